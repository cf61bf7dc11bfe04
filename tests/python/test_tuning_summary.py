#!/usr/bin/python3
"""scripts/tuning_summary.py on two small files written here: per-substep times and shares are the
files' numbers, a diverged run says so, and a file that is not HDF5 is one line with exit status 2."""
import os
import subprocess
import sys
import tempfile
import unittest

import h5py

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
SCRIPTS = os.path.join(ROOT, "scripts")
SCRIPT = os.path.join(SCRIPTS, "tuning_summary.py")


def write_run(path, name, integrator, n, **attrs):
    with h5py.File(path, "a") as f:
        f.attrs["schema_version"] = 1  # as every springbench sweep file has it
        g = f.require_group(f"runs/{name}/{integrator}/{n}")
        for k, v in attrs.items():
            g.attrs[k] = v


class TuningSummary(unittest.TestCase):
    def test_numbers_are_the_files(self):
        with tempfile.TemporaryDirectory() as tmp:
            a, b = os.path.join(tmp, "a.h5"), os.path.join(tmp, "b.h5")
            write_run(a, "cuda_march", "explicit_euler", 2048, status="ok", substeps=1, block="32x4",
                      registers_per_thread=96, median_sim_ms=0.2, p10_sim_ms=0.19, p90_sim_ms=0.25, achieved_gbs=1500.0,
                      cuda_copy_bandwidth_gbs=3000.0, cuda_variant="march: x; tuning: 16 rows per warp")
            write_run(b, "cuda_lanes", "semi_implicit_euler", 64, status="ok", substeps=16, block="64x4",
                      registers_per_thread=64, median_sim_ms=0.048, p10_sim_ms=0.032, p90_sim_ms=0.064,
                      achieved_gbs=20.0, cuda_copy_bandwidth_gbs=3000.0, cuda_variant="lanes: y")
            write_run(b, "cuda_lanes", "rk4", 64, status="diverged", status_reason="frame 7")
            r = subprocess.run([sys.executable, SCRIPT, f"prefetch={a}", f"pdl={b}"], capture_output=True, text=True)
            self.assertEqual(r.returncode, 0, r.stderr)
            lines = r.stdout.splitlines()
            march = next(line for line in lines if "cuda_march" in line)
            self.assertIn("| prefetch |", march)
            self.assertIn("200.00 us (190.00-250.00)", march)
            self.assertIn("| 50.0% |", march)
            self.assertIn("16 rows per warp", march)
            lanes = next(line for line in lines if "semi_implicit_euler" in line)
            self.assertIn("3.00 us (2.00-4.00)", lanes)  # per substep: 16 substeps a frame
            self.assertIn("| 0.7% |", lanes)
            self.assertIn("diverged frame 7", next(line for line in lines if "| rk4 |" in line))
            only = subprocess.run([sys.executable, SCRIPT, f"a={a}", f"b={b}", "--backend", "cuda_lanes"],
                                  capture_output=True, text=True)
            self.assertNotIn("cuda_march", only.stdout)

    def test_a_file_that_is_not_hdf5_is_one_line(self):
        with tempfile.TemporaryDirectory() as tmp:
            bad = os.path.join(tmp, "bad.h5")
            with open(bad, "w") as f:
                f.write("not hdf5")
            r = subprocess.run([sys.executable, SCRIPT, f"x={bad}"], capture_output=True, text=True)
            self.assertEqual(r.returncode, 2)
            self.assertEqual(len(r.stderr.strip().splitlines()), 1, r.stderr)
            self.assertIn("bad.h5: not an HDF5 file", r.stderr)


if __name__ == "__main__":
    unittest.main()
