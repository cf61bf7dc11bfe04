"""cuda_multi's scaling over the GPUs of one host: strong scaling (one grid on 1, 2, ... GPUs) and
weak scaling (the same nodes per GPU on more GPUs), from each run's time per pass and halo exchange
as it recorded them, the targets met or missed, and the plot."""

import math
import re

from .common import csv_num, fmt_ms, fmt_pct, fmt_ratio, grid_name, integrator_key, md_escape, ratio
from .files import number
from .tables import Table
from .plots import matplotlib, plt, save_figure

__all__ = ["GpuScaling", "STRONG_TARGET", "WEAK_TARGET", "gpu_scaling_section", "gpu_scaling_table",
           "gpu_targets_table", "plot_gpu_scaling", "weak_grid_per_gpu"]

BACKEND = "cuda_multi"
# The targets: strong scaling of one grid on so many GPUs, and weak scaling of so many nodes per
# GPU (a grid's side on one GPU) on so many GPUs, each with the least efficiency that meets it.
STRONG_TARGET = {"grid": 8192, "gpus": 8, "efficiency": 0.70}
WEAK_TARGET = {"grid_per_gpu": 4096, "gpus": 8, "efficiency": 0.85}


def first_word(text):
    """"exact" of "exact: -fmad=false ...", "nccl" of "nccl: NCCL 2.21 ..."; None where absent."""
    word = str(text or "").split(":", 1)[0].strip()
    return word or None


def count(v):
    """A whole number from an attribute ("8" or 8), else None."""
    x = number(v)
    return int(x) if x is not None and x == int(x) else None


def weak_grid_per_gpu(n, gpus):
    """The grid side N0 whose N0² nodes on one GPU are the nodes per GPU of N² on `gpus` GPUs, where
    N is N0 sqrt(gpus) rounded to a whole number (4096 for 5793 on 2 GPUs, 8192 on 4, 11585 on 8);
    None where no N0 rounds to N."""
    if gpus is None or gpus < 1:
        return None
    root = math.sqrt(gpus)
    n0 = round(n / root)
    return n0 if n0 >= 1 and round(n0 * root) == n else None


class GpuPoint:
    """One cuda_multi run and what the scaling reads of it."""

    def __init__(self, run):
        a = run.attrs
        self.run = run
        self.n = run.n
        scenario = a.get("scenario_name") or (run.sweep.get("scenario_name") if run.sweep is not None else None)
        # The arithmetic as recorded, else as the label names it (+fast; exact is the default), for a
        # run that stopped before recording it.
        math_ = first_word(a.get("cuda_math")) or ("fast" if "fast" in run.label.split("+")[1:] else "exact")
        self.group = (str(scenario or "not recorded"), run.integrator, math_)
        self.slabs = count(a.get("slabs"))
        self.gpus = count(a.get("gpus"))
        if self.gpus is None or self.slabs is None:
            self.from_label(run)
        self.processes = count(a.get("processes"))
        self.passes = count(a.get("passes_per_frame"))
        # The median sim_ms over the measured frames (warm-up dropped, as every other table) over the
        # frame's passes; the backend's own sim_ms_per_pass_median counts the warm-up frames too.
        sim = run.stats.get("sim") if run.ok else None
        self.per_pass = sim[0] / self.passes if sim is not None and self.passes else None
        self.halo_per_pass = number(a.get("halo_exchange_ms_per_pass_median")) if run.ok else None
        self.halo_frame = number(a.get("halo_exchange_ms_median")) if run.ok else None
        self.transport = first_word(a.get("halo_transport")) or ""
        raw = a.get("nccl_allreduce_busbw_gbs")
        self.busbw = number(raw)
        if self.busbw is not None:
            self.busbw_note = ""
        elif raw not in (None, ""):
            self.busbw_note = str(raw)  # "not measured: ...", as the run recorded it
        else:
            self.busbw_note = "not recorded" + (" (copy transport: no NCCL)" if self.transport == "copy" else "")
        self.device = str(a.get("cuda_device") or "")
        self.n0 = weak_grid_per_gpu(self.n, self.gpus)

    def from_label(self, run):
        """The slabs and GPUs of a run that stopped before recording them (one that failed at its
        start), as the backend chose them from the options its label names: +gpusG, else +slabsK
        on at most the sweep's cuda_device_count GPUs."""
        suffixes = run.label.split("+")[1:]
        given = {}
        for s in suffixes:
            m = re.fullmatch(r"(slabs|gpus)(\d+)", s)
            if m:
                given[m.group(1)] = int(m.group(2))
        if self.slabs is None:
            self.slabs = given.get("slabs")
        if self.gpus is None and "ranks" not in suffixes:
            visible = count(run.sweep.get("cuda_device_count")) if run.sweep is not None else None
            if "gpus" in given:
                self.gpus = given["gpus"]
            elif "slabs" in given and visible is not None:
                self.gpus = min(given["slabs"], visible)

    @property
    def usable(self):
        return self.per_pass is not None and self.per_pass > 0

    def state(self):
        """Why this run gives no time per pass (for a baseline's note)."""
        return self.run.state_text() if not self.run.ok else "no sim_ms or passes_per_frame recorded"


