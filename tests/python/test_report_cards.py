#!/usr/bin/python3
"""Tests of report.py on sweeps beyond one machine (unittest; CTest runs this file with /usr/bin/python3).

- AcrossCards: files from an H100, an H200 and a machine without a GPU, written here after the
  schema: Table 2 with one column group per card, labelled with card, driver and commit, and the
  ratios between cards, left out where the runs differ in rendering.
- MergedShards: a real sweep run as three shards (springbench run --shard K/3) and merged
  (springbench merge): the report takes the merged file as it takes the same sweep made in one
  process.
- CommittedResults: the H100, H200 and CPU machine's files under results/ in one report.
"""

import gzip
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
sys.path.insert(0, os.path.join(SOURCE_DIR, "scripts"))
from test_report import find_binary, markdown_table, read_csv, run_report, write_file  # noqa: E402

REPORT_PY = os.path.join(SOURCE_DIR, "scripts", "report.py")


def median(values, warmup=2):
    return float(np.percentile(np.asarray(values[warmup:], dtype=np.float64), 50))


H100 = {"gpu": "NVIDIA H100 80GB HBM3, 580.1", "git_commit": "aaaa1111"}
H200 = {"gpu": "NVIDIA H200, 580.2", "git_commit": "bbbb2222"}
CPU = {"gpu": "none found (no nvidia-smi)", "git_commit": "cccc3333", "cpu_model": "Test EPYC"}


