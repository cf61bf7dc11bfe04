#!/usr/bin/python3
"""The CPack bundle (springbench-<version>-Linux.tar.gz) on a machine without the build: the
package is made from this build tree into a fresh folder and extracted there, then its programs
run from another folder with a bare environment (env -i, PATH=/usr/bin:/bin). Every shared library
the dynamic loader resolves for a bundled program must come from the bundle's lib/ or be one the
host provides itself (glibc, the GPU driver); the bundle's springbench must compute the same
final states as the build's, its cpu_omp the same bits as its cpu_naive, its report tool must read
what it wrote, and its springbench_tests must drive its springbench."""
import glob
import os
import re
import shutil
import subprocess
import tarfile
import tempfile
import unittest

import h5py
import numpy as np

BINARY = os.environ.get("SPRINGBENCH_BINARY")
# What the host provides: glibc (with its loader), the NVIDIA driver's libraries and NCCL (which
# cuda_multi loads at run time where it needs it).
HOST_OWN = re.compile(r"^(ld-linux|linux-vdso|lib(c|m|dl|pthread|rt|resolv|util|anl|mvec|nsl|BrokenLocale|thread_db)"
                      r"\.so|libcuda\.so|libnvidia-|libEGL_nvidia|libGLX_nvidia|libnccl\.so)")
BARE = {"PATH": "/usr/bin:/bin"}


def build_dir():
    """The build tree the program came from: the folder above it that holds CPackConfig.cmake."""
    d = os.path.dirname(os.path.abspath(BINARY))
    while d != os.path.dirname(d):
        if os.path.isfile(os.path.join(d, "CPackConfig.cmake")):
            return d
        d = os.path.dirname(d)
    return None


def cache_value(build, name):
    with open(os.path.join(build, "CMakeCache.txt")) as f:
        for line in f:
            if line.startswith(name + ":"):
                return line.split("=", 1)[1].strip()
    return None


def needed(path):
    out = subprocess.run(["readelf", "-d", path], capture_output=True, text=True, check=True).stdout
    return re.findall(r"\(NEEDED\)\s+Shared library: \[([^\]]+)\]", out), out