def canonical(points):
    """The points in the order that picks one of several at a place: one slab per GPU first, one
    process, then by label."""
    return sorted(points, key=lambda p: (p.slabs != p.gpus, p.processes not in (None, 1), p.run.label))


def baseline(candidates, where):
    """The one-GPU run the others are measured against, of `candidates` (the 1-GPU runs of that
    place): (point, None), or (None, why there is none)."""
    if not candidates:
        return None, f"no 1-GPU run at {where}"
    usable = [p for p in candidates if p.usable]
    if not usable:
        p = canonical(candidates)[0]
        return None, f"the 1-GPU run at {where} ({p.run.label}): {p.state()}"
    return canonical(usable)[0], None


class GpuScaling:
    """The cuda_multi runs of the inputs and their strong and weak scaling."""

    def __init__(self, data):
        self.points = [GpuPoint(r) for r in data.runs_of() if r.backend == BACKEND]
        self.points.sort(key=lambda p: (p.group[0], integrator_key(p.group[1]), p.group[2], p.n,
                                        p.gpus if p.gpus is not None else math.inf, p.run.label))
        self.groups = []
        for p in self.points:
            if p.group not in self.groups:
                self.groups.append(p.group)
        # Strong: each (group, N) against its 1-GPU run.
        self.strong_base = {}
        for key in {(p.group, p.n) for p in self.points}:
            ones = [p for p in self.points if (p.group, p.n) == key and p.gpus == 1]
            self.strong_base[key] = baseline(ones, grid_name(key[1]))
        # Weak: the series of equal nodes per GPU (group, N0) that hold runs at two GPU counts or
        # more, or that are the weak target's, each against its 1-GPU run at N0.
        self.weak_base = {}
        for key in {(p.group, p.n0) for p in self.points if p.n0 is not None}:
            members = [p for p in self.points if (p.group, p.n0) == key]
            if len({p.gpus for p in members}) >= 2 or key[1] == WEAK_TARGET["grid_per_gpu"]:
                ones = [p for p in members if p.gpus == 1]
                self.weak_base[key] = baseline(ones, grid_name(key[1]))

    def strong(self, p):
        """(speed-up, efficiency, baseline, note) of a point against the 1-GPU run of its N."""
        base, why = self.strong_base[(p.group, p.n)]
        if base is None:
            return None, None, None, why
        if not p.usable or not p.gpus:
            return None, None, base, ""
        speedup = ratio(base.per_pass, p.per_pass)
        return speedup, base.per_pass / (p.gpus * p.per_pass), base, ""

    def weak(self, p):
        """(N0, efficiency, baseline, note) of a point in a weak series; Nones where it is in none."""
        key = (p.group, p.n0)
        if key not in self.weak_base:
            return None, None, None, ""
        base, why = self.weak_base[key]
        if base is None:
            return p.n0, None, None, why
        if not p.usable:
            return p.n0, None, base, ""
        return p.n0, ratio(base.per_pass, p.per_pass), base, ""

    def targets(self):
        """One verdict per target and group: (group, kind, N, N0, GPUs, least, point, efficiency,
        verdict, note), a line for each run at the target's place, or one "not measured"."""
        out = []
        s, w = STRONG_TARGET, WEAK_TARGET
        weak_n = round(w["grid_per_gpu"] * math.sqrt(w["gpus"]))
        for group in self.groups:
            mine = [p for p in self.points if p.group == group]
            for kind, at, n, n0, gpus, least, where in (
                    ("strong", [p for p in mine if p.n == s["grid"] and p.gpus == s["gpus"]], s["grid"], None,
                     s["gpus"], s["efficiency"], f"{grid_name(s['grid'])} on {s['gpus']} GPUs"),
                    ("weak", [p for p in mine if p.gpus == w["gpus"] and p.n0 == w["grid_per_gpu"]], weak_n,
                     w["grid_per_gpu"], w["gpus"], w["efficiency"],
                     f"{grid_name(w['grid_per_gpu'])} per GPU on {w['gpus']} GPUs ({grid_name(weak_n)})")):
                if not at:
                    out.append((group, kind, n, n0, gpus, least, None, None, "not measured",
                                f"no {BACKEND} run at {where}"))
                    continue
                for p in canonical(at):
                    _, eff, _, note = self.strong(p) if kind == "strong" else self.weak(p)
                    if eff is None:
                        note = note or f"the run at {where} ({p.run.label}): {p.state()}"
                        out.append((group, kind, p.n, n0, gpus, least, p, None, "not measured", note))
                    else:
                        out.append((group, kind, p.n, n0, gpus, least, p, eff, "met" if eff >= least else "missed", ""))
        return out


