#!/usr/bin/python3
"""Regenerate the paper's Tables 1-3 from springbench sweep files, beside the paper's numbers.

Run it with Debian's interpreter, /usr/bin/python3 (it has numpy, h5py and matplotlib from
python3-numpy, python3-h5py and python3-matplotlib); another `python3` on the PATH may lack them:

    /usr/bin/python3 scripts/report.py SWEEP.h5 [MORE.h5 ...] --out results/<name> [--notes NOTES.md]
        [--scaling CPU_OMP_T1.h5 --scaling CPU_OMP_T2.h5 ...]

It writes DIR/REPORT.md, a CSV copy of each table beside it (table1.csv, table2.csv,
table2_bandwidth.csv, cpu_bandwidth.csv, table3_<backend>.csv, render_paths.csv, renderers.csv,
thread_scaling.csv, runs.csv), PNG plots, and copies of
the snapshots it shows (DIR/snapshots/). Every number comes from the sweep files or from
scripts/paper_tables.csv (a copy of ../shared/paper/tables.csv): nothing is typed in, interpolated
or estimated. Each run's median and p10-p90 are recomputed from its `frame_ms` dataset (warm-up
frames dropped, numpy's linear percentile) and checked against the statistics stored in the run;
a mismatch is an error. Several files are merged (the same run in two files is an error).
"""

import argparse
import csv
import hashlib
import math
import os
import re
import shutil
import sys

try:
    import numpy as np
    import h5py
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker
except ImportError as e:  # pragma: no cover - depends on the interpreter
    sys.exit(f"report.py: {e}: run it with /usr/bin/python3 (Debian's python3-numpy, python3-h5py, "
             "python3-matplotlib)")

HERE = os.path.dirname(os.path.abspath(__file__))
DEFAULT_PAPER_CSV = os.path.join(HERE, "paper_tables.csv")

# The paper's five integrators (Table 3's columns, in its order) and the one-pass approximations.
INTEGRATORS = ["explicit_euler", "semi_implicit_euler", "midpoint", "rk4", "verlet"]
APPROXIMATIONS = ["midpoint_frozen", "rk4_frozen"]
INTEGRATOR_TITLES = {
    "explicit_euler": "explicit Euler",
    "semi_implicit_euler": '"implicit" Euler',
    "midpoint": "midpoint",
    "rk4": "RK4",
    "verlet": "Verlet",
    "midpoint_frozen": "midpoint_frozen (approximation)",
    "rk4_frozen": "rk4_frozen (approximation)",
}
TABLE_INTEGRATOR = "explicit_euler"  # Tables 1 and 2, as in the paper

TABLE1 = [("a", "cpu_naive"), ("b", "cpu_omp")]
TABLE2 = [("a", "cpu_omp"), ("b", "cuda_naive"), ("c", "cuda_smem"), ("d", "gl_tf")]
TABLE2_EXTRA = ("e", "gl_compute")  # shown beside gl_tf when the input has it
# The hook for the measured pass-through cost of transform feedback: runs stored under this label
# (any integrator; explicit_euler preferred), or sweep attributes gl_tf_passthrough_ms_<N>
# (ms per frame at grid N). Any other sweep attribute whose name starts with gl_tf_passthrough is
# listed verbatim. Shown as a Table 2 column only when present.
PASSTHROUGH_LABEL = "gl_tf_passthrough"
PASSTHROUGH_ATTR = re.compile(r"gl_tf_passthrough_ms_(\d+)")

BACKEND_ORDER = ["cpu_naive", "cpu_omp", "cpu_f64", "cuda_naive", "cuda_smem", "gl_tf", "gl_compute"]
GPU_BACKENDS = {"cuda_naive", "cuda_smem", "gl_tf", "gl_compute"}
CUDA_BACKENDS = ["cuda_naive", "cuda_smem"]
READBACK = "+readback"
# The CUDA backends' render paths (--render-path) and the renderers (--renderer): a run's label is
# its backend's name, then "+external" or "+readback" for a path other than interop, then
# "+compute" for the compute renderer (bench/driver/sweep.hpp, run_label).
RENDER_PATHS = ["interop", "external", "readback"]
COMPUTE = "+compute"
# The backends whose ordering is compared with the paper's (interop paths only).
ORDERED_BACKENDS = ["cpu_naive", "cpu_omp", "cuda_naive", "cuda_smem", "gl_tf", "gl_compute"]

# Sweep attributes shown in the environment section under their own names; any other is listed.
KNOWN_SWEEP_ATTRS = [
    "date", "host", "cpu_model", "cpu_cores", "gpu", "cuda_device", "cuda_driver_version",
    "cuda_copy_bandwidth_gbs", "gl_vendor", "gl_renderer", "gl_version", "compiler", "git_commit",
    "springbench_version", "scenario_name", "unavailable_backends", "command_line",
]


class ReportError(Exception):
    pass


# ---------------------------------------------------------------------------------------------
# Reading the files


def attr_value(v):
    if isinstance(v, bytes):
        return v.decode("utf-8", "replace")
    if isinstance(v, np.ndarray):
        if v.size == 1:
            return attr_value(v.reshape(-1)[0])
        return [attr_value(x) for x in v.tolist()]
    if isinstance(v, np.generic):
        return v.item()
    return v


def read_attrs(obj):
    return {k: attr_value(obj.attrs[k]) for k in obj.attrs.keys()}


LEADING_NUMBER = re.compile(r"\s*([-+]?(\d+(\.\d*)?|\.\d+)([eE][-+]?\d+)?)(\s.*)?$", re.S)


def number(v):
    """A finite float from a number or from text that starts with one ("1234.5" or "1234.5 GB/s");
    None otherwise."""
    if v is None or isinstance(v, bool):
        return None
    if isinstance(v, (int, float)):
        x = float(v)
    else:
        m = LEADING_NUMBER.match(str(v))
        if not m:
            return None
        x = float(m.group(1))
    return x if math.isfinite(x) else None


def base_of(label):
    return label.split("+", 1)[0]


def label_key(label):
    base, _, suffix = label.partition("+")
    rank = BACKEND_ORDER.index(base) if base in BACKEND_ORDER else len(BACKEND_ORDER)
    return (rank, base, suffix)


def integrator_key(name):
    order = INTEGRATORS + APPROXIMATIONS
    return (order.index(name) if name in order else len(order), name)


def percentiles(values):
    """median, p10, p90 with numpy's linear interpolation (what the driver stores)."""
    return tuple(float(np.percentile(values, q, method="linear")) for q in (50, 10, 90))


class Sweep:
    def __init__(self, source, index, attrs, root_attrs):
        self.source = source  # Source
        self.index = index
        self.attrs = dict(root_attrs)
        self.attrs.update(attrs)
        self.own_attrs = attrs

    @property
    def name(self):
        return f"{self.source.tag}sweep {self.index}"

    def get(self, key, default=None):
        return self.attrs.get(key, default)


class Source:
    def __init__(self, path, position, multiple):
        self.path = path
        self.position = position
        self.tag = f"input {position}, " if multiple else ""
        self.sha256 = sha256_of(path)
        self.size = os.path.getsize(path)
        self.root_attrs = {}
        self.sweeps = {}
        self.run_count = 0
        self.reading = ""  # the HDF5 path being read, for the message if the file is damaged


class Run:
    METRICS = ("frame", "sim", "render")

    def __init__(self, source, label, integrator, n, attrs, data, sweep):
        self.source = source
        self.label = label
        self.integrator = integrator
        self.n = n
        self.attrs = attrs
        self.data = data  # metric -> numpy array (every frame, warm-up first)
        self.sweep = sweep
        self.backend = str(attrs.get("backend") or base_of(label))
        self.status = attrs.get("status")
        self.stats = {}  # metric -> (median, p10, p90) over the measured frames

    @property
    def path(self):
        return f"/runs/{self.label}/{self.integrator}/{self.n}"

    @property
    def ok(self):
        return self.status == "ok" and "frame" in self.stats

    def state_text(self):
        """What a table shows instead of a time for a run that is not ok."""
        reason = str(self.attrs.get("status_reason") or "").strip()
        if self.status == "diverged":
            frame = self.attrs.get("status_frame")
            if isinstance(frame, int) and frame >= 0:
                return f"diverged at frame {frame}"
            return "diverged (frame not recorded)"
        if self.status == "failed":
            return f"failed: {reason}" if reason else "failed (no reason recorded)"
        if self.status is None:
            return "no status recorded"
        if self.status == "ok":
            return "no measured frames"
        return f"status {self.status}" + (f": {reason}" if reason else "")

    def gl_info(self, key):
        v = self.attrs.get(key)
        if v in (None, "") and self.sweep is not None:
            v = self.sweep.get(key)
        return v if v not in (None, "") else None


def sha256_of(path):
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def close(a, b):
    return a is not None and b is not None and math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)


def check_run(run, problems):
    """Recompute the statistics from the per-frame datasets and compare with the stored ones."""
    warmup = run.attrs.get("warmup", 0)
    if not isinstance(warmup, int) or warmup < 0:
        problems.append(f"{run.source.path}: {run.path}: warmup attribute {warmup!r} is not a count")
        return
    if run.status != "ok":
        return
    frames = run.attrs.get("frames")
    for metric in Run.METRICS:
        values = run.data.get(metric)
        if values is None:
            problems.append(f"{run.source.path}: {run.path}: dataset {metric}_ms is missing")
            continue
        if isinstance(frames, int) and len(values) != frames + warmup:
            problems.append(f"{run.source.path}: {run.path}: {metric}_ms has {len(values)} values, "
                            f"frames + warmup = {frames + warmup}")
        measured = values[warmup:]
        if len(measured) == 0:
            continue
        stats = percentiles(measured)
        run.stats[metric] = stats
        for name, value in zip(("median", "p10", "p90"), stats):
            key = f"{name}_{metric}_ms"
            raw = run.attrs.get(key)
            if isinstance(raw, float) and math.isnan(raw) and math.isnan(value):
                continue  # NaN frames: NaN both ways
            stored = number(raw)
            if stored is None:
                problems.append(f"{run.source.path}: {run.path}: attribute {key} is missing or not a number "
                                f"({raw!r})")
            elif not close(stored, value):
                problems.append(f"{run.source.path}: {run.path}: {key} is {stored!r} in the file, "
                                f"{value!r} recomputed from {metric}_ms[{warmup}:]")


# What h5py raises for a file that is damaged inside (a truncated or overwritten part).
DAMAGED = (OSError, RuntimeError, KeyError, ValueError)


def first_line(e):
    text = str(e.args[0] if isinstance(e, KeyError) and e.args else e).strip()  # KeyError's str() quotes it
    return text.splitlines()[0] if text else type(e).__name__


