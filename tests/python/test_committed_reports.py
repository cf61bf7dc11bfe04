#!/usr/bin/python3
"""The committed reports come again, byte for byte, from the files they were made from (unittest;
CTest runs this file with /usr/bin/python3).

Every results/**/REPORT.md records the command that made it ("The report's command: ..."). For
each report whose inputs results/ keeps (the sweep files, --scaling, --notes and --section files),
the test lays those inputs out in a scratch folder as they lie in results/, with the rest of the
run's folder beside them (the snapshots the report picks from), runs scripts/report.py there with
the recorded arguments, and compares every file the report writes (its manifest, .report_files)
with the committed one. A report whose inputs are not all kept is listed in NOT_KEPT with why;
the test checks that the list is right, so that a report whose inputs come back is checked again.
"""

import filecmp
import gzip
import os
import re
import shlex
import shutil
import subprocess
import sys
import tempfile
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.environ.get("SPRINGBENCH_SOURCE_DIR", os.path.dirname(os.path.dirname(HERE)))
REPORT_PY = os.path.join(ROOT, "scripts", "report.py")
COMMAND = re.compile(r"^The report's command: `/usr/bin/python3 scripts/report\.py (.*)`$", re.M)
INPUT_OPTIONS = ("--scaling", "--notes", "--section")

# The reports whose sweep files results/ does not keep (too large for the archive; each run's
# COMMANDS.md says so and how to take them back from the history). Their REPORT.md files are
# as report.py wrote them at the time.
NOT_KEPT = {
    "results/cards-20261213": "the H100's and the H200's sweep_cpu.h5 (2.3 MB) are not kept",
    "results/cpu-scaling-h100-20261221": "its thread-scaling sweeps (0.3 MB) are not kept",
    "results/h100-20261213": "sweep_cpu.h5 (1.2 MB) is not kept",
    "results/h100-20261221": "sweep_roofline.h5 and the thread-scaling sweeps (1.5 MB) are not kept",
    "results/h100-20261221/stiff": "sweep_stiff.h5 (1.2 MB) is not kept",
    "results/h100-20261225/sweep": "sweep.h5 (7.6 MB) is not kept",
    "results/h200-20261213": "sweep_cpu.h5 (1.2 MB) is not kept",
    "results/h200-20261215": "sweep_roofline.h5 and the thread-scaling sweeps (1.0 MB) are not kept",
    "results/h200-20261215/stiff": "sweep_stiff.h5 (0.5 MB) is not kept",
    "results/limits-h200-20261224": "sweep_roofline.h5 (1.1 MB) is not kept",
    "results/march-h200-20261225/sweep": "sweep.h5 (7.6 MB) is not kept",
    "results/raster-h200-20261221/render": "render.h5 (1.5 MB) is not kept",
    "results/raster-h200-20261221/repeat/render": "render.h5 (1.5 MB) is not kept",
    "results/tuning-h200-20261221": "the tuning sweeps (0.8 MB) are not kept",
    "results/tuning-h200-20261221/call2": "the tuning sweeps (0.5 MB) are not kept",
    "results/tuning-h200-20261221/call3": "the tuning sweeps (0.8 MB) are not kept",
    "results/tuning-h200-20261221/call6-h100": "the tuning sweeps (0.5 MB) are not kept",
    "results/vm-mesh-20261218/drape": "drape.h5 (0.8 MB) is not kept",
}


def committed_reports():
    """report folder (relative to the root) -> (the folder report.py ran in, its arguments)."""
    reports = {}
    for d, _, names in os.walk(os.path.join(ROOT, "results")):
        if "REPORT.md" not in names:
            continue
        folder = os.path.relpath(d, ROOT)
        with open(os.path.join(d, "REPORT.md"), encoding="utf-8") as f:
            m = COMMAND.search(f.read())
        if m is None:
            raise AssertionError(f"{folder}/REPORT.md records no report command")
        argv = shlex.split(m.group(1))
        out = argv[argv.index("--out") + 1]
        cwd = folder
        for _ in [p for p in os.path.normpath(out).split("/") if p != "."]:
            cwd = os.path.dirname(cwd)
        if os.path.normpath(os.path.join(cwd, out)) != folder:
            raise AssertionError(f"{folder}/REPORT.md: --out {out} is not this folder from any parent")
        reports[folder] = (cwd, argv)
    return reports


