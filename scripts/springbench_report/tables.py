"""The tables: Tables 1-3 beside the paper's numbers, bandwidth (GPU and CPU), the roofline,
the render paths, the renderers, thread scaling and the list of every run."""

import csv

import numpy as np

from .common import (APPROXIMATIONS, COMPUTE, FAST_RENDERERS, CUDA_BACKENDS, GPU_BACKENDS, INTEGRATORS, INTEGRATOR_TITLES,
    PASSTHROUGH_ATTR, PASSTHROUGH_LABEL, RENDER_PATHS, TABLE1, TABLE2, TABLE2_EXTRA, TABLE_INTEGRATOR,
    base_of, csv_num, fmt_ms, fmt_pct, fmt_ratio, grid_name, integrator_key, label_key, md_escape, ratio)
from .files import Run, number

# A busy team's all-core clock is seldom below about 0.65 of a lone core's turbo, AVX-512's lower
# clocks included; a clock probe that read below half its one-thread rate measured lost CPU time
# (a VM host's steal), not a clock (results/h100-20261221: 0.25, all 16 threads at 0.18-0.19
# adds/ns against one thread's 0.74).
PROBE_DISTURBED_BELOW = 0.5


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
                if bps is None and substeps and number(run.attrs.get("bytes_per_frame")) is not None:
                    bps = number(run.attrs.get("bytes_per_frame")) / substeps  # backends that record the frame's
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


def ms_per_substep(run):
    """An ok run's median sim_ms per substep, or None (not ok, no sim statistics or no substeps)."""
    substeps = number(run.attrs.get("substeps"))
    if not run.ok or "sim" not in run.stats or not substeps:
        return None
    return run.stats["sim"][0] / substeps


def roofline_flatness(data):
    """Per backend and integrator, the spread of the cost per node-substep over grids of 1024^2 and up:
    a kernel bound by bandwidth costs the same per node at every size."""
    lines = []
    for label in gpu_labels(data):
        for integrator in data.integrators_of(label):
            costs = {}
            for run in data.runs_of(label, integrator):
                per_substep = ms_per_substep(run)
                if per_substep is not None and run.n >= 1024:
                    costs[run.n] = per_substep * 1e6 / float(run.n) ** 2
            if len(costs) < 2:
                continue
            lo, hi = min(costs.values()), max(costs.values())
            grids = ", ".join(f"{grid_name(n)} {c:.4g}" for n, c in sorted(costs.items()))
            lines.append(f"- {label} {integrator}: ns per node-substep {grids}; largest / smallest "
                         f"{hi / lo:.3g} ({'within' if hi / lo <= 1.10 else 'more than'} 10%)")
    return lines


def pass_cost_lines(data, single="explicit_euler", bound=1.3):
    """Per GPU label and N, each multi-pass integrator's cost per pass (median sim per substep over its
    passes_per_substep) against the same label's single-pass explicit Euler at that N, and whether it
    stays within `bound` times it."""
    lines = []
    for label in gpu_labels(data):
        base = {run.n: per_substep for run in data.runs_of(label, single)
                if (per_substep := ms_per_substep(run)) is not None}
        for integrator in data.integrators_of(label):
            for run in data.runs_of(label, integrator):
                per_substep, passes = ms_per_substep(run), number(run.attrs.get("passes_per_substep"))
                if per_substep is None or not passes or passes < 2 or run.n not in base:
                    continue
                per_pass = per_substep / passes
                ratio = per_pass / base[run.n]
                lines.append(f"- {label} {integrator} {grid_name(run.n)}: {passes:g} passes, {per_pass:.4g} ms per pass, "
                             f"{ratio:.3g}x {single}'s {base[run.n]:.4g} ms "
                             f"({'within' if ratio <= bound else 'more than'} {bound:g}x)")
    return lines


