"""The command line and REPORT.md: the sections in order, the CSVs and the manifest of what
was written."""

import os
import re
import sys

import safe_io
from safe_io import OutputFolder

from .common import (agreement_section, DEFAULT_PAPER_CSV, PASSTHROUGH_LABEL, ReportError, TABLE1, TABLE2, TABLE2_EXTRA,
    grid_name, md_escape)
from .files import load, load_paper, load_scaling
from .tables import (scaling_topology, bandwidth_table, cpu_bandwidth_table, cpu_setup_text, diagnostics_section,
    passthrough_values,
    render_path_table, renderers_section, roofline_section, runs_table, scaling_table, table1, table2, table3)
from .plots import plot_backends, plot_integrators, plot_render_paths, plot_sim_render
from .snapshots import snapshots
from .reading import reading
from .environment import environment
from .cards import cross_card_report
from .gpu_scaling import gpu_scaling_section


# The files report.py wrote into its output folder, one a line: it replaces only those.
MANIFEST = ".report_files"


def parse_args(argv):
    p = safe_io.ArgumentParser(
        prog="report.py",
        description="Write REPORT.md (Tables 1-3 beside the paper's numbers, bandwidth, plots, snapshots, the "
                    "environment, a reading of the measurements; cuda_multi's scaling over GPUs where the sweeps "
                    "hold its runs) and CSV copies of its tables from springbench "
                    "sweep files. Run it with /usr/bin/python3, Debian's interpreter with numpy, h5py and "
                    "matplotlib (python3-numpy, python3-h5py, python3-matplotlib); another python3 on the PATH "
                    "may lack them.",
        epilog="example: /usr/bin/python3 scripts/report.py results/run/sweep.h5 --out results/run")
    p.add_argument("inputs", nargs="+", metavar="SWEEP.h5",
                   help="sweep files; several are merged (the same run in two files is an error)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder, e.g. results/<name>")
    p.add_argument("--notes", metavar="FILE.md",
                   help='profiling findings, copied verbatim into the "Notes from profiling" section')
    p.add_argument("--section", action="append", default=[], metavar="FILE.md",
                   help="a generated section copied verbatim under \"Agreement, accuracy and stability\": "
                        "springbench study's <kind>.md, plot_agreement.py's agreement.md (repeatable)")
    p.add_argument("--scaling", action="append", default=[], metavar="FILE.h5",
                   help="a sweep of cpu_omp at one thread count (springbench run --threads T), for the thread-scaling "
                        "table; one file per thread count (repeatable). Read apart from the inputs")
    p.add_argument("--title", help="report title (default: the output folder's name)")
    p.add_argument("--paper", default=DEFAULT_PAPER_CSV, metavar="CSV",
                   help="the paper's tables (default: scripts/paper_tables.csv)")
    return p.parse_args(argv)


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    return safe_io.run("report.py", lambda: write_report(parse_args(argv), argv))


def read_inputs(args):
    """Everything the report reads, read and checked before anything is written."""
    notes_text = safe_io.read_text(args.notes, "--notes") if args.notes else None
    safe_io.check_input(args.paper, "--paper")
    try:
        paper = load_paper(args.paper)
    except (KeyError, ValueError, TypeError) as e:
        raise ReportError(f"--paper {args.paper}: not a table of the paper's numbers ({type(e).__name__}: {e})")
    except (OSError, UnicodeDecodeError) as e:
        raise ReportError(f"--paper {args.paper}: cannot read: {e}")
    data = load(args.inputs)
    if data.cards is not None and args.scaling:
        raise ReportError("--scaling: the inputs come from several machines; the thread-scaling table belongs to "
                          "one machine's report (give that machine's files alone)")
    sections = [(path, safe_io.read_text(path, "--section")) for path in args.section]
    for path in args.scaling:
        safe_io.check_input(path, "--scaling")
    scaling = load_scaling(args.scaling)
    return notes_text, paper, data, sections, scaling


def write_report(args, argv):
    notes_text, paper, data, sections, scaling = read_inputs(args)
    inputs = args.inputs + ([args.notes] if args.notes else []) + list(args.section) + list(args.scaling)
    with OutputFolder(args.out, MANIFEST, "report.py", inputs=inputs) as out:
        what = write_files(args, argv, out, notes_text, paper, data, sections, scaling)
        out.commit()
    safe_io.write_stdout(f"report.py: wrote {os.path.join(args.out, 'REPORT.md')} ({what})\n")
    return 0


