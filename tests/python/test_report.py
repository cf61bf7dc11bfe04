#!/usr/bin/python3
"""Tests of scripts/report.py (unittest; CTest runs this file with /usr/bin/python3).

- RealSweep: a small real CPU sweep made with the built springbench (SPRINGBENCH_BINARY), reported
  through the command line; the CSV tables are read back and checked against the HDF5 file.
- CraftedGpu: an HDF5 file written here after the schema (README "Output file") with GPU runs, a
  diverged run, a failed run, +readback runs, gl_compute and a pass-through run.
- MissingGpu, Merge, StatisticsCheck, PaperTable, CommandLine: the other promises.
"""

import contextlib
import csv
import io
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
import unittest

import h5py
import numpy as np
from PIL import Image

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
SCRIPTS = os.path.join(ROOT, "scripts")
SOURCE_DIR = os.environ.get("SPRINGBENCH_SOURCE_DIR", ROOT)
sys.path.insert(0, os.path.join(SOURCE_DIR, "scripts"))
import report  # noqa: E402

REPORT_PY = os.path.join(SOURCE_DIR, "scripts", "report.py")
PYTHON = "/usr/bin/python3"


def find_binary():
    b = os.environ.get("SPRINGBENCH_BINARY")
    if b and os.access(b, os.X_OK):
        return b
    for d in ("build-report", "build-tests", "build"):
        p = os.path.join(SOURCE_DIR, d, "bench", "springbench")
        if os.access(p, os.X_OK):
            return p
    return None


# ---- Reading what the report wrote


def read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def num(text):
    return None if text == "" else float(text)


def markdown_table(report_text, heading):
    """Header and rows (lists of cells) of the first table after a heading line."""
    lines = report_text.splitlines()
    start = lines.index(heading)
    rows = []
    for line in lines[start + 1:]:
        if line.startswith("|"):
            cells = [c.strip().replace("\\|", "|") for c in re.split(r"(?<!\\)\|", line)[1:-1]]
            rows.append(cells)
        elif rows:
            break
    header, body = rows[0], rows[2:]
    return header, body


def row_for(body, first):
    for r in body:
        if r[0] == first:
            return r
    raise AssertionError(f"no row {first!r}")


# ---- Writing a sweep file after the schema, as the driver does


def driver_percentile(values, q):
    """The driver's percentile (bench/driver/sweep.cpp), written out independently of numpy."""
    v = sorted(values)
    pos = q * (len(v) - 1)
    lo = int(math.floor(pos))
    hi = min(lo + 1, len(v) - 1)
    return v[lo] + (v[hi] - v[lo]) * (pos - lo)


def write_file(path, runs, sweep_attrs=None, root_attrs=None, extra_sweeps=()):
    root = {"springbench_version": "0.1.0", "git_commit": "0123456789ab", "date": "2026-01-01T00:00:00Z",
            "host": "gpuhost", "cpu_model": "Test CPU 9000", "cpu_cores": 16, "gpu": "NVIDIA H100 80GB HBM3, 580.00",
            "compiler": "g++ 12.2.0; nvcc 13.0", "command_line": "springbench run --grid 64,128 --out x.h5",
            "scenario_name": "paper"}
    root.update(root_attrs or {})
    with h5py.File(path, "w") as f:
        for k, v in root.items():
            f.attrs[k] = v
        f.attrs["schema_version"] = 1
        for k, attrs in enumerate([sweep_attrs or {}] + list(extra_sweeps)):
            g = f.create_group(f"sweeps/{k}")
            for kk, v in root.items():
                g.attrs[kk] = v
            g.attrs["unavailable_backends"] = ""
            for kk, v in attrs.items():
                g.attrs[kk] = v
        for r in runs:
            write_run(f, **r)


def write_run(f, label, integrator, n, sim, render=None, status="ok", warmup=2, backend=None, frame=-1,
              reason="", attrs=None, sweep=0, stored_median_error=0.0):
    sim = np.asarray(sim, dtype=np.float64)
    render = np.zeros_like(sim) if render is None else np.asarray(render, dtype=np.float64)
    frame_ms = sim + render
    g = f.create_group(f"runs/{label}/{integrator}/{n}")
    a = {"backend": backend or label.split("+")[0], "integrator": integrator, "n": n, "sweep": sweep,
         "frames": len(sim) - warmup if status == "ok" else 100, "warmup": warmup, "status": status,
         "status_reason": reason, "status_frame": frame, "render": "on", "threads": "1",
         "precision": "float32", "timer": "test timer", "converged_frame": -1, "approximation": 0,
         "scenario_name": "paper"}
    if status == "ok":
        for name, values in (("sim", sim), ("render", render), ("frame", frame_ms)):
            m = values[warmup:].tolist()
            a[f"median_{name}_ms"] = driver_percentile(m, 0.5)
            a[f"p10_{name}_ms"] = driver_percentile(m, 0.1)
            a[f"p90_{name}_ms"] = driver_percentile(m, 0.9)
        a["median_frame_ms"] += stored_median_error
        a["bytes_per_frame"] = float(n * n * 120)
        a["achieved_gbs"] = a["bytes_per_frame"] / (a["median_sim_ms"] * 1e-3) / 1e9
    a.update(attrs or {})
    for k, v in a.items():
        g.attrs[k] = v
    g["sim_ms"] = sim
    g["render_ms"] = render
    g["frame_ms"] = frame_ms
    nan = np.full(len(sim), np.nan)
    for d in ("max_displacement", "kinetic_energy", "potential_energy"):
        g[d] = nan


def frames(rng, centre, count=12):
    return centre * (1 + 0.1 * rng.random(count))


def run_report(args):
    """report.main in this process; (exit status, stderr)."""
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        status = report.main(args)
    return status, err.getvalue()


