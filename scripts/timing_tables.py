#!/usr/bin/python3
"""Markdown tables that put two measurements of the same frames side by side.

  timing_tables.py microbench-vs-sweep BASELINE.json SWEEP.h5 [SWEEP.h5 ...] [--out FILE]
      Each benchmark frame/<backend>/<integrator>/<N>/manual_time of a springbench_microbench
      JSON (a perf-gate baseline) beside the sweep's run <backend>/<integrator>/<N>: the median
      over repetitions of each repetition's mean frame time, against the sweep's median and mean
      over its measured frames (warm-up left out), with the ratios. A benchmark with no run in the
      sweeps says so.

  timing_tables.py variants ATTRIBUTE FILE.h5 [FILE.h5 ...] [--backend LABEL] [--out FILE]
      The same runs made with different settings, one file per setting (cuda_smem's `block`,
      gl_compute's `workgroup`, cpu_omp's `threads`): for each run, every file's value of the run
      attribute ATTRIBUTE, median and p10-p90 simulation ms over the measured frames, achieved
      GB/s, and the time relative to the fastest setting. --backend keeps only the runs stored
      under LABEL (a file may hold other backends' runs, which lack the attribute).

Both read the files with report.py's reader, which checks the stored statistics against the
per-frame data, and perf_gate.py's, which refuses a malformed JSON and a diverged benchmark.
--out FILE is written whole or not at all, never over a file that exists. Exit status 0; 2 with
one line on stderr for a bad input or an --out that exists or cannot be written there; 1 when
writing fails (a full disk).
"""

import argparse
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import safe_io  # noqa: E402

safe_io.require("timing_tables", "numpy", "h5py")
import numpy as np  # noqa: E402

import perf_gate  # noqa: E402
import report  # noqa: E402


class TableError(Exception):
    pass


def fmt_ms(x):
    return "-" if x is None else f"{x:.4f}"


def fmt_ratio(x):
    return "-" if x is None else f"{x:.2f}"


def measured_sim(run):
    """Simulation ms of the run's measured frames (report.py's reader checked them; their median,
    p10 and p90 are in run.stats["sim"])."""
    return run.data["sim"][int(run.attrs.get("warmup", 0)):]


def load_sweeps(paths):
    try:
        data = report.load(paths)
    except report.ReportError as e:
        raise TableError(str(e).splitlines()[0])
    if data.cards is not None:  # these tables compare runs of one machine
        raise TableError("the sweeps come from several machines (" + "; ".join(c for c, _ in data.cards) +
                         "): give one machine's files")
    return data


