"""The plots (PNG, matplotlib's Agg backend, stored with a 256-colour palette)."""

import io
import math

import numpy as np
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.ticker  # noqa: E402
from PIL import Image  # noqa: E402  (matplotlib's own dependency)

from .common import (APPROXIMATIONS, COMPUTE, CUDA_BACKENDS, INTEGRATORS, PASSTHROUGH_LABEL, READBACK,
    RENDER_PATHS, TABLE2, TABLE_INTEGRATOR, base_of, fmt_ms)
from .tables import path_label


COLOURS = {"cpu_naive": "tab:brown", "cpu_omp": "tab:orange", "cpu_f64": "tab:gray", "cuda_naive": "tab:red",
           "cuda_smem": "tab:green", "gl_tf": "tab:blue", "gl_compute": "tab:purple"}
INTEGRATOR_COLOURS = {"explicit_euler": "tab:blue", "semi_implicit_euler": "tab:orange", "midpoint": "tab:green",
                      "rk4": "tab:red", "verlet": "tab:purple", "midpoint_frozen": "tab:olive",
                      "rk4_frozen": "tab:pink"}


def colour(label):
    return COLOURS.get(base_of(label), "black")


def paper_series(paper, table, column):
    pts = sorted((n, v[0]) for (t, n, c), v in paper.items() if t == table and c == column)
    return [p[0] for p in pts], [p[1] for p in pts]


def ok_series(data, label, integrator, metric="frame"):
    runs = [r for r in data.runs_of(label, integrator) if r.ok and metric in r.stats]
    xs = [r.n for r in runs]
    med = np.array([r.stats[metric][0] for r in runs])
    lo = np.array([r.stats[metric][1] for r in runs])
    hi = np.array([r.stats[metric][2] for r in runs])
    return xs, med, lo, hi


def loglog_axes(ax, title):
    ax.set_xscale("log", base=2)
    ax.set_yscale("log")
    xs = sorted({int(round(x)) for line in ax.get_lines() for x in line.get_xdata()})
    if xs:
        ax.set_xticks(xs, [str(x) for x in xs])
        ax.xaxis.set_minor_locator(matplotlib.ticker.NullLocator())
    ax.set_xlabel("grid N (N x N nodes)")
    ax.set_ylabel("ms per frame")
    ax.set_title(title, fontsize=10)
    ax.grid(True, which="both", alpha=0.3)


def panel_grid(count, width, height):
    """A figure of `count` panels, at most three a row, and its panels (spare axes blanked)."""
    cols = min(3, count)
    rows = math.ceil(count / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(width * cols, height * rows), squeeze=False)
    for ax in list(axes.flat)[count:]:
        ax.axis("off")
    return fig, list(axes.flat)[:count]


def save_figure(fig, path, dpi=100, title=None, title_size=10):
    if title:
        fig.suptitle(title, fontsize=title_size)
    fig.tight_layout()
    png = io.BytesIO()
    fig.savefig(png, dpi=dpi, format="png")
    plt.close(fig)
    write_palette_png(png, path)
    return True


def write_palette_png(png, path):
    """Matplotlib's truecolour PNG again with a 256-colour palette: a plot has few colours, and the
    file takes about a third of the bytes, which keeps results/ small."""
    png.seek(0)
    with Image.open(png) as im:
        im.convert("RGB").quantize(colors=256, method=Image.Quantize.MEDIANCUT).save(path, format="PNG",
                                                                                     optimize=True)


def plot_backends(data, paper, path):
    fig, ax = plt.subplots(figsize=(8, 5.5))
    labels = [l for l in data.labels if l != PASSTHROUGH_LABEL]
    drawn = False
    for label in labels:
        xs, med, lo, hi = ok_series(data, label, TABLE_INTEGRATOR)
        if xs:
            ls = ":" if label.endswith(READBACK) else "-"
            ax.errorbar(xs, med, yerr=[med - lo, hi - med], fmt="o" + ls, color=colour(label), capsize=3,
                        label=f"{label} (ours)")
            drawn = True
    for table, label in [(1, "cpu_naive")] + [(2, l) for _, l in TABLE2]:
        xs, ys = paper_series(paper, table, label)
        if xs:
            ax.plot(xs, ys, "s--", color=colour(label), mfc="none", alpha=0.8, label=f"{label} (paper, Table {table})")
            drawn = True
    if not drawn:
        plt.close(fig)
        return False
    loglog_axes(ax, "explicit Euler: ms per frame (median, bars p10-p90) against grid size")
    ax.legend(fontsize=7, ncol=2)
    return save_figure(fig, path, dpi=110)