def target_text(kind, least):
    return f"{kind} scaling >= {least:.0%}"


def gpu_scaling_table(sc):
    t = Table(["scenario", "integrator", "math", "N", "GPUs", "slabs", "processes", "transport", "ms per pass",
               "halo exchange ms per pass", "NCCL all-reduce bus GB/s", "strong speed-up", "strong efficiency",
               "weak: per GPU", "weak efficiency", "target", "run"],
              ["scenario", "integrator", "cuda_math", "grid", "gpus", "slabs", "processes", "transport", "backend",
               "status", "passes_per_frame", "ms_per_pass", "halo_exchange_ms_per_pass_median",
               "halo_exchange_ms_median", "nccl_allreduce_busbw_gbs", "nccl_allreduce_busbw_note", "strong_baseline",
               "strong_speedup", "strong_efficiency", "strong_note", "weak_grid_per_gpu", "weak_nodes_per_gpu",
               "weak_baseline", "weak_efficiency", "weak_note", "target", "cuda_device", "input"])
    verdicts = {}
    for group, kind, _, _, _, least, p, eff, verdict, _ in sc.targets():
        if p is not None:
            verdicts.setdefault(id(p), []).append(f"{target_text(kind, least)}: {verdict}")
    for p in sc.points:
        scenario, integrator, math_ = p.group
        speedup, strong_eff, sbase, snote = sc.strong(p)
        n0, weak_eff, wbase, wnote = sc.weak(p)
        status = "ok" if p.run.ok else p.run.state_text()
        target = "; ".join(verdicts.get(id(p), []))
        gpus = "" if p.gpus is None else str(p.gpus)
        if not p.run.ok:
            time_md = md_escape(status)
        elif p.per_pass is None:
            time_md = "not recorded"
        else:
            time_md = fmt_ms(p.per_pass)
        busbw_md = f"{p.busbw:.4g}" if p.busbw is not None else md_escape(p.busbw_note) if p.run.ok else ""
        t.add([md_escape(scenario), integrator, md_escape(math_), grid_name(p.n), gpus or "not recorded",
               "" if p.slabs is None else str(p.slabs), "" if p.processes is None else str(p.processes),
               md_escape(p.transport), time_md, fmt_ms(p.halo_per_pass), busbw_md,
               md_escape(snote) if snote else fmt_ratio(speedup), fmt_pct(strong_eff),
               "" if n0 is None else grid_name(n0), md_escape(wnote) if wnote else fmt_pct(weak_eff),
               md_escape(target), md_escape(p.run.label)],
              [scenario, integrator, math_, str(p.n), gpus, "" if p.slabs is None else str(p.slabs),
               "" if p.processes is None else str(p.processes), p.transport, p.run.label, status,
               "" if p.passes is None else str(p.passes), csv_num(p.per_pass), csv_num(p.halo_per_pass),
               csv_num(p.halo_frame), csv_num(p.busbw), p.busbw_note if p.run.ok else "",
               sbase.run.label if sbase is not None else "", csv_num(speedup), csv_num(strong_eff), snote,
               "" if n0 is None else str(n0), "" if n0 is None else str(n0 * n0),
               wbase.run.label if wbase is not None else "", csv_num(weak_eff), wnote, target, p.device,
               p.run.source.path])
    return t


