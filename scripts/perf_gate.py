#!/usr/bin/python3
"""perf_gate.py: the perf-regression gate for Google Benchmark JSON files (springbench_microbench).

    scripts/perf_gate.py [options] BASELINE.json NEW.json
    scripts/perf_gate.py merge OUT.json IN.json [IN.json ...]

Compares NEW against BASELINE benchmark by benchmark, matched by run_name, from the
per-repetition entries (run_type "iteration"; aggregates such as _mean/_median are ignored, and
so are cpu_time and every counter): each benchmark needs at least 9 repetitions in each file
(--min-repetitions). A repetition's value is its real_time (with UseManualTime, the time the
benchmark itself measured: the GPU timer for GPU backends), in the file's time_unit (ns, us, ms
or s), converted to seconds.

A benchmark is a REGRESSION when both
  - its median is slower than the baseline's median by more than --threshold (default 10%), and
  - a one-sided Mann-Whitney U-test says NEW's repetitions are stochastically greater (slower)
    than BASELINE's at --alpha (default 0.05); --alternative two-sided uses the two-sided test.
An IMPROVEMENT is the mirror image (faster by more than the threshold, significantly). Both are
listed; only regressions fail. Benchmarks only in NEW (added), only in BASELINE (missing), or
that reported an error (error_occurred, or a label ending in "diverged": a grid that blew up,
as files from before springbench_microbench failed such a benchmark marked it) in either file
are listed and never fail, unless
--fail-on-missing is given (for a CI job that must run every benchmark of its baseline; it also
fails when no benchmark could be compared at all).

The U-test: U counts the (new, baseline) pairs where the new repetition is slower (ties count a
half). Without ties and with at most 2500 pairs, p comes from the exact null distribution of U;
otherwise from the normal approximation with the tie correction of the variance and a continuity
correction of 0.5 (what scipy.stats.mannwhitneyu does by default with method="auto" for samples
of 8 or more; for smaller samples without ties both are exact).

`merge` joins several runs of the same program into one file (the first file's context, every
per-repetition entry, repetition_index renumbered; aggregates dropped): repetitions made in
several calls (a GPU machine's time limit per call) or interleaved with a baseline's.

Exit status: 0 no regression; 1 at least one regression (one line each on stdout, starting
"REGRESSION"); 2 an unreadable or malformed file (or not a regular file: a folder, a FIFO), too
few repetitions, a bad option, or an output that cannot be written (a full disk; merge writes
OUT.json whole or not at all): one line on stderr.
"""

import argparse
import json
import math
import os
import sys

import safe_io

safe_io.require("perf_gate", "numpy")
import numpy as np  # noqa: E402

EXIT_OK = 0
EXIT_REGRESSION = 1
EXIT_INPUT = 2

UNIT_SECONDS = {"ns": 1e-9, "us": 1e-6, "ms": 1e-3, "s": 1.0}

# The exact distribution is used without ties up to this many (new, baseline) pairs.
EXACT_MAX_PAIRS = 2500


class InputError(Exception):
    """A file the gate cannot use; str() is the one-line message."""


# ---------------------------------------------------------------------------------------------
# The Mann-Whitney U-test.


def rankdata(values):
    """Ranks 1..n of `values`, ties given the mean of the ranks they span."""
    a = np.asarray(values, dtype=float)
    order = np.argsort(a, kind="mergesort")
    s = a[order]
    ranks = np.empty(len(a), dtype=float)
    i = 0
    n = len(a)
    while i < n:
        j = i
        while j + 1 < n and s[j + 1] == s[i]:
            j += 1
        ranks[order[i:j + 1]] = 0.5 * (i + j) + 1.0
        i = j + 1
    return ranks


