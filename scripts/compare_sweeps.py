#!/usr/bin/python3
"""Runs side by side: each run's median sim_ms (warm-up dropped) in A and in B and the change
from A to B, with the diagnostics each used and their median cost per checked frame.

    /usr/bin/python3 scripts/compare_sweeps.py A.h5 B.h5 [--label-a TEXT] [--label-b TEXT] [--out TABLE.md]
    /usr/bin/python3 scripts/compare_sweeps.py FILE.h5 --backends A,B [--out TABLE.md]
    /usr/bin/python3 scripts/compare_sweeps.py FILE.h5 --after-check [--out TABLE.md]
    /usr/bin/python3 scripts/compare_sweeps.py --pairs NAME=A.h5,B.h5 [--pairs NAME=A.h5,B.h5 ...] [--out TABLE.md]
    (each form also with --frames-before F)

Two files: the runs they have in common, matched by path (label/integrator/N), for two sweeps of
one program that differ in one setting (diagnostics_every 1 against 1000, say) or two programs on
one card. One file with --backends: two run labels of it at each integrator and N they share
(cuda_naive against cuda_march, say), with the ratio B/A per frame and per pass. One file with
--after-check: each run that checked some frames and not others (diagnostics_every 2, say), the
median sim_ms of the measured frames that follow a checked frame against those that follow an
unchecked one: whether a check changes the next frame's time. With diagnostics_every 2 the frames
after a check are all odd, so a backend whose frames alternate in time (two buffer sets in turn)
reads that alternation as the check's effect: an odd diagnostics_every (3) sets frames of both
parities on each side. --pairs: several pairs of files at once, each named, one column per pair with
the change from its A to its B for each run, then the median of a run's changes over the pairs
and its largest change either way (repeated pairs of diagnostics_every 1000 against 1 made minutes
apart, say, or two runs of one setting, which show how far apart identical runs fall: where one
process's runs read a few per cent off another's, the median over interleaved pairs still resolves
a smaller change). Only ok runs are compared, unless
--frames-before F: then every run's measured frames before frame F only, and runs that diverged
at frame F or later too (a long run of an unstable integrator: a run checked every frame finds its
divergence at the first frame it happens, so that its frame bounds F for runs checked less often;
a run found diverged before F is an error). The table is Markdown; --out writes it to a new file
(an existing one is not replaced), else to stdout. Errors are one line and exit status 2."""
import argparse
import collections
import os
import statistics
import sys

from safe_io import attr_text

# One ok run: its median sim_ms over the measured frames, where its diagnostics ran ("device" or
# "host"), their median cost per checked frame (None without any), diagnostics_every, passes per
# frame, and every frame's sim_ms with whether that frame was checked (None in files without
# diagnostics_ms), warm-up frames first.
Run = collections.namedtuple("Run", "median where cost every passes sim checked warmup")


def measured(before):
    """The frames a table's medians are over."""
    return "the measured frames" if before is None else f"the measured frames before frame {before}"


def change(a, b):
    """The change from median a to median b in per cent; NaN where a is not positive."""
    return (b - a) / a * 100 if a > 0 else float("nan")


def fail(message):
    print(f"compare_sweeps.py: error: {message}", file=sys.stderr)
    sys.exit(2)