class AcrossCards(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory()
        t = cls.tmp.name
        cls.sims = {
            ("h100", "cuda_naive", 64): [1.0, 1.0, 2.0, 2.0, 2.0], ("h100", "cuda_naive", 128): [3.0, 3.0, 4.0, 4.0, 4.0],
            ("h100", "gl_tf", 64): [5.0, 5.0, 6.0, 6.0, 6.0],
            ("h200", "cuda_naive", 64): [1.0, 1.0, 1.0, 1.0, 1.0], ("h200", "cuda_naive", 128): [2.0, 2.0, 3.0, 3.0, 3.0],
            ("h200", "gl_tf", 64): [4.0, 4.0, 3.0, 3.0, 3.0], ("h200", "gl_compute", 64): [9.0, 9.0, 2.0, 2.0, 2.0],
            ("cpu", "cpu_omp", 64): [40.0, 40.0, 50.0, 50.0, 50.0], ("cpu", "gl_tf", 64): [20.0, 20.0, 30.0, 30.0, 30.0],
            ("h200", "cpu_omp", 64): [10.0, 10.0, 10.0, 10.0, 10.0],
        }

        def runs(machine, render_off=()):
            return [dict(label=label, integrator="explicit_euler", n=n, sim=sim,
                         attrs={"render": "off"} if label in render_off else None)
                    for (m, label, n), sim in cls.sims.items() if m == machine]

        cls.files = {m: os.path.join(t, f"{m}.h5") for m in ("h100", "h200", "h200cpu", "cpu")}
        write_file(cls.files["h100"], runs("h100", render_off=("gl_tf",)), root_attrs=H100)
        write_file(cls.files["h200"], [r for r in runs("h200") if r["label"] != "cpu_omp"], root_attrs=H200)
        # The H200 machine's CPU sweep, in a file of its own: the same card, so the same column group.
        write_file(cls.files["h200cpu"], [r for r in runs("h200") if r["label"] == "cpu_omp"], root_attrs=H200)
        write_file(cls.files["cpu"], runs("cpu"), root_attrs=CPU,
                   sweep_attrs={"unavailable_backends": "cuda_naive: no CUDA device\ncuda_smem: no CUDA device"})
        cls.out = os.path.join(t, "report")
        cls.status, cls.err = run_report([cls.files[m] for m in ("h100", "h200", "h200cpu", "cpu")] + ["--out", cls.out])
        with open(os.path.join(cls.out, "REPORT.md"), encoding="utf-8") as fh:
            cls.text = fh.read()
        cls.rows = {(r["backend"], int(r["grid"])): r for r in read_csv(os.path.join(cls.out, "table2_cards.csv"))}

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def test_succeeds(self):
        self.assertEqual(self.status, 0, self.err)

    def test_one_column_group_per_card_labelled_with_card_driver_and_commit(self):
        header, body = markdown_table(self.text, "## Table 2 across cards: median ms per frame, explicit Euler")
        for label in ("NVIDIA H100 80GB HBM3, driver 580.1, commit aaaa1111: ms (p10-p90)",
                      "NVIDIA H200, driver 580.2, commit bbbb2222: ms (p10-p90)",
                      "no GPU: Test EPYC, no GPU driver, commit cccc3333: ms (p10-p90)"):
            self.assertIn(label, header)
        self.assertIn("NVIDIA H200 / NVIDIA H100 80GB HBM3", header)
        cards = read_csv(os.path.join(self.out, "cards.csv"))
        self.assertEqual([(c["number"], c["card"], c["driver"], c["commit"]) for c in cards],
                         [("card1", "NVIDIA H100 80GB HBM3", "580.1", "aaaa1111"),
                          ("card2", "NVIDIA H200", "580.2", "bbbb2222"),
                          ("card3", "no GPU: Test EPYC", "-", "cccc3333")])
        self.assertEqual(cards[1]["runs"], "5")  # both H200 files
        self.assertNotIn("## Table 1", self.text)

    def test_medians_and_ratios_between_cards(self):
        for (machine, label, n), sim in self.sims.items():
            card = {"h100": 1, "h200": 2, "cpu": 3}[machine]
            self.assertAlmostEqual(float(self.rows[(label, n)][f"card{card}_median_ms"]), median(sim), msg=(label, n))
        row = self.rows[("cuda_naive", 128)]
        self.assertAlmostEqual(float(row["card2_over_card1"]), 3.0 / 4.0)
        self.assertTrue(row["card3_status"].startswith("not available here: no CUDA device"), row["card3_status"])
        self.assertEqual(row["card3_over_card1"], "")
        self.assertAlmostEqual(float(self.rows[("cpu_omp", 64)]["card3_over_card2"]), 50.0 / 10.0)
        self.assertAlmostEqual(float(self.rows[("gl_tf", 64)]["card3_over_card2"]), 30.0 / 3.0)
        self.assertEqual(self.rows[("cuda_naive", 64)]["paper_ms"], "4.05")
        self.assertEqual(self.rows[("gl_compute", 64)]["card1_status"].split(":")[0], "not available here")

    def test_runs_that_differ_in_rendering_are_not_compared(self):
        row = self.rows[("gl_tf", 64)]
        self.assertEqual(row["card2_over_card1"], "not comparable: render on / off")
        self.assertEqual(row["card3_over_card1"], "not comparable: render on / off")
        self.assertIn("the runs differ: render on / off", self.text)

    def test_a_run_twice_on_one_card_is_still_an_error(self):
        with tempfile.TemporaryDirectory() as t:
            again = os.path.join(t, "again.h5")
            write_file(again, [dict(label="cuda_naive", integrator="explicit_euler", n=64, sim=[1.0, 1.0, 7.0, 7.0])],
                       root_attrs=H200)
            status, err = run_report([self.files["h100"], self.files["h200"], again, "--out", os.path.join(t, "r")])
            self.assertEqual(status, 2)
            self.assertIn(f"/runs/cuda_naive/explicit_euler/64 is in both {self.files['h200']} and {again}", err)
            self.assertFalse(os.path.exists(os.path.join(t, "r", "REPORT.md")))

    def test_one_machines_files_give_the_report_of_one_machine(self):
        with tempfile.TemporaryDirectory() as t:
            out = os.path.join(t, "r")
            status, err = run_report([self.files["h200"], self.files["h200cpu"], "--out", out])
            self.assertEqual(status, 0, err)
            with open(os.path.join(out, "REPORT.md"), encoding="utf-8") as fh:
                text = fh.read()
            self.assertIn("## Table 2: OpenMP CPU (a), naive CUDA (b)", text)
            self.assertNotIn("across cards", text)
            self.assertFalse(os.path.exists(os.path.join(out, "table2_cards.csv")))


class MergedShards(unittest.TestCase):
    def test_the_merged_file_reports_as_the_sweep_made_in_one_process(self):
        binary = find_binary()
        if binary is None:
            self.skipTest("no springbench binary (SPRINGBENCH_BINARY is not set)")
        opts = ["--render", "off", "--quiet", "--backend", "cpu_naive,cpu_omp", "--integrator",
                "explicit_euler,rk4", "--grid", "8,16", "--frames", "4", "--warmup", "1", "--threads", "1"]
        with tempfile.TemporaryDirectory() as t:
            shards = []
            for k in (1, 2, 3):
                shards.append(os.path.join(t, f"shard-{k}-of-3.h5"))
                subprocess.run([binary, "run", *opts, "--shard", f"{k}/3", "--out", shards[-1]], check=True,
                               stdout=subprocess.DEVNULL, timeout=120)
            merged, single = os.path.join(t, "merged.h5"), os.path.join(t, "single.h5")
            subprocess.run([binary, "merge", "--shards", "3", merged, *shards], check=True, stdout=subprocess.DEVNULL,
                           timeout=120)
            subprocess.run([binary, "run", *opts, "--out", single], check=True, stdout=subprocess.DEVNULL, timeout=120)
            reports = {}
            for name, path in (("merged", merged), ("single", single)):
                out = os.path.join(t, name)
                status, err = run_report([path, "--out", out])
                self.assertEqual(status, 0, err)
                with open(os.path.join(out, "REPORT.md"), encoding="utf-8") as fh:
                    reports[name] = (fh.read(), read_csv(os.path.join(out, "runs.csv")),
                                     read_csv(os.path.join(out, "table1.csv")))
            text, runs, table1 = reports["merged"]
            key = lambda r: (r["backend"], r["integrator"], r["grid"], r["status"], r["frames"], r["warmup"])
            self.assertEqual(sorted(map(key, runs)), sorted(map(key, reports["single"][1])))
            self.assertEqual(len(runs), 8)
            self.assertIn("8 runs, 3 sweep(s)", text)
            for s in ("### Sweep 0", "### Sweep 1", "### Sweep 2"):
                self.assertIn(s, text)
            # Every run is tied to the sweep (shard) that made it.
            with h5py.File(merged, "r") as f:
                for r in runs:
                    sweep = f["sweeps"][r["sweep"]].attrs
                    src = sweep["merged_from"]
                    with h5py.File(src, "r") as s:
                        self.assertIn(f"runs/{r['backend']}/{r['integrator']}/{r['grid']}", s)
            self.assertEqual([(r["grid"], r["cpu_naive_status"]) for r in table1],
                             [(r["grid"], r["cpu_naive_status"]) for r in reports["single"][2]])


class CommittedResults(unittest.TestCase):
    def test_h100_h200_and_a_cpu_machine_in_one_table(self):
        kept = ("h100-20261213/sweep_cuda.h5.gz", "h200-20261213/sweep_gpu.h5.gz", "vm-20261213T191143Z/sweep.h5.gz")
        with tempfile.TemporaryDirectory() as t:
            # results/ keeps them gzipped: unpacked here, each under its run folder's name.
            files = []
            for p in kept:
                files.append(os.path.join(t, p.split("/")[0], os.path.basename(p)[:-3]))
                os.makedirs(os.path.dirname(files[-1]))
                with gzip.open(os.path.join(SOURCE_DIR, "results", p), "rb") as src, open(files[-1], "wb") as dst:
                    shutil.copyfileobj(src, dst)
            out = os.path.join(t, "r")
            status, err = run_report(files + ["--out", out])
            self.assertEqual(status, 0, err)
            cards = read_csv(os.path.join(out, "cards.csv"))
            self.assertEqual([c["card"] for c in cards], ["NVIDIA H100 80GB HBM3", "NVIDIA H200", "no GPU: AMD EPYC"])
            self.assertEqual([c["commit"] for c in cards], ["1d131ec8632b", "4988ba14d1eb-dirty", "5fc3ddfa4d10"])
            rows = {(r["backend"], int(r["grid"])): r for r in read_csv(os.path.join(out, "table2_cards.csv"))}
            with h5py.File(files[1], "r") as f:
                g = f["runs/cuda_naive/explicit_euler/2048"]
                expected = median(g["frame_ms"][()], int(g.attrs["warmup"]))
            self.assertAlmostEqual(float(rows[("cuda_naive", 2048)]["card2_median_ms"]), expected, places=12)
            # The H100 sweep ran with rendering off, the H200's with it on: no ratio between them.
            self.assertEqual(rows[("cuda_naive", 2048)]["card2_over_card1"], "not comparable: render on / off")
            self.assertAlmostEqual(float(rows[("gl_tf", 64)]["card3_over_card2"]),
                                   float(rows[("gl_tf", 64)]["card3_median_ms"]) /
                                   float(rows[("gl_tf", 64)]["card2_median_ms"]))


if __name__ == "__main__":
    unittest.main()