def exact_u_distribution(m, n):
    """P(U = u), u = 0..m*n, for U of a sample of m against one of n under H0 (no ties).

    The recurrence on the largest of the m + n values: it belongs to the first sample with
    probability m / (m + n), and then exceeds all n of the second (U gains n), or to the second
    (U gains nothing): p(m, n, u) = m/(m+n) p(m-1, n, u-n) + n/(m+n) p(m, n-1, u).
    """
    # table[j] holds the distribution for (i, j) while i grows row by row.
    prev = [np.ones(1) for _ in range(n + 1)]  # i = 0: U = 0 surely
    for i in range(1, m + 1):
        cur = [np.ones(1)]  # j = 0: U = 0 surely
        for j in range(1, n + 1):
            d = np.zeros(i * j + 1)
            a = prev[j]              # (i-1, j): the largest is from the first sample, U += j
            d[j:j + len(a)] += a * (i / (i + j))
            b = cur[j - 1]           # (i, j-1): the largest is from the second sample
            d[:len(b)] += b * (j / (i + j))
            cur.append(d)
        prev = cur
    return prev[n]


def normal_sf(z):
    return 0.5 * math.erfc(z / math.sqrt(2.0))


def mann_whitney_u(x, y, alternative="greater", method="auto"):
    """Mann-Whitney U-test of sample x against sample y.

    alternative "greater": H1 is that x is stochastically greater than y (x slower, for times);
    "less": the opposite; "two-sided": either. method "auto": exact without ties for at most
    EXACT_MAX_PAIRS pairs, else normal; "exact" (no ties allowed) or "normal" to force one.
    Returns (U, p, method) where U is x's statistic: the number of pairs (x_i, y_j) with
    x_i > y_j, plus half the number of tied pairs.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    m, n = len(x), len(y)
    if m == 0 or n == 0:
        raise ValueError("both samples must be non-empty")
    if alternative not in ("greater", "less", "two-sided"):
        raise ValueError("alternative must be greater, less or two-sided")
    if method not in ("auto", "exact", "normal"):
        raise ValueError("method must be auto, exact or normal")
    both = np.concatenate([x, y])
    ranks = rankdata(both)
    u = float(ranks[:m].sum() - m * (m + 1) / 2.0)
    _, counts = np.unique(both, return_counts=True)
    ties = bool((counts > 1).any())

    if method == "exact" and ties:
        raise ValueError("the exact distribution here assumes no ties")
    if method == "exact" or (method == "auto" and not ties and m * n <= EXACT_MAX_PAIRS):
        dist = exact_u_distribution(m, n)
        k = int(round(u))
        p_ge = float(dist[k:].sum())      # P(U >= u)
        p_le = float(dist[:k + 1].sum())  # P(U <= u)
        if alternative == "greater":
            p = p_ge
        elif alternative == "less":
            p = p_le
        else:
            p = 2.0 * min(p_ge, p_le)
        return u, min(max(p, 0.0), 1.0), "exact"

    total = m + n
    mu = m * n / 2.0
    tie_term = float((counts.astype(float) ** 3 - counts).sum()) / (total * (total - 1))
    var = m * n / 12.0 * ((total + 1) - tie_term)
    if var <= 0:  # every value equal: no evidence either way
        return u, 1.0, "normal"
    sigma = math.sqrt(var)
    if alternative == "greater":
        p = normal_sf((u - mu - 0.5) / sigma)
    elif alternative == "less":
        p = normal_sf((mu - u - 0.5) / sigma)
    else:
        p = 2.0 * normal_sf((abs(u - mu) - 0.5) / sigma)
    return u, min(max(p, 0.0), 1.0), "normal"


# ---------------------------------------------------------------------------------------------
# Reading Google Benchmark JSON.


def read_json(path):
    try:
        safe_io.check_input(path)
    except safe_io.ScriptError as e:
        raise InputError(str(e))
    try:
        with open(path, "r", encoding="utf-8") as f:
            text = f.read()
    except OSError as e:
        raise InputError(f"{path}: cannot read: {e.strerror or e}")
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a Google Benchmark JSON file (not UTF-8 text)")
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as e:
        raise InputError(f"{path}: not valid JSON (line {e.lineno}, column {e.colno}: {e.msg})")
    except RecursionError:
        raise InputError(f"{path}: not valid JSON (nested too deeply to be a benchmark file)")
    if not isinstance(doc, dict) or not isinstance(doc.get("benchmarks"), list):
        raise InputError(f"{path}: not a Google Benchmark JSON file (no \"benchmarks\" list)")
    return doc


def is_number(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


class Run:
    """One file's benchmarks: run_name -> repetition times in seconds, and those that errored."""

    def __init__(self, path):
        self.path = path
        self.times = {}    # run_name -> list of seconds, in file order
        self.errors = {}   # run_name -> error message
        self.order = []    # run_names in file order
        self.aggregate_only = set()
        self.context = {}


