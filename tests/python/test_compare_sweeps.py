#!/usr/bin/python3
"""Tests of scripts/compare_sweeps.py on crafted sweep files: the medians (warm-up dropped), the
change, the per-pass ratio, and its refusals."""
import os
import subprocess
import sys
import tempfile
import unittest

import h5py
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
SCRIPT = os.path.join(ROOT, "scripts", "compare_sweeps.py")


def sweep(path, runs):
    with h5py.File(path, "w") as f:
        f.attrs["schema_version"] = 1
        for (label, integrator, n), (sim, every, substeps, where) in runs.items():
            g = f.create_group(f"runs/{label}/{integrator}/{n}")
            g.attrs.update({"status": "ok", "warmup": 2, "diagnostics_every": every, "passes_per_substep": 1,
                            "substeps": substeps})
            if where:
                g.attrs["diagnostics"] = where + ": how"
            g["sim_ms"] = np.asarray(sim, dtype=np.float64)
            g["diagnostics_ms"] = np.asarray([9.0, 9.0] + [0.5] * (len(sim) - 2))


def run(*args):
    return subprocess.run([sys.executable, SCRIPT, *args], capture_output=True, text=True)


class CompareSweeps(unittest.TestCase):
    def setUp(self):
        self.d = tempfile.TemporaryDirectory()
        self.a, self.b = os.path.join(self.d.name, "a.h5"), os.path.join(self.d.name, "b.h5")
        sweep(self.a, {("cuda_naive", "explicit_euler", 64): ([100, 100, 1, 2, 3], 1000, 1, None),
                       ("cuda_march", "explicit_euler", 64): ([100, 100, 4, 4, 4], 1000, 1, None)})
        sweep(self.b, {("cuda_naive", "explicit_euler", 64): ([100, 100, 3, 3, 3], 1, 1, "device"),
                       ("cpu_naive", "explicit_euler", 64): ([1, 1, 1], 1, 1, "host")})

    def tearDown(self):
        self.d.cleanup()

    def test_two_files(self):
        p = run(self.a, self.b, "--label-a", "every 1000", "--label-b", "every 1")
        self.assertEqual(p.returncode, 0, p.stderr)
        row = [l for l in p.stdout.splitlines() if l.startswith("| cuda_naive/")]
        self.assertEqual(len(row), 1)  # cuda_march and cpu_naive are in one file only
        cells = [c.strip() for c in row[0].split("|")[1:-1]]
        self.assertEqual(cells[1:4], ["2.0000", "3.0000", "+50.0%"])
        self.assertEqual(cells[4], "host every 1000, 0.500 ms per check")
        self.assertEqual(cells[5], "device every 1, 0.500 ms per check")

    def test_two_backends_of_one_file(self):
        p = run(self.a, "--backends", "cuda_naive,cuda_march")
        self.assertEqual(p.returncode, 0, p.stderr)
        row = [l for l in p.stdout.splitlines() if l.startswith("| explicit_euler/64")][0]
        self.assertEqual([c.strip() for c in row.split("|")[1:-1]][-1], "2.000")

    def test_frames_after_a_checked_frame_against_the_others(self):
        path = os.path.join(self.d.name, "every2.h5")
        with h5py.File(path, "w") as f:
            f.attrs["schema_version"] = 1
            g = f.create_group("runs/gl_compute/explicit_euler/64")
            g.attrs.update({"status": "ok", "warmup": 2, "diagnostics_every": 2, "passes_per_substep": 1,
                            "substeps": 1})
            # Frames 0, 2, 4, ... checked; the frames after them (3, 5, 7) take 1 ms, the others (2, 4, 6) 2 ms;
            # the warm-up frames 0 and 1 are left out, frame 2 counts (frame 1, before it, was not checked).
            g["sim_ms"] = np.asarray([50, 50, 2, 1, 2, 1, 2, 1], dtype=np.float64)
            g["diagnostics_ms"] = np.asarray([0.1, np.nan] * 4)
        p = run(path, "--after-check")
        self.assertEqual(p.returncode, 0, p.stderr)
        row = [l for l in p.stdout.splitlines() if l.startswith("| gl_compute/")][0]
        self.assertEqual([c.strip() for c in row.split("|")[1:-1]][1:],
                         ["2", "1.00000 (3)", "2.00000 (3)", "-50.0%"])
        p = run(self.a, "--after-check")  # every frame checked or none: nothing to split
        self.assertEqual(p.returncode, 2)
        self.assertIn("no ok run with both", p.stderr)

    def test_frames_before_a_divergence(self):
        # A run checked every frame finds the divergence at frame 6; the same run checked every 1000
        # finds it only at its last frame, 9. Frames 2..4 (before frame 5) are compared in both.
        one, late = os.path.join(self.d.name, "every1.h5"), os.path.join(self.d.name, "every1000.h5")
        for path, sim, found in ((one, [50, 50, 2, 2, 2, 1, 1], 6), (late, [50, 50, 4, 4, 4, 9, 9, 9, 9, 9], 9)):
            with h5py.File(path, "w") as f:
                f.attrs["schema_version"] = 1
                g = f.create_group("runs/gl_compute/explicit_euler/64")
                g.attrs.update({"status": "diverged", "status_frame": found, "warmup": 2, "diagnostics_every": 1,
                                "passes_per_substep": 1, "substeps": 1})
                g["sim_ms"] = np.asarray(sim, dtype=np.float64)
                g["diagnostics_ms"] = np.asarray([0.5] * len(sim))
        p = run(late, one)
        self.assertEqual(p.returncode, 2)  # without --frames-before, diverged runs are not compared
        p = run(late, one, "--frames-before", "5")
        self.assertEqual(p.returncode, 0, p.stderr)
        self.assertIn("before frame 5", p.stdout)
        row = [l for l in p.stdout.splitlines() if l.startswith("| gl_compute/")][0]
        self.assertEqual([c.strip() for c in row.split("|")[1:-1]][1:4], ["4.0000", "2.0000", "-50.0%"])
        p = run(late, one, "--frames-before", "8")  # one found diverged at frame 6, before 8
        self.assertEqual(p.returncode, 2)
        self.assertIn("diverged at frame 6", p.stderr)
        for bad in ("2", "0", "11"):  # no measured frame left, not a frame, past the run's frames
            self.assertEqual(run(late, late, "--frames-before", bad).returncode, 2, bad)

    def test_pairs_side_by_side(self):
        c = os.path.join(self.d.name, "c.h5")
        sweep(c, {("cuda_naive", "explicit_euler", 64): ([100, 100, 1, 1, 1], 1, 1, "device"),
                  ("cuda_march", "explicit_euler", 64): ([100, 100, 5, 5, 5], 1, 1, "device")})
        p = run("--pairs", f"one={self.a},{self.b}", "--pairs", f"two={self.a},{c}", "--pairs", f"three={self.b},{c}")
        self.assertEqual(p.returncode, 0, p.stderr)
        self.assertIn(f"one: A {self.a}, B {self.b}.", p.stdout)
        self.assertIn("| run | one | two | three | median | largest |", p.stdout)
        rows = {l.split("|")[1].strip(): [x.strip() for x in l.split("|")[2:-1]]
                for l in p.stdout.splitlines() if l.startswith("| cuda_")}
        # cuda_naive: 2 -> 3 in one, 2 -> 1 in two, 3 -> 1 in three: the median of the three changes,
        # then the largest; cuda_march is in two only (4 -> 5).
        self.assertEqual(rows["cuda_naive/explicit_euler/64"], ["+50.0%", "-50.0%", "-66.7%", "-50.0%", "-66.7%"])
        self.assertEqual(rows["cuda_march/explicit_euler/64"], ["", "+25.0%", "", "+25.0%", "+25.0%"])
        for args, text in [(("--pairs", f"one={self.a}"), "not NAME=A.h5,B.h5"),
                           (("--pairs", f"{self.a},{self.b}"), "not NAME=A.h5,B.h5"),
                           (("--pairs", f"x={self.a},{self.b}", "--pairs", f"x={self.a},{c}"), "given twice"),
                           ((self.a, "--pairs", f"x={self.a},{self.b}"), "no file, --backends or --after-check"),
                           (("--pairs", f"x={self.b},{self.b.replace('b.h5', 'nope.h5')}"), "no such file")]:
            p = run(*args)
            self.assertEqual(p.returncode, 2, (args, p.stderr))
            self.assertEqual(len(p.stderr.strip().splitlines()), 1, p.stderr)
            self.assertIn(text, p.stderr)

    def test_refusals(self):
        out = os.path.join(self.d.name, "t.md")
        open(out, "w").close()
        foreign = os.path.join(self.d.name, "f.h5")
        h5py.File(foreign, "w").close()
        for args, text in [((self.a,), "give two files"), ((self.a, "nope.h5"), "no such file"),
                           ((self.a, foreign), "not a springbench sweep file"), ((self.a, self.d.name), "not a regular file"),
                           ((self.a, self.b, "--out", out), "exists; not replaced"),
                           ((self.a, "--backends", "cuda_naive"), "not two run labels"),
                           ((self.a, self.b, "--after-check"), "give two files, or one file"),
                           ((self.a, "--backends", "cuda_naive,cuda_march", "--after-check"), "give two files")]:
            p = run(*args)
            self.assertEqual(p.returncode, 2, (args, p.stderr))
            self.assertEqual(len(p.stderr.strip().splitlines()), 1, p.stderr)
            self.assertIn(text, p.stderr)
        self.assertEqual(os.path.getsize(out), 0)


if __name__ == "__main__":
    unittest.main()
