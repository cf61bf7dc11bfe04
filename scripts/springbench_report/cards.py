"""The report across cards: sweeps from several machines (each with its card, driver and commit
from the sweep's provenance), Table 2 with one column group per card and the ratios between cards."""

from .common import (agreement_section, TABLE2, TABLE2_EXTRA, TABLE_INTEGRATOR, csv_num, fmt_ms, fmt_ratio, grid_name, md_escape,
    ratio)
from .environment import environment
from .tables import Cell, Table, paper_value


def commits(data):
    out = []
    for s in data.sweeps:
        c = str(s.get("git_commit") or "?")
        if c not in out:
            out.append(c)
    return out


def hosts(data):
    out = []
    for s in data.sweeps:
        h = f"{s.get('host') or '?'} ({s.get('cpu_model') or 'CPU not recorded'})"
        if h not in out:
            out.append(h)
    return out


def card_labels(cards):
    """(short name, full label) per card: the name alone where it is unique among the cards,
    else with its driver; the label adds driver and commit(s)."""
    names = [card for card, _ in cards]
    out = []
    for (card, driver), data in cards.items():
        short = card if names.count(card) == 1 else f"{card} ({driver or 'no driver'})"
        driver_text = f"driver {driver}" if driver else "no GPU driver"
        out.append((short, f"{card}, {driver_text}, commit {', '.join(commits(data))}"))
    return out


def cards_table(data):
    t = Table(["", "card", "driver", "commit", "host (CPU)", "sweeps", "runs", "files"],
              ["number", "card", "driver", "commit", "hosts", "sweeps", "runs", "files"])
    for k, ((card, driver), d) in enumerate(data.cards.items(), 1):
        files = [s.path for s in d.sources]
        row = [f"card{k}", card, driver or "-", ", ".join(commits(d)), "; ".join(hosts(d)), str(len(d.sweeps)),
               str(len(d.runs)), "; ".join(files)]
        t.add([md_escape(x) for x in row[:7]] + [md_escape(", ".join(f"`{f}`" for f in files))], row)
    return t


# What must be the same for two runs' times to be set against each other.
COMPARED = ("render", "scenario_name", "substeps", "precision")


def incomparable(a, b):
    """"" when runs a and b ran alike, else what differs ("render off / on")."""
    diffs = [f"{k} {a.attrs.get(k, '?')} / {b.attrs.get(k, '?')}" for k in COMPARED
             if str(a.attrs.get(k)) != str(b.attrs.get(k))]
    return ", ".join(diffs)


def table2_across_cards(data, paper):
    """One row per Table 2 backend and grid, one column group per card (median ms per frame,
    p10-p90), the paper's number, and every later card's median over every earlier one's."""
    cards = list(data.cards.items())
    labels = card_labels(data.cards)
    columns = [l for _, l in TABLE2]
    if any(d.has_label(TABLE2_EXTRA[1]) for _, d in cards):
        columns.append(TABLE2_EXTRA[1])
    pairs = [(i, j) for i in range(len(cards)) for j in range(i + 1, len(cards))]
    md_h, cs_h = ["backend", "N"], ["backend", "grid"]
    for k, (short, full) in enumerate(labels):
        md_h += [f"{full}: ms (p10-p90)"]
        cs_h += [f"card{k + 1}_status", f"card{k + 1}_median_ms", f"card{k + 1}_p10_ms", f"card{k + 1}_p90_ms"]
    md_h += ["paper (Quadro FX 5800)"]
    cs_h += ["paper_ms"]
    for i, j in pairs:
        md_h += [f"{labels[j][0]} / {labels[i][0]}"]
        cs_h += [f"card{j + 1}_over_card{i + 1}"]
    t = Table(md_h, cs_h)
    for label in columns:
        grids = sorted(set().union(*(d.grids([label], [TABLE_INTEGRATOR]) for _, d in cards)))
        for n in grids:
            md, cs, medians, cells = [md_escape(label), grid_name(n)], [label, str(n)], [], []
            for _, d in cards:
                cell = Cell(d, label, TABLE_INTEGRATOR, n)
                medians.append(cell.median)
                cells.append(cell)
                md.append(cell.markdown(t.notes))
                cs += [cell.csv_status(), csv_num(cell.median), csv_num(cell.p10), csv_num(cell.p90)]
            pv, ptext = paper_value(paper, 2, n, label) if label != TABLE2_EXTRA[1] else (None, "-")
            md.append(ptext)
            cs.append(ptext if pv is not None else "")
            for i, j in pairs:
                differs = (incomparable(cells[j].run, cells[i].run)
                           if cells[i].median is not None and cells[j].median is not None else "")
                r = None if differs else ratio(medians[j], medians[i])
                md.append(f"not comparable {t.notes.ref(f'the runs differ: {differs}')}" if differs else fmt_ratio(r))
                cs.append(f"not comparable: {differs}" if differs else csv_num(r))
            t.add(md, cs)
    return t