def load_run(path):
    doc = read_json(path)
    run = Run(path)
    if isinstance(doc.get("context"), dict):
        run.context = doc["context"]
    aggregates = set()
    for i, b in enumerate(doc["benchmarks"]):
        if not isinstance(b, dict) or not isinstance(b.get("name"), str):
            raise InputError(f"{path}: benchmarks[{i}] is not a benchmark entry (an object with a \"name\")")
        name = b.get("run_name", b["name"])
        if not isinstance(name, str):
            raise InputError(f"{path}: benchmarks[{i}] ({b['name']}): run_name is not a string")
        run_type = b.get("run_type", "aggregate" if "aggregate_name" in b else "iteration")
        if run_type == "aggregate":
            aggregates.add(name)
            continue
        if run_type != "iteration":
            raise InputError(f"{path}: benchmark {b['name']}: unknown run_type {run_type!r}")
        if name not in run.times and name not in run.errors:
            run.order.append(name)
        if b.get("error_occurred"):
            run.errors[name] = str(b.get("error_message", "error"))
            continue
        # Files made before springbench_microbench failed a diverged grid labelled it instead:
        # the times of a grid that blew up are not timings of the scenario.
        if str(b.get("label", "")).split()[-1:] == ["diverged"]:
            run.errors[name] = "labelled diverged: it timed a grid that had blown up"
            continue
        unit = b.get("time_unit", "ns")
        if unit not in UNIT_SECONDS:
            raise InputError(f"{path}: benchmark {b['name']}: unknown time_unit {unit!r} (ns, us, ms or s)")
        t = b.get("real_time")
        if not is_number(t) or t < 0:
            raise InputError(f"{path}: benchmark {b['name']}: real_time {t!r} is not a non-negative number")
        run.times.setdefault(name, []).append(float(t) * UNIT_SECONDS[unit])
    run.aggregate_only = aggregates - set(run.times) - set(run.errors)
    # A benchmark that errored in one repetition is treated as errored.
    for name in run.errors:
        run.times.pop(name, None)
    return run


def check_repetitions(run, min_reps):
    if run.aggregate_only:
        name = sorted(run.aggregate_only)[0]
        raise InputError(f"{run.path}: {name} has only aggregate entries (made with "
                         f"--benchmark_report_aggregates_only?): the gate needs every repetition")
    few = [(name, len(t)) for name, t in run.times.items() if len(t) < min_reps]
    if few:
        name, k = few[0]
        more = f" (and {len(few) - 1} more benchmark(s))" if len(few) > 1 else ""
        raise InputError(f"{run.path}: {name} has {k} repetition(s){more}; the gate needs at least "
                         f"{min_reps} per benchmark: run with --benchmark_repetitions={max(min_reps, 9)} or more")
    if not run.times and not run.errors:
        raise InputError(f"{run.path}: holds no benchmark")


# ---------------------------------------------------------------------------------------------
# The comparison.


def format_seconds(s):
    for unit, scale in (("s", 1.0), ("ms", 1e-3), ("us", 1e-6)):
        if s >= scale:
            return f"{s / scale:.4g} {unit}"
    return f"{s / 1e-9:.4g} ns"


