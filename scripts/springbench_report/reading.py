"""The reading: statements of measured facts only, generated from the tables' numbers."""

from .common import (COMPUTE, CUDA_BACKENDS, ORDERED_BACKENDS, PASSTHROUGH_LABEL, RENDER_PATHS,
    TABLE_INTEGRATOR, fmt_ms, fmt_pct, fmt_ratio, grid_name, md_escape)
from .tables import Cell, bandwidth, gpu_labels, path_label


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
