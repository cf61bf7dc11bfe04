#!/usr/bin/python3
"""scripts/ingest_gpu_session.sh on a session's output made here: small real CPU and llvmpipe
sweeps under the names gpu_session.sh gives them, in its phase folders (sweep/sweep.h5,
sweep/sweep_stiff.h5, roofline/roofline.h5 with a work-group file, cpu/scaling_t<T>.h5,
tests/agree.h5, baseline/ with an A/B gate, profile/). The reports must be written where the
script says, from those files (the thread-scaling table from the scaling files, the work-group
table from the shapes), what results/ does not keep must be left out, a missing input must be said
and not fail, and an existing result folder must be refused and left as it was. The scaling
phase's files (written with h5py, no binary needed) give one report of cuda_multi's scaling."""
import os
import re
import shutil
import subprocess
import sys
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


def write(path, text):
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "w") as fh:
        fh.write(text)


@unittest.skipIf(BINARY is None, "springbench is not built (set SPRINGBENCH_BINARY)")
class Ingest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.mkdtemp(prefix="ingest_")
        cls.session = os.path.join(cls.tmp, "session")
        s = {p: os.path.join(cls.session, p) for p in ("sweep", "roofline", "cpu", "tests", "baseline", "profile")}
        for d in s.values():
            os.makedirs(d)
        sweep(os.path.join(s["sweep"], "sweep.h5"), "--backend", "cpu_omp,gl_compute", "--integrator",
              "explicit_euler", "--grid", "16", "--threads", "1")
        sweep(os.path.join(s["sweep"], "sweep_stiff.h5"), "--scenario", "stiff_cloth", "--backend", "cpu_omp",
              "--integrator", "semi_implicit_euler", "--grid", "16", "--threads", "1")
        sweep(os.path.join(s["roofline"], "roofline.h5"), "--backend", "gl_compute", "--integrator", "explicit_euler",
              "--grid", "16")
        sweep(os.path.join(s["roofline"], "workgroup_8x4.h5"), "--backend", "gl_compute", "--integrator",
              "explicit_euler", "--grid", "16", "--workgroup", "8x4")
        for t in (1, 2):
            sweep(os.path.join(s["cpu"], f"scaling_t{t}.h5"), "--backend", "cpu_omp", "--integrator",
                  "semi_implicit_euler", "--grid", "16", "--threads", str(t))
        # The largest team again with streaming stores, into the same file, as the session does (a
        # vector path is needed; the scalar one refuses them).
        listing = subprocess.run([BINARY, "list"], capture_output=True, text=True).stdout
        cls.streaming = re.search(r"cpu_simd_supported\s.*avx", listing) is not None
        if cls.streaming:
            sweep(os.path.join(s["cpu"], "scaling_t2.h5"), "--backend", "cpu_omp", "--integrator",
                  "semi_implicit_euler", "--grid", "16", "--threads", "2", "--cpu-stream-stores", "on")
        subprocess.run([BINARY, "agree", "--backend", "cpu_omp", "--grid", "8", "--frames", "5", "--threads", "1",
                        "--out", os.path.join(s["tests"], "agree.h5")], check=True, capture_output=True)
        # The baseline phase's A/B gate of two builds, here one build against itself.
        microbench = os.path.join(os.path.dirname(BINARY), "springbench_microbench")
        cls.ab = os.path.exists(microbench)
        if cls.ab:
            with open(os.path.join(s["baseline"], "ab.log"), "w") as fh:
                subprocess.run(["bash", os.path.join(SCRIPTS, "perf_ab.sh"), "--binaries", microbench, microbench,
                                "--backends", "cpu_naive", "--integrators", "explicit_euler", "--grids", "16",
                                "--rounds", "3", "--reps", "3", "--out", os.path.join(s["baseline"], "ab")],
                               stdout=fh, stderr=subprocess.STDOUT, check=True)
        write(os.path.join(s["sweep"], "sweep.log"), "==== sweep gpu: springbench run --grid 16\n"
              "==== sweep gpu: exit 0 after 1 s\n")
        # A profile label: the report (not kept) and its CSV export (kept).
        write(os.path.join(s["profile"], "exact", "grid.txt"), "2048\n")
        write(os.path.join(s["profile"], "exact", "cuda_naive_explicit_euler.ncu-rep"), "binary report\n")
        # Snapshots results/ keeps (128^2, 512^2, 2048^2) and one it does not.
        for n in (64, 128):
            write(os.path.join(s["sweep"], "snapshots", f"cuda_naive_explicit_euler_{n}.png"), "png\n")
        cls.result = os.path.join(cls.tmp, "result")
        cls.p = subprocess.run(["bash", SCRIPT, cls.session, cls.result, "test card"], capture_output=True,
                               text=True)

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.tmp, ignore_errors=True)

    def read(self, rel):
        with open(os.path.join(self.result, rel)) as fh:
            return fh.read()

    def test_reports_from_the_files_that_came_back(self):
        self.assertEqual(self.p.returncode, 0, self.p.stdout + self.p.stderr)
        main = self.read("sweep/REPORT.md")
        self.assertIn("# springbench report: test card", main)
        self.assertIn("sweep.h5", main)
        # The thread scaling from the two scaling files, 1 and 2 threads.
        self.assertIn("scaling_t1.h5", main)
        self.assertIn("scaling_t2.h5", main)
        if self.streaming:
            self.assertIn("- 16², semi_implicit_euler, cpu_omp+streaming: ", main)
        self.assertIn("# springbench report: test card: stiff_cloth", self.read("sweep/stiff/REPORT.md"))
        self.assertIn("# springbench report: test card: the roofline", self.read("roofline/REPORT.md"))
        self.assertIn("# springbench report: test card: cpu_omp's thread scaling", self.read("cpu/REPORT.md"))
        shapes = self.read("roofline/workgroups.md")
        self.assertIn("| gl_compute/explicit_euler/16 | 8x4 |", shapes)
        self.assertIn("| gl_compute/explicit_euler/16 | 256 |", shapes)  # the roofline's run, the default
        self.assertIn("cpu_omp", self.read("tests/agreement.md"))

    def test_what_results_does_not_keep_is_left_out(self):
        self.assertIn("left out 1 Nsight Compute report(s)", self.p.stdout)
        self.assertFalse(os.path.exists(os.path.join(self.result, "profile", "exact",
                                                     "cuda_naive_explicit_euler.ncu-rep")))
        self.assertEqual(self.read("profile/exact/grid.txt"), "2048\n")
        snapshots = os.path.join(self.result, "sweep", "snapshots")
        self.assertTrue(os.path.isfile(os.path.join(snapshots, "cuda_naive_explicit_euler_128.png")))
        self.assertFalse(os.path.exists(os.path.join(snapshots, "cuda_naive_explicit_euler_64.png")))
        # The session's folder itself is left as it was.
        self.assertTrue(os.path.isfile(os.path.join(self.session, "sweep", "snapshots",
                                                    "cuda_naive_explicit_euler_64.png")))
        self.assertTrue(os.path.isfile(os.path.join(self.session, "profile", "exact",
                                                    "cuda_naive_explicit_euler.ncu-rep")))

    def test_the_ab_gate_verdict_is_shown(self):
        if not self.ab:
            self.skipTest("springbench_microbench is not built")
        self.assertIn("ingest: the GPU A/B gate (baseline/ab/gate.txt", self.p.stdout)
        self.assertIn("perf_ab: pass", self.p.stdout)
        self.assertIn("frame/cpu_naive/explicit_euler/16", self.read("baseline/ab/gate.txt"))

    def test_what_did_not_come_back_is_said(self):
        self.assertIn("no render/render.h5: no report in render", self.p.stdout)
        self.assertFalse(os.path.exists(os.path.join(self.result, "render")))
        self.assertIn("sweep/sweep.log:==== sweep gpu: exit 0 after 1 s", self.p.stdout)

    def test_an_existing_result_folder_is_refused_and_kept(self):
        before = self.read("sweep/REPORT.md")
        p = subprocess.run(["bash", SCRIPT, self.session, self.result, "again"], capture_output=True, text=True)
        self.assertEqual(p.returncode, 2)
        self.assertEqual(p.stderr.strip().count("\n"), 0)
        self.assertIn("exists already (never overwritten)", p.stderr)
        self.assertEqual(self.read("sweep/REPORT.md"), before)

    def test_the_cpu_phase_alone_has_its_report(self):
        # A session that ran only the cpu phase (it needs no GPU).
        only_cpu = os.path.join(self.tmp, "only_cpu")
        shutil.copytree(os.path.join(self.session, "cpu"), os.path.join(only_cpu, "cpu"))
        result = os.path.join(self.tmp, "result_cpu")
        p = subprocess.run(["bash", SCRIPT, only_cpu, result, "cpu only"], capture_output=True, text=True)
        self.assertEqual(p.returncode, 0, p.stdout + p.stderr)
        self.assertIn("no sweep/sweep.h5: no report in sweep", p.stdout)
        with open(os.path.join(result, "cpu", "REPORT.md")) as fh:
            text = fh.read()
        self.assertIn("# springbench report: cpu only: cpu_omp's thread scaling", text)
        self.assertIn("scaling_t2.h5", text)
        self.assertEqual(sorted(os.listdir(result)), ["cpu"])

    def test_a_missing_or_empty_folder_is_one_line(self):
        for name, make in (("nothing", False), ("empty", True)):
            with self.subTest(name):
                src = os.path.join(self.tmp, name)
                if make:
                    os.makedirs(src)
                dst = os.path.join(self.tmp, "r_" + name)
                p = subprocess.run(["bash", SCRIPT, src, dst, "t"], capture_output=True, text=True)
                self.assertEqual(p.returncode, 2)
                self.assertEqual(len(p.stderr.strip().splitlines()), 1, p.stderr)
                self.assertFalse(os.path.exists(dst))