class Row:
    def __init__(self, name, old, new, threshold, alpha, alternative):
        self.name = name
        self.n_old, self.n_new = len(old), len(new)
        self.old = float(np.median(old))
        self.new = float(np.median(new))
        self.change = (self.new - self.old) / self.old if self.old > 0 else (math.inf if self.new > 0 else 0.0)
        if alternative == "two-sided":
            _, p, self.method = mann_whitney_u(new, old, "two-sided")
            self.p_slower = self.p_faster = p
        else:
            _, self.p_slower, self.method = mann_whitney_u(new, old, "greater")
            _, self.p_faster, _ = mann_whitney_u(new, old, "less")
        self.regression = self.change > threshold and self.p_slower < alpha
        self.improvement = self.change < -threshold and self.p_faster < alpha
        self.p = self.p_slower if self.change >= 0 else self.p_faster

    def verdict(self):
        if self.regression:
            return "REGRESSION"
        if self.improvement:
            return "improvement"
        return "ok"

    def line(self):
        return (f"{self.name}: old {format_seconds(self.old)}, new {format_seconds(self.new)}, "
                f"{self.change * 100:+.1f}%, p = {self.p:.3g}")


def compare(base, new, threshold, alpha, alternative):
    rows = []
    for name in base.order:
        if name in base.times and name in new.times:
            rows.append(Row(name, base.times[name], new.times[name], threshold, alpha, alternative))
    added = [n for n in new.order if n in new.times and n not in base.times and n not in base.errors]
    missing = [n for n in base.order if n in base.times and n not in new.times and n not in new.errors]
    errored = [(n, "baseline", base.errors[n]) for n in base.order if n in base.errors]
    errored += [(n, "new", new.errors[n]) for n in new.order if n in new.errors]
    return rows, added, missing, errored


def gate(args):
    try:
        base = load_run(args.baseline)
        new = load_run(args.new)
        check_repetitions(base, args.min_repetitions)
        check_repetitions(new, args.min_repetitions)
    except InputError as e:
        print(f"perf_gate: error: {e}", file=sys.stderr)
        return EXIT_INPUT

    rows, added, missing, errored = compare(base, new, args.threshold, args.alpha, args.alternative)
    test = ("one-sided (slower)" if args.alternative == "greater" else "two-sided") + " Mann-Whitney U"
    print(f"perf_gate: {args.new} against {args.baseline}: medians of the repetitions' real_time; "
          f"regression = slower by more than {args.threshold * 100:g}% with p < {args.alpha:g} ({test})")
    if not args.quiet and rows:
        width = max(len(r.name) for r in rows)
        print(f"  {'benchmark':<{width}}  {'old median':>11}  {'new median':>11}  {'change':>8}  {'p':>9}  reps     verdict")
        for r in rows:
            print(f"  {r.name:<{width}}  {format_seconds(r.old):>11}  {format_seconds(r.new):>11}  "
                  f"{r.change * 100:>+7.1f}%  {r.p:>9.3g}  {r.n_old:>2}/{r.n_new:<2}    {r.verdict()}")
    improvements = [r for r in rows if r.improvement]
    regressions = [r for r in rows if r.regression]
    for r in improvements:
        print(f"improvement: {r.line()}")
    for n in added:
        print(f"added (not in the baseline, not compared): {n}")
    for n in missing:
        print(f"missing (in the baseline, not in the new run): {n}")
    for n, where, msg in errored:
        print(f"error in the {where} run (not compared): {n}: {msg}")
    for r in regressions:
        print(f"REGRESSION: {r.line()}")
    if not rows:
        print("perf_gate: warning: no benchmark is in both files: nothing was compared")
    # A CI job that must run its baseline fails too when nothing could be compared at all.
    failed_missing = args.fail_on_missing and (missing or not rows or any(w == "new" for _, w, _ in errored))
    print(f"perf_gate: {len(rows)} compared, {len(regressions)} regression(s), {len(improvements)} improvement(s), "
          f"{len(added)} added, {len(missing)} missing, {len(errored)} with errors"
          + (" -- FAIL" if regressions or failed_missing else " -- pass"))
    if regressions:
        return EXIT_REGRESSION
    if failed_missing:
        print("perf_gate: --fail-on-missing: " + ("a benchmark of the baseline did not run" if rows else
              "no benchmark could be compared"), file=sys.stderr)
        return EXIT_REGRESSION
    return EXIT_OK


