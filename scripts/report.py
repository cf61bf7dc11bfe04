#!/usr/bin/python3
"""Regenerate the paper's Tables 1-3 from springbench sweep files, beside the paper's numbers.

Run it with Debian's interpreter, /usr/bin/python3 (it has numpy, h5py and matplotlib from
python3-numpy, python3-h5py and python3-matplotlib); another `python3` on the PATH may lack them:

    /usr/bin/python3 scripts/report.py SWEEP.h5 [MORE.h5 ...] --out results/<name> [--notes NOTES.md]
        [--scaling CPU_OMP_T1.h5 --scaling CPU_OMP_T2.h5 ...]

It writes DIR/REPORT.md, a CSV copy of each table beside it (table1.csv, table2.csv,
table2_bandwidth.csv, cpu_bandwidth.csv, table3_<backend>.csv, render_paths.csv, renderers.csv,
thread_scaling.csv, gpu_scaling.csv and gpu_scaling_targets.csv where the inputs hold cuda_multi
runs, runs.csv), PNG plots, and copies of the snapshots it shows (DIR/snapshots/). Every number
comes from the sweep files or from scripts/paper_tables.csv (the numbers of Tables 1-3 of M. M.
Movania and F. Lin, "A Novel GPU-Based Deformation Pipeline", ISRN Computer Graphics, 2012):
nothing is typed in, interpolated or estimated. Each run's median and p10-p90 are recomputed
from its `frame_ms` dataset (warm-up frames dropped, numpy's linear percentile) and checked
against the statistics stored in the run; a mismatch is an error. Several files are merged (the
same run in two files is an error).

DIR may be new, or a folder report.py wrote before: DIR/.report_files lists the files it wrote
there, and it replaces no file that the list does not name. Each file is written whole or not at
all (a full disk leaves the folder as it was). Exit status: 0; 2, with one line on stderr, for an
argument, an input or an output folder it cannot use (no such file, not a regular file, not a
springbench sweep, damaged, statistics that disagree with the frames, a file of someone else's
in the way); 1 when writing fails (a full disk, a file-size limit); 130 when interrupted.

The code is the package springbench_report/ beside this file (its __init__.py lists the parts);
this file is its command and keeps the names other scripts and the tests use (report.load, ...).
"""

import sys

import safe_io

safe_io.require("report.py", "numpy", "h5py", "matplotlib")

from springbench_report.common import *  # noqa: E402,F401,F403
from springbench_report.files import *  # noqa: E402,F401,F403
from springbench_report.tables import *  # noqa: E402,F401,F403
from springbench_report.plots import *  # noqa: E402,F401,F403
from springbench_report.gpu_scaling import *  # noqa: E402,F401,F403
from springbench_report.snapshots import *  # noqa: E402,F401,F403
from springbench_report.reading import *  # noqa: E402,F401,F403
from springbench_report.environment import *  # noqa: E402,F401,F403
from springbench_report.cli import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