def gpu_targets_table(sc):
    t = Table(["scenario", "integrator", "math", "target", "at", "efficiency", "verdict", "run"],
              ["scenario", "integrator", "cuda_math", "target", "grid", "grid_per_gpu", "gpus", "least_efficiency",
               "backend", "efficiency", "verdict", "note"])
    for group, kind, n, n0, gpus, least, p, eff, verdict, note in sc.targets():
        scenario, integrator, math_ = group
        at = (f"{grid_name(n)} on {gpus} GPUs" if kind == "strong"
              else f"{grid_name(n0)} per GPU: {grid_name(n)} on {gpus} GPUs")
        t.add([md_escape(scenario), integrator, md_escape(math_), target_text(kind, least), at, fmt_pct(eff),
               verdict + (f": {md_escape(note)}" if note else ""), md_escape(p.run.label) if p is not None else ""],
              [scenario, integrator, math_, kind, str(n), "" if n0 is None else str(n0), str(gpus), repr(least),
               p.run.label if p is not None else "", csv_num(eff), verdict, note])
    return t


def one_per_gpu_count(points):
    """{GPUs: point} of the points with a time per pass, one per GPU count (canonical)."""
    by_g = {}
    for p in canonical([p for p in points if p.usable and p.gpus]):
        by_g.setdefault(p.gpus, p)
    return by_g


def plot_gpu_scaling(sc, path):
    """Left: time per pass against GPUs (log-log), one line per grid measured at two GPU counts or
    more (strong, solid) and per weak series (dashed), each with its ideal from its 1-GPU run
    (dotted: T(1)/G, and T(1) flat for weak). Right: the efficiencies against the targets. At each
    GPU count, one run: the one of a slab per GPU (canonical)."""
    fig, (ax_t, ax_e) = plt.subplots(1, 2, figsize=(12, 4.8))
    several = len(sc.groups) > 1
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    lines = []  # (kind, group, N or N0, {GPUs: point}, baseline)
    for group, n in sorted({(p.group, p.n) for p in sc.points}, key=lambda k: (sc.groups.index(k[0]), k[1])):
        lines.append(("strong", group, n, one_per_gpu_count([p for p in sc.points if (p.group, p.n) == (group, n)]),
                      sc.strong_base[(group, n)][0]))
    for group, n0 in sorted(sc.weak_base, key=lambda k: (sc.groups.index(k[0]), k[1])):
        lines.append(("weak", group, n0, one_per_gpu_count([p for p in sc.points if (p.group, p.n0) == (group, n0)]),
                      sc.weak_base[(group, n0)][0]))
    lines = [line for line in lines if len(line[3]) >= 2]
    if not lines:
        plt.close(fig)
        return False
    most, top = 2, 1.1
    for i, (kind, group, n, by_g, base) in enumerate(lines):
        c = colours[i % len(colours)]
        gs = sorted(by_g)
        most = max(most, gs[-1])
        name = (grid_name(n) if kind == "strong" else f"weak, {grid_name(n)} per GPU") + (
            f" ({group[1]}, {group[2]})" if several else "")
        style = "o-" if kind == "strong" else "s--"
        ax_t.plot(gs, [by_g[g].per_pass for g in gs], style, color=c, label=name)
        if base is None:
            continue
        span = sorted(set(gs) | {1})
        ideal = [base.per_pass / g for g in span] if kind == "strong" else [base.per_pass] * len(span)
        ax_t.plot(span, ideal, ":", color=c, alpha=0.7)
        effs = [(g, (sc.strong if kind == "strong" else sc.weak)(by_g[g])[1]) for g in gs]
        effs = [(g, e) for g, e in effs if e is not None]
        ax_e.plot([g for g, _ in effs], [e for _, e in effs], style, color=c,
                  label=name if kind == "weak" else f"strong, {name}")
        top = max([top] + [e * 1.05 for _, e in effs])
    ax_t.plot([], [], ":", color="grey", label="ideal: T(1) / G (strong), T(1) (weak)")
    ticks = [g for g in (1, 2, 4, 8, 16, 32, 64, 128) if g <= most]
    for ax in (ax_t, ax_e):
        ax.set_xscale("log", base=2)
        ax.set_xticks(ticks, [str(g) for g in ticks])
        ax.xaxis.set_minor_locator(matplotlib.ticker.NullLocator())
        ax.set_xlabel("GPUs")
        ax.grid(True, which="both", alpha=0.3)
    ax_t.set_yscale("log")
    ax_t.yaxis.set_major_locator(matplotlib.ticker.LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
    ax_t.yaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(lambda v, _: f"{v:g}"))
    ax_t.yaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    ax_t.set_ylabel("ms per pass (median sim_ms / passes)")
    ax_t.set_title("cuda_multi: time per pass against GPUs", fontsize=10)
    ax_t.legend(fontsize=7)
    ax_e.axhline(STRONG_TARGET["efficiency"], color="tab:red", lw=0.8, ls="-.",
                 label=f"strong target {STRONG_TARGET['efficiency']:.0%} ({grid_name(STRONG_TARGET['grid'])}, "
                       f"{STRONG_TARGET['gpus']} GPUs)")
    ax_e.axhline(WEAK_TARGET["efficiency"], color="tab:purple", lw=0.8, ls="-.",
                 label=f"weak target {WEAK_TARGET['efficiency']:.0%} ({grid_name(WEAK_TARGET['grid_per_gpu'])} per "
                       f"GPU, {WEAK_TARGET['gpus']} GPUs)")
    ax_e.set_ylim(0, top)
    ax_e.set_ylabel("efficiency")
    ax_e.set_title("efficiency: strong T(1) / (G T(G)), weak T(1) / T(G)", fontsize=10)
    ax_e.legend(fontsize=7)
    return save_figure(fig, path, dpi=110)