def merge(out_path, inputs):
    try:
        docs = [(p, read_json(p)) for p in inputs]
        for p, _ in docs:
            load_run(p)  # validates every entry
    except InputError as e:
        print(f"perf_gate: error: {e}", file=sys.stderr)
        return EXIT_INPUT
    context = dict(docs[0][1].get("context", {})) if isinstance(docs[0][1].get("context"), dict) else {}
    context["perf_gate_merged_from"] = ", ".join(os.path.basename(p) for p in inputs)
    entries = []
    next_index = {}
    for _, doc in docs:
        for b in doc["benchmarks"]:
            name = b.get("run_name", b["name"])
            if b.get("run_type", "aggregate" if "aggregate_name" in b else "iteration") != "iteration":
                continue
            e = dict(b)
            e["repetition_index"] = next_index.get(name, 0)
            next_index[name] = e["repetition_index"] + 1
            entries.append(e)
    for e in entries:
        e["repetitions"] = next_index[e.get("run_name", e["name"])]
    # Whole or not at all: OUT.json may be the file an earlier merge wrote, joined again with more runs.
    safe_io.write_text(out_path, json.dumps({"context": context, "benchmarks": entries}, indent=2) + "\n",
                       replace=True)
    print(f"perf_gate: merged {len(inputs)} file(s), {len(next_index)} benchmark(s), into {out_path}")
    return EXIT_OK


def fraction(text):
    try:
        v = float(text.rstrip("%")) / (100.0 if text.endswith("%") else 1.0)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number")
    if not (0 <= v < 10):
        raise argparse.ArgumentTypeError(f"{text!r} is out of range")
    return v


def probability(text):
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number")
    if not (0 < v < 1):
        raise argparse.ArgumentTypeError(f"{text!r} is not between 0 and 1")
    return v


def main(argv=None):
    return safe_io.run("perf_gate", body, sys.argv[1:] if argv is None else argv, failure=EXIT_INPUT)


def body(argv):
    if argv and argv[0] == "merge":
        p = safe_io.ArgumentParser(prog="perf_gate.py merge",
                                   description="Joins several Google Benchmark JSON runs into one.")
        p.add_argument("out")
        p.add_argument("inputs", nargs="+")
        a = p.parse_args(argv[1:])
        return merge(a.out, a.inputs)
    p = safe_io.ArgumentParser(prog="perf_gate.py", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("baseline", help="the baseline Google Benchmark JSON file")
    p.add_argument("new", help="the new Google Benchmark JSON file")
    p.add_argument("--threshold", type=fraction, default=0.10,
                   help="slow-down of the median that counts, as a fraction or a percentage (default 0.10 = 10%%)")
    p.add_argument("--alpha", type=probability, default=0.05, help="significance level of the U-test (default 0.05)")
    p.add_argument("--alternative", choices=["greater", "two-sided"], default="greater",
                   help="greater: one-sided test that the new run is slower (default); two-sided")
    p.add_argument("--min-repetitions", type=int, default=9, help="repetitions each benchmark needs (default 9)")
    p.add_argument("--fail-on-missing", action="store_true",
                   help="also fail when a baseline benchmark is missing from, or errored in, the new run, "
                        "or when no benchmark could be compared")
    p.add_argument("--quiet", action="store_true", help="no table of every benchmark, only the lists")
    a = p.parse_args(argv)
    if a.min_repetitions < 2:
        p.error("--min-repetitions must be at least 2")
    return gate(a)


if __name__ == "__main__":
    sys.exit(main())