def plot_integrators(data, paper, path):
    labels = [l for l in data.labels if l != PASSTHROUGH_LABEL and any(r.ok for r in data.runs_of(l))]
    panels = list(labels)
    if "gl_tf" not in panels:
        panels.insert(0, "gl_tf (paper only)")
    fig, axes = panel_grid(len(panels), 5, 4)
    for ax, label in zip(axes, panels):
        real = label in labels
        for integ in (data.integrators_of(label) if real else []):
            xs, med, lo, hi = ok_series(data, label, integ)
            if xs:
                approx = integ in APPROXIMATIONS
                ax.errorbar(xs, med, yerr=[med - lo, hi - med], fmt="o" + ("-." if approx else "-"),
                            color=INTEGRATOR_COLOURS.get(integ, "black"), capsize=2,
                            label=integ + (" (approx.)" if approx else ""))
        if label.startswith("gl_tf"):
            for integ in INTEGRATORS:
                xs, ys = paper_series(paper, 3, integ)
                if xs:
                    ax.plot(xs, ys, "s--", mfc="none", color=INTEGRATOR_COLOURS[integ], alpha=0.7,
                            label=f"{integ} (paper)")
        loglog_axes(ax, label)
        ax.legend(fontsize=6)
    return save_figure(fig, path, title="integrators: ms per frame (median, bars p10-p90) against grid size",
                       title_size=11)


def plot_sim_render(data, path):
    labels = [l for l in data.labels
              if l != PASSTHROUGH_LABEL and any(r.ok for r in data.runs_of(l, TABLE_INTEGRATOR))]
    if not labels:
        return False
    fig, axes = panel_grid(len(labels), 5, 3.6)
    for ax, label in zip(axes, labels):
        runs = [r for r in data.runs_of(label, TABLE_INTEGRATOR) if r.ok]
        sim = np.array([r.stats["sim"][0] for r in runs])
        ren = np.array([r.stats["render"][0] for r in runs])
        total = sim + ren
        frac_sim = np.divide(sim, total, out=np.zeros_like(sim), where=total > 0)
        frac_ren = np.divide(ren, total, out=np.zeros_like(ren), where=total > 0)
        x = np.arange(len(runs))
        ax.bar(x, 100 * frac_sim, color="tab:blue", label="simulation (median sim_ms)")
        ax.bar(x, 100 * frac_ren, bottom=100 * frac_sim, color="tab:orange", label="rendering (median render_ms)")
        for xi, s, r in zip(x, sim, ren):
            ax.text(xi, 102, f"{fmt_ms(s)}+{fmt_ms(r)}", ha="center", fontsize=6)
        ax.set_xticks(x, [str(r.n) for r in runs])
        ax.set_ylim(0, 112)
        ax.set_xlabel("grid N")
        ax.set_ylabel("% of median sim + median render")
        renders = sorted({str(r.attrs.get("render", "?")) for r in runs})
        ax.set_title(f"{label} (render {', '.join(renders)})", fontsize=9)
        ax.legend(fontsize=6, loc="lower left")
    return save_figure(fig, path, title="explicit Euler: simulation vs rendering (labels: median sim ms + median "
                       "render ms)")


def plot_render_paths(data, path):
    panels = [(b, suffix) for b in CUDA_BACKENDS for suffix in ("", COMPUTE)
              if any(data.has_label(path_label(b, p, suffix)) for p in RENDER_PATHS[1:])]
    if not panels:
        return False
    fig, axes = plt.subplots(1, len(panels), figsize=(6 * len(panels), 4.5), squeeze=False)
    styles = {"interop": "-", "external": "--", "readback": ":"}
    for ax, (base, suffix) in zip(axes.flat, panels):
        labels = [path_label(base, p, suffix) for p in RENDER_PATHS]
        present = [l for l in labels[1:] if data.has_label(l)]
        integ = TABLE_INTEGRATOR if any(data.runs_of(l, TABLE_INTEGRATOR) for l in present) else \
            data.integrators_of(present[0])[0]
        for p, label in zip(RENDER_PATHS, labels):
            for metric, marker in (("frame", "o"), ("render", "^")):
                xs, med, lo, hi = ok_series(data, label, integ, metric)
                if xs and np.all(med > 0):
                    ax.errorbar(xs, med, yerr=[med - lo, hi - med], fmt=marker + styles[p], capsize=2,
                                color=colour(label) if metric == "frame" else "tab:orange",
                                label=f"{label}: {metric}_ms")
        renderer = "compute renderer" if suffix else "GL_POINTS"
        loglog_axes(ax, f"{base}, {integ}, {renderer}: interop (solid), external (dashed), readback (dotted)")
        ax.legend(fontsize=7)
    return save_figure(fig, path)
