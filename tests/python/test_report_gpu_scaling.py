#!/usr/bin/python3
"""Tests of report.py's multi-GPU scaling of cuda_multi (unittest; CTest runs this file with
/usr/bin/python3).

- StrongAndWeak: strong.h5 and weak.h5 written here as springbench writes them (the backend's
  attributes as text, as cuda_multi records them; sweeps with cuda_device_count), as the session's
  scaling phase makes them: gpu_scaling.csv's speed-ups and efficiencies against the 1-GPU run, a
  grid without a 1-GPU run and one whose 1-GPU run failed said so, the weak series of 4096² per
  GPU across the two files, fast math apart from exact, the targets met, missed and not measured
  (gpu_scaling_targets.csv), the plot and the section.
- NoMultiGpuRuns: a sweep without cuda_multi runs writes no gpu_scaling file and no section.
- WeakGrid: the grids of equal nodes per GPU.
"""

import os
import sys
import tempfile
import unittest

import h5py
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
SOURCE_DIR = os.environ.get("SPRINGBENCH_SOURCE_DIR", ROOT)
sys.path.insert(0, os.path.join(SOURCE_DIR, "scripts"))
from test_report import markdown_table, read_csv, run_report, write_file, write_run  # noqa: E402
import report  # noqa: E402

EXACT = ("exact: -fmad=false with IEEE division and square root, so the GPU rounds every operation as cpu_naive "
         "(built with -ffp-contract=off) does: bit-identical to it")
FAST = ("fast: --use_fast_math (fused multiply-add, approximate division and square root, denormals flushed to "
        "zero); not bit-identical to cpu_naive, checked by springbench agree against its bound")
NCCL = "nccl: NCCL 2.21.5, ncclSend/ncclRecv of the two rows, communicators from ncclCommInitAll"
COPY = "copy: cudaMemcpyAsync on the receiving slab's exchange stream"
# What the sweeps of a host with 8 GPUs record of cuda_multi's environment (text, as every
# backend environment value is).
SWEEP = {"cuda_device_count": "8", "cuda_device": "NVIDIA H100 80GB HBM3", "nccl_version": "2.21.5"}