def write_files(args, argv, out, notes_text, paper, data, sections, scaling):
    """Writes the report's files into `out` (an OutputFolder, nothing in place until it commits);
    returns what the report covers, for the line that says it was written."""
    title = args.title or os.path.basename(os.path.normpath(args.out))

    def save(table, name):
        out.write(name, table.write_csv)
        return f"CSV: [{name}]({name})\n"

    cmd = " ".join(a if re.fullmatch(r"[\w@%+=:,./-]+", a) else "'" + a.replace("'", "'\\''") + "'" for a in argv)
    if data.cards is not None:
        write_markdown(out, cross_card_report(data, paper, title, cmd, save, notes_text, args.notes, sections))
        return (f"{sum(len(d.runs) for d in data.cards.values())} runs on {len(data.cards)} machines from "
                f"{len(data.sources)} file(s)")
    md = [f"# springbench report: {md_escape(title)}\n"]
    md.append("Made by `scripts/report.py` from these sweep files:\n")
    for s in data.sources:
        md.append(f"- `{s.path}`: {s.run_count} runs, {len(s.sweeps)} sweep(s), {s.size} bytes, sha256 `{s.sha256}`")
    md.append(f"\nThe report's command: `/usr/bin/python3 scripts/report.py {cmd}`\n")
    md.append("How to read a cell: **our median ms per frame (p10-p90)** over the measured frames of the run "
              "(warm-up frames dropped), recomputed from its `frame_ms` dataset (= `sim_ms` + `render_ms`) and "
              "checked against the statistics stored in the run; beside it the paper's number (Tables 1-3 of "
              "Movania & Lin, ISRN Computer Graphics 2012, from `scripts/paper_tables.csv`) and ours/paper. A run "
              "that diverged or failed shows that instead of a time; \"not run\": the backend ran here but not this "
              "case; \"not available here\": no run of the "
              "backend in the input (the note says why, from the sweep's `unavailable_backends`). Speedups x/y are "
              "x's median over y's. Tables 1 and 2 use explicit Euler, as the paper did.\n")

    t1 = table1(data, paper)
    md.append("## Table 1: unoptimised CPU (a) vs OpenMP CPU (b)\n")
    md.append(t1.markdown())
    md.append(cpu_setup_text(data, [l for _, l in TABLE1]))
    md.append(save(t1, "table1.csv"))

    t2 = table2(data, paper)
    extra = " and (e) gl_compute, the GLSL compute-shader backend (not in the paper)" if data.has_label(
        TABLE2_EXTRA[1]) else ""
    md.append(f"## Table 2: OpenMP CPU (a), naive CUDA (b), shared-memory CUDA (c), transform feedback (d){extra}\n")
    md.append(t2.markdown())
    md.append(cpu_setup_text(data, [l for _, l in TABLE2]))
    pt, verbatim = passthrough_values(data)
    if pt:
        md.append("The pass-through column is the measured cost of a transform-feedback pass that only copies the "
                  "state: " + "; ".join(f"{grid_name(n)} from {md_escape(w)}" for n, (_, w) in sorted(pt.items())) + ".\n")
    if verbatim:
        md.append("Pass-through attributes recorded in the sweeps: " + "; ".join(
            f"`{k}` = {md_escape(v)} ({s.name})" for s, k, v in verbatim) + "\n")
    md.append(save(t2, "table2.csv"))

    bt = bandwidth_table(data)
    md.append("### Achieved bandwidth of the GPU rows (explicit Euler)\n")
    md.append("Achieved GB/s = the bytes a frame must move (`bytes_per_frame`) over the median simulation time; the "
              "share is that over the card's device-to-device copy bandwidth measured in the same sweep "
              "(`cuda_copy_bandwidth_gbs`, bytes read + written).\n")
    md.append(bt.markdown())
    md.append(save(bt, "table2_bandwidth.csv"))

    cbt = cpu_bandwidth_table(data)
    if cbt is not None:
        md.append("### Achieved bandwidth of the CPU rows (explicit Euler)\n")
        md.append("Achieved GB/s = the bytes a frame must move (`bytes_per_frame`, the backend's own layout) over the "
                  "median simulation time; the shares are that over the host's STREAM triad measured in the same "
                  "sweep (`host_triad_gbs` with one pinned thread per CPU, and `host_triad_one_thread_gbs`).\n")
        md.append(cbt.markdown())
        md.append(save(cbt, "cpu_bandwidth.csv"))

    md.append("## Thread scaling of cpu_omp\n")
    if args.scaling:
        st, summary = scaling_table(scaling)
        md.append("From " + ", ".join(f"`{p}`" for p in args.scaling) + " (one sweep per thread count, rendering as "
                  "recorded in each run): median simulation ms per frame over the measured frames, speed-up = cpu_omp's "
                  "one-thread median over this one (a variant such as cpu_omp+streaming against plain cpu_omp), "
                  "parallel efficiency = speed-up / threads. Where the runs recorded it "
                  "(cpu_thread_* attributes, over the measured frames' passes): the team's time in rows = every "
                  "thread's time in its block of rows over the passes' fork-to-join time times the team's size, "
                  "imbalance = the slowest thread's time over the mean thread's, thread ns per node = a thread's "
                  "time in rows per node and pass. Efficiency is about the time in rows times one thread's ns per "
                  "node over a team thread's, so the two say whether threads lost time waiting or ran slower. "
                  "Clock probe vs 1 thread (cpu_clock_probe_* attributes, at init): the rate of a chain of "
                  "dependent adds of the run's SIMD width in every team thread at once, over a one-thread run's; "
                  "below 1, the cores ran a slower clock with the team busy, and a thread's node time over one "
                  "thread's times it is what memory, shared caches and cores add.\n")
        md.append(st.markdown())
        topology = scaling_topology(scaling)
        if topology:
            md.append("\n".join(topology) + "\n")
        if summary:
            md.append("At the most threads measured:\n\n" + "\n".join(summary) + "\n")
        md.append(save(st, "thread_scaling.csv"))
    else:
        md.append("_No thread-scaling files were given (`--scaling FILE.h5`, one `springbench run --threads T` sweep "
                  "per thread count; `scripts/gpu_session.sh cpu` makes them)._\n")

    gpu_scaling = gpu_scaling_section(data, out, save)
    if gpu_scaling:
        md.append(gpu_scaling)

    md.append(roofline_section(data, save))
    diagnostics = diagnostics_section(data, save)
    if diagnostics:
        md.append(diagnostics)

    md.append("## Table 3: the integrators\n")
    md.append("The paper timed the five integrators on transform feedback only, so the paper's numbers stand beside "
              "gl_tf's; the other backends' tables have ours alone. Columns marked (approximation) are the one-pass "
              "variants that hold the neighbours at the start-of-step state (docs/user-guide.md, \"The model\"); the paper has no "
              "numbers for them.\n")
    t3_labels = ["gl_tf"] + [l for l in data.labels if l not in ("gl_tf", PASSTHROUGH_LABEL)]
    for label in t3_labels:
        t3 = table3(data, paper, label)
        md.append(f"### Table 3, {label}\n")
        md.append(t3.markdown())
        md.append(save(t3, f"table3_{label}.csv"))

    rp = render_path_table(data)
    md.append("## Render paths of the CUDA backends: interop, external, readback\n")
    if rp is None:
        md.append("No `+external` or `+readback` runs in the input (`springbench run --render-path external|readback`).\n")
    else:
        md.append("interop maps, copies into and unmaps the renderer's buffer every frame; external shares it once "
                  "(external memory, ordered by external semaphores); readback copies to the host and uploads. "
                  "Median ms per frame (p10-p90), and the ratio of each path's median to interop's.\n")
        md.append(rp.markdown())
        md.append(save(rp, "render_paths.csv"))

    md.append(renderers_section(data, save))

    md.append("## Plots\n")
    plots = [("plot_backends.png", "ms per frame against grid size, per backend, ours and the paper's",
              lambda p: plot_backends(data, paper, p)),
             ("plot_integrators.png", "the integrators, per backend", lambda p: plot_integrators(data, paper, p)),
             ("plot_sim_render.png", "the split between simulation and rendering", lambda p: plot_sim_render(data, p)),
             ("plot_render_paths.png", "interop, external and readback, CUDA backends",
              lambda p: plot_render_paths(data, p))]
    for name, caption, fn in plots:
        if out.write(name, fn):
            md.append(f"![{caption}]({name})\n")
        else:
            md.append(f"({caption}: nothing to plot in this input)\n")

    md.append("## Snapshots of the final frame\n")
    md.append(snapshots(data, out))

    md.append("## Reading\n")
    md.append("Generated from the measurements above only: statements of what the numbers show, no explanation of "
              "causes (those belong in the notes from profiling below).\n")
    md.append(reading(data, paper))

    md.extend(agreement_section(sections, "_No agreement or study results were given (`--section FILE.md`; "
                                          "docs/user-guide.md, \"Agreement\")._\n"))
    md.append("## Notes from profiling\n")
    if notes_text is not None:
        md.append(f"From `{args.notes}`:\n")
        md.append(notes_text.rstrip() + "\n")
    else:
        md.append("_No notes file was given (`--notes FILE.md`): this is the place for findings from a profiler. "
                  "Nothing here is generated._\n")

    md.append("## Environment\n")
    md.append(environment(data))

    rt = runs_table(data)
    md.append("## Every run\n")
    md.append(rt.markdown())
    md.append(save(rt, "runs.csv"))

    write_markdown(out, md)
    return f"{len(data.runs)} runs from {len(data.sources)} file(s)"


def write_markdown(out, md):
    def write(path):
        with open(path, "w", encoding="utf-8") as f:
            f.write("\n".join(md))
    out.write("REPORT.md", write)
