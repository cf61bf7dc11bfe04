"""The environment of each sweep: host, CPU, GPU, GL, compiler, commit, timers."""

import re

from .common import label_key, md_escape
from .tables import cpu_topology_text


# Sweep attributes shown in the environment section under their own names; any other is listed.
KNOWN_SWEEP_ATTRS = [
    "date", "host", "cpu_model", "cpu_cores", "cpu_physical_cores", "cpu_sockets", "cpu_threads_per_core",
    "numa_nodes", "cpu_l3_cache", "gpu", "cuda_device", "cuda_driver_version",
    "cuda_copy_bandwidth_gbs", "gl_vendor", "gl_renderer", "gl_version", "compiler", "git_commit",
    "springbench_version", "scenario_name", "unavailable_backends", "command_line",
]


NUMBER_IN_TEXT = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")


def timers(runs):
    """One line per distinct timer of these runs: its text with each number (the calibration's
    readings) shown as the range over the runs, the labels that used it and how many runs."""
    groups = {}  # the text with its numbers taken out -> [labels, count, [numbers of each run]]
    for r in sorted(runs, key=lambda r: label_key(r.label)):
        v = r.attrs.get("timer")
        if v in (None, ""):
            continue
        text = str(v)
        g = groups.setdefault(NUMBER_IN_TEXT.sub("#", text), [[], 0, []])
        if r.label not in g[0]:
            g[0].append(r.label)
        g[1] += 1
        g[2].append(NUMBER_IN_TEXT.findall(text))
    lines = []
    for template, (labels, count, numbers) in groups.items():
        pieces = template.split("#")
        text = pieces[0]
        for slot, piece in enumerate(pieces[1:]):
            values = [row[slot] for row in numbers]
            lo, hi = min(values, key=float), max(values, key=float)
            text += (lo if float(lo) == float(hi) else f"{lo} to {hi}") + piece
        lines.append(f"{text} ({', '.join(labels)}; {count} run{'s' if count != 1 else ''})")
    return "\n".join(lines)


def environment(data):
    out = []
    for sweep in data.sweeps:
        runs = [r for r in data.runs.values() if r.sweep is sweep]
        a = sweep.attrs

        def per_label(key):
            """value (labels that recorded it), for each distinct value of a run attribute."""
            vals = {}
            for r in sorted(runs, key=lambda r: label_key(r.label)):
                v = r.attrs.get(key)
                if v not in (None, ""):
                    vals.setdefault(str(v), [])
                    if r.label not in vals[str(v)]:
                        vals[str(v)].append(r.label)
            return "; ".join(f"{v} ({', '.join(ls)})" for v, ls in vals.items())

        rows = [
            ("file", f"`{sweep.source.path}`"),
            ("runs", str(len(runs))),
            ("date", a.get("date", "")),
            ("host", a.get("host", "")),
            ("CPU", a.get("cpu_model", "")),
            ("cores", a.get("cpu_cores", "")),
            ("CPU topology", cpu_topology_text(a) or ""),
            ("threads used", per_label("threads")),
            ("GPU (nvidia-smi: name, driver)", a.get("gpu", "")),
            ("CUDA device", a.get("cuda_device", "")),
            ("CUDA driver", a.get("cuda_driver_version", "")),
            ("measured copy bandwidth, GB/s", a.get("cuda_copy_bandwidth_gbs", "")),
            ("GL vendor", a.get("gl_vendor", "")),
            ("GL renderer", a.get("gl_renderer", "")),
            ("GL version", a.get("gl_version", "")),
            ("compiler", a.get("compiler", "")),
            ("commit", a.get("git_commit", "")),
            ("springbench", a.get("springbench_version", "")),
            ("scenario", a.get("scenario_name", "")),
            ("timers", timers(runs)),
            ("precision", per_label("precision")),
            ("render path", per_label("render_path")),
            ("unavailable backends", "<br>".join(md_escape(x) for x in str(a.get("unavailable_backends")).splitlines())
             or "none" if "unavailable_backends" in a else ""),
        ]
        extra = [(k, v) for k, v in sorted(sweep.own_attrs.items()) if k not in KNOWN_SWEEP_ATTRS]
        text = f"### {sweep.name[0].upper() + sweep.name[1:]}\n\n| | |\n|---|---|\n"
        for k, v in rows + [(f"`{k}`", v) for k, v in extra]:
            shown = "not recorded" if v in (None, "") else (v if k in ("file", "unavailable backends") else md_escape(v))
            text += f"| {k} | {shown} |\n"
        text += f"\nThe command that made this sweep:\n\n```\n{a.get('command_line', '(not recorded)')}\n```\n"
        out.append(text)
    return "\n".join(out)