def microbench_vs_sweep(baseline_path, sweep_paths):
    try:
        bench = perf_gate.load_run(baseline_path)
    except perf_gate.InputError as e:
        raise TableError(str(e))
    data = load_sweeps(sweep_paths)
    lines = [
        f"Microbenchmark: `{os.path.basename(baseline_path)}` "
        f"(commit {bench.context.get('springbench_commit', '?')}, {bench.context.get('gpu', '?')}); "
        f"sweep: {', '.join('`' + os.path.basename(p) + '`' for p in sweep_paths)}.",
        "Microbenchmark ms: median over repetitions of each repetition's mean frame time. Sweep ms: "
        "median and mean over the run's measured frames.",
        "",
        "| benchmark | repetitions | microbench ms | sweep median ms | sweep mean ms "
        "| microbench / sweep median | microbench / sweep mean |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for name in bench.order:
        parts = name.split("/")
        if name in bench.errors:
            lines.append(f"| {name} | - | failed: {bench.errors[name]} | | | | |")
            continue
        times_ms = [t * 1e3 for t in bench.times[name]]
        micro = float(np.median(times_ms))
        run = None
        if len(parts) >= 4 and parts[0] == "frame" and parts[3].isdigit():
            run = data.runs.get((parts[1], parts[2], int(parts[3])))
        if run is None:
            lines.append(f"| {name} | {len(times_ms)} | {fmt_ms(micro)} | not in the sweep | | | |")
            continue
        if not run.ok:
            lines.append(f"| {name} | {len(times_ms)} | {fmt_ms(micro)} | {run.state_text()} | | | |")
            continue
        median, mean = run.stats["sim"][0], float(np.mean(measured_sim(run)))
        lines.append(f"| {name} | {len(times_ms)} | {fmt_ms(micro)} | {fmt_ms(median)} | {fmt_ms(mean)} "
                     f"| {fmt_ratio(micro / median)} | {fmt_ratio(micro / mean)} |")
    return "\n".join(lines) + "\n"


def variants(attribute, paths, backend=None):
    rows = {}  # (label, integrator, n) -> [(value, path, run)]
    empty = []
    for path in paths:
        runs = {k: r for k, r in load_sweeps([path]).runs.items() if backend is None or k[0] == backend}
        if not runs:
            empty.append(os.path.basename(path))
        for key, run in runs.items():
            value = run.attrs.get(attribute)
            if value is None:
                raise TableError(f"{path}: run {run.path} has no attribute {attribute!r}")
            rows.setdefault(key, []).append((str(value), path, run))
    if not rows:
        raise TableError("the files hold no run" + (f" of {backend}" if backend else ""))
    lines = [
        f"Runs by `{attribute}` (one file per setting): median and p10-p90 simulation ms over the measured "
        "frames, achieved GB/s, and the time over the fastest setting's.",
        "",
        f"| run | {attribute} | file | sim ms | p10-p90 | GB/s | / fastest |",
        "|---|---|---|---:|---|---:|---:|",
    ]
    for key in sorted(rows, key=lambda k: (report.label_key(k[0]), report.integrator_key(k[1]), k[2])):
        entries = rows[key]
        ok = [r.stats["sim"][0] for _, _, r in entries if r.ok]
        fastest = min(ok) if ok else None
        for value, path, run in entries:
            name = f"{key[0]}/{key[1]}/{key[2]}"
            if not run.ok:
                lines.append(f"| {name} | {value} | {os.path.basename(path)} | {run.state_text()} | | | |")
                continue
            median, p10, p90 = run.stats["sim"]
            gbs = report.number(run.attrs.get("achieved_gbs"))
            lines.append(f"| {name} | {value} | {os.path.basename(path)} | {fmt_ms(median)} | "
                         f"{p10:.4f}-{p90:.4f} | {'-' if gbs is None else f'{gbs:.0f}'} | "
                         f"{fmt_ratio(median / fastest)} |")
    if empty:
        lines += ["", "No finished run in: " + ", ".join(f"`{e}`" for e in empty) + "."]
    return "\n".join(lines) + "\n"


def main(argv=None):
    return safe_io.run("timing_tables", body, sys.argv[1:] if argv is None else argv)


def body(argv):
    p = safe_io.ArgumentParser(description=__doc__.split("\n\n")[0],
                               formatter_class=argparse.RawDescriptionHelpFormatter, epilog="\n\n".join(__doc__.split("\n\n")[1:]))
    sub = p.add_subparsers(dest="command", required=True, parser_class=safe_io.ArgumentParser)
    a = sub.add_parser("microbench-vs-sweep", help="a microbenchmark JSON beside sweeps of the same frames")
    a.add_argument("baseline")
    a.add_argument("sweeps", nargs="+")
    a.add_argument("--out")
    b = sub.add_parser("variants", help="the same runs, one file per setting")
    b.add_argument("attribute")
    b.add_argument("files", nargs="+")
    b.add_argument("--backend")
    b.add_argument("--out")
    args = p.parse_args(argv)
    if args.out and os.path.lexists(args.out):
        raise safe_io.ScriptError(f"{args.out} exists; not overwritten")
    try:
        if args.command == "microbench-vs-sweep":
            text = microbench_vs_sweep(args.baseline, args.sweeps)
        else:
            text = variants(args.attribute, args.files, args.backend)
    except TableError as e:
        raise safe_io.ScriptError(str(e))
    if args.out:
        safe_io.write_text(args.out, text)
    else:
        safe_io.write_stdout(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