@unittest.skipIf(BINARY is None, "springbench is not built (set SPRINGBENCH_BINARY)")
class Bundle(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.build = build_dir()
        if cls.build is None:
            raise unittest.SkipTest(f"no CPackConfig.cmake above {BINARY}")
        cls.tmp = tempfile.mkdtemp(prefix="bundle_")
        cpack = cache_value(cls.build, "CMAKE_CPACK_COMMAND") or "cpack"
        packages = os.path.join(cls.tmp, "packages")
        cls.cpack = subprocess.run([cpack, "-G", "TGZ", "--config", os.path.join(cls.build, "CPackConfig.cmake"),
                                    "-B", packages], capture_output=True, text=True)
        cls.archives = glob.glob(os.path.join(packages, "*.tar.gz"))
        cls.version = cache_value(cls.build, "CMAKE_PROJECT_VERSION")
        cls.root = None
        if cls.cpack.returncode == 0 and len(cls.archives) == 1:
            with tarfile.open(cls.archives[0]) as tar:
                tops = {m.name.split("/")[0] for m in tar.getmembers()}
                tar.extractall(os.path.join(cls.tmp, "host"))
            if len(tops) == 1:
                cls.root = os.path.join(cls.tmp, "host", tops.pop())
        shutil.rmtree(packages, ignore_errors=True)  # the archive's staging copy: not needed
        cls.work = os.path.join(cls.tmp, "elsewhere")
        os.makedirs(cls.work)

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.tmp, ignore_errors=True)

    def setUp(self):
        self.assertEqual(self.cpack.returncode, 0, self.cpack.stdout + self.cpack.stderr)
        self.assertIsNotNone(self.root, "the archive has not one top folder")

    def bare(self, *cmd, env=None):
        """A bundled program run from another folder with a bare environment."""
        return subprocess.run(list(cmd), capture_output=True, text=True, cwd=self.work, env=dict(BARE, **(env or {})),
                              timeout=600)

    def programs(self):
        names = ["springbench"] + [p for p in ("springbench_microbench", "springbench_tests")
                                   if os.path.exists(os.path.join(os.path.dirname(BINARY), p))]
        return [os.path.join(self.root, "bin", n) for n in names]

    def test_the_archive_is_named_and_laid_out_for_a_user(self):
        self.assertEqual(os.path.basename(self.archives[0]), f"springbench-{self.version}-Linux.tar.gz")
        self.assertEqual(os.path.basename(self.root), f"springbench-{self.version}-Linux")
        for rel in ("bin/springbench_env.sh", "bin/springbench_report", "bin/springbench_gpu_session",
                    "share/springbench/scripts/report.py", "share/springbench/scripts/springbench_report/cli.py",
                    "share/springbench/scripts/paper_tables.csv", "share/springbench/scripts/gpu_session.sh"):
            self.assertTrue(os.path.isfile(os.path.join(self.root, rel)), rel)
        for program in self.programs():
            self.assertTrue(os.access(program, os.X_OK), program)

    def test_every_library_comes_from_the_bundle_or_the_host(self):
        lib = os.path.join(self.root, "lib")
        for program in self.programs():
            with self.subTest(program=os.path.basename(program)):
                names, dynamic = needed(program)
                # NCCL is loaded at run time (dlopen), so that a host without it runs everything else.
                self.assertEqual([n for n in names if n.startswith("libnccl")], [])
                self.assertIn("(RPATH)              Library rpath: [$ORIGIN/../lib]", dynamic)
                self.assertNotIn("RUNPATH", dynamic)
                p = self.bare("ldd", program)
                self.assertEqual(p.returncode, 0, p.stderr)
                self.assertNotIn("not found", p.stdout)
                for line in p.stdout.splitlines():
                    m = re.match(r"\s*(\S+) => (\S+)", line)
                    if not m:
                        continue
                    name, path = m.groups()
                    if HOST_OWN.match(name):
                        self.assertFalse(os.path.realpath(path).startswith(self.root), f"{name} is bundled")
                    else:
                        self.assertEqual(os.path.dirname(os.path.realpath(path)), os.path.realpath(lib),
                                         f"{name} resolves to {path}, outside the bundle")
        # The vendor-neutral GL/EGL dispatch travels (a GPU host may have only NVIDIA's parts); the
        # host's own libraries do not.
        build_needs, _ = needed(BINARY)
        bundled = set(os.listdir(lib))
        if "libEGL.so.1" in build_needs:
            self.assertLessEqual({"libEGL.so.1", "libOpenGL.so.0", "libGLdispatch.so.0"}, bundled)
        self.assertEqual([n for n in bundled if HOST_OWN.match(n)], [])

    def test_the_bundled_program_lists_runs_and_computes_what_the_build_does(self):
        sb = os.path.join(self.root, "bin", "springbench")
        p = self.bare(sb, "list")
        self.assertEqual(p.returncode, 0, p.stderr)
        self.assertRegex(p.stdout, r"\n  cpu_naive +available ")
        self.assertRegex(p.stdout, r"\n  cpu_omp +available ")
        self.assertEqual(self.bare(sb, "--version").stdout, subprocess.run([BINARY, "--version"], capture_output=True,
                                                                           text=True).stdout)
        sweep = ["run", "--backend", "cpu_naive,cpu_omp", "--integrator", "explicit_euler,rk4", "--grid", "16",
                 "--frames", "5", "--warmup", "1", "--threads", "1", "--render", "off", "--quiet"]
        p = self.bare(sb, *sweep, "--out", "bundle.h5")
        self.assertEqual(p.returncode, 0, p.stderr)
        built = os.path.join(self.work, "build.h5")
        subprocess.run([BINARY, *sweep, "--out", built], capture_output=True, check=True)
        with h5py.File(os.path.join(self.work, "bundle.h5")) as f, h5py.File(built) as g:
            final = {}
            for integrator in ("explicit_euler", "rk4"):
                naive = final[integrator] = f[f"runs/cpu_naive/{integrator}/16/final_positions"][()]
                np.testing.assert_array_equal(naive, g[f"runs/cpu_naive/{integrator}/16/final_positions"][()])
                np.testing.assert_array_equal(f[f"runs/cpu_omp/{integrator}/16/final_positions"][()], naive)
            self.assertFalse(np.array_equal(final["explicit_euler"], final["rk4"]), "the runs computed nothing")
        # The bundle's report tool reads the file (with whichever python3 on PATH has its modules).
        p = self.bare(os.path.join(self.root, "bin", "springbench_report"), "bundle.h5", "--out", "report",
                      "--title", "bundle")
        self.assertEqual(p.returncode, 0, p.stdout + p.stderr)
        with open(os.path.join(self.work, "report", "REPORT.md")) as f:
            report = f.read()
        self.assertIn("# springbench report: bundle", report)
        self.assertIn("cpu_omp", report)

    def test_the_bundled_session_runs_the_bundled_programs(self):
        # The cpu phase needs no GPU: from the bundle's own launcher, it takes the bundle's programs.
        if not os.path.exists(os.path.join(self.root, "bin", "springbench_microbench")):
            self.skipTest("springbench_microbench is not built")
        out = os.path.join(self.work, "session")
        p = self.bare(os.path.join(self.root, "bin", "springbench_gpu_session"), "cpu",
                      env={"OUT": out, "CPU_THREADS": "1", "CPU_GRIDS": "32"})
        self.assertEqual(p.returncode, 0, p.stdout + p.stderr)
        self.assertIn(f"gpu_session: programs: {self.root}/bin ", p.stdout)
        self.assertIn("gpu_session: every step passed", p.stdout)
        with h5py.File(os.path.join(out, "cpu", "scaling_t1.h5")) as f:
            self.assertEqual(list(f["runs"]), ["cpu_omp"])
            self.assertEqual(list(f["runs/cpu_omp/semi_implicit_euler"]), ["32"])
            self.assertIn(self.root, str(f.attrs["command_line"]))
        with open(os.path.join(out, "cpu", "cpu_reference.json")) as f:
            self.assertIn("frame/cpu_scalar_reference/semi_implicit_euler/512", f.read())

    def test_the_bundled_tests_drive_the_bundled_program(self):
        tests = os.path.join(self.root, "bin", "springbench_tests")
        if not os.path.exists(tests):
            self.skipTest("springbench_tests is not built")
        # The environment script names the bundle's springbench for them, and puts bin/ on PATH.
        p = self.bare("bash", "-c", f'source "{self.root}/bin/springbench_env.sh" && echo "$SPRINGBENCH_BINARY" && '
                      "command -v springbench_tests")
        self.assertEqual(p.returncode, 0, p.stderr)
        sb = os.path.join(self.root, "bin", "springbench")
        self.assertEqual(p.stdout.split(), [sb, tests])
        p = self.bare(tests, "--gtest_filter=Driver.VersionSaysTheCommitItWasBuiltFrom:"
                      "Driver.SweepWritesEveryRunWithItsDataAndPrintsASummary", env={"SPRINGBENCH_BINARY": sb})
        self.assertEqual(p.returncode, 0, p.stdout[-3000:])
        self.assertIn("[  PASSED  ] 2 tests.", p.stdout)


if __name__ == "__main__":
    unittest.main()
