#!/usr/bin/python3
"""scripts/ingest_device_session.sh on a session's output made here: small real CPU and llvmpipe
sweeps under the names device_session.sh gives them (sweep_roofline.h5, sweep_stiff.h5,
render.h5, and logs.tar.gz with scaling_t<T>.h5 and gl_tile_<WxH>.h5). The reports must be
written where the script says, from those files (the thread-scaling table from the scaling files,
the work-group table from the tiles), a missing input must be said and not fail, and an existing
result folder must be refused and left as it was."""
import os
import shutil
import subprocess
import tarfile
import tempfile
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
SCRIPTS = os.path.join(ROOT, "scripts")
SCRIPT = os.path.join(SCRIPTS, "ingest_gpu_session.sh")
BINARY = os.environ.get("SPRINGBENCH_BINARY")


def sweep(out, *args):
    subprocess.run([BINARY, "run", "--quiet", "--render", "off", "--frames", "4", "--warmup", "1", "--out", out,
                    *args], check=True, capture_output=True)


@unittest.skipIf(BINARY is None, "springbench is not built (set SPRINGBENCH_BINARY)")
class Ingest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.mkdtemp(prefix="ingest_")
        cls.came_back = os.path.join(cls.tmp, "out")
        logs = os.path.join(cls.tmp, "logs")
        os.makedirs(cls.came_back)
        os.makedirs(logs)
        sweep(os.path.join(cls.came_back, "sweep_roofline.h5"), "--backend", "cpu_omp,gl_compute", "--integrator",
              "explicit_euler", "--grid", "16", "--threads", "1")
        sweep(os.path.join(cls.came_back, "sweep_stiff.h5"), "--scenario", "stiff_cloth", "--backend", "cpu_omp",
              "--integrator", "semi_implicit_euler", "--grid", "16", "--threads", "1")
        for t in (1, 2):
            sweep(os.path.join(logs, f"scaling_t{t}.h5"), "--backend", "cpu_omp", "--integrator",
                  "semi_implicit_euler", "--grid", "16", "--threads", str(t))
        # The largest team again with streaming stores, into the same file, as the session does (a
        # vector path is needed; the scalar one refuses them).
        listing = subprocess.run([BINARY, "list"], capture_output=True, text=True).stdout
        cls.streaming = "cpu_simd_supported: avx" in listing
        if cls.streaming:
            sweep(os.path.join(logs, "scaling_t2.h5"), "--backend", "cpu_omp", "--integrator", "semi_implicit_euler",
                  "--grid", "16", "--threads", "2", "--cpu-stream-stores", "on")
        sweep(os.path.join(logs, "gl_tile_8x4.h5"), "--backend", "gl_compute", "--integrator", "explicit_euler",
              "--grid", "16", "--workgroup", "8x4")
        # The session's A/B step (issue 17): the gate of two builds, here one build against itself.
        microbench = os.path.join(os.path.dirname(BINARY), "springbench_microbench")
        if os.path.exists(microbench):
            with open(os.path.join(logs, "ab.log"), "w") as fh:
                subprocess.run(["bash", os.path.join(SCRIPTS, "perf_ab.sh"), "--binaries", microbench, microbench,
                                "--backends", "cpu_naive", "--integrators", "explicit_euler", "--grids", "16",
                                "--rounds", "3", "--reps", "3", "--out", os.path.join(logs, "ab")],
                               stdout=fh, stderr=subprocess.STDOUT, check=True)
        with open(os.path.join(logs, "sweep.log"), "w") as fh:
            fh.write("==== roofline: springbench run --grid 16\n==== roofline: exit 0 after 1 s\n")
        with tarfile.open(os.path.join(cls.came_back, "logs.tar.gz"), "w:gz") as tar:
            tar.add(logs, arcname=".")
        cls.result = os.path.join(cls.tmp, "result")
        cls.p = subprocess.run(["bash", SCRIPT, cls.came_back, cls.result, "test card"], capture_output=True,
                               text=True)

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.tmp, ignore_errors=True)

    def read(self, rel):
        with open(os.path.join(self.result, rel)) as fh:
            return fh.read()

    def test_reports_from_the_files_that_came_back(self):
        self.assertEqual(self.p.returncode, 0, self.p.stdout + self.p.stderr)
        main = self.read("REPORT.md")
        self.assertIn("# springbench report: test card", main)
        self.assertIn("sweep_roofline.h5", main)
        # The thread scaling from the two scaling files, 1 and 2 threads.
        self.assertIn("logs/scaling_t1.h5", main)
        self.assertIn("logs/scaling_t2.h5", main)
        if self.streaming:
            self.assertIn("- 16², semi_implicit_euler, cpu_omp+streaming: ", main)
        self.assertIn("# springbench report: test card: stiff_cloth", self.read("stiff/REPORT.md"))
        tiles = self.read("gl_tiles.md")
        self.assertIn("| gl_compute/explicit_euler/16 | 8x4 |", tiles)
        self.assertIn("| gl_compute/explicit_euler/16 | 256 |", tiles)  # the roofline's run, the default

    def test_the_ab_gate_verdict_is_shown(self):
        if not os.path.exists(os.path.join(os.path.dirname(BINARY), "springbench_microbench")):
            self.skipTest("springbench_microbench is not built")
        self.assertIn("ingest: the GPU A/B gate (logs/ab/gate.txt", self.p.stdout)
        self.assertIn("perf_ab: pass", self.p.stdout)
        self.assertIn("frame/cpu_naive/explicit_euler/16", self.read("logs/ab/gate.txt"))

    def test_what_did_not_come_back_is_said(self):
        self.assertIn("no render.h5: no report in", self.p.stdout)
        self.assertIn("no snapshots.tar.gz came back", self.p.stdout)
        self.assertIn("no profile.tar.gz came back", self.p.stdout)
        self.assertFalse(os.path.exists(os.path.join(self.result, "render")))
        self.assertIn("==== roofline: exit 0 after 1 s", self.p.stdout)

    def test_an_existing_result_folder_is_refused_and_kept(self):
        before = self.read("REPORT.md")
        p = subprocess.run(["bash", SCRIPT, self.came_back, self.result, "again"], capture_output=True, text=True)
        self.assertEqual(p.returncode, 2)
        self.assertEqual(p.stderr.strip().count("\n"), 0)
        self.assertIn("exists already (never overwritten)", p.stderr)
        self.assertEqual(self.read("REPORT.md"), before)

    def test_without_the_roofline_the_scaling_has_a_report_of_its_own(self):
        # As when the session's time ran out before the roofline (or its sweep failed): only the
        # logs came back, with the thread-scaling files in them.
        only_logs = os.path.join(self.tmp, "only_logs")
        os.makedirs(only_logs)
        shutil.copy(os.path.join(self.came_back, "logs.tar.gz"), only_logs)
        result = os.path.join(self.tmp, "result_cpu")
        p = subprocess.run(["bash", SCRIPT, only_logs, result, "cpu only"], capture_output=True, text=True)
        self.assertEqual(p.returncode, 0, p.stdout + p.stderr)
        self.assertIn("no sweep_roofline.h5: the thread scaling's report is in", p.stdout)
        with open(os.path.join(result, "cpu", "REPORT.md")) as fh:
            text = fh.read()
        self.assertIn("# springbench report: cpu only: cpu_omp's thread scaling", text)
        self.assertIn("logs/scaling_t2.h5", text)
        self.assertFalse(os.path.exists(os.path.join(result, "REPORT.md")))

    def test_the_profile_is_kept_once(self):
        # The session's logs.tar.gz holds its profile/ as well as profile.tar.gz does: one copy is kept.
        came_back, result = os.path.join(self.tmp, "out_profile"), os.path.join(self.tmp, "result_profile")
        packed = os.path.join(self.tmp, "packed_profile")
        os.makedirs(os.path.join(packed, "profile", "exact2048"))
        os.makedirs(came_back)
        with open(os.path.join(packed, "profile", "exact2048", "grid.txt"), "w") as fh:
            fh.write("2048\n")
        for name in ("logs", "profile"):
            with tarfile.open(os.path.join(came_back, f"{name}.tar.gz"), "w:gz") as tar:
                tar.add(os.path.join(packed, "profile"), arcname="profile" if name == "profile" else "./profile")
        p = subprocess.run(["bash", SCRIPT, came_back, result, "test card"], capture_output=True, text=True)
        self.assertIn("logs/profile is profile/ again: removed", p.stdout, p.stdout + p.stderr)
        self.assertFalse(os.path.exists(os.path.join(result, "logs", "profile")))
        self.assertTrue(os.path.isfile(os.path.join(result, "profile", "exact2048", "grid.txt")))

    def test_a_missing_folder_is_one_line(self):
        p = subprocess.run(["bash", SCRIPT, os.path.join(self.tmp, "nothing"), os.path.join(self.tmp, "r2"), "t"],
                           capture_output=True, text=True)
        self.assertEqual(p.returncode, 2)
        self.assertIn("is not a folder", p.stderr)
        self.assertFalse(os.path.exists(os.path.join(self.tmp, "r2")))


if __name__ == "__main__":
    unittest.main()