def multi(n, gpus, per_pass, busbw=None, integrator="semi_implicit_euler", math="exact", halo=0.01, status="ok",
          reason="", passes=1):
    """A cuda_multi run of `gpus` slabs on `gpus` GPUs, as `springbench run --backend cuda_multi
    --slabs G` stores it: label cuda_multi+slabsG, the backend's attributes as text (format_fixed's
    digits), every frame `per_pass` x passes ms."""
    label = f"cuda_multi+slabs{gpus}" + ("+fast" if math == "fast" else "")
    # 7 warm-up frames three times slower than the 5 measured ones, so that the backend's own
    # sim_ms_per_pass_median (over every frame it stepped) is 3 x per_pass: the table must drop them.
    sim = [3 * per_pass * passes] * 7 + [per_pass * passes] * 5 if status == "ok" else []  # a failed start steps none
    attrs = {"render": "off", "scenario_name": "paper", "substeps": 1, "passes_per_substep": passes,
             "diagnostics_every": 1000}
    if status == "ok":
        attrs.update({
            "precision": "float32", "cuda_math": EXACT if math == "exact" else FAST, "slabs": str(gpus),
            "slab_rows": ",".join([str(n // gpus)] * gpus), "halo_rows": "2", "gpus": str(gpus), "processes": "1",
            "slab_devices": ",".join(str(g) for g in range(gpus)), "cuda_device": "NVIDIA H100 80GB HBM3",
            "halo_transport": NCCL if gpus > 1 else COPY, "block": "32x8", "registers_per_thread": "40",
            "bytes_per_substep": str(n * n * 64), "passes_per_frame": str(passes),
            "halo_exchange_ms_median": f"{halo * passes:.4f}", "halo_exchange_ms_max": f"{halo * passes:.4f}",
            "halo_exchange_frames": "12", "halo_exchange_ms_per_pass_median": f"{halo:.5f}",
            "sim_ms_per_pass_median": f"{3 * per_pass:.5f}"})
        if gpus > 1:
            attrs.update({"nccl_version": "2.21.5", "nccl_nvls_enable": "0 (set by springbench)"})
            attrs["nccl_allreduce_busbw_gbs"] = busbw
            if busbw is not None and not busbw.startswith("not measured"):
                attrs["nccl_allreduce_method"] = "ncclAllReduce in place, float sum of 64 MiB per rank"
    return dict(label=label, integrator=integrator, n=n, sim=sim, status=status, reason=reason, warmup=7,
                frame=0 if status != "ok" else -1, backend="cuda_multi", attrs=attrs)


def write_sweep(path, runs):
    write_file(path, [], sweep_attrs=SWEEP, root_attrs={
        "command_line": "springbench run --backend cuda_multi --slabs 8 --render off --out strong.h5"})
    with h5py.File(path, "a") as f:
        for r in runs:
            write_run(f, **r)
            g = f[f"runs/{r['label']}/{r['integrator']}/{r['n']}"]
            checked = np.full(len(r["sim"]), np.nan)
            if len(checked):
                checked[-1] = 0.5  # the last frame is always checked
            g["diagnostics_ms"] = checked


class StrongAndWeak(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory()
        t = cls.tmp.name
        cls.strong, cls.weak = os.path.join(t, "strong.h5"), os.path.join(t, "weak.h5")
        write_sweep(cls.strong, [
            # 2048²: no 1-GPU run.
            multi(2048, 2, 1.0, "41.5"), multi(2048, 4, 0.6, "80.0"),
            multi(8192, 1, 8.0), multi(8192, 2, 4.2, "41.5"), multi(8192, 4, 2.5, "80.25"),
            multi(8192, 8, 1.25, "150.5"),
            # 16384²: the 1-GPU run failed at its start, before the backend recorded its attributes.
            multi(16384, 1, 0.0, status="failed", reason="grid 16384^2 needs 27.0 GB on GPU 0"),
            multi(16384, 8, 5.0, "not measured: the all-reduces took no measurable time"),
            # rk4: four passes a frame, no run at the targets' places.
            multi(1024, 1, 3.0, integrator="rk4", passes=4), multi(1024, 2, 1.6, "41.5", integrator="rk4", passes=4),
            # Fast math is its own series: no 1-GPU fast run, so no speed-up against the exact one.
            multi(8192, 2, 3.9, "41.5", math="fast"),
            # Another backend in the same file is no part of it.
            dict(label="cuda_naive", integrator="explicit_euler", n=64, sim=[1.0] * 12),
        ])
        # The weak series of 4096² per GPU; its 8192² on 4 GPUs is strong.h5's run.
        write_sweep(cls.weak, [multi(4096, 1, 2.0), multi(5793, 2, 2.1, "40.0"), multi(11585, 8, 2.5, "150.0")])
        cls.out = os.path.join(t, "report")
        cls.status, cls.err = run_report([cls.strong, cls.weak, "--out", cls.out])
        cls.rows = {}
        for r in read_csv(os.path.join(cls.out, "gpu_scaling.csv")):
            cls.rows[(r["integrator"], r["cuda_math"], int(r["grid"]), r["gpus"])] = r
        cls.targets = read_csv(os.path.join(cls.out, "gpu_scaling_targets.csv"))
        with open(os.path.join(cls.out, "REPORT.md"), encoding="utf-8") as f:
            cls.text = f.read()

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def row(self, n, gpus, integrator="semi_implicit_euler", math="exact"):
        return self.rows[(integrator, math, n, str(gpus))]

    def test_succeeds(self):
        self.assertEqual(self.status, 0, self.err)

    def test_one_row_per_cuda_multi_run_and_no_other(self):
        self.assertEqual(len(self.rows), 14)
        self.assertNotIn("cuda_naive", {r["backend"] for r in self.rows.values()})
        r = self.row(8192, 8)
        self.assertEqual((r["scenario"], r["slabs"], r["processes"], r["transport"], r["backend"], r["status"]),
                         ("paper", "8", "1", "nccl", "cuda_multi+slabs8", "ok"))
        self.assertEqual(float(r["ms_per_pass"]), 1.25)
        self.assertEqual(float(r["halo_exchange_ms_per_pass_median"]), 0.01)
        self.assertEqual(float(r["nccl_allreduce_busbw_gbs"]), 150.5)
        self.assertTrue(r["input"].endswith("strong.h5"))
        self.assertTrue(self.row(11585, 8)["input"].endswith("weak.h5"))
        rk4 = self.row(1024, 2, "rk4")
        self.assertEqual(rk4["passes_per_frame"], "4")
        self.assertEqual(float(rk4["halo_exchange_ms_median"]), 0.04)

    def test_strong_scaling_against_the_one_gpu_run(self):
        for gpus, ms in ((1, 8.0), (2, 4.2), (4, 2.5), (8, 1.25)):
            r = self.row(8192, gpus)
            self.assertEqual(r["strong_baseline"], "cuda_multi+slabs1")
            self.assertEqual(float(r["strong_speedup"]), 8.0 / ms)
            self.assertEqual(float(r["strong_efficiency"]), 8.0 / (gpus * ms))
            self.assertEqual(r["strong_note"], "")
        self.assertEqual(float(self.row(8192, 8)["strong_efficiency"]), 0.8)
        rk4 = self.row(1024, 2, "rk4")
        self.assertEqual(float(rk4["strong_speedup"]), 3.0 / 1.6)
        self.assertEqual(float(rk4["strong_efficiency"]), 3.0 / (2 * 1.6))

    def test_a_missing_or_failed_one_gpu_run_is_said_and_nothing_is_filled_in(self):
        for gpus in (2, 4):
            r = self.row(2048, gpus)
            self.assertEqual(r["strong_note"], "no 1-GPU run at 2048²")
            self.assertEqual((r["strong_baseline"], r["strong_speedup"], r["strong_efficiency"]), ("", "", ""))
            self.assertEqual(float(r["ms_per_pass"]), {2: 1.0, 4: 0.6}[gpus])  # its own time stands
        failed = self.row(16384, 1)  # its GPUs from its label and the sweep, as the backend chose them
        self.assertEqual((failed["status"], failed["slabs"], failed["ms_per_pass"]),
                         ("failed: grid 16384^2 needs 27.0 GB on GPU 0", "1", ""))
        r = self.row(16384, 8)
        self.assertEqual(r["strong_note"], "the 1-GPU run at 16384² (cuda_multi+slabs1): failed: grid 16384^2 needs "
                                           "27.0 GB on GPU 0")
        self.assertEqual(r["strong_speedup"], "")
        self.assertEqual(r["nccl_allreduce_busbw_gbs"], "")
        self.assertEqual(r["nccl_allreduce_busbw_note"], "not measured: the all-reduces took no measurable time")
        self.assertEqual(self.row(8192, 1)["nccl_allreduce_busbw_note"], "not recorded (copy transport: no NCCL)")
        fast = self.row(8192, 2, math="fast")
        self.assertEqual(fast["strong_note"], "no 1-GPU run at 8192²")
        self.assertEqual(fast["strong_speedup"], "")

    def test_weak_scaling_over_equal_nodes_per_gpu_across_the_files(self):
        for n, gpus, ms in ((4096, 1, 2.0), (5793, 2, 2.1), (8192, 4, 2.5), (11585, 8, 2.5)):
            r = self.row(n, gpus)
            self.assertEqual((r["weak_grid_per_gpu"], r["weak_nodes_per_gpu"], r["weak_baseline"]),
                             ("4096", str(4096 * 4096), "cuda_multi+slabs1"), n)
            self.assertEqual(float(r["weak_efficiency"]), 2.0 / ms)
        # Runs of no weak series with two GPU counts are left out of it.
        for n, gpus in ((8192, 1), (8192, 2), (8192, 8), (2048, 2), (16384, 8)):
            r = self.row(n, gpus)
            self.assertEqual((r["weak_grid_per_gpu"], r["weak_efficiency"]), ("", ""), (n, gpus))

    def test_the_targets_met_missed_and_not_measured(self):
        got = {(t["integrator"], t["cuda_math"], t["target"]): t for t in self.targets}
        self.assertEqual(len(self.targets), 6)
        strong = got[("semi_implicit_euler", "exact", "strong")]
        self.assertEqual((strong["grid"], strong["gpus"], strong["backend"], strong["verdict"]),
                         ("8192", "8", "cuda_multi+slabs8", "met"))
        self.assertEqual(float(strong["efficiency"]), 0.8)
        self.assertEqual(float(strong["least_efficiency"]), 0.7)
        weak = got[("semi_implicit_euler", "exact", "weak")]
        self.assertEqual((weak["grid"], weak["grid_per_gpu"], weak["gpus"], weak["verdict"]),
                         ("11585", "4096", "8", "missed"))
        self.assertEqual(float(weak["efficiency"]), 0.8)
        for key, note in (
                (("rk4", "exact", "strong"), "no cuda_multi run at 8192² on 8 GPUs"),
                (("rk4", "exact", "weak"), "no cuda_multi run at 4096² per GPU on 8 GPUs (11585²)"),
                (("semi_implicit_euler", "fast", "strong"), "no cuda_multi run at 8192² on 8 GPUs")):
            self.assertEqual((got[key]["verdict"], got[key]["note"], got[key]["efficiency"]),
                             ("not measured", note, ""), key)
        self.assertEqual(self.row(8192, 8)["target"], "strong scaling >= 70%: met")
        self.assertEqual(self.row(11585, 8)["target"], "weak scaling >= 85%: missed")
        self.assertEqual(self.row(8192, 4)["target"], "")

    def test_a_target_whose_baseline_is_missing_is_not_measured(self):
        with tempfile.TemporaryDirectory() as t:
            h5 = os.path.join(t, "weak.h5")
            write_sweep(h5, [multi(5793, 2, 2.1, "40.0"), multi(11585, 8, 2.5, "150.0")])
            out = os.path.join(t, "report")
            status, err = run_report([h5, "--out", out])
            self.assertEqual(status, 0, err)
            weak = [r for r in read_csv(os.path.join(out, "gpu_scaling_targets.csv")) if r["target"] == "weak"]
            self.assertEqual([(r["verdict"], r["note"], r["efficiency"]) for r in weak],
                             [("not measured", "no 1-GPU run at 4096²", "")])
            rows = read_csv(os.path.join(out, "gpu_scaling.csv"))
            self.assertEqual({r["weak_note"] for r in rows}, {"no 1-GPU run at 4096²"})
            self.assertEqual({r["weak_efficiency"] for r in rows}, {""})

    def test_a_run_in_both_files_is_one_line_and_exit_2(self):
        # Why the session does not run 8192² on 4 GPUs into weak.h5 again: each run comes from one file.
        with tempfile.TemporaryDirectory() as t:
            again = os.path.join(t, "weak.h5")
            write_sweep(again, [multi(8192, 4, 2.5, "80.25")])
            out = os.path.join(t, "report")
            status, err = run_report([self.strong, again, "--out", out])
            self.assertEqual(status, 2)
            self.assertEqual(len(err.strip().splitlines()), 1, err)
            self.assertIn("run /runs/cuda_multi+slabs4/semi_implicit_euler/8192 is in both", err)
            self.assertFalse(os.path.exists(out))

    def test_the_section_plot_and_manifest(self):
        self.assertIn("## Multi-GPU scaling of cuda_multi", self.text)
        header, body = markdown_table(self.text, "## Multi-GPU scaling of cuda_multi")
        r = next(b for b in body if b[header.index("N")] == "2048²" and b[header.index("GPUs")] == "2")
        self.assertEqual(r[header.index("strong speed-up")], "no 1-GPU run at 2048²")
        r = next(b for b in body if b[header.index("N")] == "8192²" and b[header.index("GPUs")] == "8")
        self.assertEqual(r[header.index("strong efficiency")], "80.0%")
        self.assertEqual(r[header.index("NCCL all-reduce bus GB/s")], "150.5")
        self.assertIn("CSV: [gpu_scaling.csv](gpu_scaling.csv)", self.text)
        self.assertIn("CSV: [gpu_scaling_targets.csv](gpu_scaling_targets.csv)", self.text)
        self.assertIn("(gpu_scaling.png)", self.text)
        with open(os.path.join(self.out, "gpu_scaling.png"), "rb") as f:
            self.assertEqual(f.read(8), b"\x89PNG\r\n\x1a\n")
        with open(os.path.join(self.out, ".report_files"), encoding="utf-8") as f:
            written = f.read().split()
        for name in ("gpu_scaling.csv", "gpu_scaling_targets.csv", "gpu_scaling.png"):
            self.assertIn(name, written)


class NoMultiGpuRuns(unittest.TestCase):
    def test_no_gpu_scaling_files_or_section(self):
        with tempfile.TemporaryDirectory() as t:
            h5 = os.path.join(t, "sweep.h5")
            write_file(h5, [dict(label="cuda_naive", integrator="explicit_euler", n=64, sim=[1.0] * 12),
                            dict(label="cpu_omp", integrator="explicit_euler", n=64, sim=[2.0] * 12)])
            out = os.path.join(t, "report")
            status, err = run_report([h5, "--out", out])
            self.assertEqual(status, 0, err)
            self.assertEqual([n for n in os.listdir(out) if n.startswith("gpu_scaling")], [])
            with open(os.path.join(out, "REPORT.md"), encoding="utf-8") as f:
                self.assertNotIn("Multi-GPU scaling", f.read())


class WeakGrid(unittest.TestCase):
    def test_equal_nodes_per_gpu(self):
        for n, gpus in ((4096, 1), (5793, 2), (8192, 4), (11585, 8)):
            self.assertEqual(report.weak_grid_per_gpu(n, gpus), 4096)
        self.assertEqual(report.weak_grid_per_gpu(16384, 4), 8192)
        self.assertIsNone(report.weak_grid_per_gpu(5792, 2))  # no whole N0 rounds to it
        self.assertIsNone(report.weak_grid_per_gpu(8193, 4))
        self.assertIsNone(report.weak_grid_per_gpu(4096, None))


if __name__ == "__main__":
    unittest.main()
