#!/usr/bin/python3
"""Tests of scripts/timing_tables.py (unittest; CTest runs this file with /usr/bin/python3).

Real CPU sweeps made with the built springbench (SPRINGBENCH_BINARY), a microbenchmark JSON
written here, and the tables' numbers checked against the files read directly.
"""

import json
import os
import shutil
import subprocess
import sys
import tempfile
import unittest

import h5py
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
SCRIPTS = os.path.join(ROOT, "scripts")
SOURCE_DIR = os.environ.get("SPRINGBENCH_SOURCE_DIR", ROOT)
TOOL = os.path.join(SOURCE_DIR, "scripts", "timing_tables.py")
sys.path.insert(0, os.path.join(SOURCE_DIR, "scripts"))
from test_report import find_binary  # noqa: E402

BINARY = find_binary()


def table_rows(text):
    """The rows of the markdown table in text, each a list of cells (the header and rule left out)."""
    rows = [line for line in text.splitlines() if line.startswith("|")]
    return [[c.strip() for c in line.strip("|").split("|")] for line in rows[2:]]


def measured_sim_ms(path, run):
    with h5py.File(path, "r") as f:
        g = f["runs/" + run]
        return np.asarray(g["sim_ms"][()])[int(g.attrs["warmup"]):]


def benchmark_json(path, entries, errored=()):
    """A Google Benchmark JSON: entries maps a run name to its repetition times in ms."""
    benchmarks = []
    for name, times in entries.items():
        for i, t in enumerate(times):
            benchmarks.append({"name": name, "run_name": name, "run_type": "iteration", "repetitions": len(times),
                               "repetition_index": i, "iterations": 100, "real_time": t, "cpu_time": t,
                               "time_unit": "ms"})
    for name in errored:
        benchmarks.append({"name": name, "run_name": name, "run_type": "iteration", "error_occurred": True,
                           "error_message": "diverged by frame 40 of an episode"})
    with open(path, "w") as f:
        json.dump({"context": {"springbench_commit": "test", "gpu": "none"}, "benchmarks": benchmarks}, f)
    return path