def diagnostics_section(data, save):
    """What the diagnostics cost per checked frame, apart from sim_ms, where the runs recorded it
    (`diagnostics_ms`); nothing for inputs from before it was recorded."""
    runs = [data.runs[k] for k in sorted(data.runs, key=lambda k: (label_key(k[0]), integrator_key(k[1]), k[2]))
            if "diagnostics" in data.runs[k].data]
    if not runs:
        return ""
    t = Table(["backend", "integrator", "N", "diagnostics", "every", "checks", "median ms per check", "median sim ms",
               "check over sim"],
              ["backend", "integrator", "grid", "diagnostics", "diagnostics_every", "checks", "median_diagnostics_ms",
               "median_sim_ms", "diagnostics_over_sim"])
    for run in runs:
        warmup = number(run.attrs.get("warmup")) or 0
        cost = run.data["diagnostics"][int(warmup):]
        cost = cost[np.isfinite(cost)]
        where = str(run.attrs.get("diagnostics") or "host").split(":")[0]
        every = run.attrs.get("diagnostics_every")
        med = float(np.median(cost)) if cost.size else None
        sim = run.stats["sim"][0] if run.ok and "sim" in run.stats else None
        over = med / sim if med is not None and sim else None
        t.add([run.label, run.integrator, grid_name(run.n), where, str(every), str(cost.size), fmt_ms(med), fmt_ms(sim),
               fmt_ratio(over)],
              [run.label, run.integrator, str(run.n), where, str(every), str(cost.size), csv_num(med), csv_num(sim),
               csv_num(over)])
    out = ["## Diagnostics\n",
           "The energies, the largest displacement and the divergence check, every `diagnostics_every` frames and at "
           "the last: on the device (the GPU backends reduce the state where it lives; 32 bytes come back) or on the "
           "host (after a download of the state). Their cost is the host's time for one check (`diagnostics_ms`), "
           "outside `sim_ms`; medians over the measured frames' checks.\n",
           t.markdown(), save(t, "diagnostics.csv")]
    return "\n".join(out)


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
    per_pass = pass_cost_lines(data)
    if per_pass:
        out.append("Cost per pass of the multi-pass integrators against the same backend's explicit Euler (one pass) "
                   "at the same N, from the same file:\n")
        out.append("\n".join(per_pass) + "\n")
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
    """Each backend's (and render path's) render_ms with GL_POINTS beside each other renderer it ran
    with (the compute rasteriser, the CUDA one), per grid, as points per second; explicit Euler runs
    with rendering on."""
    t = Table(["backend", "N", "renderer", "points render ms", "points G points/s", "its render ms",
               "its G points/s", "points/it", "its sim ms", "its render/sim", "its frame ms"],
              ["backend", "grid", "renderer", "points_status", "points_median_render_ms", "points_gpoints_per_s",
               "status", "median_render_ms", "gpoints_per_s", "points_over_renderer", "median_sim_ms",
               "render_over_sim", "median_frame_ms"])
    suffixes = [suffix for _, suffix in FAST_RENDERERS]
    bases = sorted({next((l[:-len(x)] for x in suffixes if l.endswith(x)), l) for l in data.labels
                    if l != PASSTHROUGH_LABEL}, key=label_key)
    found = False
    for base in bases:
        for renderer, suffix in FAST_RENDERERS:
            if not data.has_label(base + suffix):
                continue
            found = True
            grids = sorted({r.n for l in (base, base + suffix) for r in data.runs_of(l, TABLE_INTEGRATOR)})
            for n in grids:
                cells = [Cell(data, label, TABLE_INTEGRATOR, n, metric="render") for label in (base, base + suffix)]
                rates = [n * n / (c.median * 1e-3) / 1e9 if c.kind == "ok" and c.median > 0 else None for c in cells]
                rendered = [c.run is not None and c.run.attrs.get("render") == "on" for c in cells]
                for i, c in enumerate(cells):
                    if c.kind == "ok" and not rendered[i]:
                        c.kind, c.text, c.median, rates[i] = "off", "rendering off", None, None
                speedup = ratio(cells[0].median, cells[1].median)
                ok = cells[1].kind == "ok"
                sim = cells[1].run.stats["sim"][0] if ok else None
                frame = cells[1].run.stats["frame"][0] if ok else None
                share = ratio(cells[1].median, sim)
                t.add([base, grid_name(n), renderer, cells[0].markdown(t.notes), fmt_ratio(rates[0]),
                       cells[1].markdown(t.notes), fmt_ratio(rates[1]), fmt_ratio(speedup), fmt_ms(sim),
                       fmt_ratio(share), fmt_ms(frame)],
                      [base, str(n), renderer, cells[0].csv_status(), csv_num(cells[0].median), csv_num(rates[0]),
                       cells[1].csv_status(), csv_num(cells[1].median), csv_num(rates[1]), csv_num(speedup),
                       csv_num(sim), csv_num(share), csv_num(frame)])
    return t if found else None