class Scaling(unittest.TestCase):
    """The scaling phase's strong.h5 and weak.h5 (written with h5py as springbench writes them, so
    no binary is needed): one report of both, made again in the result folder over the session's
    own, and a one-GPU host's SKIP line said."""

    def test_one_report_of_strong_and_weak(self):
        sys.path.insert(0, HERE)
        sys.path.insert(0, SCRIPTS)
        from test_report import read_csv, run_report
        from test_report_gpu_scaling import multi, write_sweep
        with tempfile.TemporaryDirectory() as tmp:
            scaling = os.path.join(tmp, "session", "scaling")
            os.makedirs(scaling)
            write_sweep(os.path.join(scaling, "strong.h5"), [multi(8192, 1, 8.0), multi(8192, 2, 4.2, "41.5")])
            write_sweep(os.path.join(scaling, "weak.h5"), [multi(4096, 1, 2.0), multi(5793, 2, 2.1, "40.0")])
            # The session's own report, naming the host's paths.
            status, err = run_report([os.path.join(scaling, "strong.h5"), os.path.join(scaling, "weak.h5"),
                                      "--out", os.path.join(scaling, "report")])
            self.assertEqual(status, 0, err)
            result = os.path.join(tmp, "result")
            p = subprocess.run(["bash", SCRIPT, os.path.join(tmp, "session"), result, "test card"],
                               capture_output=True, text=True)
            self.assertEqual(p.returncode, 0, p.stdout + p.stderr)
            with open(os.path.join(result, "scaling", "report", "REPORT.md"), encoding="utf-8") as fh:
                self.assertIn("# springbench report: test card: cuda_multi's scaling", fh.read())
            rows = read_csv(os.path.join(result, "scaling", "report", "gpu_scaling.csv"))
            self.assertEqual(sorted(os.path.relpath(r["input"], result) for r in rows),
                             ["scaling/strong.h5", "scaling/strong.h5", "scaling/weak.h5", "scaling/weak.h5"])
            self.assertEqual({r["grid"]: r["strong_speedup"] for r in rows if r["gpus"] == "2"}["8192"],
                             repr(8.0 / 4.2))

    def test_a_one_gpu_hosts_skip_is_said(self):
        with tempfile.TemporaryDirectory() as tmp:
            write(os.path.join(tmp, "session", "scaling", "SKIP"), "SKIP: 1 GPU(s) visible here (nvidia-smi -L); "
                  "the scaling phase needs 2 or more\n")
            p = subprocess.run(["bash", SCRIPT, os.path.join(tmp, "session"), os.path.join(tmp, "result"), "t"],
                               capture_output=True, text=True)
            self.assertEqual(p.returncode, 0, p.stdout + p.stderr)
            self.assertIn("ingest: scaling: SKIP: 1 GPU(s) visible here", p.stdout)


if __name__ == "__main__":
    unittest.main()
