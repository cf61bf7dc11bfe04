#!/usr/bin/python3
"""plot_agreement.py on a real `springbench agree` file: one PNG per integrator, a table whose
numbers are the file's."""
import os
import subprocess
import sys
import tempfile
import unittest

import h5py
from PIL import Image

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
SCRIPTS = os.path.join(ROOT, "scripts")
BINARY = os.environ.get("SPRINGBENCH_BINARY", os.path.join(ROOT, "build", "bench", "springbench"))


class PlotAgreement(unittest.TestCase):
    def test_plots_and_table_match_the_file(self):
        with tempfile.TemporaryDirectory() as d:
            agree = os.path.join(d, "a.h5")
            subprocess.run([BINARY, "agree", "--backend", "cpu_naive", "--integrator", "rk4,verlet", "--grid", "8",
                            "--frames", "10", "--out", agree], check=True, capture_output=True)
            out = os.path.join(d, "plots")
            subprocess.run([sys.executable, os.path.join(SCRIPTS, "plot_agreement.py"), agree, "--out", out], check=True,
                           capture_output=True)
            for name in ("agreement_rk4_8.png", "agreement_verlet_8.png"):
                with open(os.path.join(out, name), "rb") as png:
                    self.assertEqual(png.read(8), b"\x89PNG\r\n\x1a\n")
                with Image.open(os.path.join(out, name)) as im:
                    self.assertEqual(im.mode, "P")  # a plot's few colours as a palette: small files
            lines = open(os.path.join(out, "agreement.md")).read().splitlines()
            self.assertIn("![deviation from float64, rk4, 8x8](agreement_rk4_8.png)", lines)
            first = lines.index(next(l for l in lines if l.startswith("| integrator")))
            table = [l for l in lines[first + 2:] if l.startswith("|")]
            with h5py.File(agree, "r") as f:
                for row in table:
                    cells = [c.strip() for c in row.strip("|").split("|")]
                    g = f[f"agree/{cells[2]}/{cells[0]}/{cells[1]}"]
                    self.assertEqual(cells[3], "ok")
                    self.assertEqual(cells[4], f"{g['max_deviation'][9]:.3g}")
                    self.assertEqual(cells[5], f"{g['bound'][9]:.3g}")

    def test_damaged_file_is_one_line_and_no_output(self):
        with tempfile.TemporaryDirectory() as d:
            agree = os.path.join(d, "a.h5")
            subprocess.run([BINARY, "agree", "--backend", "cpu_naive", "--integrator", "rk4,verlet", "--grid", "8",
                            "--frames", "10", "--out", agree], check=True, capture_output=True)
            with open(agree, "rb") as fh:
                data = fh.read()
            truncated = os.path.join(d, "truncated.h5")
            with open(truncated, "wb") as fh:
                fh.write(data[:len(data) // 2])
            overwritten = os.path.join(d, "overwritten.h5")
            with h5py.File(agree, "r") as f:
                addr = h5py.h5o.get_info(f["agree/cpu_naive/verlet/8/max_deviation"].id).addr
            with open(overwritten, "wb") as fh:
                fh.write(data[:addr] + b"\xff" * 64 + data[addr + 64:])
            for bad, message in ((truncated, "not a readable HDF5 file (Unable to open file (truncated file"),
                                 (overwritten, "damaged, cannot read /agree/cpu_naive/verlet/8 (")):
                out = os.path.join(d, "plots_" + os.path.basename(bad))
                r = subprocess.run([sys.executable, os.path.join(SCRIPTS, "plot_agreement.py"), bad, "--out", out],
                                   capture_output=True, text=True)
                self.assertEqual(r.returncode, 2, r.stderr)
                self.assertEqual(len(r.stderr.strip().splitlines()), 1, r.stderr)
                self.assertTrue(r.stderr.startswith(f"plot_agreement: error: {bad}: {message}"), r.stderr)
                self.assertFalse(os.path.exists(out), "nothing is written for a damaged file")

    def test_not_an_agree_file_is_a_clear_error(self):
        with tempfile.TemporaryDirectory() as d:
            path = os.path.join(d, "x.h5")
            h5py.File(path, "w").close()
            r = subprocess.run([sys.executable, os.path.join(SCRIPTS, "plot_agreement.py"), path, "--out", d],
                               capture_output=True, text=True)
            self.assertEqual(r.returncode, 2)
            self.assertIn("no /agree group", r.stderr)


if __name__ == "__main__":
    unittest.main()