def load(paths):
    problems = []
    sources, runs, where = [], {}, {}
    multiple = len(paths) > 1
    for position, path in enumerate(paths, 1):
        if not os.path.isfile(path):
            raise ReportError(f"{path}: no such file")
        source = Source(path, position, multiple)
        sources.append(source)
        try:
            f = h5py.File(path, "r")
        except OSError as e:
            raise ReportError(f"{path}: not a readable HDF5 file ({first_line(e)})")
        try:
            with f:
                for run in read_runs(f, source, problems):
                    key = (run.label, run.integrator, run.n)
                    if key in runs:
                        raise ReportError(f"run {run.path} is in both {where[key]} and {path}: "
                                          "each run may come from one input file only")
                    runs[key] = run
                    where[key] = path
                    source.run_count += 1
                    check_run(run, problems)
        except DAMAGED as e:
            raise ReportError(f"{path}: damaged, cannot read {source.reading} ({first_line(e)})")
    if problems:
        raise ReportError("the files do not agree with themselves:\n  " + "\n  ".join(problems))
    return Data(sources, runs)


def read_runs(f, source, problems):
    """Reads one sweep file's provenance into `source` and yields each run. Everything a report
    needs is read here, so that a damaged file stops the report before it writes anything;
    source.reading says where it is."""
    path = source.path
    source.reading = "/"
    source.root_attrs = read_attrs(f)
    schema = source.root_attrs.get("schema_version")
    if schema != 1:
        print(f"report.py: warning: {path} has schema_version {schema!r}; this report was written "
              "for schema version 1", file=sys.stderr)
    if "sweeps" in f:
        for k in f["sweeps"]:
            try:
                idx = int(k)
            except ValueError:
                continue
            source.reading = f"/sweeps/{k}"
            source.sweeps[idx] = Sweep(source, idx, read_attrs(f["sweeps"][k]), source.root_attrs)
    if not source.sweeps:  # a file from before /sweeps existed: the root is its only sweep
        source.sweeps[0] = Sweep(source, 0, {}, source.root_attrs)
    source.reading = "/runs"
    if "runs" not in f:
        return
    for label in f["runs"]:
        source.reading = f"/runs/{label}"
        for integrator in f["runs"][label]:
            source.reading = f"/runs/{label}/{integrator}"
            for n_name in f["runs"][label][integrator]:
                group_path = source.reading = f"/runs/{label}/{integrator}/{n_name}"
                g = f["runs"][label][integrator][n_name]
                if not isinstance(g, h5py.Group):
                    continue
                attrs = read_attrs(g)
                n = attrs.get("n")
                if not isinstance(n, int):
                    try:
                        n = int(n_name)
                    except ValueError:
                        problems.append(f"{path}: {group_path}: no grid size")
                        continue
                data = {}
                names = set(g)  # listed first: a damaged group raises here rather than looking empty
                for metric in Run.METRICS:
                    if f"{metric}_ms" in names and isinstance(g[f"{metric}_ms"], h5py.Dataset):
                        data[metric] = np.asarray(g[f"{metric}_ms"][()], dtype=np.float64).reshape(-1)
                sweep = source.sweeps.get(attrs.get("sweep"))
                yield Run(source, label, integrator, n, attrs, data, sweep)


class Data:
    def __init__(self, sources, runs):
        self.sources = sources
        self.runs = runs
        self.labels = sorted({k[0] for k in runs}, key=label_key)
        self.sweeps = [s for src in sources for _, s in sorted(src.sweeps.items())]
        # base backend -> [(sweep, reason)] from every sweep's unavailable_backends
        self.unavailable = {}
        for sweep in self.sweeps:
            text = sweep.own_attrs.get("unavailable_backends") or ""
            for line in str(text).splitlines():
                name, sep, reason = line.partition(":")
                if sep and name.strip():
                    self.unavailable.setdefault(name.strip(), []).append((sweep, reason.strip()))

    def run(self, label, integrator, n):
        return self.runs.get((label, integrator, n))

    def has_label(self, label):
        return label in self.labels

    def grids(self, labels, integrators):
        return sorted({n for (l, i, n) in self.runs if l in labels and i in integrators})

    def integrators_of(self, label):
        return sorted({i for (l, i, n) in self.runs if l == label}, key=integrator_key)

    def runs_of(self, label=None, integrator=None):
        out = [r for (l, i, n), r in self.runs.items()
               if (label is None or l == label) and (integrator is None or i == integrator)]
        return sorted(out, key=lambda r: (label_key(r.label), integrator_key(r.integrator), r.n))

    def unavailable_reason(self, label):
        entries = self.unavailable.get(base_of(label), [])
        reasons = []
        for sweep, reason in entries:
            text = reason if len(self.sweeps) == 1 else f"{reason} ({sweep.name})"
            if text not in reasons:
                reasons.append(text)
        return "; ".join(reasons)


def load_paper(path):
    """(table, grid, column) -> (value, the paper's text of it)."""
    paper = {}
    with open(path, newline="") as f:
        rows = csv.DictReader(line for line in f if not line.lstrip().startswith("#"))
        for row in rows:
            text = row["ms_per_frame"].strip()
            paper[(int(row["table"]), int(row["grid"]), row["column"].strip())] = (float(text), text)
    return paper


# ---------------------------------------------------------------------------------------------
# Formatting


def fmt_ms(x):
    if x is None:
        return ""
    if abs(x) >= 1000:
        return f"{x:.0f}"
    return f"{x:.4g}"


def fmt_ratio(x):
    if x is None:
        return ""
    return f"{x:.0f}" if abs(x) >= 1000 else f"{x:.3g}"


def fmt_pct(x):
    if x is None:
        return ""
    return f"{100 * x:.1f}%" if abs(x) >= 0.01 else f"{100 * x:.2g}%"


def csv_num(x):
    return "" if x is None else repr(float(x))


def md_escape(text):
    return str(text).replace("|", "\\|").replace("\r", " ").replace("\n", "<br>")


def grid_name(n):
    return f"{n}²"


def ratio(a, b):
    if a is None or b is None or b == 0:
        return None
    return a / b


class Notes:
    """Numbered notes under a table (the reasons behind "not available here" cells)."""

    def __init__(self):
        self.items = []

    def ref(self, text):
        if text not in self.items:
            self.items.append(text)
        return f"[{self.items.index(text) + 1}]"

    def markdown(self):
        return "".join(f"\n[{i}] {md_escape(t)}" + "  " for i, t in enumerate(self.items, 1))


# A cell shows the mean beside the median where they differ by more than this fraction.
SPREAD = 0.10
SPREAD_NOTE = ("mean: the mean of the run's measured frames, shown where it differs from their median by more "
               f"than {SPREAD:.0%}. The times are then spread or fall into groups (gl_tf's simulation times "
               "alternate between two levels on NVIDIA GPUs: results/gate-20261213/notes.md), and the median "
               "describes only part of them.")


class Cell:
    """One backend x integrator x grid: numbers for an ok run, otherwise the reason there are none."""

    def __init__(self, data, label, integrator, n, metric="frame"):
        self.label, self.integrator, self.n = label, integrator, n
        self.run = data.run(label, integrator, n)
        self.median = self.p10 = self.p90 = self.mean = None
        if self.run is not None:
            if self.run.ok and metric in self.run.stats:
                self.kind = "ok"
                self.text = "ok"
                self.median, self.p10, self.p90 = self.run.stats[metric]
                self.mean = float(np.mean(self.run.data[metric][int(self.run.attrs.get("warmup", 0)):]))
            else:
                self.kind = self.run.status or "unknown"
                self.text = self.run.state_text()
        elif data.has_label(label):
            self.kind = "not_run"
            self.text = "not run"
        else:
            self.kind = "not_available"
            reason = data.unavailable_reason(label)
            self.reason = reason or (f"no run of {label} in the input files, and no sweep recorded it as "
                                     "unavailable")
            self.text = "not available here"

    def csv_status(self):
        if self.kind == "not_available":
            return f"not available here: {self.reason}"
        return self.text

    def spread(self):
        """Whether the mean is far enough from the median to be shown."""
        return self.kind == "ok" and self.median > 0 and abs(self.mean / self.median - 1) > SPREAD

    def markdown(self, notes):
        if self.kind == "ok":
            text = f"{fmt_ms(self.median)} ({fmt_ms(self.p10)}-{fmt_ms(self.p90)})"
            if self.spread():
                text += f"; mean {fmt_ms(self.mean)} {notes.ref(SPREAD_NOTE)}"
            return text
        if self.kind == "not_available":
            return f"not available here {notes.ref(f'{self.label}: {self.reason}')}"
        return md_escape(self.text)