class RealSweep(unittest.TestCase):
    """A real CPU sweep from the built binary, reported through the command line."""

    @classmethod
    def setUpClass(cls):
        cls.binary = find_binary()
        if cls.binary is None:
            raise unittest.SkipTest("no springbench binary (SPRINGBENCH_BINARY is not set)")
        cls.tmp = tempfile.mkdtemp(prefix="report_real_")
        cls.h5 = os.path.join(cls.tmp, "sweep.h5")
        cmd = [cls.binary, "run", "--render", "off", "--backend", "cpu_naive,cpu_omp", "--grid", "8,16",
               "--frames", "6", "--warmup", "2", "--integrator", "all", "--threads", "2", "--quiet",
               "--out", cls.h5]
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, timeout=120)
        cls.out = os.path.join(cls.tmp, "report")
        cls.proc = subprocess.run([PYTHON, REPORT_PY, cls.h5, "--out", cls.out], capture_output=True, text=True,
                                  timeout=120)
        with open(os.path.join(cls.out, "REPORT.md"), encoding="utf-8") as fh:
            cls.text = fh.read()
        cls.file = h5py.File(cls.h5, "r")

    @classmethod
    def tearDownClass(cls):
        cls.file.close()
        shutil.rmtree(cls.tmp, ignore_errors=True)

    def recomputed(self, label, integrator, n, metric="frame"):
        g = self.file[f"runs/{label}/{integrator}/{n}"]
        w = int(g.attrs["warmup"])
        values = g[f"{metric}_ms"][()][w:]
        return [float(np.percentile(values, q)) for q in (50, 10, 90)], g.attrs

    def assert_cell(self, row, prefix, label, integrator, n):
        (med, p10, p90), attrs = self.recomputed(label, integrator, n)
        self.assertEqual(row[f"{prefix}_status"], "ok")
        for name, ours in (("median", med), ("p10", p10), ("p90", p90)):
            written = float(row[f"{prefix}_{name}_ms"])
            self.assertEqual(written, ours, f"{label} {integrator} {n} {name}")
            self.assertTrue(math.isclose(written, float(attrs[f"{name}_frame_ms"]), rel_tol=1e-12),
                            f"{label} {integrator} {n}: the CSV's {name} is not the file's attribute")
        return med

    def test_command_line_succeeds(self):
        self.assertEqual(self.proc.returncode, 0, self.proc.stderr)
        for name in ("REPORT.md", "table1.csv", "table2.csv", "table2_bandwidth.csv", "table3_gl_tf.csv",
                     "table3_cpu_naive.csv", "table3_cpu_omp.csv", "runs.csv", "plot_backends.png",
                     "plot_integrators.png", "plot_sim_render.png"):
            self.assertTrue(os.path.isfile(os.path.join(self.out, name)), name)
        for name in ("plot_backends.png", "plot_integrators.png", "plot_sim_render.png"):
            with open(os.path.join(self.out, name), "rb") as fh:
                self.assertEqual(fh.read(8), b"\x89PNG\r\n\x1a\n")
            with Image.open(os.path.join(self.out, name)) as im:  # a palette, not matplotlib's truecolour
                self.assertEqual(im.mode, "P", name)
        self.assertFalse(os.path.exists(os.path.join(self.out, "plot_render_paths.png")))

    def test_table1_csv_holds_the_files_numbers(self):
        rows = {int(r["grid"]): r for r in read_csv(os.path.join(self.out, "table1.csv"))}
        for n in (8, 16):
            a = self.assert_cell(rows[n], "cpu_naive", "cpu_naive", "explicit_euler", n)
            b = self.assert_cell(rows[n], "cpu_omp", "cpu_omp", "explicit_euler", n)
            self.assertEqual(float(rows[n]["a_over_b"]), a / b)
            self.assertEqual(rows[n]["cpu_naive_paper_ms"], "")  # the paper has no 8 or 16
        self.assertEqual(rows[64]["cpu_naive_status"], "not run")
        self.assertEqual(rows[64]["cpu_naive_median_ms"], "")
        self.assertEqual(float(rows[64]["cpu_naive_paper_ms"]), 1408.45)
        self.assertEqual(float(rows[64]["a_over_b_paper"]), 1408.45 / 99.90)

    def test_table2_and_table3_csv_hold_the_files_numbers(self):
        rows = {int(r["grid"]): r for r in read_csv(os.path.join(self.out, "table2.csv"))}
        for n in (8, 16):
            self.assert_cell(rows[n], "cpu_omp", "cpu_omp", "explicit_euler", n)
        for label in ("cpu_naive", "cpu_omp"):
            rows = {int(r["grid"]): r for r in read_csv(os.path.join(self.out, f"table3_{label}.csv"))}
            self.assertEqual(sorted(rows), [8, 16])
            for integrator in report.INTEGRATORS + report.APPROXIMATIONS:
                for n in (8, 16):
                    self.assert_cell(rows[n], integrator, label, integrator, n)

    def test_runs_csv_holds_every_run(self):
        rows = read_csv(os.path.join(self.out, "runs.csv"))
        in_file = [(l, i, int(n)) for l in self.file["runs"] for i in self.file["runs"][l]
                   for n in self.file["runs"][l][i]]
        self.assertEqual(sorted((r["backend"], r["integrator"], int(r["grid"])) for r in rows), sorted(in_file))
        for r in rows:
            for metric in ("frame", "sim", "render"):
                stats, attrs = self.recomputed(r["backend"], r["integrator"], int(r["grid"]), metric)
                self.assertEqual([float(r[f"{q}_{metric}_ms"]) for q in ("median", "p10", "p90")], stats)
            self.assertEqual(float(r["achieved_gbs"]), float(attrs["achieved_gbs"]))
            self.assertEqual(float(r["bytes_per_frame"]), float(attrs["bytes_per_frame"]))
            self.assertEqual(r["threads"], attrs["threads"])

    def test_markdown_shows_the_csv_numbers(self):
        header, body = markdown_table(self.text, "## Table 1: unoptimised CPU (a) vs OpenMP CPU (b)")
        rows = {int(r["grid"]): r for r in read_csv(os.path.join(self.out, "table1.csv"))}
        cell = row_for(body, "16²")[header.index("(a) cpu_naive ours")]
        r = rows[16]
        median, mean = float(r["cpu_naive_median_ms"]), float(r["cpu_naive_mean_ms"])
        expected = (f"{report.fmt_ms(median)} ({report.fmt_ms(float(r['cpu_naive_p10_ms']))}-"
                    f"{report.fmt_ms(float(r['cpu_naive_p90_ms']))})")
        if abs(mean / median - 1) > report.SPREAD:  # a noisy machine: the mean is shown beside it
            self.assertRegex(cell, "^" + re.escape(f"{expected}; mean {report.fmt_ms(mean)} [") + r"\d+\]$")
        else:
            self.assertEqual(cell, expected)
        self.assertEqual(row_for(body, "64²")[header.index("(a) paper")], "1408.45")
        self.assertEqual(row_for(body, "2048²")[header.index("(a) paper")], "n/a")

    def test_gpu_columns_without_gpu_runs(self):
        rows = {int(r["grid"]): r for r in read_csv(os.path.join(self.out, "table2.csv"))}
        for label in ("cuda_naive", "cuda_smem", "gl_tf"):
            self.assertTrue(rows[16][f"{label}_status"].startswith("not available here"))
            self.assertEqual(rows[16][f"{label}_median_ms"], "")
        header, body = markdown_table(self.text, "## Table 2: OpenMP CPU (a), naive CUDA (b), shared-memory CUDA (c), "
                                                 "transform feedback (d)")
        self.assertTrue(row_for(body, "64²")[header.index("(d) gl_tf ours")].startswith("not available here"))
        # Whatever this build's sweep recorded as unavailable is the reason the table gives.
        for line in str(self.file["sweeps/0"].attrs["unavailable_backends"]).splitlines():
            name, _, reason = line.partition(":")
            if f"{name}_status" in rows[16]:
                self.assertEqual(rows[16][f"{name}_status"], f"not available here: {reason.strip()}")
                self.assertIn(f"{name}: {reason.strip()}", self.text)

    def test_environment_and_command(self):
        for key in ("command_line", "cpu_model", "compiler", "git_commit", "host"):
            self.assertIn(str(self.file.attrs[key]), self.text, key)
        self.assertIn("```\n" + self.file.attrs["command_line"] + "\n```", self.text)
        self.assertIn("| threads used | 1 (cpu_naive); 2 (cpu_omp) |", self.text)
        self.assertIn("## Notes from profiling", self.text)
        self.assertIn("rendering off", self.text)


