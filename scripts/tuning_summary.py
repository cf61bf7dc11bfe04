#!/usr/bin/python3
"""One table of the runs of several sweeps that ran the same backends under different builds or
options (a tuning study: cuda_march's builds, cuda_lanes' blocks), which report.py cannot merge
because their runs share names. Per run: the label given for its file, the run's name, integrator,
N, substeps, block, registers per thread, the median simulation time per substep with its p10-p90,
the achieved GB/s on the run's bytes model and its share of the card's measured copy bandwidth, and
the build's tuning where its cuda_variant names one. Every number is read from the file.

  scripts/tuning_summary.py LABEL=FILE.h5 [LABEL=FILE.h5 ...] [--backend NAME]   (markdown on stdout)

Exit status 0; 2 with one line on stderr for a file that is not a readable springbench sweep (not
a regular file, not HDF5, no schema_version attribute, damaged or missing a run's attribute).
"""
import sys

import safe_io
from safe_io import attr_text

safe_io.require("tuning_summary", "h5py")
import h5py  # noqa: E402


class SummaryError(safe_io.ScriptError):
    pass


# What h5py raises for a file that is damaged inside (a truncated or overwritten part), and what a
# run without an attribute the table needs raises.
DAMAGED = (OSError, RuntimeError, KeyError, ValueError, TypeError, AttributeError)


def first_line(e):
    words = str(e.args[0] if isinstance(e, KeyError) and e.args else e).strip()  # KeyError's str() quotes it
    return words.splitlines()[0] if words else type(e).__name__


def rows_of(label, path, backend=None):
    safe_io.check_input(path)
    try:
        f = h5py.File(path, "r")
    except OSError as e:
        raise SummaryError(f"{path}: not an HDF5 file ({first_line(e)})")
    rows = []
    with f:
        if "schema_version" not in f.attrs:  # what springbench merge checks: every sweep file has it
            raise SummaryError(f"{path}: not a springbench sweep file (no schema_version attribute)")
        if "runs" not in f:
            raise SummaryError(f"{path}: no runs group")
        where = "/runs"
        try:
            for name, by_integrator in f["runs"].items():
                if backend and name != backend:
                    continue
                for integrator, by_n in by_integrator.items():
                    for n, run in by_n.items():
                        where = f"/runs/{name}/{integrator}/{n}"
                        a = run.attrs
                        if attr_text(a.get("status", "")) != "ok":
                            rows.append({"label": label, "run": name, "integrator": integrator, "n": int(n),
                                         "status": f"{attr_text(a.get('status', '?'))} {attr_text(a.get('status_reason', ''))}"})
                            continue
                        substeps = int(a["substeps"])
                        variant = attr_text(a.get("cuda_variant", ""))
                        copy = float(a["cuda_copy_bandwidth_gbs"]) if "cuda_copy_bandwidth_gbs" in a else None
                        gbs = float(a["achieved_gbs"]) if "achieved_gbs" in a else None
                        rows.append({
                            "label": label, "run": name, "integrator": integrator, "n": int(n), "status": "ok",
                            "substeps": substeps, "block": attr_text(a.get("block", "")),
                            "registers": attr_text(a.get("registers_per_thread", "")),
                            "ms": float(a["median_sim_ms"]) / substeps,
                            "p10": float(a["p10_sim_ms"]) / substeps, "p90": float(a["p90_sim_ms"]) / substeps,
                            "gbs": gbs, "share": gbs / copy if gbs is not None and copy else None,
                            "tuning": variant.split("; tuning: ", 1)[1] if "; tuning: " in variant else "",
                        })
        except DAMAGED as e:
            raise SummaryError(f"{path}: damaged, cannot read {where} ({first_line(e)})")
    return rows


def table(rows):
    out = ["| file | run | integrator | N | substeps | block | registers | sim ms per substep (p10-p90) | GB/s | "
           "share of copy bandwidth | tuning |",
           "|---|---|---|---:|---:|---|---:|---:|---:|---:|---|"]
    for r in sorted(rows, key=lambda r: (r["integrator"], r["n"], r["run"], r["label"])):
        if r["status"] != "ok":
            out.append(f"| {r['label']} | {r['run']} | {r['integrator']} | {r['n']} | | | | {r['status'].strip()} | | | |")
            continue
        gbs = f"{r['gbs']:.0f}" if r["gbs"] is not None else "-"
        share = f"{100 * r['share']:.1f}%" if r["share"] is not None else "-"
        out.append(f"| {r['label']} | {r['run']} | {r['integrator']} | {r['n']} | {r['substeps']} | {r['block']} | "
                   f"{r['registers']} | {r['ms'] * 1000:.2f} us ({r['p10'] * 1000:.2f}-{r['p90'] * 1000:.2f}) | {gbs} | "
                   f"{share} | {r['tuning']} |")
    return "\n".join(out) + "\n"


def main(argv):
    return safe_io.run("tuning_summary", body, argv)


def body(argv):
    p = safe_io.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("files", nargs="+", metavar="LABEL=FILE.h5")
    p.add_argument("--backend", help="only the runs of this name")
    args = p.parse_args(argv)
    rows = []
    for item in args.files:
        if "=" not in item:
            raise SummaryError(f"{item}: not LABEL=FILE.h5")
        label, path = item.split("=", 1)
        rows += rows_of(label, path, args.backend)
    safe_io.write_stdout(table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