def gpu_scaling_section(data, out, save):
    """The section on cuda_multi's scaling, with gpu_scaling.csv, gpu_scaling_targets.csv and
    gpu_scaling.png; "" where the inputs hold no cuda_multi run (and nothing is written)."""
    sc = GpuScaling(data)
    if not sc.points:
        return ""
    s, w = STRONG_TARGET, WEAK_TARGET
    md = ["## Multi-GPU scaling of cuda_multi\n",
          "One row per cuda_multi run, by scenario, integrator, `cuda_math` and N. The times are the run's own "
          "records: the median `sim_ms` over the measured frames (warm-up dropped) over the frame's passes "
          "(`passes_per_frame`), and `halo_exchange_ms_per_pass_median` (the halo exchanges' time, which runs "
          "alongside the interiors and is not a share of the pass), and NCCL's all-reduce bus bandwidth measured at "
          "the run's start (`nccl_allreduce_busbw_gbs`; copies have none). Strong scaling: speed-up = T(1) / T(G) "
          "and efficiency = T(1) / (G T(G)), against the 1-GPU cuda_multi run of the same N, scenario, integrator "
          "and math. Weak scaling: the runs of equal nodes per GPU (N² / G, N rounded to a whole number: 4096, "
          "5793, 8192, 11585 on 1, 2, 4, 8 GPUs), efficiency = T(1) / T(G) against the 1-GPU run of the series; "
          "shown for a series with runs at two GPU counts or more, and for the target's. Where several runs share a "
          "place, the one with a slab per GPU is the baseline. A missing run or time is said, never filled in.\n"]
    t = gpu_scaling_table(sc)
    md.append(t.markdown())
    md.append(save(t, "gpu_scaling.csv"))
    tt = gpu_targets_table(sc)
    md.append(f"The targets: strong scaling of {grid_name(s['grid'])} on {s['gpus']} GPUs at an efficiency of at "
              f"least {s['efficiency']:.0%}, and weak scaling of {grid_name(w['grid_per_gpu'])} nodes per GPU on "
              f"{w['gpus']} GPUs at least {w['efficiency']:.0%}:\n")
    md.append(tt.markdown())
    md.append(save(tt, "gpu_scaling_targets.csv"))
    caption = ("cuda_multi: ms per pass against GPUs for each grid and weak series measured at two GPU counts or "
               "more, with the ideal, and the efficiencies against the targets")
    if out.write("gpu_scaling.png", lambda p: plot_gpu_scaling(sc, p)):
        md.append(f"![{caption}](gpu_scaling.png)\n")
    else:
        md.append(f"({caption}: no grid or series with times per pass at two GPU counts to plot)\n")
    return "\n".join(md)