class CraftedGpu(unittest.TestCase):
    """GPU runs, a diverged and a failed run, readback runs, gl_compute and a pass-through run."""

    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.mkdtemp(prefix="report_gpu_")
        rng = np.random.default_rng(5)
        snap_dir = os.path.join(cls.tmp, "snaps")
        os.makedirs(snap_dir)
        snap = os.path.join(snap_dir, "cuda_smem_explicit_euler_64.png")
        import matplotlib.pyplot as plt
        plt.imsave(snap, rng.random((8, 8)))
        runs = []
        for n, scale in ((64, 1.0), (128, 3.0)):
            runs.append(dict(label="cpu_omp", integrator="explicit_euler", n=n, sim=frames(rng, 90 * scale)))
            runs.append(dict(label="cuda_naive", integrator="explicit_euler", n=n, sim=frames(rng, 3 * scale),
                             render=frames(rng, 0.5), attrs={"render_path": "interop"}))
            runs.append(dict(label="cuda_smem", integrator="explicit_euler", n=n, sim=frames(rng, 2 * scale),
                             render=frames(rng, 0.5), attrs={"render_path": "interop"}))
            runs.append(dict(label="cuda_smem+readback", backend="cuda_smem", integrator="explicit_euler", n=n,
                             sim=frames(rng, 2 * scale), render=frames(rng, 4.0), attrs={"render_path": "readback"}))
            runs.append(dict(label="gl_compute", integrator="explicit_euler", n=n, sim=frames(rng, 1.5 * scale),
                             render=frames(rng, 0.4)))
            # The external path and the compute renderer (the latter only at 128 for gl_compute).
            runs.append(dict(label="cuda_smem+external", backend="cuda_smem", integrator="explicit_euler", n=n,
                             sim=frames(rng, 2 * scale), render=frames(rng, 0.3), attrs={"render_path": "external"}))
            runs.append(dict(label="cuda_smem+compute", backend="cuda_smem", integrator="explicit_euler", n=n,
                             sim=frames(rng, 2 * scale), render=frames(rng, 0.05),
                             attrs={"render_path": "interop", "renderer": "compute"}))
            runs.append(dict(label="cuda_smem+external+compute", backend="cuda_smem", integrator="explicit_euler",
                             n=n, sim=frames(rng, 2 * scale), render=frames(rng, 0.02),
                             attrs={"render_path": "external", "renderer": "compute"}))
        runs.append(dict(label="gl_compute+compute", backend="gl_compute", integrator="explicit_euler", n=128,
                         sim=frames(rng, 4.5), render=frames(rng, 0.01), attrs={"renderer": "compute"}))
        # The CUDA rasteriser (--renderer cuda), at 64 only.
        runs.append(dict(label="cuda_smem+cuda", backend="cuda_smem", integrator="explicit_euler", n=64,
                         sim=frames(rng, 2.0), render=frames(rng, 0.004),
                         attrs={"render_path": "cuda", "renderer": "cuda"}))
        runs[2]["attrs"]["snapshot"] = snap  # cuda_smem 64
        runs[2]["attrs"]["snapshot_style"] = "mesh: a lit triangle mesh of the final state, 64x64 vertices, the ground"
        runs.append(dict(label="gl_tf", integrator="explicit_euler", n=64, sim=frames(rng, 1.2),
                         render=frames(rng, 0.4)))
        runs.append(dict(label="gl_tf", integrator="explicit_euler", n=128, sim=frames(rng, 3.0, 40),
                         status="diverged", frame=37, reason="node 5 is non-finite",
                         attrs={"status_node": 5}))
        runs.append(dict(label="gl_tf", integrator="verlet", n=64, sim=frames(rng, 1.1)))
        # Two levels, as gl_tf's sim times on NVIDIA: after the 2 warm-up frames, 6 at 1.0 and 4 at
        # 1.6 ms: the median is the lower level and the mean (1.24) is 24% above it.
        runs.append(dict(label="gl_tf", integrator="semi_implicit_euler", n=64,
                         sim=np.array([5.0, 5.0] + [1.0, 1.0, 1.6, 1.0, 1.6, 1.0, 1.6, 1.0, 1.6, 1.0])))
        runs.append(dict(label="gl_tf", integrator="rk4", n=64, sim=frames(rng, 1.0, 3), status="failed",
                         reason="driver lost the context | twice"))
        runs.append(dict(label="gl_tf", integrator="rk4_frozen", n=64, sim=frames(rng, 1.3)))
        runs.append(dict(label="gl_tf_passthrough", backend="gl_tf", integrator="explicit_euler", n=64,
                         sim=frames(rng, 0.3)))
        cls.h5 = os.path.join(cls.tmp, "gpu.h5")
        write_file(cls.h5, runs, sweep_attrs={
            "cuda_device": "NVIDIA H100 80GB HBM3", "cuda_driver_version": "13.0",
            "cuda_copy_bandwidth_gbs": "2000.5", "gl_vendor": "NVIDIA Corporation",
            "gl_renderer": "NVIDIA H100 80GB HBM3/PCIe/SSE2", "gl_version": "4.6.0 NVIDIA 580.00",
            "unavailable_backends": "cpu_naive: left out of this sweep by --backend"})
        cls.notes = os.path.join(cls.tmp, "notes.md")
        with open(cls.notes, "w") as fh:
            fh.write("Nsight says: the naive kernel's loads are uncoalesced.\n")
        cls.out = os.path.join(cls.tmp, "report")
        cls.status, cls.err = run_report([cls.h5, "--out", cls.out, "--notes", cls.notes])
        with open(os.path.join(cls.out, "REPORT.md"), encoding="utf-8") as fh:
            cls.text = fh.read()
        cls.file = h5py.File(cls.h5, "r")

    @classmethod
    def tearDownClass(cls):
        cls.file.close()
        shutil.rmtree(cls.tmp, ignore_errors=True)

    def median(self, label, integrator, n, metric="frame"):
        g = self.file[f"runs/{label}/{integrator}/{n}"]
        return float(np.percentile(g[f"{metric}_ms"][()][int(g.attrs["warmup"]):], 50))

    def test_succeeds(self):
        self.assertEqual(self.status, 0, self.err)

    def test_a_mean_far_from_the_median_is_shown_beside_it(self):
        header, body = markdown_table(self.text, "### Table 3, gl_tf")
        row = row_for(body, "64²")
        cell = row[[i for i, h in enumerate(header) if h.startswith('"implicit" Euler')][0]]
        self.assertRegex(cell, r"^1 \(1-1\.6\); mean 1\.24 \[\d+\]$")
        note = re.search(r"\[(\d+)\]$", cell).group(1)
        self.assertIn(f"[{note}] mean: the mean of the run's measured frames", self.text)
        # A tight run shows no mean; the CSV has the mean of every ok cell.
        tight = row[[i for i, h in enumerate(header) if h.startswith("Verlet")][0]]
        self.assertNotIn("mean", tight)
        rows = {int(r["grid"]): r for r in read_csv(os.path.join(self.out, "table3_gl_tf.csv"))}
        self.assertAlmostEqual(float(rows[64]["semi_implicit_euler_mean_ms"]), 1.24)
        g = self.file["runs/gl_tf/verlet/64"]
        self.assertAlmostEqual(float(rows[64]["verlet_mean_ms"]), float(np.mean(g["frame_ms"][()][2:])))

    def test_table2_columns(self):
        rows = read_csv(os.path.join(self.out, "table2.csv"))
        cols = list(rows[0])
        for c in ("cpu_omp_median_ms", "cuda_naive_median_ms", "cuda_smem_median_ms", "gl_tf_median_ms",
                  "gl_compute_median_ms", "gl_tf_passthrough_ms", "a_over_d", "b_over_d", "c_over_d", "e_over_d"):
            self.assertIn(c, cols)
        self.assertNotIn("gl_compute_paper_ms", cols)  # not in the paper
        r = {int(x["grid"]): x for x in rows}
        self.assertEqual(float(r[64]["b_over_d"]), self.median("cuda_naive", "explicit_euler", 64) /
                         self.median("gl_tf", "explicit_euler", 64))
        self.assertEqual(float(r[64]["e_over_d"]), self.median("gl_compute", "explicit_euler", 64) /
                         self.median("gl_tf", "explicit_euler", 64))
        self.assertEqual(float(r[64]["gl_tf_passthrough_ms"]),
                         self.median("gl_tf_passthrough", "explicit_euler", 64, "sim"))
        self.assertEqual(float(r[64]["gl_tf_paper_ms"]), 1.07)
        self.assertEqual(float(r[64]["gl_tf_ratio"]), self.median("gl_tf", "explicit_euler", 64) / 1.07)
        self.assertEqual(r[128]["cuda_smem_status"], "ok")  # the interop run, not the readback one
        self.assertEqual(float(r[128]["cuda_smem_median_ms"]), self.median("cuda_smem", "explicit_euler", 128))

    def test_diverged_run_shows_no_time(self):
        r = {int(x["grid"]): x for x in read_csv(os.path.join(self.out, "table2.csv"))}[128]
        self.assertEqual(r["gl_tf_status"], "diverged at frame 37")
        for c in ("gl_tf_median_ms", "gl_tf_p10_ms", "gl_tf_p90_ms", "gl_tf_ratio", "a_over_d", "b_over_d",
                  "c_over_d", "e_over_d"):
            self.assertEqual(r[c], "", c)
        header, body = markdown_table(self.text, "## Table 2: OpenMP CPU (a), naive CUDA (b), shared-memory CUDA (c), "
                                                 "transform feedback (d) and (e) gl_compute, the GLSL compute-shader "
                                                 "backend (not in the paper)")
        row = row_for(body, "128²")
        self.assertEqual(row[header.index("(d) gl_tf ours")], "diverged at frame 37")
        self.assertEqual(row[header.index("(d) paper")], "1.47")
        for c in ("(d) ours/paper", "a/d ours", "b/d ours", "c/d ours", "e/d ours"):
            self.assertEqual(row[header.index(c)], "", c)
        self.assertIn("gl_tf explicit_euler 128²: diverged at frame 37", self.text)
        runs = {(x["backend"], x["integrator"], x["grid"]): x for x in read_csv(os.path.join(self.out, "runs.csv"))}
        d = runs[("gl_tf", "explicit_euler", "128")]
        self.assertEqual(d["status"], "diverged at frame 37")
        self.assertEqual([d[c] for c in ("median_frame_ms", "median_sim_ms", "achieved_gbs", "share")], [""] * 4)

    def test_failed_run_and_table3(self):
        rows = {int(x["grid"]): x for x in read_csv(os.path.join(self.out, "table3_gl_tf.csv"))}
        self.assertEqual(rows[64]["rk4_status"], "failed: driver lost the context | twice")
        self.assertEqual(rows[64]["rk4_median_ms"], "")
        self.assertEqual(float(rows[64]["verlet_median_ms"]), self.median("gl_tf", "verlet", 64))
        self.assertEqual(float(rows[64]["verlet_paper_ms"]), 0.853)
        self.assertEqual(float(rows[64]["rk4_frozen_median_ms"]), self.median("gl_tf", "rk4_frozen", 64))
        self.assertNotIn("rk4_frozen_paper_ms", rows[64])  # an approximation: no paper number beside it
        self.assertEqual(rows[64]["midpoint_status"], "not run")
        header, _ = markdown_table(self.text, "### Table 3, gl_tf")
        self.assertIn("rk4_frozen (approximation) ours", header)
        for label in ("cuda_smem", "cuda_smem+readback", "gl_compute", "cpu_omp"):
            self.assertTrue(os.path.isfile(os.path.join(self.out, f"table3_{label}.csv")), label)
        self.assertFalse(os.path.exists(os.path.join(self.out, "table3_gl_tf_passthrough.csv")))

    def test_bandwidth_shares(self):
        rows = {(x["backend"], x["grid"]): x for x in read_csv(os.path.join(self.out, "table2_bandwidth.csv"))}
        for label in ("cuda_naive", "cuda_smem", "cuda_smem+readback", "gl_tf", "gl_compute"):
            r = rows[(label, "64")]
            achieved = float(self.file[f"runs/{label}/explicit_euler/64"].attrs["achieved_gbs"])
            self.assertEqual(float(r["achieved_gbs"]), achieved)
            self.assertEqual(float(r["copy_bandwidth_gbs"]), 2000.5)
            self.assertEqual(float(r["share"]), achieved / 2000.5, label)
        self.assertEqual(rows[("gl_tf", "128")]["status"], "diverged at frame 37")
        self.assertEqual(rows[("gl_tf", "128")]["share"], "")
        self.assertNotIn(("cpu_omp", "64"), rows)  # CPU rows have no card bandwidth
        share = float(rows[("cuda_smem", "64")]["share"])
        self.assertIn(report.fmt_pct(share), self.text)
        self.assertIn("of the card's measured copy bandwidth (2000 GB/s)", self.text)

    def test_render_paths(self):
        rows = {(x["backend"], x["renderer"], x["grid"]): x
                for x in read_csv(os.path.join(self.out, "render_paths.csv"))}
        r = rows[("cuda_smem", "points", "128")]
        interop = self.median("cuda_smem", "explicit_euler", 128)
        self.assertEqual(float(r["interop_median_ms"]), interop)
        self.assertEqual(float(r["readback_over_interop"]), self.median("cuda_smem+readback", "explicit_euler", 128) /
                         interop)
        self.assertEqual(float(r["external_over_interop"]), self.median("cuda_smem+external", "explicit_euler", 128) /
                         interop)
        self.assertEqual(float(r["external_median_render_ms"]),
                         self.median("cuda_smem+external", "explicit_euler", 128, "render"))
        # The compute renderer's row: external beside interop, readback not run (not "not available").
        c = rows[("cuda_smem", "compute", "64")]
        self.assertEqual(float(c["external_over_interop"]),
                         self.median("cuda_smem+external+compute", "explicit_euler", 64) /
                         self.median("cuda_smem+compute", "explicit_euler", 64))
        self.assertEqual(c["readback_status"], "not run")
        self.assertEqual(c["readback_over_interop"], "")
        self.assertNotIn(("cuda_naive", "points", "64"), rows)  # no other path of cuda_naive
        header, body = markdown_table(self.text, "## Render paths of the CUDA backends: interop, external, readback")
        self.assertEqual(header[4:7], ["interop frame ms", "external frame ms", "readback frame ms"])
        self.assertTrue(os.path.isfile(os.path.join(self.out, "plot_render_paths.png")))
        self.assertIn("![interop, external and readback, CUDA backends](plot_render_paths.png)", self.text)
        reading = self.text.split("## Reading\n", 1)[1].split("\n## ", 1)[0]
        self.assertIn("- cuda_smem: external over interop frame time", reading)
        self.assertIn("- cuda_smem+compute: external over interop frame time", reading)

    def test_renderers_points_per_second(self):
        rows = {(x["backend"], x["grid"], x["renderer"]): x for x in read_csv(os.path.join(self.out, "renderers.csv"))}
        for base, n, renderer in (("cuda_smem", 64, "compute"), ("cuda_smem+external", 128, "compute"),
                                  ("gl_compute", 128, "compute"), ("cuda_smem", 64, "cuda")):
            r = rows[(base, str(n), renderer)]
            label = base + "+" + renderer
            points = self.median(base, "explicit_euler", n, "render")
            its = self.median(label, "explicit_euler", n, "render")
            self.assertEqual(float(r["points_median_render_ms"]), points)
            self.assertEqual(float(r["median_render_ms"]), its)
            self.assertAlmostEqual(float(r["points_gpoints_per_s"]), n * n / (points * 1e-3) / 1e9)
            self.assertAlmostEqual(float(r["gpoints_per_s"]), n * n / (its * 1e-3) / 1e9)
            self.assertAlmostEqual(float(r["points_over_renderer"]), points / its)
            self.assertAlmostEqual(float(r["render_over_sim"]), its / self.median(label, "explicit_euler", n, "sim"))
            self.assertEqual(float(r["median_frame_ms"]), self.median(label, "explicit_euler", n))
        # gl_compute has no compute run at 64, cuda_smem no cuda run at 128: that side says so, with no rate.
        for key in (("gl_compute", "64", "compute"), ("cuda_smem", "128", "cuda")):
            self.assertEqual(rows[key]["status"], "not run")
            self.assertEqual(rows[key]["gpoints_per_s"], "")
        self.assertNotIn(("cuda_naive", "64", "compute"), rows)  # no compute runs of cuda_naive
        self.assertNotIn(("gl_compute", "128", "cuda"), rows)  # nor cuda runs of gl_compute
        header, body = markdown_table(self.text, "## Renderers: GL_POINTS vs the compute rasteriser")
        self.assertIn("its G points/s", header)
        self.assertIn("renderer", header)

    def test_snapshot_copied(self):
        self.assertTrue(os.path.isfile(os.path.join(self.out, "snapshots", "cuda_smem_explicit_euler_64.png")))
        self.assertIn('src="snapshots/cuda_smem_explicit_euler_64.png"', self.text)
        # The style the run recorded, in the caption and said once under the pictures.
        self.assertIn("cuda_smem, explicit_euler, 64², mesh |", self.text)
        self.assertIn("\nmesh: a lit triangle mesh of the final state, 64x64 vertices, the ground.\n", self.text)

    def test_environment_notes_and_reading(self):
        for text in ("NVIDIA H100 80GB HBM3/PCIe/SSE2", "| measured copy bandwidth, GB/s | 2000.5 |",
                     "| CUDA driver | 13.0 |", "| GL version | 4.6.0 NVIDIA 580.00 |", "springbench run --grid 64,128"):
            self.assertIn(text, self.text)
        notes = self.text.split("## Notes from profiling\n", 1)[1].split("\n## ", 1)[0]
        self.assertIn("Nsight says: the naive kernel's loads are uncoalesced.", notes)
        reading = self.text.split("## Reading\n", 1)[1].split("\n## ", 1)[0]
        self.assertIn("64²: the same order as the paper's" if self.ordering_matches(64) else "64²: a different order",
                      reading)
        self.assertNotIn("because", reading.lower())
        # The absent cpu_naive: not available, with the sweep's reason.
        self.assertIn("cpu_naive: left out of this sweep by --backend", self.text)

    def ordering_matches(self, n):
        paper = report.load_paper(report.DEFAULT_PAPER_CSV)
        labels = ["cpu_omp", "cuda_naive", "cuda_smem", "gl_tf"]
        ours = sorted(labels, key=lambda l: self.median(l, "explicit_euler", n))
        theirs = sorted(labels, key=lambda l: paper[(2, n, l)][0])
        return ours == theirs

    def test_regenerating_replaces_old_outputs(self):
        out = os.path.join(self.tmp, "again")
        self.assertEqual(run_report([self.h5, "--out", out])[0], 0)
        stale = os.path.join(out, "render_paths.csv")
        self.assertTrue(os.path.isfile(stale))
        small = os.path.join(self.tmp, "small.h5")
        write_file(small, [dict(label="cpu_omp", integrator="explicit_euler", n=64, sim=[1.0, 2.0, 3.0, 4.0])])
        self.assertEqual(run_report([small, "--out", out])[0], 0)
        self.assertFalse(os.path.exists(stale))  # written by the first report, not by this one
        self.assertFalse(os.path.exists(os.path.join(out, "table3_gl_compute.csv")))


