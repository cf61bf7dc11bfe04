#!/usr/bin/python3
"""Draws the deviation curves of a `springbench agree --out FILE.h5` file.

    /usr/bin/python3 scripts/plot_agreement.py agree.h5 --out DIR

One PNG per integrator and grid size (agreement_<integrator>_<N>.png, 256 colours): each backend's largest
position deviation from the float64 CPU model over the frames, relative to the grid's extent,
with the bound that `springbench agree` checks (dashed). Also writes agreement.md, a table of
the result per backend, and .plot_agreement_files, the list of the files it wrote: it replaces no
other file in DIR. Needs Debian's python3-h5py, python3-numpy and python3-matplotlib
(/usr/bin/python3; the python3 first on PATH may lack them).
"""
import argparse
import io
import sys

import safe_io
from safe_io import ScriptError

safe_io.require("plot_agreement", "numpy", "h5py", "matplotlib")
import h5py  # noqa: E402
import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from springbench_report.plots import write_palette_png  # noqa: E402

# The files plot_agreement.py wrote into its output folder, one a line: it replaces only those.
MANIFEST = ".plot_agreement_files"


def attr(f, name):
    return safe_io.attr_text(f.attrs.get(name, ""))


# What h5py raises for a file that is damaged inside (a truncated or overwritten part).
DAMAGED = (OSError, RuntimeError, KeyError, ValueError)


def first_line(e):
    text = str(e.args[0] if isinstance(e, KeyError) and e.args else e).strip()  # KeyError's str() quotes it
    return text.splitlines()[0] if text else type(e).__name__


def read(path):
    """The checked horizon, the command line and {(integrator, n): {backend: (deviation, bound,
    status, worst ratio)}}: everything, read before anything is written, so that a damaged file
    is one line and no half-made output."""
    safe_io.check_input(path)
    try:
        f = h5py.File(path, "r")
    except OSError as e:
        raise ScriptError(f"{path}: not a readable HDF5 file ({first_line(e)})")
    with f:
        if "agree" not in f:
            raise ScriptError(f"{path} holds no /agree group (not a springbench agree file)")
        where = "/"
        try:
            checked, command_line, cases = int(f.attrs["frames"]), attr(f, "command_line"), {}
            for backend in f["agree"]:
                for integrator in f["agree"][backend]:
                    for n in f["agree"][backend][integrator]:
                        where = f"/agree/{backend}/{integrator}/{n}"
                        g = f["agree"][backend][integrator][n]
                        cases.setdefault((integrator, int(n)), {})[backend] = (
                            np.asarray(g["max_deviation"][()]), np.asarray(g["bound"][()]), attr(g, "status"),
                            float(g.attrs["worst_ratio"]))
        except DAMAGED as e:
            raise ScriptError(f"{path}: damaged, cannot read {where} ({first_line(e)})")
    return checked, command_line, cases


def main(argv):
    p = safe_io.ArgumentParser(prog="plot_agreement.py", description=__doc__,
                               formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("agree_file")
    p.add_argument("--out", required=True, help="folder for the PNGs and agreement.md")
    a = p.parse_args(argv)
    checked, command_line, cases = read(a.agree_file)
    with safe_io.OutputFolder(a.out, MANIFEST, "plot_agreement.py", inputs=[a.agree_file]) as out:
        rows = write_files(out, checked, command_line, cases)
        out.commit()
    safe_io.write_stdout(f"plot_agreement: {len(rows)} curves in {a.out}\n")
    return 0


def write_files(out, checked, command_line, cases):
    """The PNGs and agreement.md, into `out` (an OutputFolder); the table's rows."""
    rows = []
    pictures = []
    for (integrator, n), backends in sorted(cases.items(), key=lambda kv: (kv[0][1], kv[0][0])):
        fig, ax = plt.subplots(figsize=(7, 4.2))
        try:
            bound = None
            for backend, (dev, own_bound, status, worst) in sorted(backends.items()):
                if len(dev):
                    ax.semilogy(np.arange(len(dev)), np.maximum(dev, 1e-12), label=backend)
                if bound is None and len(own_bound):
                    bound = own_bound
                k = min(checked, len(dev)) - 1
                rows.append((integrator, n, backend, status, dev[k] if k >= 0 else float("nan"),
                             own_bound[k] if k >= 0 and len(own_bound) > k else float("nan"), worst))
            if bound is not None:
                ax.semilogy(np.arange(len(bound)), bound, "k--", label="bound")
            ax.axvline(checked - 1, color="grey", lw=0.8)
            ax.set_xlabel("frame")
            ax.set_ylabel("largest deviation from float64 / extent")
            ax.set_title(f"{integrator}, {n}x{n}: deviation from the float64 CPU model")
            ax.legend(fontsize=8)
            fig.tight_layout()
            picture = f"agreement_{integrator}_{n}.png"
            png = io.BytesIO()
            fig.savefig(png, format="png", dpi=110)
            out.write(picture, lambda tmp: write_palette_png(png, tmp))
            pictures.append((integrator, n, picture))
        finally:
            plt.close(fig)

    def write_table(path):
        with open(path, "w") as md:
            md.write("## Agreement with the float64 CPU model\n\n"
                     f"Largest position deviation from the float64 model relative to the grid's extent, checked over "
                     f"{checked} frames against the bound `springbench agree` derives from float32 rounding (docs/user-guide.md, "
                     f"\"Agreement\"). Made by `{command_line}`.\n\n")
            md.write(f"| integrator | N | backend | status | deviation at frame {checked - 1} | bound | "
                     "worst deviation/bound |\n|---|---|---|---|---|---|---|\n")
            for r in rows:
                md.write(f"| {r[0]} | {r[1]} | {r[2]} | {r[3]} | {r[4]:.3g} | {r[5]:.3g} | {r[6]:.3g} |\n")
            md.write("\n")
            for integrator, n, picture in pictures:
                md.write(f"![deviation from float64, {integrator}, {n}x{n}]({picture})\n")
    out.write("agreement.md", write_table)
    return rows


if __name__ == "__main__":
    sys.exit(safe_io.run("plot_agreement", main, sys.argv[1:]))
