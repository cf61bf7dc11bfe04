"""Reading the sweep files (and the paper's CSV): every run with its attributes and per-frame
times, its statistics recomputed and checked against the stored ones, and a damaged file
reported as one line."""

import csv
import hashlib
import math
import os
import re
import sys

import numpy as np
import h5py

import safe_io
from .common import ReportError, base_of, integrator_key, label_key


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


# The problems of a file that disagrees with itself that its one-line message names.
PROBLEMS_SHOWN = 5

# What h5py raises for a file that is damaged inside (a truncated or overwritten part).
DAMAGED = (OSError, RuntimeError, KeyError, ValueError)


def first_line(e):
    text = str(e.args[0] if isinstance(e, KeyError) and e.args else e).strip()  # KeyError's str() quotes it
    return text.splitlines()[0] if text else type(e).__name__


def card_of(attrs):
    """(card, driver) of a sweep's machine, from its provenance: the GPU that nvidia-smi named
    ("name, driver" per card), else the CPU of a machine without one."""
    gpu = str(attrs.get("gpu") or "").strip()
    names, drivers = [], []
    if gpu and not gpu.startswith("none found"):
        for line in gpu.splitlines():
            name, _, driver = line.rpartition(",")
            name, driver = (name, driver) if name else (driver, "")
            if name.strip() not in names:
                names.append(name.strip())
            if driver.strip() and driver.strip() not in drivers:
                drivers.append(driver.strip())
    if not names:
        return (f"no GPU: {attrs.get('cpu_model') or 'unknown CPU'}", "")
    return (" + ".join(names), ", ".join(drivers))


def load(paths):
    problems = []
    sources, runs, where = [], {}, {}
    by_card = {}  # (card, driver) -> {(label, integrator, n): run}, in the order first met
    multiple = len(paths) > 1
    for position, path in enumerate(paths, 1):
        try:
            safe_io.check_input(path)
        except safe_io.ScriptError as e:
            raise ReportError(str(e))
        try:
            source = Source(path, position, multiple)
        except OSError as e:
            raise ReportError(f"{path}: cannot read: {safe_io.reason(e)}")
        sources.append(source)
        try:
            f = h5py.File(path, "r")
        except OSError as e:
            raise ReportError(f"{path}: not a readable HDF5 file ({first_line(e)})")
        try:
            with f:
                for run in read_runs(f, source, problems):
                    # The same run may come from two machines (cards), never twice from one.
                    card = card_of(run.sweep.attrs if run.sweep is not None else source.root_attrs)
                    key = (run.label, run.integrator, run.n)
                    if (card, key) in where:
                        raise ReportError(f"run {run.path} is in both {where[(card, key)]} and {path}: "
                                          "each run may come from one input file only")
                    by_card.setdefault(card, {})[key] = run
                    where[(card, key)] = path
                    source.run_count += 1
                    check_run(run, problems)
        except DAMAGED as e:
            raise ReportError(f"{path}: damaged, cannot read {source.reading} ({first_line(e)})")
    if problems:
        shown = problems[:PROBLEMS_SHOWN]
        more = f" (and {len(problems) - len(shown)} more)" if len(problems) > len(shown) else ""
        raise ReportError("the files do not agree with themselves: " + "; ".join(shown) + more)
    if len(by_card) > 1:
        return Data(sources, {}, cards=by_card)
    return Data(sources, next(iter(by_card.values()), {}))


def read_runs(f, source, problems):
    """Reads one sweep file's provenance into `source` and yields each run. Everything a report
    needs is read here, so that a damaged file stops the report before it writes anything;
    source.reading says where it is."""
    path = source.path
    source.reading = "/"
    source.root_attrs = read_attrs(f)
    if "schema_version" not in source.root_attrs:  # what springbench merge checks: every sweep file has it
        raise ReportError(f"{path}: not a springbench sweep file (no schema_version attribute)")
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
                for metric in Run.METRICS + ("diagnostics",):
                    if f"{metric}_ms" in names and isinstance(g[f"{metric}_ms"], h5py.Dataset):
                        data[metric] = np.asarray(g[f"{metric}_ms"][()], dtype=np.float64).reshape(-1)
                sweep = source.sweeps.get(attrs.get("sweep"))
                yield Run(source, label, integrator, n, attrs, data, sweep)


class Data:
    """The runs of the inputs. From one machine, `runs` holds them all and `cards` is None; from
    several, `cards` holds one Data per machine ((card, driver) -> Data, in the order the inputs
    name them), each with that machine's runs and sweeps, and `runs` is empty."""

    def __init__(self, sources, runs, cards=None, sweeps=None):
        self.sources = sources
        self.runs = runs
        self.labels = sorted({k[0] for k in runs}, key=label_key)
        self.sweeps = sweeps if sweeps is not None else [s for src in sources for _, s in sorted(src.sweeps.items())]
        self.cards = None
        if cards:
            every = self.sweeps
            self.cards = {}
            for card, card_runs in cards.items():
                own = [s for s in every if card_of(s.attrs) == card]
                used = {id(r.source) for r in card_runs.values()}
                self.cards[card] = Data([src for src in sources if id(src) in used], card_runs, sweeps=own)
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


def load_scaling(paths):
    """cpu_omp's runs, and its variants' (cpu_omp+streaming), in thread-scaling files (one sweep file per
    thread count, each read and checked as the inputs are): (integrator, N) -> {(threads, label): run}."""
    out = {}
    for path in paths:
        for (label, integrator, n), run in sorted(load([path]).runs.items()):
            if label != "cpu_omp" and not label.startswith("cpu_omp+"):
                continue
            threads = number(run.attrs.get("threads"))
            if threads is None:
                raise ReportError(f"{path}: {run.path} has no threads attribute")
            runs = out.setdefault((integrator, n), {})
            key = (int(threads), label)
            if key in runs:
                raise ReportError(f"{run.path} at {int(threads)} threads is in both {runs[key].source.path} "
                                  f"and {path}: one run per thread count")
            runs[key] = run
    return out