class SnapshotInPlace(unittest.TestCase):
    def test_drivers_snapshot_in_the_output_folder_is_kept(self):
        # scripts/main.sh may pass --snapshot <out>/snapshots: the report links it and never removes it.
        with tempfile.TemporaryDirectory() as tmp:
            out = os.path.join(tmp, "r")
            os.makedirs(os.path.join(out, "snapshots"))
            png = os.path.join(out, "snapshots", "gl_tf_explicit_euler_64.png")
            import matplotlib.pyplot as plt
            plt.imsave(png, np.zeros((4, 4)))
            h5 = os.path.join(out, "sweep.h5")
            write_file(h5, [dict(label="gl_tf", integrator="explicit_euler", n=64, sim=[1.0, 2.0, 3.0, 4.0],
                                 attrs={"snapshot": png})])
            for _ in range(2):
                self.assertEqual(run_report([h5, "--out", out])[0], 0)
                self.assertTrue(os.path.isfile(png))
                self.assertTrue(os.path.isfile(h5))
            with open(os.path.join(out, "REPORT.md"), encoding="utf-8") as fh:
                self.assertIn('src="snapshots/gl_tf_explicit_euler_64.png"', fh.read())


class SnapshotsNotKept(unittest.TestCase):
    """Snapshots a run recorded in a scratch folder that is gone: the report shows those it finds
    (smallest and largest grid of them) and says once how many were not kept, naming no file."""

    def write(self, tmp, kept_grids):
        import matplotlib.pyplot as plt
        os.makedirs(os.path.join(tmp, "snapshots"))
        runs = []
        for n in (64, 128, 256, 512):
            name = f"gl_tf_explicit_euler_{n}.png"
            if n in kept_grids:
                plt.imsave(os.path.join(tmp, "snapshots", name), np.zeros((4, 4)))
            runs.append(dict(label="gl_tf", integrator="explicit_euler", n=n, sim=[1.0, 2.0, 3.0, 4.0],
                             attrs={"snapshot": f"/tmp/tmp.gone1234/{name}"}))
        h5 = os.path.join(tmp, "sweep.h5")
        write_file(h5, runs)
        out = os.path.join(tmp, "r")
        status, err = run_report([h5, "--out", out])
        self.assertEqual(status, 0, err)
        with open(os.path.join(out, "REPORT.md"), encoding="utf-8") as fh:
            text = fh.read()
        return text[text.index("## Snapshots"):text.index("## Reading")]

    def test_those_found_are_shown_and_the_rest_counted_once(self):
        with tempfile.TemporaryDirectory() as tmp:
            section = self.write(tmp, kept_grids=(128, 256))
        self.assertIn('src="snapshots/gl_tf_explicit_euler_128.png"', section)
        self.assertIn('src="snapshots/gl_tf_explicit_euler_256.png"', section)
        self.assertNotIn("_64.png", section)
        self.assertNotIn("_512.png", section)
        self.assertEqual(section.count("not kept"), 1, section)
        self.assertIn("2 of the 4 snapshots that the runs recorded were not kept: they were written to "
                      "`/tmp/tmp.gone1234`", section)

    def test_none_kept(self):
        with tempfile.TemporaryDirectory() as tmp:
            section = self.write(tmp, kept_grids=())
        self.assertNotIn("<img", section)
        self.assertNotIn("No run in the input has a snapshot", section)
        self.assertIn("4 of the 4 snapshots that the runs recorded were not kept", section)


