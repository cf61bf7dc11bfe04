#!/usr/bin/python3
"""The runs two sweep files have in common, side by side: each run's median sim_ms (warm-up
dropped) in A and in B and the change from A to B, with the diagnostics each used and their median
cost per checked frame. For two sweeps of one program that differ in one setting (diagnostics_every
1 against 1000, say), or two programs on one card.

    /usr/bin/python3 scripts/compare_sweeps.py A.h5 B.h5 [--label-a TEXT] [--label-b TEXT] [--out TABLE.md]

Runs are matched by their path (label/integrator/N); only ok runs in both are compared. The table
is Markdown; --out writes it to a new file (an existing one is not replaced), else to stdout.
Errors are one line and exit status 2."""
import argparse
import os
import sys


def fail(message):
    print(f"compare_sweeps.py: error: {message}", file=sys.stderr)
    sys.exit(2)


def runs_of(path):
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
            if not isinstance(obj, h5py.Group) or "status" not in obj.attrs or obj.attrs["status"] != "ok":
                return
            warmup = int(obj.attrs["warmup"])
            sim = np.asarray(obj["sim_ms"])[warmup:]
            cost = np.asarray(obj["diagnostics_ms"])[warmup:] if "diagnostics_ms" in obj else np.array([])
            cost = cost[np.isfinite(cost)]
            where = obj.attrs.get("diagnostics", "host")  # before the attribute, every run diagnosed on the host
            where = where.decode() if isinstance(where, bytes) else str(where)
            out[name] = (float(np.median(sim)), where.split(":")[0], float(np.median(cost)) if cost.size else None,
                         int(obj.attrs["diagnostics_every"]))

        try:
            f["runs"].visititems(visit)
        except (KeyError, OSError) as e:
            fail(f"{path}: damaged ({e})")
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("a")
    ap.add_argument("b")
    ap.add_argument("--label-a", default="A")
    ap.add_argument("--label-b", default="B")
    ap.add_argument("--out")
    args = ap.parse_args()
    a, b = runs_of(args.a), runs_of(args.b)
    common = sorted(set(a) & set(b), key=lambda k: (k.split("/")[0], k.split("/")[1], int(k.split("/")[2])))
    if not common:
        fail(f"{args.a} and {args.b} have no ok run in common")
    la, lb = args.label_a, args.label_b
    lines = [f"Median sim_ms over the measured frames; {la}: {args.a}, {lb}: {args.b}.", "",
             f"| run | {la} sim ms | {lb} sim ms | change | {la} diagnostics | {lb} diagnostics |",
             "|---|---|---|---|---|---|"]

    def diag(r):
        cost = f", {r[2]:.3f} ms per check" if r[2] is not None else ""
        return f"{r[1]} every {r[3]}{cost}"

    for k in common:
        ra, rb = a[k], b[k]
        change = (rb[0] - ra[0]) / ra[0] * 100 if ra[0] > 0 else float("nan")
        lines.append(f"| {k} | {ra[0]:.4f} | {rb[0]:.4f} | {change:+.1f}% | {diag(ra)} | {diag(rb)} |")
    text = "\n".join(lines) + "\n"
    if args.out:
        if os.path.lexists(args.out):
            fail(f"--out {args.out}: exists; not replaced")
        try:
            tmp = f"{args.out}.partial-{os.getpid()}"
            with open(tmp, "w") as f:
                f.write(text)
            os.rename(tmp, args.out)
        except OSError as e:
            try:
                os.unlink(tmp)
            except OSError:
                pass
            print(f"compare_sweeps.py: error: --out {args.out}: {e.strerror}", file=sys.stderr)
            sys.exit(1)
    else:
        sys.stdout.write(text)


if __name__ == "__main__":
    try:
        main()
    except ModuleNotFoundError as e:
        fail(f"{e.name} is missing: run it with /usr/bin/python3")
    except KeyboardInterrupt:
        sys.exit(130)