def runs_of(path, before=None):
    import h5py
    import numpy as np
    if not os.path.exists(path):
        fail(f"{path}: no such file")
    if not os.path.isfile(path):
        fail(f"{path}: not a regular file")
    try:
        f = h5py.File(path, "r")
    except OSError as e:
        fail(f"{path}: not a readable HDF5 file ({e})")
    with f:
        if "schema_version" not in f.attrs or "runs" not in f:
            fail(f"{path}: not a springbench sweep file")
        out = {}

        def visit(name, obj):
            if not isinstance(obj, h5py.Group) or "status" not in obj.attrs:
                return
            status = attr_text(obj.attrs["status"])
            if status != "ok" and not (before is not None and status == "diverged"):
                return
            if status == "diverged" and int(obj.attrs.get("status_frame", -1)) < before:
                fail(f"{path}: {name} diverged at frame {int(obj.attrs.get('status_frame', -1))}, before "
                     f"--frames-before {before}")
            warmup = int(obj.attrs["warmup"])
            if before is not None and (before <= warmup or before > len(obj["sim_ms"])):
                fail(f"{path}: {name} has frames {warmup} to {len(obj['sim_ms']) - 1} measured: --frames-before "
                     f"{before} leaves none or reaches past them")
            all_sim = np.asarray(obj["sim_ms"])[:before]
            sim = all_sim[warmup:]
            cost = np.asarray(obj["diagnostics_ms"])[warmup:before] if "diagnostics_ms" in obj else np.array([])
            cost = cost[np.isfinite(cost)]
            where = attr_text(obj.attrs.get("diagnostics", "host"))  # before the attribute, every run diagnosed on the host
            passes = int(obj.attrs["passes_per_substep"]) * int(obj.attrs["substeps"])
            checked = np.isfinite(np.asarray(obj["diagnostics_ms"])[:before]) if "diagnostics_ms" in obj else None
            out[name] = Run(float(np.median(sim)), where.split(":")[0], float(np.median(cost)) if cost.size else None,
                            int(obj.attrs["diagnostics_every"]), passes, all_sim, checked, warmup)

        try:
            f["runs"].visititems(visit)
        except (KeyError, OSError) as e:
            fail(f"{path}: damaged ({e})")
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("a", nargs="?")
    ap.add_argument("b", nargs="?")
    ap.add_argument("--label-a", default="A")
    ap.add_argument("--label-b", default="B")
    ap.add_argument("--backends", help="A,B: two run labels of one file")
    ap.add_argument("--after-check", action="store_true",
                    help="one file: the frames after a checked frame against those after an unchecked one")
    ap.add_argument("--frames-before", type=int, metavar="F",
                    help="the measured frames before frame F only, diverged runs included (see above)")
    ap.add_argument("--pairs", action="append", metavar="NAME=A.h5,B.h5",
                    help="a named pair of files; repeat it for a column per pair")
    ap.add_argument("--out")
    args = ap.parse_args()
    if args.frames_before is not None and args.frames_before < 1:
        fail(f"--frames-before {args.frames_before}: give a frame number of 1 or more")
    one_file = args.backends is not None or args.after_check
    if args.pairs:
        if args.a is not None or one_file:
            fail("--pairs takes its files in its own arguments: no file, --backends or --after-check beside it")
        text = pairs_table(args.pairs, args.frames_before)
    elif args.a is None or (args.b is None) != one_file or (args.backends is not None and args.after_check):
        fail("give two files, or one file and --backends A,B or --after-check, or --pairs (see --help)")
    elif args.after_check:
        text = after_check_table(args.a, args.frames_before)
    elif args.backends:
        text = backends_table(args.a, args.backends, args.frames_before)
    else:
        text = files_table(args)
    write(args.out, text)


def backends_table(path, backends, before=None):
    labels = backends.split(",")
    if len(labels) != 2 or not all(labels):
        fail(f"--backends {backends}: not two run labels A,B")
    runs = runs_of(path, before)
    la, lb = labels
    pairs = {}
    for k in runs:
        label, rest = k.split("/", 1)
        if label in labels:
            pairs.setdefault(rest, {})[label] = runs[k]
    common = sorted((r for r in pairs if len(pairs[r]) == 2), key=lambda r: (r.split("/")[0], int(r.split("/")[1])))
    if not common:
        fail(f"{path}: no integrator and N with ok runs of both {la} and {lb}")
    lines = [f"Median sim_ms over {measured(before)}, from {path}; per pass = per frame / (substeps x passes).", "",
             f"| integrator/N | {la} ms per frame | {lb} ms per frame | {la} ms per pass | {lb} ms per pass | "
             f"{lb} / {la} |", "|---|---|---|---|---|---|"]
    for r in common:
        a, b = pairs[r][la], pairs[r][lb]
        lines.append(f"| {r} | {a.median:.4f} | {b.median:.4f} | {a.median / a.passes:.5f} | "
                     f"{b.median / b.passes:.5f} | {b.median / a.median:.3f} |")
    return "\n".join(lines) + "\n"


def run_order(path):
    """A run's path label/integrator/N, sorted by label, integrator and N as a number."""
    label, integrator, n = path.split("/")
    return label, integrator, int(n)