class TimersInTheEnvironment(unittest.TestCase):
    def test_one_line_per_timer_with_its_count_and_the_range_of_its_readings(self):
        calibrations = [("20.65", "21.0"), ("16.75", "17.3"), ("1.256", "1.6"), ("82.58", "82.9"), ("18.01", "18.6")]
        runs = [dict(label="gl_tf", integrator="explicit_euler", n=16 << k, sim=[1.0, 2.0, 3.0, 4.0],
                     attrs={"timer": f"GL_TIME_ELAPSED query (it read {a} ms over a calibration of {b} ms wall time)"})
                for k, (a, b) in enumerate(calibrations)]
        runs += [dict(label="cpu_omp", integrator="explicit_euler", n=n, sim=[1.0, 2.0, 3.0, 4.0]) for n in (16, 32)]
        with tempfile.TemporaryDirectory() as tmp:
            h5 = os.path.join(tmp, "s.h5")
            write_file(h5, runs)
            status, err = run_report([h5, "--out", os.path.join(tmp, "r")])
            self.assertEqual(status, 0, err)
            with open(os.path.join(tmp, "r", "REPORT.md"), encoding="utf-8") as fh:
                cell = [line for line in fh if line.startswith("| timers |")]
        self.assertEqual(len(cell), 1)
        lines = cell[0][len("| timers | "):].rstrip(" |\n").split("<br>")
        self.assertEqual(lines, [
            "test timer (cpu_omp; 2 runs)",
            "GL_TIME_ELAPSED query (it read 1.256 to 82.58 ms over a calibration of 1.6 to 82.9 ms wall time) "
            "(gl_tf; 5 runs)"])