def cross_card_report(data, paper, title, cmd, save, notes_text, notes_path, sections):
    """REPORT.md's text for inputs from several machines."""
    md = [f"# springbench report: {md_escape(title)}\n"]
    md.append(f"Made by `scripts/report.py` from these sweep files, measured on {len(data.cards)} machines "
              "(one card each, or no GPU), told apart by the `gpu` attribute of each run's sweep:\n")
    for s in data.sources:
        md.append(f"- `{s.path}`: {s.run_count} runs, {len(s.sweeps)} sweep(s), {s.size} bytes, sha256 `{s.sha256}`")
    md.append(f"\nThe report's command: `/usr/bin/python3 scripts/report.py {cmd}`\n")
    md.append("## The cards\n")
    md.append("Each card's name and driver as nvidia-smi gave them to the sweep (`gpu`), the commit of the programs "
              "(`git_commit`) and the host, from the provenance of the sweeps whose runs are shown (a machine "
              "without a GPU is named by its CPU).\n")
    ct = cards_table(data)
    md.append(ct.markdown())
    md.append(save(ct, "cards.csv"))
    md.append("## Table 2 across cards: median ms per frame, explicit Euler\n")
    md.append("One column group per card: our median ms per frame (p10-p90) over the measured frames, recomputed from "
              "each run's `frame_ms` and checked against its stored statistics, as in the report of one machine; the "
              "paper's number beside them; then each later card's median over each earlier card's (below 1: the "
              "later card is faster). The rows are the paper's Table 2 backends (a) cpu_omp, (b) cuda_naive, "
              "(c) cuda_smem, (d) gl_tf, and gl_compute where a card has it; a cell without a run says why (\"not "
              "run\", or \"not available here\" with the sweep's reason). cpu_omp's row is the host CPU of that "
              "card's machine. Where two cards' runs differ in rendering, scenario, substeps or precision, "
              "the ratio is left out (\"not comparable\", with what differs).\n")
    t2 = table2_across_cards(data, paper)
    md.append(t2.markdown())
    md.append(save(t2, "table2_cards.csv"))
    md.append("## Each card on its own\n")
    md.append("Tables 1-3, bandwidth, plots and the environment of one machine: `scripts/report.py` given only that "
              "card's files (the table above lists them).\n")
    md.append("## Environment\n")
    for (short, full), d in zip(card_labels(data.cards), data.cards.values()):
        md.append(f"### {md_escape(full)}\n")
        md.append(environment(d))
    md.extend(agreement_section(sections, "_No agreement or study results were given (`--section FILE.md`)._\n"))
    md.append("## Notes from profiling\n")
    if notes_text is not None:
        md.append(f"From `{notes_path}`:\n")
        md.append(notes_text.rstrip() + "\n")
    else:
        md.append("_No notes file was given (`--notes FILE.md`). Nothing here is generated._\n")
    return md
