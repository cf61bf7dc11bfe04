"""The snapshots: the runs' final frames, copied beside the report."""

import os
import shutil

from .common import grid_name, integrator_key


def resolve_snapshot(run, recorded):
    h5dir = os.path.dirname(os.path.abspath(run.source.path))
    # As recorded; relative to the file; beside it; in a folder of the same name beside it; in a
    # snapshots/ folder beside it (where results/ keeps a GPU run's pictures).
    candidates = [recorded, os.path.join(h5dir, recorded), os.path.join(h5dir, os.path.basename(recorded)),
                  os.path.join(h5dir, os.path.basename(os.path.dirname(recorded)), os.path.basename(recorded)),
                  os.path.join(h5dir, "snapshots", os.path.basename(recorded))]
    for c in candidates:
        if os.path.isfile(c):
            return c
    return None


def snapshots(data, out):
    """Copies one or two snapshots per backend (smallest and largest grid of those found, explicit
    Euler preferred) into snapshots/ of `out` (an OutputFolder); returns markdown. Snapshots that runs recorded but
    that were not kept (written to a scratch folder of the machine that ran them) are counted in
    one sentence."""
    lines, recorded, not_kept, lost_folders, styles = [], 0, 0, [], {}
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
            dst = out.target(rel)
            if os.path.exists(dst) and os.path.samefile(src, dst):
                out.keep(rel)  # in place already: the driver's (never removed), or a copy of ours that a run reads
            else:
                out.write(rel, lambda tmp: shutil.copyfile(src, tmp))
            # --snapshot-style: "points: ..." or "mesh: ..." (sweeps before it drew points and say nothing).
            style = str(run.attrs.get("snapshot_style", ""))
            kind, _, what = style.partition(": ")
            if kind:
                styles.setdefault(kind, what)
            cells.append(f'<img src="{rel}" width="320" alt="{run.label} {run.integrator} {run.n}x{run.n}"><br>'
                         f"{run.label}, {run.integrator}, {grid_name(run.n)}" + (f", {kind}" if kind else ""))
        lines.append("| " + " | ".join(cells) + " |\n|" + "|".join("---" for _ in cells) + "|\n")
    if not recorded:
        return "No run in the input has a snapshot (`springbench run --snapshot DIR`).\n"
    out = "\n".join(lines)
    if styles:
        out += "\n" + "; ".join(f"{kind}: {what}" for kind, what in styles.items()) + ".\n"
    if not_kept:
        kept = recorded - not_kept
        out += (("\n" if out else "") + f"{not_kept} of the {recorded} snapshots that the runs recorded were not "
                f"kept: they were written to {', '.join(f'`{d}`' for d in lost_folders)}, and no copy of them is "
                "beside the sweep files" +
                (f"; the pictures above are chosen from the {kept} that were.\n" if kept else ".\n"))
    return out