def damaged_copy(src, dst, obj=None):
    """A copy of an HDF5 file cut to half its length (obj None), or with the header of object
    `obj` overwritten: what a disk, a copy or a killed writer may leave."""
    if obj is None:
        with open(src, "rb") as fh:
            data = fh.read()
        with open(dst, "wb") as fh:
            fh.write(data[:len(data) // 2])
        return dst
    with h5py.File(src, "r") as f:
        addr = h5py.h5o.get_info(f[obj].id).addr
    shutil.copyfile(src, dst)
    with open(dst, "r+b") as fh:
        fh.seek(addr)
        fh.write(b"\xff" * 16)
    return dst


class DamagedInput(unittest.TestCase):
    """A truncated or overwritten file: one line naming it, exit 2, no traceback, no report."""

    def test_one_line_naming_the_file(self):
        with tempfile.TemporaryDirectory() as tmp:
            good = os.path.join(tmp, "good.h5")
            write_file(good, [dict(label="cpu_omp", integrator=i, n=n, sim=[1.0, 2.0, 3.0, 4.0])
                              for i in ("explicit_euler", "rk4") for n in (64, 128)])
            cases = [(None, "not a readable HDF5 file (Unable to open file (truncated file"),
                     ("runs/cpu_omp/rk4", "damaged, cannot read /runs/cpu_omp/"),
                     ("runs/cpu_omp/rk4/128", "damaged, cannot read /runs/cpu_omp/rk4/"),
                     ("runs/cpu_omp/rk4/128/frame_ms", "damaged, cannot read /runs/cpu_omp/rk4/128 ("),
                     ("sweeps/0", "damaged, cannot read /sweeps/0 (")]
            for k, (obj, message) in enumerate(cases):
                with self.subTest(damaged=obj or "truncated"):
                    bad = damaged_copy(good, os.path.join(tmp, f"bad{k}.h5"), obj)
                    out = os.path.join(tmp, f"r{k}")
                    p = subprocess.run([PYTHON, REPORT_PY, bad, "--out", out], capture_output=True, text=True,
                                       timeout=120)
                    self.assertEqual(p.returncode, 2, p.stderr)
                    self.assertEqual(len(p.stderr.strip().splitlines()), 1, p.stderr)
                    self.assertTrue(p.stderr.startswith(f"report.py: error: {bad}: {message}"), p.stderr)
                    self.assertFalse(os.path.exists(os.path.join(out, "REPORT.md")))


class TwoSweepsOneFile(unittest.TestCase):
    def test_copy_bandwidth_from_the_other_sweep_on_the_same_card(self):
        with tempfile.TemporaryDirectory() as tmp:
            h5 = os.path.join(tmp, "s.h5")
            write_file(h5, [dict(label="cuda_smem", integrator="explicit_euler", n=64, sim=[1.0, 2.0, 3.0, 4.0]),
                            dict(label="gl_tf", integrator="explicit_euler", n=64, sim=[1.0, 1.5, 2.0, 2.5], sweep=1)],
                       sweep_attrs={"cuda_copy_bandwidth_gbs": "1500"},
                       extra_sweeps=[{"gl_vendor": "NVIDIA Corporation", "command_line": "springbench run --backend gl_tf"}])
            out = os.path.join(tmp, "r")
            status, err = run_report([h5, "--out", out])
            self.assertEqual(status, 0, err)
            rows = {x["backend"]: x for x in read_csv(os.path.join(out, "table2_bandwidth.csv"))}
            self.assertEqual(rows["gl_tf"]["copy_bandwidth_sweep"], "sweep 0")
            self.assertEqual(float(rows["gl_tf"]["share"]), float(rows["gl_tf"]["achieved_gbs"]) / 1500)
            with open(os.path.join(out, "REPORT.md"), encoding="utf-8") as fh:
                text = fh.read()
            self.assertIn("### Sweep 1", text)
            self.assertIn("```\nspringbench run --backend gl_tf\n```", text)


class GlOnSoftwareRenderer(unittest.TestCase):
    def test_no_share_of_the_cuda_cards_bandwidth(self):
        with tempfile.TemporaryDirectory() as tmp:
            h5 = os.path.join(tmp, "s.h5")
            write_file(h5, [dict(label="gl_tf", integrator="explicit_euler", n=64, sim=[1.0, 2.0, 3.0, 4.0])],
                       sweep_attrs={"cuda_copy_bandwidth_gbs": "1500", "gl_vendor": "Mesa",
                                    "gl_renderer": "llvmpipe (LLVM 15.0.6, 256 bits)"})
            self.assertEqual(run_report([h5, "--out", os.path.join(tmp, "r")])[0], 0)
            r = read_csv(os.path.join(tmp, "r", "table2_bandwidth.csv"))
            row = [x for x in r if x["backend"] == "gl_tf"][0]
            self.assertEqual(row["share"], "")
            self.assertIn("llvmpipe", row["note"])


class MissingGpu(unittest.TestCase):
    def test_not_available_here(self):
        with tempfile.TemporaryDirectory() as tmp:
            h5 = os.path.join(tmp, "cpu.h5")
            write_file(h5, [dict(label="cpu_omp", integrator="explicit_euler", n=64, sim=[5.0, 6.0, 7.0, 8.0, 9.0]),
                            dict(label="cpu_naive", integrator="explicit_euler", n=64, sim=[50.0, 60.0, 70.0, 80.0])],
                       sweep_attrs={"gpu": "none found (no nvidia-smi)", "unavailable_backends":
                                    "cuda_naive: no CUDA device found\ncuda_smem: no CUDA device found\n"
                                    "gl_tf: EGL: no usable device"})
            out = os.path.join(tmp, "r")
            status, err = run_report([h5, "--out", out])
            self.assertEqual(status, 0, err)
            rows = {int(x["grid"]): x for x in read_csv(os.path.join(out, "table2.csv"))}
            self.assertEqual(rows[64]["cuda_naive_status"], "not available here: no CUDA device found")
            self.assertEqual(rows[64]["gl_tf_status"], "not available here: EGL: no usable device")
            self.assertEqual(rows[64]["gl_tf_median_ms"], "")
            self.assertEqual(rows[64]["a_over_d"], "")
            self.assertEqual(float(rows[64]["a_over_d_paper"]), 99.90 / 1.07)
            with open(os.path.join(out, "REPORT.md"), encoding="utf-8") as fh:
                text = fh.read()
            header, body = markdown_table(text, "## Table 2: OpenMP CPU (a), naive CUDA (b), shared-memory CUDA (c), "
                                                "transform feedback (d)")
            cell = row_for(body, "64²")[header.index("(b) cuda_naive ours")]
            self.assertRegex(cell, r"^not available here \[\d\]$")
            self.assertIn(f"{cell[-3:]} cuda_naive: no CUDA device found", text)
            bw = {x["backend"]: x for x in read_csv(os.path.join(out, "table2_bandwidth.csv"))}
            self.assertEqual(bw["cuda_smem"]["status"], "not available here: no CUDA device found")
            t3 = {int(x["grid"]): x for x in read_csv(os.path.join(out, "table3_gl_tf.csv"))}
            self.assertTrue(t3[512]["verlet_status"].startswith("not available here"))
            self.assertEqual(float(t3[512]["verlet_paper_ms"]), 11.027)
            self.assertIn("No GPU run in the input", text)
            self.assertFalse(os.path.exists(os.path.join(out, "render_paths.csv")))


class Sections(unittest.TestCase):
    def test_generated_sections_are_copied_and_kept(self):
        with tempfile.TemporaryDirectory() as tmp:
            h5 = os.path.join(tmp, "cpu.h5")
            write_file(h5, [dict(label="cpu_omp", integrator="explicit_euler", n=64, sim=[5.0, 6.0, 7.0, 8.0, 9.0])])
            out = os.path.join(tmp, "r")
            os.makedirs(out)
            study = os.path.join(out, "stability.md")
            with open(study, "w") as fh:
                fh.write("## Stability: largest stable time step\n\n| integrator | dt_max |\n|---|---|\n| rk4 | 0.13 |\n")
            for _ in range(2):  # a second report over the same folder keeps the section file
                status, err = run_report([h5, "--out", out, "--section", study])
                self.assertEqual(status, 0, err)
                self.assertTrue(os.path.isfile(study))
            with open(os.path.join(out, "REPORT.md"), encoding="utf-8") as fh:
                text = fh.read()
            self.assertIn("## Agreement, accuracy and stability", text)
            self.assertIn("| rk4 | 0.13 |", text)
            status, err = run_report([h5, "--out", out, "--section", os.path.join(tmp, "missing.md")])
            self.assertEqual(status, 2)
            self.assertIn("--section", err)


class Merge(unittest.TestCase):
    def test_files_are_merged_and_duplicates_refused(self):
        with tempfile.TemporaryDirectory() as tmp:
            a, b, c = (os.path.join(tmp, x) for x in ("a.h5", "b.h5", "c.h5"))
            write_file(a, [dict(label="cpu_omp", integrator="explicit_euler", n=64, sim=[9.0, 9.0, 10.0, 11.0, 12.0])])
            write_file(b, [dict(label="gl_tf", integrator="explicit_euler", n=64, sim=[1.0, 1.0, 1.5, 2.0, 2.5])],
                       sweep_attrs={"gl_renderer": "second file's renderer"},
                       root_attrs={"command_line": "springbench run --backend gl_tf --out b.h5"})
            write_file(c, [dict(label="cpu_omp", integrator="explicit_euler", n=64, sim=[1.0, 2.0, 3.0, 4.0])])
            out = os.path.join(tmp, "r")
            status, err = run_report([a, b, "--out", out])
            self.assertEqual(status, 0, err)
            row = {int(x["grid"]): x for x in read_csv(os.path.join(out, "table2.csv"))}[64]
            self.assertEqual(float(row["a_over_d"]), float(np.median([10.0, 11.0, 12.0])) /
                             float(np.median([1.5, 2.0, 2.5])))
            with open(os.path.join(out, "REPORT.md"), encoding="utf-8") as fh:
                text = fh.read()
            self.assertIn("springbench run --backend gl_tf --out b.h5", text)
            self.assertIn("### Input 2, sweep 0", text)
            status, err = run_report([a, b, c, "--out", os.path.join(tmp, "r2")])
            self.assertEqual(status, 2)
            self.assertIn("/runs/cpu_omp/explicit_euler/64", err)
            self.assertIn(a, err)
            self.assertIn(c, err)


class StatisticsCheck(unittest.TestCase):
    def test_stored_statistics_must_match(self):
        with tempfile.TemporaryDirectory() as tmp:
            h5 = os.path.join(tmp, "bad.h5")
            write_file(h5, [dict(label="cpu_omp", integrator="explicit_euler", n=64, sim=[1.0, 2.0, 3.0, 4.0, 5.0],
                                 stored_median_error=0.25)])
            status, err = run_report([h5, "--out", os.path.join(tmp, "r")])
            self.assertEqual(status, 2)
            self.assertIn("/runs/cpu_omp/explicit_euler/64: median_frame_ms", err)
            self.assertFalse(os.path.exists(os.path.join(tmp, "r", "REPORT.md")))


class AttributeForms(unittest.TestCase):
    def test_numbers_in_text_attributes(self):
        self.assertEqual(report.number("2000.5"), 2000.5)
        self.assertEqual(report.number("2000.5 GB/s"), 2000.5)
        self.assertIsNone(report.number("fast"))
        self.assertIsNone(report.number("12abc"))
        self.assertIsNone(report.number(float("nan")))

    def test_copy_bandwidth_with_unit_and_nan_render_times(self):
        with tempfile.TemporaryDirectory() as tmp:
            h5 = os.path.join(tmp, "s.h5")
            nan = float("nan")
            write_file(h5, [dict(label="cuda_smem", integrator="explicit_euler", n=64, sim=[1.0, 2.0, 3.0, 4.0],
                                 render=[0.0] * 4)], sweep_attrs={"cuda_copy_bandwidth_gbs": "1800 GB/s"})
            with h5py.File(h5, "r+") as f:  # a backend that could not time its rendering: NaN both ways
                g = f["runs/cuda_smem/explicit_euler/64"]
                del g["render_ms"]
                g["render_ms"] = np.full(4, nan)
                for q in ("median", "p10", "p90"):
                    g.attrs[f"{q}_render_ms"] = nan
            status, err = run_report([h5, "--out", os.path.join(tmp, "r")])
            self.assertEqual(status, 0, err)
            row = [x for x in read_csv(os.path.join(tmp, "r", "table2_bandwidth.csv")) if x["backend"] == "cuda_smem"][0]
            self.assertEqual(float(row["copy_bandwidth_gbs"]), 1800.0)
            self.assertEqual(float(row["share"]), float(row["achieved_gbs"]) / 1800.0)


class Roofline(unittest.TestCase):
    """The roofline table: every ok GPU run's time per substep against the floor its bytes model
    sets at the card's copy bandwidth, recomputed here from the file."""

    def test_rows_against_the_floor_and_the_flatness_lines(self):
        rng = np.random.default_rng(3)
        copy = 3000.0
        runs = []
        for n, scale in ((1024, 1.0), (2048, 4.1)):
            for label, substeps, cost in (("cuda_smem", 1, 0.06), ("cuda_fused", 16, 0.5)):
                bps = n * n * 64.0
                runs.append(dict(label=label, integrator="semi_implicit_euler", n=n, sim=frames(rng, cost * scale),
                                 render=np.zeros(12), attrs={"substeps": substeps, "bytes_per_substep": bps}))
        runs.append(dict(label="cuda_fused", integrator="rk4", n=1024, sim=frames(rng, 1.0), status="diverged",
                         frame=3, attrs={"substeps": 16, "bytes_per_substep": 1024 * 1024 * 448.0}))
        with tempfile.TemporaryDirectory() as tmp:
            h5 = os.path.join(tmp, "s.h5")
            write_file(h5, runs, sweep_attrs={"cuda_copy_bandwidth_gbs": str(copy)})
            out = os.path.join(tmp, "r")
            status, err = run_report([h5, "--out", out])
            self.assertEqual(status, 0, err)
            rows = {(x["backend"], x["integrator"], x["grid"]): x for x in read_csv(os.path.join(out, "roofline.csv"))}
            with open(os.path.join(out, "REPORT.md"), encoding="utf-8") as fh:
                text = fh.read()
            with h5py.File(h5, "r") as f:
                for (label, integrator, grid), r in rows.items():
                    g = f[f"runs/{label}/{integrator}/{grid}"]
                    sim = float(np.percentile(g["sim_ms"][()][int(g.attrs["warmup"]):], 50))
                    substeps, bps = float(g.attrs["substeps"]), float(g.attrs["bytes_per_substep"])
                    floor = bps / (copy * 1e9) * 1e3
                    self.assertAlmostEqual(float(r["ms_per_substep"]), sim / substeps, places=12)
                    self.assertAlmostEqual(float(r["floor_ms_per_substep"]), floor, places=12)
                    self.assertAlmostEqual(float(r["ratio_to_floor"]), sim / substeps / floor, places=9)
                    node_substeps = int(grid) ** 2 * substeps
                    self.assertAlmostEqual(float(r["ns_per_node_substep"]), sim * 1e6 / node_substeps, places=9)
            self.assertEqual(len(rows), 4)  # the diverged run has no row
            self.assertNotIn(("cuda_fused", "rk4", "1024"), rows)
            self.assertIn("## Roofline of the GPU runs", text)
            # 4.1 x the time for 4 x the nodes: the cost per node-substep grows by 2.5%, within 10%.
            self.assertRegex(text, r"- cuda_smem semi_implicit_euler: ns per node-substep 1024² [0-9.e-]+, 2048² "
                                   r"[0-9.e-]+; largest / smallest 1\.0[0-9]* \(within 10%\)")


    def test_cost_per_pass_of_the_multi_pass_integrators(self):
        # explicit Euler 0.1 ms in one pass; RK4 0.48 ms in four (1.2x per pass), midpoint 0.3 ms in two
        # (1.5x); a diverged RK4 run at another N and a run without passes_per_substep get no line.
        runs = []
        for integrator, sim, passes in (("explicit_euler", 0.1, 1), ("rk4", 0.48, 4), ("midpoint", 0.3, 2)):
            runs.append(dict(label="cuda_naive", integrator=integrator, n=1024, sim=np.full(12, sim),
                             attrs={"substeps": 1, "passes_per_substep": passes, "bytes_per_substep": 6.4e7}))
        runs.append(dict(label="cuda_naive", integrator="rk4", n=2048, sim=np.full(12, 2.0), status="diverged",
                         frame=3, attrs={"substeps": 1, "passes_per_substep": 4}))
        runs.append(dict(label="cuda_smem", integrator="explicit_euler", n=1024, sim=np.full(12, 0.1),
                         attrs={"substeps": 1, "bytes_per_substep": 6.4e7}))
        runs.append(dict(label="cuda_smem", integrator="rk4", n=1024, sim=np.full(12, 0.5),
                         attrs={"substeps": 1, "bytes_per_substep": 6.4e7}))
        with tempfile.TemporaryDirectory() as tmp:
            h5 = os.path.join(tmp, "s.h5")
            write_file(h5, runs, sweep_attrs={"cuda_copy_bandwidth_gbs": "3000"})
            status, err = run_report([h5, "--out", os.path.join(tmp, "r")])
            self.assertEqual(status, 0, err)
            with open(os.path.join(tmp, "r", "REPORT.md"), encoding="utf-8") as fh:
                lines = [x for x in fh.read().splitlines() if " passes, " in x]
        self.assertEqual(sorted(lines), [
            "- cuda_naive midpoint 1024²: 2 passes, 0.15 ms per pass, 1.5x explicit_euler's 0.1 ms (more than 1.3x)",
            "- cuda_naive rk4 1024²: 4 passes, 0.12 ms per pass, 1.2x explicit_euler's 0.1 ms (within 1.3x)"])


class PaperTable(unittest.TestCase):
    def test_copy_of_the_papers_numbers(self):
        paper = report.load_paper(report.DEFAULT_PAPER_CSV)
        self.assertEqual(len(paper), 61)
        self.assertEqual(paper[(2, 2048, "cuda_smem")], (172.408, "172.408"))
        self.assertEqual(paper[(1, 128, "cpu_omp")][0], 368.83)  # Table 1 and Table 2 disagree here
        self.assertEqual(paper[(2, 128, "cpu_omp")][0], 396.82)
        self.assertEqual(sorted({t for t, _, _ in paper}), [1, 2, 3])

    def test_the_paper_is_cited_table_by_table(self):
        # The source is the paper, cited in the file's header; each table's rows follow a comment that
        # names that table of the paper. No path outside the repository is given as a source.
        with open(report.DEFAULT_PAPER_CSV, encoding="utf-8") as f:
            lines = f.read().splitlines()
        header = " ".join(l[2:] for l in lines[:lines.index("table,grid,column,ms_per_frame")])
        self.assertIn('M. M. Movania and F. Lin, "A Novel GPU-Based Deformation Pipeline", ISRN Computer Graphics, '
                      "2012", header)
        opened, last_comment = [], None
        for line in lines:
            if re.match(r"# Table \d+: ", line):
                last_comment = line
            elif not line.startswith("#") and not line.startswith("table,"):
                table = line.split(",")[0]
                if not opened or opened[-1] != table:
                    self.assertTrue(last_comment and last_comment.startswith(f"# Table {table}:"), (line, last_comment))
                    opened.append(table)
        self.assertEqual(opened, ["1", "2", "3"])
        for line in lines:
            self.assertNotRegex(line, r"\.\./|(^|[\s(`])/\w", "a path outside the repository")


def report_with_scaling(tmp, main, scaling):
    """report.py over MAIN with one --scaling per file, into TMP/report: (out, status, stderr, REPORT.md)."""
    out = os.path.join(tmp, "report")
    args = [main, "--out", out]
    for p in scaling:
        args += ["--scaling", p]
    status, err = run_report(args)
    with open(os.path.join(out, "REPORT.md"), encoding="utf-8") as fh:
        return out, status, err, fh.read()


class CpuRows(unittest.TestCase):
    """The CPU set-up under Tables 1 and 2, the CPU rows' share of the host's triad, and the
    thread-scaling table built from one file per thread count."""

    TRIAD = {"host_triad_gbs": "40.5", "host_triad_threads": "16", "host_triad_one_thread_gbs": "12.25"}
    TEAM_TIME = {1: {"cpu_thread_busy_share": "0.99", "cpu_thread_imbalance": "1", "cpu_thread_ns_per_node": "7.6",
                     "cpu_clock_probe_adds_per_ns": "1.25"},
                 4: {"cpu_thread_busy_share": "0.9", "cpu_thread_imbalance": "1.1", "cpu_thread_ns_per_node": "8.5",
                     "cpu_clock_probe_adds_per_ns": "1"}}

    @staticmethod
    def omp(n, sim, threads, simd="avx512", lanes="16", label="cpu_omp"):
        return dict(label=label, integrator="semi_implicit_euler" if n > 100 else "explicit_euler", n=n,
                    sim=np.asarray(sim, dtype=np.float64),
                    attrs={"threads": str(threads), "cpu_simd": simd, "cpu_simd_lanes": lanes,
                           "cpu_pinning": "pinned by springbench (pthread_setaffinity_np): thread t -> CPU 0,1"})

    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.mkdtemp(prefix="report_cpu_")
        rng = np.random.default_rng(3)
        main = [dict(label="cpu_naive", integrator="explicit_euler", n=64, sim=frames(rng, 40.0),
                     attrs={"cpu_simd": "scalar", "cpu_simd_lanes": "1"}),
                cls.omp(64, frames(rng, 2.0), 16)]
        cls.main = os.path.join(cls.tmp, "main.h5")
        write_file(cls.main, main, sweep_attrs=cls.TRIAD)
        # One file per thread count; the 4-thread one also has a diverged run.
        cls.scaling = []
        for threads, ms in ((1, 8.0), (2, 4.2), (4, 2.5)):
            runs = [cls.omp(1024, [20.0, 20.0] + [ms] * 9, threads)]
            if threads != 2:  # the 2-thread sweep is of a build before the cpu_thread_* attributes
                runs[0]["attrs"].update(cls.TEAM_TIME[threads])
            if threads == 4:
                runs.append(dict(cls.omp(2048, [9.0] * 10, threads), status="diverged", frame=3, reason="x"))
                # A variant at the largest team only: measured against plain cpu_omp on one thread.
                runs.append(cls.omp(1024, [20.0, 20.0] + [2.0] * 9, threads, label="cpu_omp+streaming"))
                # Its clock probe read 0.5 against one thread's 1.25: lost CPU time, not a clock.
                runs[-1]["attrs"].update(dict(cls.TEAM_TIME[4], cpu_clock_probe_adds_per_ns="0.5"))
            path = os.path.join(cls.tmp, f"t{threads}.h5")
            write_file(path, runs, sweep_attrs=cls.TRIAD)
            cls.scaling.append(path)
        cls.out, cls.status, cls.err, cls.text = report_with_scaling(cls.tmp, cls.main, cls.scaling)

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.tmp, ignore_errors=True)

    def test_succeeds(self):
        self.assertEqual(self.status, 0, self.err)

    def test_tables_1_and_2_state_the_cpu_threads_and_simd_width(self):
        naive = "- cpu_naive: Test CPU 9000 (16 cores); 1 thread; SIMD scalar, 1 float lane (64²)"
        omp = "- cpu_omp: Test CPU 9000 (16 cores); 16 threads; SIMD avx512, 16 float lanes (64²)"
        t1 = self.text.index("## Table 1")
        t2 = self.text.index("## Table 2")
        t3 = self.text.index("### Achieved bandwidth of the GPU rows")
        self.assertIn(naive, self.text[t1:t2])
        self.assertIn(omp, self.text[t1:t2])
        self.assertNotIn(naive, self.text[t2:t3])  # Table 2 has cpu_omp only
        self.assertIn(omp, self.text[t2:t3])

    def test_cpu_rows_share_of_the_host_triad(self):
        rows = {r["backend"]: r for r in read_csv(os.path.join(self.out, "cpu_bandwidth.csv"))}
        with h5py.File(self.main, "r") as f:
            for label in ("cpu_naive", "cpu_omp"):
                gbs = float(f[f"runs/{label}/explicit_euler/64"].attrs["achieved_gbs"])
                self.assertEqual(float(rows[label]["achieved_gbs"]), gbs)
                self.assertEqual(float(rows[label]["share"]), gbs / 40.5)
                self.assertEqual(float(rows[label]["share_one_thread"]), gbs / 12.25)
                self.assertEqual(rows[label]["host_triad_threads"], "16")
        self.assertEqual(rows["cpu_omp"]["cpu_simd"], "avx512")
        header, body = markdown_table(self.text, "### Achieved bandwidth of the CPU rows (explicit Euler)")
        self.assertEqual(row_for(body, "cpu_omp")[header.index("host triad GB/s (threads)")], "40.5 (16)")

    def test_thread_scaling_from_one_file_per_thread_count(self):
        rows = {(int(r["grid"]), int(r["threads"])): r for r in read_csv(os.path.join(self.out, "thread_scaling.csv"))
                if r["backend"] == "cpu_omp"}
        streaming = [r for r in read_csv(os.path.join(self.out, "thread_scaling.csv")) if r["backend"] != "cpu_omp"]
        self.assertEqual([(r["backend"], r["grid"], r["threads"]) for r in streaming],
                         [("cpu_omp+streaming", "1024", "4")])
        self.assertEqual(float(streaming[0]["speedup"]), 8.0 / 2.0)
        self.assertIn("- 1024², semi_implicit_euler, cpu_omp+streaming: 4x on 4 threads, parallel efficiency 100.0%",
                      self.text)
        # A probe at 0.4 of one thread's rate splits nothing: no "left for memory" arithmetic on it.
        streaming_line = next(l for l in self.text.splitlines() if l.startswith("- 1024², semi_implicit_euler, cpu_omp+"))
        self.assertIn("the clock probe ran at 0.4 of its one-thread rate, a larger drop than a clock makes: the host "
                      "took CPU time from the team while it ran (a shared VM's steal), so it splits nothing here",
                      streaming_line)
        self.assertNotIn("is left for memory", streaming_line)
        self.assertEqual(float(streaming[0]["clock_vs_one_thread"]), 0.5 / 1.25)
        for threads, ms in ((1, 8.0), (2, 4.2), (4, 2.5)):
            r = rows[(1024, threads)]
            self.assertEqual(float(r["median_sim_ms"]), ms)  # the warm-up frames (20 ms) are left out
            self.assertEqual(float(r["speedup"]), 8.0 / ms)
            self.assertEqual(float(r["efficiency"]), 8.0 / ms / threads)
            self.assertEqual(float(r["node_updates_per_s"]), 1024 * 1024 / (ms * 1e-3))
            self.assertTrue(r["input"].endswith(f"t{threads}.h5"))
        self.assertEqual(rows[(2048, 4)]["status"], "diverged at frame 3")
        self.assertEqual(rows[(2048, 4)]["speedup"], "")
        self.assertIn("- 1024², semi_implicit_euler: 3.2x on 4 threads, parallel efficiency 80.0%; the team spent "
                      "90.0% of its time in rows (the rest: fork, join and waiting for the slowest thread), and a "
                      "thread took 1.12x one thread's time per node (8.5 ns against 7.6: clocks, shared cores or "
                      "memory); the clock probe ran at 0.8 of its one-thread rate, so 0.895x is left for memory, "
                      "shared caches and cores", self.text)
        self.assertEqual(float(rows[(1024, 4)]["clock_vs_one_thread"]), 1 / 1.25)
        self.assertEqual(float(rows[(1024, 4)]["clock_probe_adds_per_ns"]), 1.0)
        self.assertEqual(rows[(1024, 2)]["clock_vs_one_thread"], "")  # not recorded by that build
        self.assertEqual(float(rows[(1024, 4)]["busy_share"]), 0.9)
        self.assertEqual(float(rows[(1024, 4)]["imbalance"]), 1.1)
        self.assertEqual(float(rows[(1024, 1)]["thread_ns_per_node"]), 7.6)
        self.assertEqual(rows[(1024, 2)]["busy_share"], "")  # not recorded: left empty, not guessed
        self.assertIn("- 2048², semi_implicit_euler: no one-thread run of cpu_omp, so no speed-up", self.text)
        header, body = markdown_table(self.text, "## Thread scaling of cpu_omp")
        self.assertEqual(body[0][header.index("pinned by")], "springbench")
        self.assertEqual(body[2][header.index("team's time in rows")], "90.0% (imbalance 1.1)")
        self.assertEqual(body[2][header.index("thread ns per node")], "8.5")
        self.assertEqual(body[2][header.index("clock probe vs 1 thread")], "0.8")

    def test_a_thread_count_twice_or_a_missing_file_is_an_error(self):
        out = os.path.join(self.tmp, "again")
        status, err = run_report([self.main, "--out", out, "--scaling", self.scaling[1], "--scaling", self.scaling[1]])
        self.assertEqual(status, 2)
        self.assertIn("at 2 threads is in both", err)
        self.assertFalse(os.path.exists(os.path.join(out, "REPORT.md")))
        status, err = run_report([self.main, "--out", out, "--scaling", os.path.join(self.tmp, "none.h5")])
        self.assertEqual(status, 2)
        self.assertIn("--scaling", err)

    def test_sweeps_without_a_recorded_topology_claim_none(self):
        self.assertNotIn("The host:", self.text)
        self.assertNotIn("physical core", self.text)
        self.assertIn("| CPU topology | not recorded |", self.text)

    def test_without_scaling_files_the_section_says_how_to_make_them(self):
        out = os.path.join(self.tmp, "plain")
        status, err = run_report([self.main, "--out", out])
        self.assertEqual(status, 0, err)
        with open(os.path.join(out, "REPORT.md"), encoding="utf-8") as fh:
            self.assertIn("No thread-scaling files were given", fh.read())


class CpuTopology(unittest.TestCase):
    """The host's topology (physical cores, SMT, sockets) recorded in the sweeps is stated
    under Tables 1 and 2, in the environment and beside the thread-scaling table, which says when the
    largest team shared physical cores; sweeps without it read as before."""

    TOPOLOGY = {"cpu_physical_cores": 8, "cpu_sockets": 1, "cpu_threads_per_core": 2, "numa_nodes": 1,
                "cpu_l3_cache": "107520K"}

    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.mkdtemp(prefix="report_topo_")
        rng = np.random.default_rng(5)
        cls.main = os.path.join(cls.tmp, "main.h5")
        write_file(cls.main, [CpuRows.omp(64, frames(rng, 2.0), 16)], sweep_attrs=dict(CpuRows.TRIAD, **cls.TOPOLOGY))
        cls.scaling = []
        for threads, ms in ((1, 8.0), (8, 1.2), (16, 0.9)):
            path = os.path.join(cls.tmp, f"t{threads}.h5")
            write_file(path, [CpuRows.omp(1024, [20.0, 20.0] + [ms] * 9, threads)],
                       sweep_attrs=dict(CpuRows.TRIAD, **cls.TOPOLOGY))
            cls.scaling.append(path)
        cls.out, cls.status, cls.err, cls.text = report_with_scaling(cls.tmp, cls.main, cls.scaling)

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.tmp, ignore_errors=True)

    PHRASE = ("8 physical cores on 1 socket, 2 threads per core (SMT), 16 logical CPUs, 1 NUMA node, "
              "L3 107520K (per the first CPU's cache)")

    def test_succeeds(self):
        self.assertEqual(self.status, 0, self.err)

    def test_the_scaling_section_names_the_topology_and_the_shared_cores(self):
        section = self.text[self.text.index("## Thread scaling of cpu_omp"):]
        section = section[:section.index("\n## ", 1)]
        self.assertIn("The host: " + self.PHRASE + ".", section)
        self.assertIn("At 16 threads some threads share a physical core", section)
        self.assertIn("above 8 threads", section)

    def test_tables_and_environment_state_it(self):
        t1, t2 = self.text.index("## Table 1"), self.text.index("## Table 2")
        self.assertIn("- cpu_omp: Test CPU 9000 (16 cores: " + self.PHRASE + "); 16 threads;", self.text[t1:t2])
        self.assertIn("| CPU topology | " + self.PHRASE + " |", self.text)