class Table:
    def __init__(self, md_header, csv_header):
        self.md_header = md_header
        self.csv_header = csv_header
        self.md_rows, self.csv_rows = [], []
        self.notes = Notes()

    def add(self, md_row, csv_row):
        assert len(md_row) == len(self.md_header) and len(csv_row) == len(self.csv_header)
        self.md_rows.append(md_row)
        self.csv_rows.append(csv_row)

    def markdown(self):
        out = "| " + " | ".join(self.md_header) + " |\n"
        out += "|" + "|".join("---" for _ in self.md_header) + "|\n"
        for row in self.md_rows:
            out += "| " + " | ".join(row) + " |\n"
        if self.notes.items:
            out += self.notes.markdown() + "\n"
        return out

    def write_csv(self, path):
        with open(path, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(self.csv_header)
            w.writerows(self.csv_rows)


# ---------------------------------------------------------------------------------------------
# Bandwidth


def copy_bandwidth(data, run):
    """The card's measured copy bandwidth (GB/s) for a run, and the sweep it was measured in: the
    run's own sweep, else another sweep of the same file on the same host and GPU."""
    sweep = run.sweep
    if sweep is None:
        return None, None
    value = number(sweep.own_attrs.get("cuda_copy_bandwidth_gbs"))
    if value is not None:
        return value, sweep
    for other in sorted(run.source.sweeps.values(), key=lambda s: s.index):
        v = number(other.own_attrs.get("cuda_copy_bandwidth_gbs"))
        if v is not None and other.get("host") == sweep.get("host") and other.get("gpu") == sweep.get("gpu"):
            return v, other
    return None, None


def bandwidth(data, run):
    """(achieved GB/s, copy GB/s, source sweep, share, note) for a run."""
    gbs = number(run.attrs.get("achieved_gbs")) if run.ok else None
    if run.backend not in GPU_BACKENDS and not run.backend.startswith(("cuda", "gl_")):
        return gbs, None, None, None, "CPU backend"
    copy, source = copy_bandwidth(data, run)
    if copy is None:
        return gbs, None, None, None, "no measured copy bandwidth (cuda_copy_bandwidth_gbs) in the input"
    if run.backend.startswith("gl_"):
        device = " ".join(str(run.gl_info(k) or "") for k in ("gl_vendor", "gl_renderer")).strip()
        if not device:
            return gbs, copy, source, None, "the GL device is not recorded (gl_vendor, gl_renderer)"
        if "nvidia" not in device.lower():
            return gbs, copy, source, None, f"GL ran on {device}, not on the CUDA card"
    if gbs is None:
        return None, copy, source, None, "no achieved_gbs recorded" if run.ok else ""
    return gbs, copy, source, gbs / copy, ""


# ---------------------------------------------------------------------------------------------
# The tables


def paper_value(paper, table, n, column):
    v = paper.get((table, n, column))
    return (v[0], v[1]) if v else (None, "n/a")


def paper_grids(paper, table=None):
    """The grid sizes of one of the paper's tables (all of them for None)."""
    return {n for (t, n, _) in paper if table is None or t == table}


def backend_group(table_number, letter, label, integrator, data, paper, n, notes, with_paper=True,
                  paper_column=None):
    """Markdown and CSV cells of one backend in a comparison table: ours, the paper's, ratio."""
    cell = Cell(data, label, integrator, n)
    md = [cell.markdown(notes)]
    cs = [cell.csv_status(), csv_num(cell.median), csv_num(cell.p10), csv_num(cell.p90), csv_num(cell.mean)]
    pv = None
    if with_paper:
        pv, ptext = paper_value(paper, table_number, n, paper_column or label)
        r = ratio(cell.median, pv)
        md += [ptext, fmt_ratio(r)]
        cs += [ptext if pv is not None else "", csv_num(r)]
    return cell, pv, md, cs


def group_headers(letter, label, with_paper=True, title=None):
    name = title or label
    tag = f"({letter}) " if letter else ""
    md = [f"{tag}{name} ours"]
    cs = [f"{label}_status", f"{label}_median_ms", f"{label}_p10_ms", f"{label}_p90_ms", f"{label}_mean_ms"]
    if with_paper:
        md += [f"{tag}paper", f"{tag}ours/paper"]
        cs += [f"{label}_paper_ms", f"{label}_ratio"]
    return md, cs


def table1(data, paper):
    labels = [l for _, l in TABLE1]
    # Every size the paper studied (its Table 1 prints 64..2048, n/a where it has no time).
    grids = sorted(paper_grids(paper) | set(data.grids(labels, [TABLE_INTEGRATOR])))
    md_h, cs_h = ["N"], ["grid"]
    for letter, label in TABLE1:
        m, c = group_headers(letter, label)
        md_h += m
        cs_h += c
    md_h += ["a/b ours", "a/b paper"]
    cs_h += ["a_over_b", "a_over_b_paper"]
    t = Table(md_h, cs_h)
    for n in grids:
        md, cs, cells, pvs = [grid_name(n)], [str(n)], [], []
        for letter, label in TABLE1:
            cell, pv, m, c = backend_group(1, letter, label, TABLE_INTEGRATOR, data, paper, n, t.notes)
            cells.append(cell)
            pvs.append(pv)
            md += m
            cs += c
        ours, theirs = ratio(cells[0].median, cells[1].median), ratio(pvs[0], pvs[1])
        md += [fmt_ratio(ours), fmt_ratio(theirs) or "n/a"]
        cs += [csv_num(ours), csv_num(theirs)]
        t.add(md, cs)
    return t


def passthrough_values(data):
    """grid -> (ms, where it came from) for the transform-feedback pass-through column, and the
    verbatim list of pass-through sweep attributes."""
    values, verbatim = {}, []
    for sweep in data.sweeps:
        for key, v in sorted(sweep.own_attrs.items()):
            if key.startswith(PASSTHROUGH_LABEL):
                verbatim.append((sweep, key, v))
                m = PASSTHROUGH_ATTR.fullmatch(key)
                if m and number(v) is not None:
                    values[int(m.group(1))] = (number(v), f"attribute {key} of {sweep.name}")
    if data.has_label(PASSTHROUGH_LABEL):
        integrators = data.integrators_of(PASSTHROUGH_LABEL)
        chosen = TABLE_INTEGRATOR if TABLE_INTEGRATOR in integrators else integrators[0]
        for run in data.runs_of(PASSTHROUGH_LABEL, chosen):
            if run.ok and "sim" in run.stats:
                values[run.n] = (run.stats["sim"][0], f"median sim_ms of {run.path}")
            else:
                values[run.n] = (None, run.state_text())
    return values, verbatim


def table2(data, paper):
    columns = list(TABLE2)
    if data.has_label(TABLE2_EXTRA[1]):
        columns.append(TABLE2_EXTRA)
    labels = [l for _, l in columns]
    pt, _ = passthrough_values(data)
    grids = sorted(paper_grids(paper) | set(data.grids(labels, [TABLE_INTEGRATOR])) | set(pt))
    md_h, cs_h = ["N"], ["grid"]
    for letter, label in columns:
        m, c = group_headers(letter, label, with_paper=label != TABLE2_EXTRA[1])
        md_h += m
        cs_h += c
    if pt:
        md_h += ["gl_tf pass-through ms (sim)"]
        cs_h += ["gl_tf_passthrough_ms"]
    speedups = [("a", "d"), ("b", "d"), ("c", "d")]
    for x, y in speedups:
        md_h += [f"{x}/{y} ours", f"{x}/{y} paper"]
        cs_h += [f"{x}_over_{y}", f"{x}_over_{y}_paper"]
    if len(columns) > len(TABLE2):
        md_h += ["e/d ours"]
        cs_h += ["e_over_d"]
    t = Table(md_h, cs_h)
    for n in grids:
        md, cs, ours, theirs = [grid_name(n)], [str(n)], {}, {}
        for letter, label in columns:
            cell, pv, m, c = backend_group(2, letter, label, TABLE_INTEGRATOR, data, paper, n, t.notes,
                                           with_paper=label != TABLE2_EXTRA[1])
            ours[letter], theirs[letter] = cell.median, pv
            md += m
            cs += c
        if pt:
            v, where = pt.get(n, (None, "not run"))
            md += [fmt_ms(v) if v is not None else md_escape(where)]
            cs += [csv_num(v)]
        for x, y in speedups:
            o, p = ratio(ours[x], ours[y]), ratio(theirs[x], theirs[y])
            md += [fmt_ratio(o), fmt_ratio(p) or "n/a"]
            cs += [csv_num(o), csv_num(p)]
        if len(columns) > len(TABLE2):
            o = ratio(ours["e"], ours["d"])
            md += [fmt_ratio(o)]
            cs += [csv_num(o)]
        t.add(md, cs)
    return t


def gpu_labels(data):
    """Every GPU label of Table 2's integrator: the paper's and any present (readback, gl_compute)."""
    labels = {l for _, l in TABLE2 if l in GPU_BACKENDS}
    labels |= {l for l in data.labels if base_of(l) in GPU_BACKENDS or base_of(l).startswith(("cuda", "gl_"))}
    return sorted(labels, key=label_key)


def bandwidth_table(data):
    t = Table(["backend", "N", "status", "median sim ms", "MB per frame", "achieved GB/s",
               "card copy GB/s", "share of copy bandwidth", "note"],
              ["backend", "grid", "status", "median_sim_ms", "bytes_per_frame", "achieved_gbs",
               "copy_bandwidth_gbs", "copy_bandwidth_sweep", "share", "note"])
    for label in gpu_labels(data):
        runs = data.runs_of(label, TABLE_INTEGRATOR)
        if not data.has_label(label):
            cell = Cell(data, label, TABLE_INTEGRATOR, 0)
            t.add([label, "", cell.markdown(t.notes), "", "", "", "", "", ""],
                  [label, "", cell.csv_status(), "", "", "", "", "", "", ""])
            continue
        if not runs:
            t.add([label, "", f"no {TABLE_INTEGRATOR} run", "", "", "", "", "", ""],
                  [label, "", f"no {TABLE_INTEGRATOR} run", "", "", "", "", "", "", ""])
        for run in runs:
            gbs, copy, source, share, note = bandwidth(data, run)
            sim = run.stats["sim"][0] if run.ok and "sim" in run.stats else None
            bpf = number(run.attrs.get("bytes_per_frame"))
            status = "ok" if run.ok else run.state_text()
            copy_md = fmt_ms(copy) + (f" ({source.name})" if source is not None and source is not run.sweep else "")
            t.add([label, grid_name(run.n), md_escape(status), fmt_ms(sim),
                   "" if bpf is None else f"{bpf / 1e6:.4g}", fmt_ms(gbs), copy_md, fmt_pct(share),
                   md_escape(note)],
                  [label, str(run.n), status, csv_num(sim), csv_num(bpf), csv_num(gbs), csv_num(copy),
                   source.name if source is not None else "", csv_num(share), note])
    return t


def roofline_table(data):
    """Every ok GPU run as a point against the card's copy bandwidth: its cost per node-substep and per
    substep, beside the floor a kernel that reads and writes the state once per substep cannot beat."""
    t = Table(["backend", "integrator", "N", "substeps", "median sim ms", "ns per node-substep",
               "G node-substeps/s", "MB per substep", "achieved GB/s", "card copy GB/s", "share of copy bandwidth",
               "floor ms per substep", "ms per substep", "x floor"],
              ["backend", "integrator", "grid", "substeps", "median_sim_ms", "ns_per_node_substep",
               "node_substeps_per_s", "bytes_per_substep", "achieved_gbs", "copy_bandwidth_gbs", "share",
               "floor_ms_per_substep", "ms_per_substep", "ratio_to_floor"])
    for label in gpu_labels(data):
        for integrator in data.integrators_of(label):
            for run in data.runs_of(label, integrator):
                if not run.ok or "sim" not in run.stats:
                    continue
                sim = run.stats["sim"][0]
                substeps = number(run.attrs.get("substeps"))
                bps = number(run.attrs.get("bytes_per_substep"))
                gbs, copy, _, share, _ = bandwidth(data, run)
                if not substeps or not bps or copy is None:
                    continue
                per_substep = sim / substeps
                node_substeps = float(run.n) ** 2 * substeps
                floor = bps / (copy * 1e9) * 1e3
                t.add([label, integrator, grid_name(run.n), f"{substeps:g}", fmt_ms(sim),
                       f"{sim * 1e6 / node_substeps:.4g}", f"{node_substeps / (sim * 1e-3) / 1e9:.4g}",
                       f"{bps / 1e6:.4g}", fmt_ms(gbs), fmt_ms(copy), fmt_pct(share), fmt_ms(floor),
                       fmt_ms(per_substep), f"{per_substep / floor:.3g}"],
                      [label, integrator, str(run.n), csv_num(substeps), csv_num(sim),
                       csv_num(sim * 1e6 / node_substeps), csv_num(node_substeps / (sim * 1e-3)), csv_num(bps),
                       csv_num(gbs), csv_num(copy), csv_num(share), csv_num(floor), csv_num(per_substep),
                       csv_num(per_substep / floor)])
    return t if t.md_rows else None


def roofline_flatness(data):
    """Per backend and integrator, the spread of the cost per node-substep over grids of 1024^2 and up:
    a kernel bound by bandwidth costs the same per node at every size."""
    lines = []
    for label in gpu_labels(data):
        for integrator in data.integrators_of(label):
            costs = {}
            for run in data.runs_of(label, integrator):
                substeps = number(run.attrs.get("substeps"))
                if run.ok and "sim" in run.stats and substeps and run.n >= 1024:
                    costs[run.n] = run.stats["sim"][0] * 1e6 / (float(run.n) ** 2 * substeps)
            if len(costs) < 2:
                continue
            lo, hi = min(costs.values()), max(costs.values())
            grids = ", ".join(f"{grid_name(n)} {c:.4g}" for n, c in sorted(costs.items()))
            lines.append(f"- {label} {integrator}: ns per node-substep {grids}; largest / smallest "
                         f"{hi / lo:.3g} ({'within' if hi / lo <= 1.10 else 'more than'} 10%)")
    return lines


def roofline_section(data, save):
    t = roofline_table(data)
    out = ["## Roofline of the GPU runs\n"]
    if t is None:
        out.append("No ok GPU run with a measured copy bandwidth in the input.\n")
        return "\n".join(out)
    out.append("Every ok GPU run: its median simulation time per substep against the floor, the time the run's bytes "
               "model (`bytes_per_substep`: the integrator's passes each read their inputs and write their outputs "
               "once, float4 state, 64 B per node for a one-pass method; neighbour re-reads served by caches not "
               "counted) takes at the card's measured copy bandwidth. A kernel that writes the state every substep "
               "cannot run below the floor (x floor >= 1); cuda_fused writes it once per launch of --fuse K "
               "substeps, so its achieved GB/s is an effective rate on the same per-substep model and may exceed "
               "the copy bandwidth.\n")
    out.append(t.markdown())
    out.append(save(t, "roofline.csv"))
    flat = roofline_flatness(data)
    if flat:
        out.append("Cost per node-substep from 1024² up (a bandwidth-bound kernel's is flat):\n")
        out.append("\n".join(flat) + "\n")
    return "\n".join(out)


def table3(data, paper, label):
    with_paper = label == "gl_tf"
    integrators = list(INTEGRATORS) + [i for i in APPROXIMATIONS if i in data.integrators_of(label)]
    grids = set(data.grids([label], integrators))
    if with_paper:
        grids |= paper_grids(paper, 3)
    md_h, cs_h = ["N"], ["grid"]
    for integ in integrators:
        m, c = group_headers("", integ, with_paper=with_paper and integ in INTEGRATORS,
                             title=INTEGRATOR_TITLES.get(integ, integ))
        md_h += m
        cs_h += c
    t = Table(md_h, cs_h)
    for n in sorted(grids):
        md, cs = [grid_name(n)], [str(n)]
        for integ in integrators:
            _, _, m, c = backend_group(3, "", label, integ, data, paper, n, t.notes,
                                       with_paper=with_paper and integ in INTEGRATORS, paper_column=integ)
            md += m
            cs += c
        t.add(md, cs)
    return t


def path_label(base, path, renderer_suffix=""):
    return base + ("" if path == "interop" else "+" + path) + renderer_suffix


def render_path_table(data):
    """The CUDA backends' three render paths side by side, per renderer, where a path other than
    interop was run."""
    md_h = ["backend", "renderer", "integrator", "N"] + [f"{p} frame ms" for p in RENDER_PATHS] + \
        [f"{p}/interop" for p in RENDER_PATHS[1:]] + [f"{p} sim / render ms" for p in RENDER_PATHS]
    cs_h = ["backend", "renderer", "integrator", "grid"]
    for p in RENDER_PATHS:
        cs_h += [f"{p}_status", f"{p}_median_ms"]
    cs_h += [f"{p}_over_interop" for p in RENDER_PATHS[1:]]
    for p in RENDER_PATHS:
        cs_h += [f"{p}_median_sim_ms", f"{p}_median_render_ms"]
    t = Table(md_h, cs_h)
    found = False
    for base in CUDA_BACKENDS:
        for suffix, renderer in (("", "points"), (COMPUTE, "compute")):
            others = [path_label(base, p, suffix) for p in RENDER_PATHS[1:] if data.has_label(path_label(base, p, suffix))]
            if not others:
                continue
            found = True
            keys = sorted({(r.integrator, r.n) for label in others for r in data.runs_of(label)},
                          key=lambda k: (integrator_key(k[0]), k[1]))
            for integ, n in keys:
                cells = [Cell(data, path_label(base, p, suffix), integ, n) for p in RENDER_PATHS]
                for c in cells:
                    if c.kind == "not_available" and not data.unavailable_reason(c.label):
                        c.kind, c.text = "not_run", "not run"  # a path not asked for, not one refused
                split = []
                for c in cells:
                    ok = c.run is not None and c.run.ok
                    split.append((c.run.stats["sim"][0], c.run.stats["render"][0]) if ok else (None, None))
                ratios = [ratio(c.median, cells[0].median) for c in cells[1:]]
                md = [base, renderer, integ, grid_name(n)] + [c.markdown(t.notes) for c in cells] + \
                    [fmt_ratio(r) for r in ratios] + \
                    [f"{fmt_ms(si)} / {fmt_ms(re_)}" if si is not None else "" for si, re_ in split]
                cs = [base, renderer, integ, str(n)]
                for c in cells:
                    cs += [c.csv_status(), csv_num(c.median)]
                cs += [csv_num(r) for r in ratios]
                for si, re_ in split:
                    cs += [csv_num(si), csv_num(re_)]
                t.add(md, cs)
    return t if found else None


def renderers_table(data):
    """Each backend's (and render path's) render_ms with GL_POINTS and with the compute renderer,
    per grid, as points per second; explicit Euler runs with rendering on."""
    t = Table(["backend", "N", "points render ms", "points G points/s", "compute render ms",
               "compute G points/s", "points/compute", "compute sim ms", "compute render/sim"],
              ["backend", "grid", "points_status", "points_median_render_ms", "points_gpoints_per_s",
               "compute_status", "compute_median_render_ms", "compute_gpoints_per_s", "points_over_compute",
               "compute_median_sim_ms", "compute_render_over_sim"])
    bases = sorted({l[:-len(COMPUTE)] if l.endswith(COMPUTE) else l for l in data.labels
                    if l != PASSTHROUGH_LABEL}, key=label_key)
    found = False
    for base in bases:
        if not data.has_label(base + COMPUTE):
            continue
        found = True
        grids = sorted({r.n for l in (base, base + COMPUTE) for r in data.runs_of(l, TABLE_INTEGRATOR)})
        for n in grids:
            cells = [Cell(data, label, TABLE_INTEGRATOR, n, metric="render") for label in (base, base + COMPUTE)]
            rates = [n * n / (c.median * 1e-3) / 1e9 if c.kind == "ok" and c.median > 0 else None for c in cells]
            rendered = [c.run is not None and c.run.attrs.get("render") == "on" for c in cells]
            for i, c in enumerate(cells):
                if c.kind == "ok" and not rendered[i]:
                    c.kind, c.text, c.median, rates[i] = "off", "rendering off", None, None
            speedup = ratio(cells[0].median, cells[1].median)
            sim = cells[1].run.stats["sim"][0] if cells[1].kind == "ok" else None
            share = ratio(cells[1].median, sim)
            t.add([base, grid_name(n), cells[0].markdown(t.notes), fmt_ratio(rates[0]), cells[1].markdown(t.notes),
                   fmt_ratio(rates[1]), fmt_ratio(speedup), fmt_ms(sim), fmt_ratio(share)],
                  [base, str(n), cells[0].csv_status(), csv_num(cells[0].median), csv_num(rates[0]),
                   cells[1].csv_status(), csv_num(cells[1].median), csv_num(rates[1]), csv_num(speedup),
                   csv_num(sim), csv_num(share)])
    return t if found else None


def renderers_section(data, save):
    """The renderers' section of REPORT.md (its table goes to renderers.csv through `save`)."""
    out = ["## Renderers: GL_POINTS vs the compute rasteriser\n"]
    t = renderers_table(data)
    if t is None:
        out.append("No `+compute` runs in the input (`springbench run --renderer compute`).\n")
        return "\n".join(out)
    out.append(f"{INTEGRATOR_TITLES[TABLE_INTEGRATOR]}, rendering on: median render_ms (p10-p90) over the measured "
               "frames with each renderer (`points`: GL_POINTS, the paper's; `compute`: the compute-shader "
               "rasteriser, one pixel per point), points per second = N² over that median, points/compute = the "
               "ratio of the two medians, and the compute run's median sim_ms beside its render_ms. render_ms "
               "includes what the backend's path to the renderer costs: the upload (CPU backends), the copy "
               "(CUDA backends' interop and external paths), the read-back and upload (readback).\n")
    out.append(t.markdown())
    out.append(save(t, "renderers.csv"))
    return "\n".join(out)


def runs_table(data):
    t = Table(["backend", "integrator", "N", "status", "frames (+warm-up)", "render", "render path",
               "threads", "frame ms median (p10-p90)", "sim ms", "render ms", "GB/s", "share of copy",
               "converged at frame", "sweep"],
              ["backend", "base_backend", "integrator", "grid", "status", "frames", "warmup", "render",
               "render_path", "threads", "precision", "median_frame_ms", "p10_frame_ms", "p90_frame_ms",
               "median_sim_ms", "p10_sim_ms", "p90_sim_ms", "median_render_ms", "p10_render_ms",
               "p90_render_ms", "bytes_per_frame", "achieved_gbs", "copy_bandwidth_gbs", "share",
               "converged_frame", "approximation", "input", "sweep"])
    for run in data.runs_of():
        gbs, copy, _, share, _ = bandwidth(data, run)
        st = {m: run.stats.get(m, (None, None, None)) for m in Run.METRICS}
        status = "ok" if run.ok else run.state_text()
        a = run.attrs
        conv = a.get("converged_frame")
        conv_md = "" if not run.ok else str(conv) if isinstance(conv, int) and conv >= 0 else (
            "never" if conv == -1 else "")
        frame_md = (f"{fmt_ms(st['frame'][0])} ({fmt_ms(st['frame'][1])}-{fmt_ms(st['frame'][2])})"
                    if run.ok else "")
        t.add([run.label, run.integrator, grid_name(run.n), md_escape(status),
               f"{a.get('frames', '')} (+{a.get('warmup', '')})", md_escape(a.get("render", "")),
               md_escape(a.get("render_path", "")), md_escape(a.get("threads", "")), frame_md,
               fmt_ms(st["sim"][0]), fmt_ms(st["render"][0]), fmt_ms(gbs), fmt_pct(share), conv_md,
               md_escape(run.sweep.name if run.sweep else "?")],
              [run.label, run.backend, run.integrator, str(run.n), status, a.get("frames", ""),
               a.get("warmup", ""), a.get("render", ""), a.get("render_path", ""), a.get("threads", ""),
               a.get("precision", "")] + [csv_num(v) for m in Run.METRICS for v in st[m]] +
              [csv_num(number(a.get("bytes_per_frame"))), csv_num(gbs), csv_num(copy), csv_num(share),
               conv if conv is not None else "", a.get("approximation", ""), run.source.path,
               run.sweep.index if run.sweep else ""])
    return t


# ---------------------------------------------------------------------------------------------
# Plots

COLOURS = {"cpu_naive": "tab:brown", "cpu_omp": "tab:orange", "cpu_f64": "tab:gray", "cuda_naive": "tab:red",
           "cuda_smem": "tab:green", "gl_tf": "tab:blue", "gl_compute": "tab:purple"}
INTEGRATOR_COLOURS = {"explicit_euler": "tab:blue", "semi_implicit_euler": "tab:orange", "midpoint": "tab:green",
                      "rk4": "tab:red", "verlet": "tab:purple", "midpoint_frozen": "tab:olive",
                      "rk4_frozen": "tab:pink"}


def colour(label):
    return COLOURS.get(base_of(label), "black")


def paper_series(paper, table, column):
    pts = sorted((n, v[0]) for (t, n, c), v in paper.items() if t == table and c == column)
    return [p[0] for p in pts], [p[1] for p in pts]


def ok_series(data, label, integrator, metric="frame"):
    runs = [r for r in data.runs_of(label, integrator) if r.ok and metric in r.stats]
    xs = [r.n for r in runs]
    med = np.array([r.stats[metric][0] for r in runs])
    lo = np.array([r.stats[metric][1] for r in runs])
    hi = np.array([r.stats[metric][2] for r in runs])
    return xs, med, lo, hi


def loglog_axes(ax, title):
    ax.set_xscale("log", base=2)
    ax.set_yscale("log")
    xs = sorted({int(round(x)) for line in ax.get_lines() for x in line.get_xdata()})
    if xs:
        ax.set_xticks(xs, [str(x) for x in xs])
        ax.xaxis.set_minor_locator(matplotlib.ticker.NullLocator())
    ax.set_xlabel("grid N (N x N nodes)")
    ax.set_ylabel("ms per frame")
    ax.set_title(title, fontsize=10)
    ax.grid(True, which="both", alpha=0.3)


def panel_grid(count, width, height):
    """A figure of `count` panels, at most three a row, and its panels (spare axes blanked)."""
    cols = min(3, count)
    rows = math.ceil(count / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(width * cols, height * rows), squeeze=False)
    for ax in list(axes.flat)[count:]:
        ax.axis("off")
    return fig, list(axes.flat)[:count]


def save_figure(fig, path, dpi=100, title=None, title_size=10):
    if title:
        fig.suptitle(title, fontsize=title_size)
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return True


def plot_backends(data, paper, path):
    fig, ax = plt.subplots(figsize=(8, 5.5))
    labels = [l for l in data.labels if l != PASSTHROUGH_LABEL]
    drawn = False
    for label in labels:
        xs, med, lo, hi = ok_series(data, label, TABLE_INTEGRATOR)
        if xs:
            ls = ":" if label.endswith(READBACK) else "-"
            ax.errorbar(xs, med, yerr=[med - lo, hi - med], fmt="o" + ls, color=colour(label), capsize=3,
                        label=f"{label} (ours)")
            drawn = True
    for table, label in [(1, "cpu_naive")] + [(2, l) for _, l in TABLE2]:
        xs, ys = paper_series(paper, table, label)
        if xs:
            ax.plot(xs, ys, "s--", color=colour(label), mfc="none", alpha=0.8, label=f"{label} (paper, Table {table})")
            drawn = True
    if not drawn:
        plt.close(fig)
        return False
    loglog_axes(ax, "explicit Euler: ms per frame (median, bars p10-p90) against grid size")
    ax.legend(fontsize=7, ncol=2)
    return save_figure(fig, path, dpi=110)


def plot_integrators(data, paper, path):
    labels = [l for l in data.labels if l != PASSTHROUGH_LABEL and any(r.ok for r in data.runs_of(l))]
    panels = list(labels)
    if "gl_tf" not in panels:
        panels.insert(0, "gl_tf (paper only)")
    fig, axes = panel_grid(len(panels), 5, 4)
    for ax, label in zip(axes, panels):
        real = label in labels
        for integ in (data.integrators_of(label) if real else []):
            xs, med, lo, hi = ok_series(data, label, integ)
            if xs:
                approx = integ in APPROXIMATIONS
                ax.errorbar(xs, med, yerr=[med - lo, hi - med], fmt="o" + ("-." if approx else "-"),
                            color=INTEGRATOR_COLOURS.get(integ, "black"), capsize=2,
                            label=integ + (" (approx.)" if approx else ""))
        if label.startswith("gl_tf"):
            for integ in INTEGRATORS:
                xs, ys = paper_series(paper, 3, integ)
                if xs:
                    ax.plot(xs, ys, "s--", mfc="none", color=INTEGRATOR_COLOURS[integ], alpha=0.7,
                            label=f"{integ} (paper)")
        loglog_axes(ax, label)
        ax.legend(fontsize=6)
    return save_figure(fig, path, title="integrators: ms per frame (median, bars p10-p90) against grid size",
                       title_size=11)


def plot_sim_render(data, path):
    labels = [l for l in data.labels
              if l != PASSTHROUGH_LABEL and any(r.ok for r in data.runs_of(l, TABLE_INTEGRATOR))]
    if not labels:
        return False
    fig, axes = panel_grid(len(labels), 5, 3.6)
    for ax, label in zip(axes, labels):
        runs = [r for r in data.runs_of(label, TABLE_INTEGRATOR) if r.ok]
        sim = np.array([r.stats["sim"][0] for r in runs])
        ren = np.array([r.stats["render"][0] for r in runs])
        total = sim + ren
        frac_sim = np.divide(sim, total, out=np.zeros_like(sim), where=total > 0)
        frac_ren = np.divide(ren, total, out=np.zeros_like(ren), where=total > 0)
        x = np.arange(len(runs))
        ax.bar(x, 100 * frac_sim, color="tab:blue", label="simulation (median sim_ms)")
        ax.bar(x, 100 * frac_ren, bottom=100 * frac_sim, color="tab:orange", label="rendering (median render_ms)")
        for xi, s, r in zip(x, sim, ren):
            ax.text(xi, 102, f"{fmt_ms(s)}+{fmt_ms(r)}", ha="center", fontsize=6)
        ax.set_xticks(x, [str(r.n) for r in runs])
        ax.set_ylim(0, 112)
        ax.set_xlabel("grid N")
        ax.set_ylabel("% of median sim + median render")
        renders = sorted({str(r.attrs.get("render", "?")) for r in runs})
        ax.set_title(f"{label} (render {', '.join(renders)})", fontsize=9)
        ax.legend(fontsize=6, loc="lower left")
    return save_figure(fig, path, title="explicit Euler: simulation vs rendering (labels: median sim ms + median "
                       "render ms)")


def plot_render_paths(data, path):
    panels = [(b, suffix) for b in CUDA_BACKENDS for suffix in ("", COMPUTE)
              if any(data.has_label(path_label(b, p, suffix)) for p in RENDER_PATHS[1:])]
    if not panels:
        return False
    fig, axes = plt.subplots(1, len(panels), figsize=(6 * len(panels), 4.5), squeeze=False)
    styles = {"interop": "-", "external": "--", "readback": ":"}
    for ax, (base, suffix) in zip(axes.flat, panels):
        labels = [path_label(base, p, suffix) for p in RENDER_PATHS]
        present = [l for l in labels[1:] if data.has_label(l)]
        integ = TABLE_INTEGRATOR if any(data.runs_of(l, TABLE_INTEGRATOR) for l in present) else \
            data.integrators_of(present[0])[0]
        for p, label in zip(RENDER_PATHS, labels):
            for metric, marker in (("frame", "o"), ("render", "^")):
                xs, med, lo, hi = ok_series(data, label, integ, metric)
                if xs and np.all(med > 0):
                    ax.errorbar(xs, med, yerr=[med - lo, hi - med], fmt=marker + styles[p], capsize=2,
                                color=colour(label) if metric == "frame" else "tab:orange",
                                label=f"{label}: {metric}_ms")
        renderer = "compute renderer" if suffix else "GL_POINTS"
        loglog_axes(ax, f"{base}, {integ}, {renderer}: interop (solid), external (dashed), readback (dotted)")
        ax.legend(fontsize=7)
    return save_figure(fig, path)


# ---------------------------------------------------------------------------------------------
# Snapshots


def resolve_snapshot(run, recorded):
    h5dir = os.path.dirname(os.path.abspath(run.source.path))
    # As recorded; relative to the file; beside it; in a folder of the same name beside it; in a
    # snapshots/ folder beside it (where results/ keeps a device run's pictures).
    candidates = [recorded, os.path.join(h5dir, recorded), os.path.join(h5dir, os.path.basename(recorded)),
                  os.path.join(h5dir, os.path.basename(os.path.dirname(recorded)), os.path.basename(recorded)),
                  os.path.join(h5dir, "snapshots", os.path.basename(recorded))]
    for c in candidates:
        if os.path.isfile(c):
            return c
    return None


def snapshots(data, out_dir, written):
    """Copies one or two snapshots per backend (smallest and largest grid of those found, explicit
    Euler preferred) into out_dir/snapshots; returns markdown. Snapshots that runs recorded but
    that were not kept (written to a scratch folder of the machine that ran them) are counted in
    one sentence."""
    lines, recorded, not_kept, lost_folders = [], 0, 0, []
    for label in data.labels:
        found = []
        for run in data.runs_of(label):
            if not (run.ok and run.attrs.get("snapshot")):
                continue
            recorded += 1
            src = resolve_snapshot(run, str(run.attrs["snapshot"]))
            if src is not None:
                found.append((run, src))
                continue
            not_kept += 1
            folder = os.path.dirname(str(run.attrs["snapshot"])) or "."
            if folder not in lost_folders:
                lost_folders.append(folder)
        if not found:
            continue
        first = sorted({r.integrator for r, _ in found}, key=integrator_key)[0]
        found = [f for f in found if f[0].integrator == first]  # explicit Euler where it was found
        chosen = [found[0]] if len(found) == 1 else [found[0], found[-1]]
        cells = []
        for run, src in chosen:
            rel = os.path.join("snapshots", f"{run.label}_{run.integrator}_{run.n}.png")
            dst = os.path.join(out_dir, rel)
            os.makedirs(os.path.dirname(dst), exist_ok=True)
            if not (os.path.exists(dst) and os.path.samefile(src, dst)):
                shutil.copyfile(src, dst)
                written.append(rel)  # a copy of ours; a snapshot already in place is the driver's, never removed
            cells.append(f'<img src="{rel}" width="320" alt="{run.label} {run.integrator} {run.n}x{run.n}"><br>'
                         f"{run.label}, {run.integrator}, {grid_name(run.n)}")
        lines.append("| " + " | ".join(cells) + " |\n|" + "|".join("---" for _ in cells) + "|\n")
    if not recorded:
        return "No run in the input has a snapshot (`springbench run --snapshot DIR`).\n"
    out = "\n".join(lines)
    if not_kept:
        kept = recorded - not_kept
        out += (("\n" if out else "") + f"{not_kept} of the {recorded} snapshots that the runs recorded were not "
                f"kept: they were written to {', '.join(f'`{d}`' for d in lost_folders)}, and no copy of them is "
                "beside the sweep files" +
                (f"; the pictures above are chosen from the {kept} that were.\n" if kept else ".\n"))
    return out


# ---------------------------------------------------------------------------------------------
# The reading: statements of measured facts only.


def paper_ms_for_order(paper, label, n):
    table = 1 if label == "cpu_naive" else 2
    v = paper.get((table, n, label))
    return v[0] if v else None


def reading(data, paper):
    out = []
    all_runs = data.runs_of()
    renders = sorted({str(r.attrs.get("render", "?")) for r in all_runs})
    if not all_runs:
        return "The input holds no runs.\n"
    if renders == ["off"]:
        out.append("Every run was made with rendering off (`render` = off): the times here are the simulation "
                   "alone, while the paper's times are deformation plus rendering.")
    elif "off" in renders:
        out.append("Some runs were made with rendering off and some with it on (see the run list's render "
                   "column); frame times of the two kinds are not alike.")
    else:
        out.append("Every run was made with rendering on: frame_ms = sim_ms + render_ms, like the paper's "
                   "deformation plus rendering.")

    labels = [l for l in ORDERED_BACKENDS if data.has_label(l)]
    grids = data.grids(labels, [TABLE_INTEGRATOR])
    lines = []
    for n in grids:
        cells = [Cell(data, l, TABLE_INTEGRATOR, n) for l in labels]
        ok = sorted([c for c in cells if c.kind == "ok"], key=lambda c: c.median)
        if not ok:
            continue
        parts = [f"{ok[0].label} {fmt_ms(ok[0].median)} ms"]
        parts += [f"{c.label} {fmt_ms(c.median)} ms ({fmt_ratio(c.median / ok[0].median)}x)" for c in ok[1:]]
        lines.append(f"- {grid_name(n)}: " + " < ".join(parts))
    if lines:
        out.append("**Fastest first, explicit Euler, median ms per frame** (in brackets: times the fastest):\n\n"
                   + "\n".join(lines))

    lines = []
    for n in sorted(set(grids) | {k[1] for k in paper}):
        both = []
        for l in labels:
            c = Cell(data, l, TABLE_INTEGRATOR, n)
            p = paper_ms_for_order(paper, l, n)
            if c.kind == "ok" and p is not None:
                both.append((l, c.median, p))
        if len(both) < 2:
            continue
        missing = []
        for l in labels:
            c = Cell(data, l, TABLE_INTEGRATOR, n)
            if c.kind != "ok" and paper_ms_for_order(paper, l, n) is not None and data.run(l, TABLE_INTEGRATOR, n):
                missing.append(f"{l}: {c.text}")
        without = f" (no time here for {'; '.join(missing)})" if missing else ""
        ours = [b[0] for b in sorted(both, key=lambda b: b[1])]
        theirs = [b[0] for b in sorted(both, key=lambda b: b[2])]
        if ours == theirs:
            lines.append(f"- {grid_name(n)}: the same order as the paper's: {' < '.join(ours)}{without}")
        else:
            flips = []
            for i in range(len(both)):
                for j in range(i + 1, len(both)):
                    (a, ao, ap), (b, bo, bp) = both[i], both[j]
                    if (ao < bo) != (ap < bp):
                        fo, so = (a, b) if ao < bo else (b, a)
                        flips.append(f"{fo} is faster than {so} here ({fmt_ms(min(ao, bo))} vs {fmt_ms(max(ao, bo))} ms), "
                                     f"the paper has {so} faster ({fmt_ms(min(ap, bp))} vs {fmt_ms(max(ap, bp))} ms)")
            lines.append(f"- {grid_name(n)}: a different order: ours {' < '.join(ours)}, the paper's "
                         f"{' < '.join(theirs)}; " + "; ".join(flips) + without)
    if lines:
        out.append("**Our ordering against the paper's** (backends that both timed at that size; the paper's cpu_naive "
                   "from Table 1, the rest from Table 2):\n\n" + "\n".join(lines))
    else:
        out.append("No grid size has two or more backends measured here that the paper also timed, so the ordering "
                   "of the backends cannot be compared with the paper's from this input.")

    lines = []
    for l in labels:
        rs = []
        for r in data.runs_of(l, TABLE_INTEGRATOR):
            p = paper_ms_for_order(paper, l, r.n)
            if r.ok and p is not None:
                rs.append((r.stats["frame"][0] / p, r.n))
        if rs:
            lo, hi = min(rs), max(rs)
            rng = f"{fmt_ratio(lo[0])} (at {grid_name(lo[1])})" if lo == hi else \
                f"from {fmt_ratio(lo[0])} (at {grid_name(lo[1])}) to {fmt_ratio(hi[0])} (at {grid_name(hi[1])})"
            lines.append(f"- {l}: ours/paper {rng}, over {len(rs)} size(s)")
    if lines:
        out.append("**Our time over the paper's** (explicit Euler; below 1: ours is faster):\n\n" + "\n".join(lines))

    lines = []
    for label in gpu_labels(data):
        rows = []
        for r in data.runs_of(label, TABLE_INTEGRATOR):
            gbs, copy, _, share, note = bandwidth(data, r)
            if gbs is not None:
                rows.append((r.n, gbs, copy, share, note))
        if rows:
            best = max(rows, key=lambda x: x[1])
            text = f"- {label}: achieved " + ", ".join(f"{fmt_ms(g)} GB/s at {grid_name(n)}" +
                                                     (f" ({fmt_pct(s)})" if s is not None else "")
                                                     for n, g, _, s, _ in rows)
            text += f"; highest {fmt_ms(best[1])} GB/s at {grid_name(best[0])}"
            if best[3] is not None:
                text += f", {fmt_pct(best[3])} of the card's measured copy bandwidth ({fmt_ms(best[2])} GB/s)"
            elif best[4]:
                text += f" (no share: {best[4]})"
            lines.append(text)
    if lines:
        out.append("**Achieved bandwidth** (bytes a frame must move over the median simulation time; in brackets the "
                   "share of the card's measured device-to-device copy bandwidth):\n\n" + "\n".join(lines))
    else:
        out.append("No GPU run in the input: there is no achieved bandwidth to set against a card's copy bandwidth.")

    lines = []
    for label in data.labels:
        if label == PASSTHROUGH_LABEL:
            continue
        ee = [r for r in data.runs_of(label, TABLE_INTEGRATOR) if r.ok]
        others = [i for i in data.integrators_of(label) if i != TABLE_INTEGRATOR]
        if not ee or not others:
            continue
        n = ee[-1].n
        base = ee[-1].stats["frame"][0]
        parts = []
        for integ in others:
            c = Cell(data, label, integ, n)
            if c.kind == "ok":
                text = f"{integ} {fmt_ratio(c.median / base)}x"
                p, pe = paper.get((3, n, integ)), paper.get((3, n, TABLE_INTEGRATOR))
                if label == "gl_tf" and p and pe:
                    text += f" (paper {fmt_ratio(p[0] / pe[0])}x)"
                parts.append(text)
            elif c.kind != "not_run":
                parts.append(f"{integ} {c.text}")
        if parts:
            lines.append(f"- {label} at {grid_name(n)}: " + ", ".join(parts))
    if lines:
        out.append("**Integrators, relative to explicit Euler's median at the largest size run**:\n\n" + "\n".join(lines))

    lines = []
    for label in data.labels:
        if label == PASSTHROUGH_LABEL:
            continue
        runs = [r for r in data.runs_of(label, TABLE_INTEGRATOR) if r.ok and r.attrs.get("render") == "on"]
        if runs:
            parts = []
            for r in runs:
                s, rn = r.stats["sim"][0], r.stats["render"][0]
                if s + rn > 0:
                    parts.append(f"{fmt_pct(rn / (s + rn))} at {grid_name(r.n)}")
            if parts:
                lines.append(f"- {label}: rendering is " + ", ".join(parts))
    if lines:
        out.append("**Rendering's share** of median sim + median render (explicit Euler):\n\n" + "\n".join(lines))

    lines = []
    for base in CUDA_BACKENDS:
        for suffix in ("", COMPUTE):
            for path in RENDER_PATHS[1:]:
                parts = []
                for r in data.runs_of(path_label(base, path, suffix), TABLE_INTEGRATOR):
                    a = data.run(base + suffix, TABLE_INTEGRATOR, r.n)
                    if r.ok and a is not None and a.ok:
                        parts.append(f"{fmt_ratio(r.stats['frame'][0] / a.stats['frame'][0])}x at {grid_name(r.n)}")
                if parts:
                    lines.append(f"- {base + suffix}: {path} over interop frame time " + ", ".join(parts))
    if lines:
        out.append("**Render paths**:\n\n" + "\n".join(lines))

    bad = [r for r in all_runs if not r.ok]
    if bad:
        out.append("**Runs without a time**:\n\n" + "\n".join(
            f"- {r.label} {r.integrator} {grid_name(r.n)}: {md_escape(r.state_text())}" for r in bad))

    ok = [r for r in all_runs if r.ok and r.stats["frame"][0] > 0]
    if ok:
        widest = max(ok, key=lambda r: (r.stats["frame"][2] - r.stats["frame"][1]) / r.stats["frame"][0])
        m, lo, hi = widest.stats["frame"]
        out.append(f"The widest spread is {widest.label} {widest.integrator} {grid_name(widest.n)}: p10-p90 "
                   f"{fmt_ms(lo)}-{fmt_ms(hi)} ms around a median of {fmt_ms(m)} ms "
                   f"({fmt_pct((hi - lo) / m)} of the median).")
    return "\n\n".join(out) + "\n"


# ---------------------------------------------------------------------------------------------
# Environment


NUMBER_IN_TEXT = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")


def timers(runs):
    """One line per distinct timer of these runs: its text with each number (the calibration's
    readings) shown as the range over the runs, the labels that used it and how many runs."""
    groups = {}  # the text with its numbers taken out -> [labels, count, [numbers of each run]]
    for r in sorted(runs, key=lambda r: label_key(r.label)):
        v = r.attrs.get("timer")
        if v in (None, ""):
            continue
        text = str(v)
        g = groups.setdefault(NUMBER_IN_TEXT.sub("#", text), [[], 0, []])
        if r.label not in g[0]:
            g[0].append(r.label)
        g[1] += 1
        g[2].append(NUMBER_IN_TEXT.findall(text))
    lines = []
    for template, (labels, count, numbers) in groups.items():
        pieces = template.split("#")
        text = pieces[0]
        for slot, piece in enumerate(pieces[1:]):
            values = [row[slot] for row in numbers]
            lo, hi = min(values, key=float), max(values, key=float)
            text += (lo if float(lo) == float(hi) else f"{lo} to {hi}") + piece
        lines.append(f"{text} ({', '.join(labels)}; {count} run{'s' if count != 1 else ''})")
    return "\n".join(lines)


def environment(data):
    out = []
    for sweep in data.sweeps:
        runs = [r for r in data.runs.values() if r.sweep is sweep]
        a = sweep.attrs

        def per_label(key):
            """value (labels that recorded it), for each distinct value of a run attribute."""
            vals = {}
            for r in sorted(runs, key=lambda r: label_key(r.label)):
                v = r.attrs.get(key)
                if v not in (None, ""):
                    vals.setdefault(str(v), [])
                    if r.label not in vals[str(v)]:
                        vals[str(v)].append(r.label)
            return "; ".join(f"{v} ({', '.join(ls)})" for v, ls in vals.items())

        rows = [
            ("file", f"`{sweep.source.path}`"),
            ("runs", str(len(runs))),
            ("date", a.get("date", "")),
            ("host", a.get("host", "")),
            ("CPU", a.get("cpu_model", "")),
            ("cores", a.get("cpu_cores", "")),
            ("threads used", per_label("threads")),
            ("GPU (nvidia-smi: name, driver)", a.get("gpu", "")),
            ("CUDA device", a.get("cuda_device", "")),
            ("CUDA driver", a.get("cuda_driver_version", "")),
            ("measured copy bandwidth, GB/s", a.get("cuda_copy_bandwidth_gbs", "")),
            ("GL vendor", a.get("gl_vendor", "")),
            ("GL renderer", a.get("gl_renderer", "")),
            ("GL version", a.get("gl_version", "")),
            ("compiler", a.get("compiler", "")),
            ("commit", a.get("git_commit", "")),
            ("springbench", a.get("springbench_version", "")),
            ("scenario", a.get("scenario_name", "")),
            ("timers", timers(runs)),
            ("precision", per_label("precision")),
            ("render path", per_label("render_path")),
            ("unavailable backends", "<br>".join(md_escape(x) for x in str(a.get("unavailable_backends")).splitlines())
             or "none" if "unavailable_backends" in a else ""),
        ]
        extra = [(k, v) for k, v in sorted(sweep.own_attrs.items()) if k not in KNOWN_SWEEP_ATTRS]
        text = f"### {sweep.name[0].upper() + sweep.name[1:]}\n\n| | |\n|---|---|\n"
        for k, v in rows + [(f"`{k}`", v) for k, v in extra]:
            shown = "not recorded" if v in (None, "") else (v if k in ("file", "unavailable backends") else md_escape(v))
            text += f"| {k} | {shown} |\n"
        text += f"\nThe command that made this sweep:\n\n```\n{a.get('command_line', '(not recorded)')}\n```\n"
        out.append(text)
    return "\n".join(out)


# ---------------------------------------------------------------------------------------------
# The CPU (issue 14): what the CPU rows ran on, their bandwidth against the host's triad, and
# cpu_omp's thread scaling from files made one per thread count.


def is_cpu_label(label):
    return base_of(label).startswith("cpu_")


def cpu_setup_text(data, labels):
    """Markdown lines under a table: for each CPU backend of the table, the CPU's model and cores and
    the threads and SIMD width its runs used (from the run and sweep attributes)."""
    lines = []
    for label in labels:
        if not is_cpu_label(label):
            continue
        groups = {}
        for run in data.runs_of(label, TABLE_INTEGRATOR):
            sweep = run.sweep.attrs if run.sweep is not None else {}
            lanes = run.attrs.get("cpu_simd_lanes")
            simd = run.attrs.get("cpu_simd")
            simd_text = (f"{simd}, {lanes} float lane{'' if str(lanes) == '1' else 's'}" if simd and lanes
                         else simd or "SIMD not recorded")
            key = (str(sweep.get("cpu_model") or "CPU not recorded"), str(sweep.get("cpu_cores") or "?"),
                   str(run.attrs.get("threads") or "?"), simd_text)
            groups.setdefault(key, []).append(run.n)
        for (model, cores, threads, simd_text), grids in groups.items():
            at = ", ".join(grid_name(n) for n in sorted(grids))
            lines.append(f"- {label}: {md_escape(model)} ({cores} cores); {threads} thread{'' if threads == '1' else 's'}; "
                         f"SIMD {md_escape(simd_text)} ({at})")
    if not lines:
        return ""
    return "The CPU rows ran on (`cpu_model`, `cpu_cores`, the runs' `threads` and `cpu_simd`):\n\n" + "\n".join(lines) + "\n"


def host_triad(run):
    """(triad GB/s with one thread per CPU, its thread count, one thread's triad GB/s, the sweep) for a
    run: its own sweep's, else another sweep of the same file on the same host."""
    sweep = run.sweep
    if sweep is None:
        return None, None, None, None
    candidates = [sweep] + [s for s in sorted(run.source.sweeps.values(), key=lambda s: s.index)
                            if s is not sweep and s.get("host") == sweep.get("host")]
    for s in candidates:
        v = number(s.own_attrs.get("host_triad_gbs"))
        if v is not None:
            return v, s.own_attrs.get("host_triad_threads"), number(s.own_attrs.get("host_triad_one_thread_gbs")), s
    return None, None, None, None


def cpu_bandwidth_table(data):
    t = Table(["backend", "N", "status", "threads", "SIMD", "median sim ms", "MB per frame", "achieved GB/s",
               "host triad GB/s (threads)", "share of triad", "one thread's triad GB/s", "share of one thread's"],
              ["backend", "grid", "status", "threads", "cpu_simd", "median_sim_ms", "bytes_per_frame",
               "achieved_gbs", "host_triad_gbs", "host_triad_threads", "share", "host_triad_one_thread_gbs",
               "share_one_thread", "triad_sweep"])
    for label in [l for l in data.labels if is_cpu_label(l)]:
        for run in data.runs_of(label, TABLE_INTEGRATOR):
            gbs = number(run.attrs.get("achieved_gbs")) if run.ok else None
            sim = run.stats["sim"][0] if run.ok and "sim" in run.stats else None
            bpf = number(run.attrs.get("bytes_per_frame"))
            triad, triad_threads, one, source = host_triad(run)
            share, share_one = ratio(gbs, triad), ratio(gbs, one)
            status = "ok" if run.ok else run.state_text()
            where = f" ({source.name})" if source is not None and source is not run.sweep else ""
            triad_md = "not recorded" if triad is None else f"{fmt_ms(triad)} ({triad_threads}){where}"
            t.add([label, grid_name(run.n), md_escape(status), md_escape(run.attrs.get("threads", "")),
                   md_escape(run.attrs.get("cpu_simd", "")), fmt_ms(sim), "" if bpf is None else f"{bpf / 1e6:.4g}",
                   fmt_ms(gbs), triad_md, fmt_pct(share), fmt_ms(one), fmt_pct(share_one)],
                  [label, str(run.n), status, run.attrs.get("threads", ""), run.attrs.get("cpu_simd", ""),
                   csv_num(sim), csv_num(bpf), csv_num(gbs), csv_num(triad), triad_threads or "", csv_num(share),
                   csv_num(one), csv_num(share_one), source.name if source is not None else ""])
    return t if t.md_rows else None


def load_scaling(paths):
    """cpu_omp's runs in thread-scaling files (one sweep file per thread count, each read and checked
    as the inputs are): (integrator, N) -> {threads: run}."""
    out = {}
    for path in paths:
        for (label, integrator, n), run in sorted(load([path]).runs.items()):
            if label != "cpu_omp":
                continue
            threads = number(run.attrs.get("threads"))
            if threads is None:
                raise ReportError(f"{path}: {run.path} has no threads attribute")
            runs = out.setdefault((integrator, n), {})
            if int(threads) in runs:
                raise ReportError(f"{run.path} at {int(threads)} threads is in both {runs[int(threads)].source.path} "
                                  f"and {path}: one run per thread count")
            runs[int(threads)] = run
    return out


def scaling_table(scaling):
    """One row per cpu_omp run of the scaling files: time, node updates per second, speed-up over one
    thread and parallel efficiency (speed-up / threads), achieved GB/s and its share of the host's triad."""
    t = Table(["N", "integrator", "threads", "SIMD", "median sim ms (p10-p90)", "M node updates/s",
               "speed-up over 1 thread", "parallel efficiency", "achieved GB/s", "share of host triad", "pinned by"],
              ["grid", "integrator", "threads", "cpu_simd", "status", "median_sim_ms", "p10_sim_ms", "p90_sim_ms",
               "node_updates_per_s", "speedup", "efficiency", "achieved_gbs", "host_triad_gbs", "share", "input"])
    summary = []
    for (integrator, n) in sorted(scaling, key=lambda k: (k[1], integrator_key(k[0]))):
        runs = scaling[(integrator, n)]
        one = runs.get(1)
        t1 = one.stats["sim"][0] if one is not None and one.ok else None
        last = None
        for threads in sorted(runs):
            run = runs[threads]
            simd = run.attrs.get("cpu_simd", "")
            if not run.ok:
                t.add([grid_name(n), integrator, str(threads), md_escape(simd), md_escape(run.state_text()), "", "", "",
                       "", "", ""],
                      [str(n), integrator, str(threads), simd, run.state_text(), "", "", "", "", "", "", "", "", "",
                       run.source.path])
                continue
            med, p10, p90 = run.stats["sim"]
            substeps = number(run.attrs.get("substeps")) or 1
            rate = n * n * substeps / (med * 1e-3) if med > 0 else None
            speedup = ratio(t1, med)
            efficiency = None if speedup is None else speedup / threads
            gbs = number(run.attrs.get("achieved_gbs"))
            triad, _, _, _ = host_triad(run)
            share = ratio(gbs, triad)
            pinning = str(run.attrs.get("cpu_pinning", ""))
            pinned = ("springbench" if pinning.startswith("pinned by springbench") else
                      "OpenMP binding" if pinning.startswith("bound by OpenMP") else
                      "no" if pinning.startswith("not pinned") else "not recorded" if not pinning else "see cpu_pinning")
            t.add([grid_name(n), integrator, str(threads), md_escape(simd),
                   f"{fmt_ms(med)} ({fmt_ms(p10)}-{fmt_ms(p90)})", "" if rate is None else f"{rate / 1e6:.4g}",
                   fmt_ratio(speedup), fmt_pct(efficiency), fmt_ms(gbs), fmt_pct(share),
                   pinned],
                  [str(n), integrator, str(threads), simd, "ok", csv_num(med), csv_num(p10), csv_num(p90), csv_num(rate),
                   csv_num(speedup), csv_num(efficiency), csv_num(gbs), csv_num(triad), csv_num(share),
                   run.source.path])
            if efficiency is not None:
                last = (threads, speedup, efficiency)
        if last is not None and last[0] > 1:
            summary.append(f"- {grid_name(n)}, {integrator}: {fmt_ratio(last[1])}x on {last[0]} threads, "
                           f"parallel efficiency {fmt_pct(last[2])}")
        elif t1 is None:
            summary.append(f"- {grid_name(n)}, {integrator}: no one-thread run, so no speed-up")
    return t, summary


# ---------------------------------------------------------------------------------------------
# Main


MANIFEST = ".report_files"


def remove_previous_outputs(out_dir, keep):
    """Removes what an earlier report wrote into out_dir (listed in its manifest), never an input."""
    manifest = os.path.join(out_dir, MANIFEST)
    if not os.path.isfile(manifest):
        return
    keep = {os.path.realpath(k) for k in keep}
    with open(manifest) as f:
        for line in f:
            rel = line.strip()
            if not rel or os.path.isabs(rel) or ".." in rel.split("/"):
                continue
            p = os.path.join(out_dir, rel)
            if os.path.isfile(p) and os.path.realpath(p) not in keep:
                os.remove(p)


def parse_args(argv):
    p = argparse.ArgumentParser(
        prog="report.py",
        description="Write REPORT.md (Tables 1-3 beside the paper's numbers, bandwidth, plots, snapshots, the "
                    "environment, a reading of the measurements) and CSV copies of its tables from springbench "
                    "sweep files. Run it with /usr/bin/python3, Debian's interpreter with numpy, h5py and "
                    "matplotlib (python3-numpy, python3-h5py, python3-matplotlib); another python3 on the PATH "
                    "may lack them.",
        epilog="example: /usr/bin/python3 scripts/report.py results/run/sweep.h5 --out results/run")
    p.add_argument("inputs", nargs="+", metavar="SWEEP.h5",
                   help="sweep files; several are merged (the same run in two files is an error)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder, e.g. results/<name>")
    p.add_argument("--notes", metavar="FILE.md",
                   help='profiling findings, copied verbatim into the "Notes from profiling" section')
    p.add_argument("--section", action="append", default=[], metavar="FILE.md",
                   help="a generated section copied verbatim under \"Agreement, accuracy and stability\": "
                        "springbench study's <kind>.md, plot_agreement.py's agreement.md (repeatable)")
    p.add_argument("--scaling", action="append", default=[], metavar="FILE.h5",
                   help="a sweep of cpu_omp at one thread count (springbench run --threads T), for the thread-scaling "
                        "table; one file per thread count (repeatable). Read apart from the inputs")
    p.add_argument("--title", help="report title (default: the output folder's name)")
    p.add_argument("--paper", default=DEFAULT_PAPER_CSV, metavar="CSV",
                   help="the paper's tables (default: scripts/paper_tables.csv)")
    return p.parse_args(argv)


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    try:
        write_report(args, sys.argv[1:] if argv is None else argv)
    except ReportError as e:
        print(f"report.py: error: {e}", file=sys.stderr)
        return 1
    return 0


def write_report(args, argv):
    notes_text = None
    if args.notes:
        if not os.path.isfile(args.notes):
            raise ReportError(f"--notes {args.notes}: no such file")
        with open(args.notes, encoding="utf-8") as f:
            notes_text = f.read()
    paper = load_paper(args.paper)
    data = load(args.inputs)
    out = args.out
    os.makedirs(out, exist_ok=True)
    sections = []
    for path in args.section:
        if not os.path.isfile(path):
            raise ReportError(f"--section {path}: no such file")
        with open(path, encoding="utf-8") as f:
            sections.append((path, f.read()))
    for path in args.scaling:
        if not os.path.isfile(path):
            raise ReportError(f"--scaling {path}: no such file")
    scaling = load_scaling(args.scaling)
    remove_previous_outputs(out, args.inputs + ([args.notes] if args.notes else []) + list(args.section) +
                            list(args.scaling))
    written = []
    title = args.title or os.path.basename(os.path.normpath(out))

    def save(table, name):
        table.write_csv(os.path.join(out, name))
        written.append(name)
        return f"CSV: [{name}]({name})\n"

    md = [f"# springbench report: {md_escape(title)}\n"]
    md.append("Made by `scripts/report.py` from these sweep files:\n")
    for s in data.sources:
        md.append(f"- `{s.path}`: {s.run_count} runs, {len(s.sweeps)} sweep(s), {s.size} bytes, sha256 `{s.sha256}`")
    cmd = " ".join(a if re.fullmatch(r"[\w@%+=:,./-]+", a) else "'" + a.replace("'", "'\\''") + "'" for a in argv)
    md.append(f"\nThe report's command: `/usr/bin/python3 scripts/report.py {cmd}`\n")
    md.append("How to read a cell: **our median ms per frame (p10-p90)** over the measured frames of the run "
              "(warm-up frames dropped), recomputed from its `frame_ms` dataset (= `sim_ms` + `render_ms`) and "
              "checked against the statistics stored in the run; beside it the paper's number (PAPER.md Tables 1-3, "
              "from `scripts/paper_tables.csv`) and ours/paper. A run that diverged or failed shows that instead of a "
              "time; \"not run\": the backend ran here but not this case; \"not available here\": no run of the "
              "backend in the input (the note says why, from the sweep's `unavailable_backends`). Speedups x/y are "
              "x's median over y's. Tables 1 and 2 use explicit Euler, as the paper did.\n")

    t1 = table1(data, paper)
    md.append("## Table 1: unoptimised CPU (a) vs OpenMP CPU (b)\n")
    md.append(t1.markdown())
    md.append(cpu_setup_text(data, [l for _, l in TABLE1]))
    md.append(save(t1, "table1.csv"))

    t2 = table2(data, paper)
    extra = " and (e) gl_compute, the GLSL compute-shader backend (not in the paper)" if data.has_label(
        TABLE2_EXTRA[1]) else ""
    md.append(f"## Table 2: OpenMP CPU (a), naive CUDA (b), shared-memory CUDA (c), transform feedback (d){extra}\n")
    md.append(t2.markdown())
    md.append(cpu_setup_text(data, [l for _, l in TABLE2]))
    pt, verbatim = passthrough_values(data)
    if pt:
        md.append("The pass-through column is the measured cost of a transform-feedback pass that only copies the "
                  "state: " + "; ".join(f"{grid_name(n)} from {md_escape(w)}" for n, (_, w) in sorted(pt.items())) + ".\n")
    if verbatim:
        md.append("Pass-through attributes recorded in the sweeps: " + "; ".join(
            f"`{k}` = {md_escape(v)} ({s.name})" for s, k, v in verbatim) + "\n")
    md.append(save(t2, "table2.csv"))

    bt = bandwidth_table(data)
    md.append("### Achieved bandwidth of the GPU rows (explicit Euler)\n")
    md.append("Achieved GB/s = the bytes a frame must move (`bytes_per_frame`) over the median simulation time; the "
              "share is that over the card's device-to-device copy bandwidth measured in the same sweep "
              "(`cuda_copy_bandwidth_gbs`, bytes read + written).\n")
    md.append(bt.markdown())
    md.append(save(bt, "table2_bandwidth.csv"))

    cbt = cpu_bandwidth_table(data)
    if cbt is not None:
        md.append("### Achieved bandwidth of the CPU rows (explicit Euler)\n")
        md.append("Achieved GB/s = the bytes a frame must move (`bytes_per_frame`, the backend's own layout) over the "
                  "median simulation time; the shares are that over the host's STREAM triad measured in the same "
                  "sweep (`host_triad_gbs` with one pinned thread per CPU, and `host_triad_one_thread_gbs`).\n")
        md.append(cbt.markdown())
        md.append(save(cbt, "cpu_bandwidth.csv"))

    md.append("## Thread scaling of cpu_omp\n")
    if args.scaling:
        st, summary = scaling_table(scaling)
        md.append("From " + ", ".join(f"`{p}`" for p in args.scaling) + " (one sweep per thread count, rendering as "
                  "recorded in each run): median simulation ms per frame over the measured frames, speed-up = the "
                  "one-thread median over this one, parallel efficiency = speed-up / threads.\n")
        md.append(st.markdown())
        if summary:
            md.append("At the most threads measured:\n\n" + "\n".join(summary) + "\n")
        md.append(save(st, "thread_scaling.csv"))
    else:
        md.append("_No thread-scaling files were given (`--scaling FILE.h5`, one `springbench run --threads T` sweep "
                  "per thread count; `scripts/device_session.sh cpu` makes them)._\n")

    md.append(roofline_section(data, save))

    md.append("## Table 3: the integrators\n")
    md.append("The paper timed the five integrators on transform feedback only, so the paper's numbers stand beside "
              "gl_tf's; the other backends' tables have ours alone. Columns marked (approximation) are the one-pass "
              "variants that hold the neighbours at the start-of-step state (README, \"The model\"); the paper has no "
              "numbers for them.\n")
    t3_labels = ["gl_tf"] + [l for l in data.labels if l not in ("gl_tf", PASSTHROUGH_LABEL)]
    for label in t3_labels:
        t3 = table3(data, paper, label)
        md.append(f"### Table 3, {label}\n")
        md.append(t3.markdown())
        md.append(save(t3, f"table3_{label}.csv"))

    rp = render_path_table(data)
    md.append("## Render paths of the CUDA backends: interop, external, readback\n")
    if rp is None:
        md.append("No `+external` or `+readback` runs in the input (`springbench run --render-path external|readback`).\n")
    else:
        md.append("interop maps, copies into and unmaps the renderer's buffer every frame; external shares it once "
                  "(external memory, ordered by external semaphores); readback copies to the host and uploads. "
                  "Median ms per frame (p10-p90), and the ratio of each path's median to interop's.\n")
        md.append(rp.markdown())
        md.append(save(rp, "render_paths.csv"))

    md.append(renderers_section(data, save))

    md.append("## Plots\n")
    plots = [("plot_backends.png", "ms per frame against grid size, per backend, ours and the paper's",
              lambda p: plot_backends(data, paper, p)),
             ("plot_integrators.png", "the integrators, per backend", lambda p: plot_integrators(data, paper, p)),
             ("plot_sim_render.png", "the split between simulation and rendering", lambda p: plot_sim_render(data, p)),
             ("plot_render_paths.png", "interop, external and readback, CUDA backends",
              lambda p: plot_render_paths(data, p))]
    for name, caption, fn in plots:
        if fn(os.path.join(out, name)):
            written.append(name)
            md.append(f"![{caption}]({name})\n")
        else:
            md.append(f"({caption}: nothing to plot in this input)\n")

    md.append("## Snapshots of the final frame\n")
    md.append(snapshots(data, out, written))

    md.append("## Reading\n")
    md.append("Generated from the measurements above only: statements of what the numbers show, no explanation of "
              "causes (those belong in the notes from profiling below).\n")
    md.append(reading(data, paper))

    md.append("## Agreement, accuracy and stability\n")
    if sections:
        for path, text in sections:
            md.append(f"From `{path}` (generated by springbench):\n")
            md.append(text.rstrip() + "\n")
    else:
        md.append("_No agreement or study results were given (`--section FILE.md`; README, \"Agreement between "
                  "backends\")._\n")

    md.append("## Notes from profiling\n")
    if notes_text is not None:
        md.append(f"From `{args.notes}`:\n")
        md.append(notes_text.rstrip() + "\n")
    else:
        md.append("_No notes file was given (`--notes FILE.md`): this is the place for findings from a profiler. "
                  "Nothing here is generated._\n")

    md.append("## Environment\n")
    md.append(environment(data))

    rt = runs_table(data)
    md.append("## Every run\n")
    md.append(rt.markdown())
    md.append(save(rt, "runs.csv"))

    with open(os.path.join(out, "REPORT.md"), "w", encoding="utf-8") as f:
        f.write("\n".join(md))
    written.append("REPORT.md")
    with open(os.path.join(out, MANIFEST), "w") as f:
        f.write("\n".join(written) + "\n")
    print(f"report.py: wrote {os.path.join(out, 'REPORT.md')} ({len(data.runs)} runs from {len(data.sources)} file(s))")


if __name__ == "__main__":
    sys.exit(main())
