#!/usr/bin/python3
"""scripts/ncu_summary.py against a small export written here in ncu's CSV layout: the table's
numbers are the file's, and a damaged file is one line naming it with exit status 2."""
import gzip
import os
import subprocess
import sys
import tempfile
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
SCRIPTS = os.path.join(ROOT, "scripts")
SCRIPT = os.path.join(SCRIPTS, "ncu_summary.py")
sys.path.insert(0, SCRIPTS)
import ncu_summary  # noqa: E402

HEADER = ['"ID"', '"Process ID"', '"Process Name"', '"Host Name"', '"Kernel Name"', '"Context"', '"Stream"',
          '"Block Size"', '"Grid Size"', '"Device"', '"CC"', '"Section Name"', '"Metric Name"', '"Metric Unit"',
          '"Metric Value"', '"Rule Name"', '"Rule Type"', '"Rule Description"', '"Estimated Speedup Type"',
          '"Estimated Speedup"']


def details_rows(kid, kernel, metrics):
    rows = [",".join(HEADER)]
    for section, name, unit, value in metrics:
        rows.append(",".join(f'"{x}"' for x in [kid, "1", "springbench", "host", kernel, "1", "14", "(8, 8, 1)",
                                                 "(256, 256, 1)", "0", "9.0", section, name, unit, value]))
    return "\n".join(rows) + "\n"


class Summary(unittest.TestCase):
    def test_rows_hold_the_exports_numbers(self):
        metrics = [("GPU Speed Of Light Throughput", "Duration", "us", "167.42"),
                   ("GPU Speed Of Light Throughput", "DRAM Throughput", "%", "31.27"),
                   ("Compute Workload Analysis", "Issue Slots Busy", "%", "76.74"),
                   ("Instruction Statistics", "Executed Instructions", "inst", "131,995,686"),
                   ("Launch Statistics", "Threads", "thread", "4,194,304")]
        raw = ('"ID","smsp__average_warps_issue_stalled_long_scoreboard_per_issue_active.ratio",'
               '"smsp__average_warps_issue_stalled_wait_per_issue_active.ratio"\n"","ratio","ratio"\n"0","5.2","2.2"\n')
        with tempfile.TemporaryDirectory() as tmp:
            d = os.path.join(tmp, "current")
            os.makedirs(d)
            with gzip.open(os.path.join(d, "cuda_naive_explicit_euler.details.csv.gz"), "wt") as f:
                f.write("==PROF== Connected\n" + details_rows("0", "void naive_kernel<0>(ModelParams<float>, PassArgs)",
                                                           metrics))
            with gzip.open(os.path.join(d, "cuda_naive_explicit_euler.raw.csv.gz"), "wt") as f:
                f.write(raw)
            p = subprocess.run(["/usr/bin/python3", SCRIPT, d], capture_output=True, text=True, timeout=60)
            self.assertEqual(p.returncode, 0, p.stderr)
            row = [line for line in p.stdout.splitlines() if "naive_kernel<0>" in line]
            self.assertEqual(len(row), 1, p.stdout)
            cells = [c.strip() for c in row[0].split("|")[1:-1]]
            header = [c.strip() for c in p.stdout.splitlines()[0].split("|")[1:-1]]
            at = dict(zip(header, cells))
            self.assertEqual(at["Duration"], "167.42 us")
            self.assertEqual(at["DRAM %"], "31.27 %")
            self.assertEqual(at["issue slots busy %"], "76.74 %")
            # 131,995,686 warp instructions x 32 threads over 4,194,304 threads
            self.assertEqual(at["thread instructions per thread"], f"{131995686 * 32 / 4194304:.4g}")
            self.assertEqual(at["top stalls (cycles per issue)"], "long_scoreboard 5.2, wait 2.2")
            # 167.42 us x 76.74 % of issue slots busy: the time if every slot issued
            self.assertEqual(at["time at full issue"], f"{167.42 * 0.7674:.4g} us")

    def test_a_damaged_export_is_one_line_and_exit_2(self):
        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, "x.details.csv.gz")
            with open(path, "wb") as f:
                f.write(gzip.compress(b"==ERROR== the report could not be imported\n")[:30])
            p = subprocess.run(["/usr/bin/python3", SCRIPT, tmp], capture_output=True, text=True, timeout=60)
            self.assertEqual(p.returncode, 2)
            self.assertEqual(len(p.stderr.strip().splitlines()), 1, p.stderr)
            self.assertIn("x.details.csv.gz", p.stderr)
            self.assertNotIn("Traceback", p.stderr)

    def test_the_instruction_mix_from_the_source_page(self):
        # Four SASS lines of an 8 x 8 grid's kernel (64 nodes): 100 FADD and 60 predicated FFMA (fp32),
        # 20 MUFU, 20 BRA; the mix is per 32 nodes and as shares of the 200 executed.
        source = ('"Kernel Name","void naive_kernel<0>(ModelParams<float>, PassArgs)",\n'
                  '"Address","Source","Warp Stall Sampling (All Samples)","Instructions Executed"\n'
                  '"0x0","      FADD R1, R2, R3","5","100"\n'
                  '"0x10","  @!P0 FFMA R1, R2, R3, R4","5","60"\n'
                  '"0x20","      MUFU.RSQ R5, R6","1","20"\n'
                  '"0x30","      BRA 0x80","1","20"\n')
        with tempfile.TemporaryDirectory() as tmp:
            d = os.path.join(tmp, "exact")
            os.makedirs(d)
            with gzip.open(os.path.join(d, "cuda_naive_explicit_euler.source.csv.gz"), "wt") as f:
                f.write(source)
            with open(os.path.join(d, "grid.txt"), "w") as f:
                f.write("8\n")
            p = subprocess.run(["/usr/bin/python3", SCRIPT, "--mix", d], capture_output=True, text=True, timeout=60)
            self.assertEqual(p.returncode, 0, p.stderr)
            lines = [x for x in p.stdout.splitlines() if x.startswith("|")]
            at = dict(zip([c.strip() for c in lines[0].split("|")[1:-1]],
                          [c.strip() for c in lines[2].split("|")[1:-1]]))
            self.assertEqual(at["all"], "100")  # 200 warp instructions x 32 / 64 nodes
            self.assertEqual(at["fp32 arithmetic"], "80 (80.0%)")
            self.assertEqual(at["special functions (MUFU)"], "10 (10.0%)")
            self.assertEqual(at["control"], "10 (10.0%)")
            self.assertEqual(at["shuffles"], "0 (0.0%)")
            # DIR:N overrides grid.txt: 16 x 16 nodes
            p = subprocess.run(["/usr/bin/python3", SCRIPT, "--mix", d + ":16"], capture_output=True, text=True,
                               timeout=60)
            self.assertIn("| exact | cuda_naive_explicit_euler | 25 |", p.stdout)

    def test_numbers_with_thousands_separators(self):
        self.assertEqual(ncu_summary.num("4,194,304"), 4194304.0)
        self.assertIsNone(ncu_summary.num("n/a"))


if __name__ == "__main__":
    unittest.main()