class CommandLine(unittest.TestCase):
    def test_help_names_the_interpreter(self):
        with open(REPORT_PY) as fh:
            self.assertEqual(fh.readline().strip(), "#!/usr/bin/python3")
        p = subprocess.run([PYTHON, REPORT_PY, "--help"], capture_output=True, text=True, timeout=60)
        self.assertEqual(p.returncode, 0)
        self.assertIn("/usr/bin/python3", p.stdout)

    def test_missing_input(self):
        with tempfile.TemporaryDirectory() as tmp:
            status, err = run_report([os.path.join(tmp, "none.h5"), "--out", os.path.join(tmp, "r")])
            self.assertEqual(status, 2)
            self.assertIn("none.h5: no such file", err)



class DiagnosticsCost(unittest.TestCase):
    """The Diagnostics section: where each run's diagnostics ran and their median cost per checked
    frame (warm-up and unchecked frames left out), only for inputs that recorded it."""

    def test_section_and_csv(self):
        with tempfile.TemporaryDirectory() as d:
            h5 = os.path.join(d, "diag.h5")
            nan = float("nan")
            write_file(h5, [])
            with h5py.File(h5, "a") as f:
                write_run(f, "cuda_naive", "explicit_euler", 64, [9.0, 9.0, 1.0, 1.0, 1.0, 1.0], warmup=2,
                          attrs={"diagnostics": "device: a CUDA reduction", "diagnostics_every": 2})
                f["runs/cuda_naive/explicit_euler/64/diagnostics_ms"] = [5.0, nan, 0.5, nan, 0.25, 0.125]
                write_run(f, "cpu_naive", "explicit_euler", 64, [3.0, 3.0, 2.0, 2.0, 2.0, 2.0], warmup=2,
                          attrs={"diagnostics": "host: downloaded", "diagnostics_every": 1})
                f["runs/cpu_naive/explicit_euler/64/diagnostics_ms"] = [7.0, 7.0, 1.0, 3.0, 2.0, 4.0]
            out = os.path.join(d, "rep")
            p = subprocess.run([PYTHON, REPORT_PY, h5, "--out", out], capture_output=True, text=True)
            self.assertEqual(p.returncode, 0, p.stderr)
            rows = {r["backend"]: r for r in read_csv(os.path.join(out, "diagnostics.csv"))}
            self.assertEqual(rows["cuda_naive"]["diagnostics"], "device")
            self.assertEqual(rows["cuda_naive"]["checks"], "3")
            self.assertEqual(num(rows["cuda_naive"]["median_diagnostics_ms"]), 0.25)
            self.assertEqual(num(rows["cuda_naive"]["median_sim_ms"]), 1.0)
            self.assertEqual(rows["cpu_naive"]["diagnostics"], "host")
            self.assertEqual(num(rows["cpu_naive"]["median_diagnostics_ms"]), 2.5)
            self.assertEqual(num(rows["cpu_naive"]["diagnostics_over_sim"]), 1.25)
            with open(os.path.join(out, "REPORT.md")) as f:
                self.assertIn("## Diagnostics", f.read())

    def test_no_section_without_the_dataset(self):
        with tempfile.TemporaryDirectory() as d:
            h5 = os.path.join(d, "old.h5")
            write_file(h5, [dict(label="cpu_naive", integrator="explicit_euler", n=64, sim=[1.0, 1.0, 1.0])])
            out = os.path.join(d, "rep")
            p = subprocess.run([PYTHON, REPORT_PY, h5, "--out", out], capture_output=True, text=True)
            self.assertEqual(p.returncode, 0, p.stderr)
            self.assertFalse(os.path.exists(os.path.join(out, "diagnostics.csv")))
            with open(os.path.join(out, "REPORT.md")) as f:
                self.assertNotIn("## Diagnostics", f.read())


if __name__ == "__main__":
    unittest.main()