@unittest.skipIf(BINARY is None, "springbench is not built (set SPRINGBENCH_BINARY)")
class TimingTables(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.dir = tempfile.mkdtemp(prefix="timing_tables_")
        cls.sweep = os.path.join(cls.dir, "sweep.h5")
        cls.run_springbench("--backend", "cpu_naive", "--integrator", "explicit_euler,rk4", "--grid", "16,24",
                            "--out", cls.sweep)
        cls.threads = []
        for t in ("1", "2"):
            path = os.path.join(cls.dir, f"threads_{t}.h5")
            cls.run_springbench("--backend", "cpu_omp", "--integrator", "explicit_euler", "--grid", "24",
                                "--threads", t, "--out", path)
            cls.threads.append(path)

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.dir, ignore_errors=True)

    @classmethod
    def run_springbench(cls, *args):
        cmd = [BINARY, "run", *args, "--frames", "20", "--warmup", "3", "--render", "off", "--quiet"]
        p = subprocess.run(cmd, capture_output=True, text=True, env=dict(os.environ, OMP_WAIT_POLICY="passive"))
        if p.returncode != 0:
            raise AssertionError(f"{' '.join(cmd)}: exit {p.returncode}\n{p.stderr}")

    def tool(self, *args):
        return subprocess.run(["/usr/bin/python3", TOOL, *args], capture_output=True, text=True)

    def test_microbench_beside_the_sweep(self):
        reps = [0.30, 0.10, 0.20, 0.50, 0.40, 0.25, 0.35, 0.15, 0.45]  # median 0.30
        name = "frame/cpu_naive/rk4/24/manual_time"
        path = benchmark_json(os.path.join(self.dir, "mb.json"), {
            name: reps,
            "frame/cpu_naive/rk4/64/manual_time": reps,  # no such run in the sweep
        }, errored=["frame/cpu_naive/explicit_euler/16/manual_time"])
        p = self.tool("microbench-vs-sweep", path, self.sweep)
        self.assertEqual(p.returncode, 0, p.stderr)
        rows = {r[0]: r for r in table_rows(p.stdout)}
        sim = measured_sim_ms(self.sweep, "cpu_naive/rk4/24")
        self.assertEqual(len(sim), 20)  # the warm-up is left out
        row = rows[name]
        self.assertEqual(row[1], "9")
        self.assertEqual(row[2], "0.3000")
        self.assertEqual(row[3], f"{np.median(sim):.4f}")
        self.assertEqual(row[4], f"{np.mean(sim):.4f}")
        self.assertEqual(row[5], f"{0.30 / np.median(sim):.2f}")
        self.assertEqual(row[6], f"{0.30 / np.mean(sim):.2f}")
        self.assertEqual(rows["frame/cpu_naive/rk4/64/manual_time"][3], "not in the sweep")
        self.assertIn("failed: diverged by frame 40", rows["frame/cpu_naive/explicit_euler/16/manual_time"][2])

    def test_variants_by_attribute(self):
        p = self.tool("variants", "threads", *self.threads)
        self.assertEqual(p.returncode, 0, p.stderr)
        rows = table_rows(p.stdout)
        self.assertEqual([r[1] for r in rows], ["1", "2"])
        medians = []
        for row, path in zip(rows, self.threads):
            self.assertEqual(row[0], "cpu_omp/explicit_euler/24")
            self.assertEqual(row[2], os.path.basename(path))
            sim = measured_sim_ms(path, "cpu_omp/explicit_euler/24")
            self.assertEqual(row[3], f"{np.percentile(sim, 50):.4f}")
            medians.append(float(np.percentile(sim, 50)))
        self.assertEqual(sorted(r[6] for r in rows)[0], "1.00")
        for row, m in zip(rows, medians):
            self.assertEqual(row[6], f"{m / min(medians):.2f}")

    def test_variants_of_one_backend_beside_others(self):
        # A file of another backend's runs beside the settings' files: --backend keeps only the
        # chosen backend's rows, and says which file held none of them.
        p = self.tool("variants", "threads", self.sweep, *self.threads, "--backend", "cpu_omp")
        self.assertEqual(p.returncode, 0, p.stderr)
        rows = table_rows(p.stdout)
        self.assertEqual({r[0] for r in rows}, {"cpu_omp/explicit_euler/24"})
        self.assertIn("No finished run in: `sweep.h5`.", p.stdout)
        p = self.tool("variants", "threads", self.sweep, "--backend", "gl_compute")
        self.assertEqual(p.returncode, 2)
        self.assertIn("the files hold no run of gl_compute", p.stderr)

    def test_bad_inputs_are_one_line_errors(self):
        bad = os.path.join(self.dir, "bad.json")
        with open(bad, "w") as f:
            f.write("{not json")
        cases = [
            ("microbench-vs-sweep", bad, self.sweep),
            ("microbench-vs-sweep", os.path.join(self.dir, "absent.json"), self.sweep),
            ("microbench-vs-sweep", benchmark_json(os.path.join(self.dir, "ok.json"), {"frame/a/b/8/manual_time": [1.0]}),
             os.path.join(self.dir, "absent.h5")),
            ("variants", "no_such_attribute", self.threads[0]),
            ("variants",),
        ]
        for args in cases:
            p = self.tool(*args)
            self.assertEqual(p.returncode, 2, (args, p.stdout, p.stderr))
            self.assertTrue(p.stderr.startswith("timing_tables: error: "), p.stderr)
            self.assertEqual(len(p.stderr.strip().splitlines()), 1, p.stderr)

    def test_an_existing_output_is_never_overwritten(self):
        out = os.path.join(self.dir, "table.md")
        with open(out, "w") as f:
            f.write("earlier result\n")
        p = self.tool("variants", "threads", *self.threads, "--out", out)
        self.assertEqual(p.returncode, 2)
        self.assertIn("exists", p.stderr)
        with open(out) as f:
            self.assertEqual(f.read(), "earlier result\n")
        fresh = os.path.join(self.dir, "fresh.md")
        self.assertEqual(self.tool("variants", "threads", *self.threads, "--out", fresh).returncode, 0)
        with open(fresh) as f:
            self.assertEqual(len(table_rows(f.read())), 2)


if __name__ == "__main__":
    unittest.main()