def renderers_section(data, save):
    """The renderers' section of REPORT.md (its table goes to renderers.csv through `save`)."""
    out = ["## Renderers: GL_POINTS vs the compute rasteriser\n"]
    t = renderers_table(data)
    if t is None:
        out.append("No `+compute` or `+cuda` runs in the input (`springbench run --renderer compute`, "
                   "`--renderer cuda`).\n")
        return "\n".join(out)
    out.append(f"{INTEGRATOR_TITLES[TABLE_INTEGRATOR]}, rendering on: median render_ms (p10-p90) over the measured "
               "frames with GL_POINTS (`points`, the paper's) beside each other renderer the backend ran with "
               "(`compute`: the compute-shader rasteriser, one pixel per point; `cuda`: the same rasteriser as CUDA "
               "kernels on a CUDA backend's stream, into an image shared with GL, no GL work per frame), points per "
               "second = N² over that median, points/it = the ratio of the two medians, and that run's median "
               "sim_ms and whole frame beside its render_ms. render_ms includes what the backend's path to the "
               "renderer costs: the upload (CPU backends), the copy (CUDA backends' interop and external paths), "
               "the read-back and upload (readback); `cuda` has none.\n")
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
            topology = cpu_topology_text(sweep)
            key = (str(sweep.get("cpu_model") or "CPU not recorded"), str(sweep.get("cpu_cores") or "?"),
                   str(run.attrs.get("threads") or "?"), simd_text, topology)
            groups.setdefault(key, []).append(run.n)
        for (model, cores, threads, simd_text, topology), grids in groups.items():
            at = ", ".join(grid_name(n) for n in sorted(grids))
            where = f"{cores} cores" + (f": {md_escape(topology)}" if topology else "")
            lines.append(f"- {label}: {md_escape(model)} ({where}); {threads} thread{'' if threads == '1' else 's'}; "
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


def cpu_topology_text(attrs):
    """The host's CPU topology from a sweep's attributes (recorded from sysfs since 2026-12-18), as one
    phrase, or None where the sweep did not record it."""
    cores = number(attrs.get("cpu_physical_cores"))
    if cores is None:
        return None
    sockets, smt = number(attrs.get("cpu_sockets")), number(attrs.get("cpu_threads_per_core"))
    logical = number(attrs.get("cpu_cores"))
    text = f"{int(cores)} physical cores"
    if sockets is not None:
        text += f" on {int(sockets)} socket{'s' if int(sockets) != 1 else ''}"
    if smt is not None:
        text += ", no SMT" if int(smt) == 1 else f", {int(smt)} threads per core (SMT)"
    if logical is not None:
        text += f", {int(logical)} logical CPUs"
    numa = number(attrs.get("numa_nodes"))
    if numa is not None:
        text += f", {int(numa)} NUMA node{'s' if int(numa) != 1 else ''}"
    l3 = attrs.get("cpu_l3_cache")
    if l3 not in (None, ""):
        text += f", L3 {l3} (per the first CPU's cache)"
    return text


def scaling_topology(scaling):
    """What the scaling runs' host was, and whether the largest team had a physical core per thread:
    lines for the report (empty where the sweeps did not record the topology)."""
    seen, lines = {}, []
    most = 0
    for runs in scaling.values():
        for (threads, _), run in runs.items():
            most = max(most, threads)
            if run.sweep is not None:
                text = cpu_topology_text(run.sweep.own_attrs)
                if text is not None:
                    seen.setdefault(text, (number(run.sweep.own_attrs.get("cpu_physical_cores")),
                                           number(run.sweep.own_attrs.get("cpu_cores"))))
    for text, (cores, logical) in seen.items():
        line = f"The host: {md_escape(text)}."
        if logical is not None and most > logical:
            line += (f" {most} threads are more than its {int(logical)} logical CPUs: the largest teams shared "
                     "CPUs, so their efficiency says nothing about the code.")
        elif cores is not None and most > cores:
            line += (f" At {most} threads some threads share a physical core (SMT siblings are pinned after one "
                     f"thread per core), so efficiency above {int(cores)} threads is bounded by what SMT adds, "
                     "not only by the code.")
        lines.append(line)
    return lines


def team_time(run):
    """cpu_omp's cpu_thread_* attributes (measured over the counted frames): the team's share of time in
    rows, the slowest thread over the mean, and a thread's ns per node and pass; Nones if not recorded."""
    busy = number(run.attrs.get("cpu_thread_busy_share"))
    imbalance = number(run.attrs.get("cpu_thread_imbalance"))
    node_ns = number(run.attrs.get("cpu_thread_ns_per_node"))
    if busy is None or imbalance is None:
        return None, None, node_ns
    return busy, imbalance, node_ns


def scaling_table(scaling):
    """One row per cpu_omp run of the scaling files (cpu_omp and its variants, cpu_omp+streaming): time,
    node updates per second, speed-up over cpu_omp on one thread and parallel efficiency (speed-up /
    threads), achieved GB/s and its share of the host's triad, and where the team's time went."""
    t = Table(["N", "integrator", "backend", "threads", "SIMD", "median sim ms (p10-p90)", "M node updates/s",
               "speed-up over cpu_omp on 1 thread", "parallel efficiency", "achieved GB/s", "share of host triad",
               "team's time in rows", "thread ns per node", "clock probe vs 1 thread", "pinned by"],
              ["grid", "integrator", "backend", "threads", "cpu_simd", "status", "median_sim_ms", "p10_sim_ms",
               "p90_sim_ms", "node_updates_per_s", "speedup", "efficiency", "achieved_gbs", "host_triad_gbs", "share",
               "busy_share", "imbalance", "thread_ns_per_node", "clock_probe_adds_per_ns", "clock_vs_one_thread",
               "input"])
    summary = []
    for (integrator, n) in sorted(scaling, key=lambda k: (k[1], integrator_key(k[0]))):
        runs = scaling[(integrator, n)]
        one = runs.get((1, "cpu_omp"))
        t1 = one.stats["sim"][0] if one is not None and one.ok else None
        one_ns = team_time(one)[2] if one is not None and one.ok else None
        one_probe = number(one.attrs.get("cpu_clock_probe_adds_per_ns")) if one is not None and one.ok else None
        last = {}  # label -> the largest team's (threads, speed-up, efficiency, busy share, ns per node, clock)
        for (threads, label) in sorted(runs):
            run = runs[(threads, label)]
            simd = run.attrs.get("cpu_simd", "")
            if not run.ok:
                t.add([grid_name(n), integrator, label, str(threads), md_escape(simd), md_escape(run.state_text()), "",
                       "", "", "", "", "", "", "", ""],
                      [str(n), integrator, label, str(threads), simd, run.state_text(), "", "", "", "", "", "", "",
                       "", "", "", "", "", "", "", run.source.path])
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
            busy, imbalance, node_ns = team_time(run)
            probe = number(run.attrs.get("cpu_clock_probe_adds_per_ns"))
            clock = ratio(probe, one_probe)
            t.add([grid_name(n), integrator, label, str(threads), md_escape(simd),
                   f"{fmt_ms(med)} ({fmt_ms(p10)}-{fmt_ms(p90)})", "" if rate is None else f"{rate / 1e6:.4g}",
                   fmt_ratio(speedup), fmt_pct(efficiency), fmt_ms(gbs), fmt_pct(share),
                   "" if busy is None else f"{fmt_pct(busy)} (imbalance {imbalance:.3g})",
                   "" if node_ns is None else f"{node_ns:.3g}", "" if clock is None else f"{clock:.3g}", pinned],
                  [str(n), integrator, label, str(threads), simd, "ok", csv_num(med), csv_num(p10), csv_num(p90),
                   csv_num(rate), csv_num(speedup), csv_num(efficiency), csv_num(gbs), csv_num(triad), csv_num(share),
                   csv_num(busy), csv_num(imbalance), csv_num(node_ns), csv_num(probe), csv_num(clock),
                   run.source.path])
            if efficiency is not None:
                last[label] = (threads, speedup, efficiency, busy, node_ns, clock)
        if t1 is None:
            summary.append(f"- {grid_name(n)}, {integrator}: no one-thread run of cpu_omp, so no speed-up")
            continue
        for label in sorted(last, key=lambda k: (k != "cpu_omp", k)):
            threads, speedup, efficiency, busy, node_ns, clock = last[label]
            if threads == 1 and label == "cpu_omp":
                continue
            line = (f"- {grid_name(n)}, {integrator}{'' if label == 'cpu_omp' else ', ' + label}: "
                    f"{fmt_ratio(speedup)}x on {threads} threads, parallel efficiency {fmt_pct(efficiency)}")
            if busy is not None and node_ns is not None and one_ns:
                # efficiency = busy share x (one thread's node time / a team thread's), up to the median's noise
                line += (f"; the team spent {fmt_pct(busy)} of its time in rows (the rest: fork, join and waiting "
                         f"for the slowest thread), and a thread took {fmt_ratio(node_ns / one_ns)}x one thread's "
                         f"time per node ({node_ns:.3g} ns against {one_ns:.3g}: clocks, shared cores or memory)")
                if clock is not None and clock < PROBE_DISTURBED_BELOW:
                    line += (f"; the clock probe ran at {clock:.3g} of its one-thread rate, a larger drop than a "
                             f"clock makes: the host took CPU time from the team while it ran (a shared VM's "
                             f"steal), so it splits nothing here")
                elif clock is not None:
                    # A thread's node time = its clock's share times what else slows it (cycles per node).
                    line += (f"; the clock probe ran at {clock:.3g} of its one-thread rate, so "
                             f"{fmt_ratio(node_ns / one_ns * clock)}x is left for memory, shared caches and cores")
            summary.append(line)
    return t, summary
