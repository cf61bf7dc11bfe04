#!/usr/bin/python3
"""perf_gate.py, timing_tables.py, tuning_summary.py and ncu_summary.py against bad paths and real
faults (unittest; CTest runs this file with /usr/bin/python3): a FIFO or a folder as an input (the
child has a timeout, so that a script that blocks on the FIFO fails the test instead of hanging
it), a file-size limit (RLIMIT_FSIZE in the child) while an output is written, a full standard
output (/dev/full); and every script that needs numpy, h5py or matplotlib run by an interpreter
without them. Each: the exit status, exactly one line on stderr, no traceback, no partial file,
a file that was there before byte for byte as it was."""

import os
import shutil
import subprocess
import sys
import tempfile
import unittest

import h5py

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from test_report_faults import BINARY, PYTHON, SCRIPTS, TIMEOUT, Case, file_size_limit, run, tree  # noqa: E402

GATE = os.path.join(SCRIPTS, "perf_gate.py")
TABLES = os.path.join(SCRIPTS, "timing_tables.py")
TUNING = os.path.join(SCRIPTS, "tuning_summary.py")
NCU = os.path.join(SCRIPTS, "ncu_summary.py")
BASELINE = os.path.join(HERE, "fixtures", "baseline.json")


class Faults(Case):
    def setUp(self):
        self.dir = tempfile.mkdtemp(prefix="script_faults_")
        self.addCleanup(shutil.rmtree, self.dir, ignore_errors=True)
        self.fifo = os.path.join(self.dir, "fifo")
        os.mkfifo(self.fifo)
        self.folder = os.path.join(self.dir, "folder")
        os.mkdir(self.folder)

    def full_stdout(self, script, *args):
        with open("/dev/full", "w") as full:
            return run(script, *args, stdout=full)


class PerfGate(Faults):
    def test_a_fifo_or_a_folder_as_input(self):
        self.assert_refused(run(GATE, BASELINE, self.fifo, timeout=30), 2, self.fifo, "a FIFO, not a regular file")
        self.assert_refused(run(GATE, self.folder, BASELINE), 2, self.folder, "a folder, not a regular file")
        self.assert_refused(run(GATE, "merge", os.path.join(self.dir, "m.json"), self.fifo, timeout=30), 2, "a FIFO")

    def test_merge_past_the_file_size_limit_keeps_the_earlier_file(self):
        out = os.path.join(self.dir, "merged.json")
        with open(out, "w") as f:
            f.write('{"context": {}, "benchmarks": []}\n')  # what an earlier merge left
        before = tree(self.dir)
        p = run(GATE, "merge", out, BASELINE, BASELINE, preexec_fn=file_size_limit(4096))
        self.assert_refused(p, 2, out, "File too large")
        self.assertEqual(tree(self.dir), before)

    def test_merge_onto_a_folder(self):
        self.assert_refused(run(GATE, "merge", self.folder, BASELINE), 2, self.folder, "a folder, not a regular file")

    def test_full_standard_output(self):
        self.assert_refused(self.full_stdout(GATE, BASELINE, BASELINE), 2, "cannot write to standard output")


@unittest.skipIf(BINARY is None, "springbench is not built (set SPRINGBENCH_BINARY)")
class TimingTables(Faults):
    def sweeps(self):
        paths = []
        for threads in (1, 2):
            path = os.path.join(self.dir, f"t{threads}.h5")
            subprocess.run([BINARY, "run", "--render", "off", "--backend", "cpu_omp", "--grid", "8", "--frames", "4",
                            "--warmup", "1", "--threads", str(threads), "--quiet", "--out", path],
                           check=True, stdout=subprocess.DEVNULL, timeout=TIMEOUT)
            paths.append(path)
        return paths

    def test_a_fifo_as_input(self):
        self.assert_refused(run(TABLES, "variants", "threads", self.fifo, timeout=30), 2, "a FIFO, not a regular file")

    def test_out_past_the_file_size_limit(self):
        sweeps = self.sweeps()
        before = tree(self.dir)
        out = os.path.join(self.dir, "threads.md")
        p = run(TABLES, "variants", "threads", *sweeps, "--out", out, preexec_fn=file_size_limit(64))
        self.assert_refused(p, 1, out, "File too large")
        self.assertEqual(tree(self.dir), before)
        self.assertEqual(run(TABLES, "variants", "threads", *sweeps, "--out", out).returncode, 0)
        with open(out) as f:
            self.assertIn("| threads |", f.read())


class TuningSummary(Faults):
    def test_a_fifo_an_empty_or_a_foreign_file(self):
        self.assert_refused(run(TUNING, f"a={self.fifo}", timeout=30), 2, "a FIFO, not a regular file")
        empty = os.path.join(self.dir, "empty.h5")
        h5py.File(empty, "w").close()
        self.assert_refused(run(TUNING, f"a={empty}"), 2, empty, "not a springbench sweep file")

    def test_a_run_without_its_attributes_is_one_line(self):
        path = os.path.join(self.dir, "odd.h5")
        with h5py.File(path, "w") as f:
            f.attrs["schema_version"] = 1
            f.create_group("runs/cuda_march/rk4/64").attrs["status"] = "ok"  # no substeps, no times
        self.assert_refused(run(TUNING, f"a={path}"), 2, path, "/runs/cuda_march/rk4/64")

    def test_full_standard_output(self):
        path = os.path.join(self.dir, "s.h5")
        with h5py.File(path, "w") as f:
            f.attrs["schema_version"] = 1
            f.create_group("runs")
        self.assert_refused(self.full_stdout(TUNING, f"a={path}"), 1, "cannot write to standard output")


class NcuSummary(Faults):
    def test_a_dir_that_is_not_a_folder(self):
        self.assert_refused(run(NCU, self.fifo, timeout=30), 2, self.fifo, "a FIFO, not a folder")
        self.assert_refused(run(NCU, os.path.join(self.dir, "none")), 2, "no such folder")

    def test_a_fifo_in_the_folder(self):
        os.mkfifo(os.path.join(self.folder, "cuda_smem_rk4.details.csv.gz"))
        self.assert_refused(run(NCU, self.folder, timeout=30), 2, "cuda_smem_rk4.details.csv.gz", "a FIFO")

    def test_full_standard_output(self):
        self.assert_refused(self.full_stdout(NCU, self.folder), 1, "cannot write to standard output")


class WrongInterpreter(Case):
    def test_one_line_naming_the_interpreter(self):
        # python3 -S: no site packages, so no numpy, h5py or matplotlib, as in an interpreter without
        # Debian's packages.
        for script in ("report.py", "plot_agreement.py", "perf_gate.py", "timing_tables.py", "tuning_summary.py"):
            with self.subTest(script=script):
                p = subprocess.run([PYTHON, "-S", os.path.join(SCRIPTS, script), "--help"], capture_output=True,
                                   text=True, timeout=TIMEOUT)
                self.assert_refused(p, 2, "No module named", "run it with /usr/bin/python3")


if __name__ == "__main__":
    unittest.main()