def after_check_table(path, before=None):
    import numpy as np
    runs, rows = runs_of(path, before), []
    for k in sorted(runs, key=run_order):
        r = runs[k]
        if r.checked is None:
            continue
        frames = np.arange(max(r.warmup, 1), len(r.sim))  # measured frames that have a previous frame
        after = frames[r.checked[frames - 1]]
        other = frames[~r.checked[frames - 1]]
        if after.size and other.size:
            a, b = float(np.median(r.sim[after])), float(np.median(r.sim[other]))
            rows.append(f"| {k} | {r.every} | {a:.5f} ({after.size}) | {b:.5f} ({other.size}) | "
                        f"{(a - b) / b * 100:+.1f}% |")
    if not rows:
        fail(f"{path}: no ok run with both frames after a checked frame and frames after an unchecked one "
             "(diagnostics_every 2, say)")
    return "\n".join([f"Median sim_ms of {measured(before)}, from {path}, by whether the frame before was checked "
                      "(its diagnostics ran); frames in brackets. With an even diagnostics_every the frames after "
                      "a check all have one parity: a backend whose frames alternate in time reads that here too.",
                      "",
                      "| run | diagnostics every | after a checked frame | after an unchecked frame | change |",
                      "|---|---|---|---|---|"] + rows) + "\n"


def files_table(args):
    a, b = runs_of(args.a, args.frames_before), runs_of(args.b, args.frames_before)
    common = sorted(set(a) & set(b), key=run_order)
    if not common:
        fail(f"{args.a} and {args.b} have no ok run in common")
    la, lb = args.label_a, args.label_b
    lines = [f"Median sim_ms over {measured(args.frames_before)}; {la}: {args.a}, {lb}: {args.b}.", "",
             f"| run | {la} sim ms | {lb} sim ms | change | {la} diagnostics | {lb} diagnostics |",
             "|---|---|---|---|---|---|"]

    def diag(r):
        cost = f", {r.cost:.3f} ms per check" if r.cost is not None else ""
        return f"{r.where} every {r.every}{cost}"

    for k in common:
        ra, rb = a[k], b[k]
        lines.append(f"| {k} | {ra.median:.4f} | {rb.median:.4f} | {change(ra.median, rb.median):+.1f}% | "
                     f"{diag(ra)} | {diag(rb)} |")
    return "\n".join(lines) + "\n"


def pairs_table(specs, before=None):
    names, changes = [], {}
    lines = [f"Median sim_ms over {measured(before)}; each column the change from its A to its B:"]
    for spec in specs:
        name, eq, files = spec.partition("=")
        paths = files.split(",")
        if not eq or not name or "|" in name or len(paths) != 2 or not all(paths):
            fail(f"--pairs {spec}: not NAME=A.h5,B.h5")
        if name in names:
            fail(f"--pairs {spec}: the name {name} is given twice")
        a, b = runs_of(paths[0], before), runs_of(paths[1], before)
        names.append(name)
        lines.append(f"{name}: A {paths[0]}, B {paths[1]}.")
        for k in set(a) & set(b):
            if a[k].median > 0:
                changes.setdefault(k, {})[name] = change(a[k].median, b[k].median)
    if not changes:
        fail("the pairs have no ok run in common between their A and B")
    lines += ["", "| run | " + " | ".join(names) + " | median | largest |", "|---|" + "---:|" * (len(names) + 2)]
    for k in sorted(changes, key=run_order):
        c = changes[k]
        cells = [f"{c[n]:+.1f}%" if n in c else "" for n in names]
        lines.append(f"| {k} | " + " | ".join(cells) +
                     f" | {statistics.median(c.values()):+.1f}% | {max(c.values(), key=abs):+.1f}% |")
    return "\n".join(lines) + "\n"


def write(out, text):
    if not out:
        sys.stdout.write(text)
        return
    if os.path.lexists(out):
        fail(f"--out {out}: exists; not replaced")
    tmp = f"{out}.partial-{os.getpid()}"
    try:
        with open(tmp, "w") as f:
            f.write(text)
        os.rename(tmp, out)
    except OSError as e:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        print(f"compare_sweeps.py: error: --out {out}: {e.strerror}", file=sys.stderr)
        sys.exit(1)


if __name__ == "__main__":
    try:
        main()
    except ModuleNotFoundError as e:
        fail(f"{e.name} is missing: run it with /usr/bin/python3")
    except KeyboardInterrupt:
        sys.exit(130)