def inputs(cwd, argv):
    """The files the command reads, relative to the root."""
    files, i = [], 0
    while i < len(argv):
        a = argv[i]
        if a in INPUT_OPTIONS:
            files.append(argv[i + 1])
            i += 2
        elif a.startswith("--"):
            i += 2
        else:
            files.append(a)
            i += 1
    return [os.path.normpath(os.path.join(cwd, f)) for f in files]


def kept(f):
    """Whether results/ keeps input F (relative to the root), as it is or gzipped beside it (F.gz)."""
    return os.path.isfile(os.path.join(ROOT, f)) or os.path.isfile(os.path.join(ROOT, f + ".gz"))


def missing_inputs(cwd, argv):
    return [f for f in inputs(cwd, argv) if not kept(f)]


def unpack_inputs(scratch, cwd, argv):
    """Each input that results/ keeps gzipped (F.gz), unpacked into SCRATCH at F, where the report's
    command reads it."""
    for f in inputs(cwd, argv):
        if not os.path.isfile(os.path.join(ROOT, f)):
            with gzip.open(os.path.join(ROOT, f + ".gz"), "rb") as src, open(os.path.join(scratch, f), "wb") as dst:
                shutil.copyfileobj(src, dst)


def lay_out(scratch, folder):
    """Links every file of the report's run folder (results/<run>/) into SCRATCH at the same path,
    except what the committed report wrote (its manifest): report.py writes those anew."""
    run = os.path.join(*folder.split("/")[:2])
    with open(os.path.join(ROOT, folder, ".report_files")) as f:
        written = {os.path.normpath(os.path.join(folder, line.strip())) for line in f if line.strip()}
    written.add(os.path.join(folder, ".report_files"))
    for d, _, names in os.walk(os.path.join(ROOT, run)):
        for n in names:
            rel = os.path.relpath(os.path.join(d, n), ROOT)
            if rel in written:
                continue
            dst = os.path.join(scratch, rel)
            os.makedirs(os.path.dirname(dst), exist_ok=True)
            os.symlink(os.path.realpath(os.path.join(ROOT, rel)), dst)


class CommittedReports(unittest.TestCase):
    def test_every_report_is_checked_or_says_why_not(self):
        reports = committed_reports()
        self.assertGreater(len(reports), 0)
        self.assertEqual(sorted(set(NOT_KEPT) - set(reports)), [], "NOT_KEPT names a report that is not there")
        for folder, (cwd, argv) in sorted(reports.items()):
            missing = missing_inputs(cwd, argv)
            if folder in NOT_KEPT:
                self.assertTrue(missing, f"{folder}: every input is kept now: take it out of NOT_KEPT")
            else:
                self.assertEqual(missing, [], f"{folder}: inputs not in results/; keep them or add the report to "
                                              "NOT_KEPT with why")

    def test_reports_come_again_byte_for_byte(self):
        checked = 0
        for folder, (cwd, argv) in sorted(committed_reports().items()):
            if folder in NOT_KEPT:
                continue
            with self.subTest(report=folder), tempfile.TemporaryDirectory() as scratch:
                lay_out(scratch, folder)
                unpack_inputs(scratch, cwd, argv)
                r = subprocess.run([sys.executable, REPORT_PY] + argv, cwd=os.path.join(scratch, cwd),
                                   capture_output=True, text=True)
                self.assertEqual(r.returncode, 0, f"{folder}: report.py failed: {r.stderr}")
                made = os.path.join(scratch, folder)
                with open(os.path.join(made, ".report_files")) as f:
                    names = [line.strip() for line in f if line.strip()] + [".report_files"]
                for name in names:
                    committed = os.path.join(ROOT, folder, name)
                    self.assertTrue(os.path.isfile(committed), f"{folder}: the report writes {name}, not committed")
                    self.assertTrue(filecmp.cmp(os.path.join(made, name), committed, shallow=False),
                                    f"{folder}/{name} differs from what report.py makes of its inputs today "
                                    f"(make it again with the command in its REPORT.md, or say in NOT_KEPT why not)")
                checked += 1
        self.assertGreaterEqual(checked, 7)


if __name__ == "__main__":
    unittest.main()
