#!/usr/bin/python3
"""A short table of what Nsight Compute measured, from the CSV exports that gpu_session.sh profile writes
(`ncu --import R.ncu-rep --page details --csv`, gzipped): one row per profiled kernel launch with
its duration, throughputs, occupancy, the top warp stall reasons and the instruction mix, and the time
the kernel would take at its instruction count if every scheduler issued every cycle (duration x
issue slots busy): no change of latency, occupancy or memory makes it faster than that.

    /usr/bin/python3 scripts/ncu_summary.py DIR [DIR ...] > summary.md
    /usr/bin/python3 scripts/ncu_summary.py --mix DIR [DIR ...] > mix.md

Each DIR holds <backend>_<integrator>.details.csv.gz (and .raw.csv.gz for the instruction mix and
the stall reasons); a DIR that is not a folder, or a malformed, truncated or not regular file,
is one line naming it and exit status 2.
--mix DIR[:N] ...: the executed instruction mix instead, from the SASS source page
(`ncu --import R --page source --print-source sass --csv`, <backend>_<integrator>.source.csv.gz,
written by gpu_session.sh profile): per kernel, the warp instructions executed in
each class of opcode (MIX_CLASSES) per node the kernel updates and as a share of all."""
import contextlib
import csv
import glob
import gzip
import io
import os
import sys

import safe_io

DETAILS = [("Duration", "GPU Speed Of Light Throughput", "Duration"),
           ("SM %", "GPU Speed Of Light Throughput", "Compute (SM) Throughput"),
           ("memory %", "GPU Speed Of Light Throughput", "Memory Throughput"),
           ("DRAM %", "GPU Speed Of Light Throughput", "DRAM Throughput"),
           ("L1/TEX %", "GPU Speed Of Light Throughput", "L1/TEX Cache Throughput"),
           ("L2 %", "GPU Speed Of Light Throughput", "L2 Cache Throughput"),
           ("DRAM GB/s", "Memory Workload Analysis", "Memory Throughput"),
           ("issue slots busy %", "Compute Workload Analysis", "Issue Slots Busy"),
           ("executed IPC", "Compute Workload Analysis", "Executed Ipc Active"),
           ("registers", "Launch Statistics", "Registers Per Thread"),
           ("achieved occupancy %", "Occupancy", "Achieved Occupancy"),
           ("theoretical occupancy %", "Occupancy", "Theoretical Occupancy"),
           ("shared memory per block", "Launch Statistics", "Dynamic Shared Memory Per Block"),
           ("executed instructions (warp)", "Instruction Statistics", "Executed Instructions"),
           ("threads", "Launch Statistics", "Threads")]


class Bad(safe_io.ScriptError):
    pass


def read_csv_gz(path, header='"ID"', what="ncu CSV header"):
    """The rows of a gzipped ncu export from its header line on (ncu prints its own lines first)."""
    safe_io.check_input(path)
    try:
        with gzip.open(path, "rt", newline="") as f:
            text = f.read()
    except (OSError, EOFError, UnicodeDecodeError) as e:
        raise Bad(f"{path}: cannot read: {e}")
    start = text.find(header)
    if start < 0:
        raise Bad(f"{path}: no {what} (ncu's import failed?): {text[:120]!r}")
    return list(csv.reader(io.StringIO(text[start:])))


def details(path):
    rows = read_csv_gz(path)
    head = rows[0]
    col = {name: i for i, name in enumerate(head)}
    kernels = {}
    for r in rows[1:]:
        if len(r) <= col["Metric Value"]:
            continue
        key = (r[col["ID"]], r[col["Kernel Name"]])
        k = kernels.setdefault(key, {"block": r[col["Block Size"]], "grid": r[col["Grid Size"]]})
        k[(r[col["Section Name"]], r[col["Metric Name"]])] = (r[col["Metric Value"]], r[col["Metric Unit"]])
    return kernels


def raw(path):
    """ID -> {metric: value} from the raw page (two header rows: names, units)."""
    rows = read_csv_gz(path)
    names, units = rows[0], rows[1]
    out = {}
    for r in rows[2:]:
        if len(r) == len(names):
            out[r[0]] = {n: (v, u) for n, v, u in zip(names, r, units)}
    return out


def num(v):
    try:
        return float(str(v).replace(",", ""))
    except ValueError:
        return None


def stalls(metrics, top=3):
    """The largest warp stall reasons (cycles per issued instruction)."""
    prefix = "smsp__average_warps_issue_stalled_"
    suffix = "_per_issue_active.ratio"
    found = []
    for name, (v, _) in metrics.items():
        if name.startswith(prefix) and name.endswith(suffix):
            x = num(v)
            if x is not None and x > 0:
                found.append((x, name[len(prefix):-len(suffix)]))
    return ", ".join(f"{n} {x:.2g}" for x, n in sorted(found, reverse=True)[:top])


# Classes of SASS opcodes for --mix, by the opcode's first word; anything else is "other".
MIX_CLASSES = [
    ("fp32 arithmetic", {"FADD", "FMUL", "FFMA", "FMNMX", "FSEL", "FSETP", "FCHK", "FSET", "HFMA2", "HADD2", "HMUL2"}),
    ("special functions (MUFU)", {"MUFU"}),
    ("global loads and stores", {"LDG", "STG", "LD", "ST"}),
    ("local memory (spills)", {"LDL", "STL"}),
    ("shared memory", {"LDS", "STS", "LDSM"}),
    ("shuffles", {"SHFL"}),
    ("moves", {"MOV", "UMOV", "CS2R", "S2R", "S2UR", "MOVM", "PRMT"}),
    ("constants", {"LDC", "ULDC"}),
    ("integer and address", {"IMAD", "IADD3", "LEA", "LOP3", "SHF", "ISETP", "IABS", "IMNMX", "SEL", "VIADD", "UIADD3",
                             "UIMAD", "ULOP3", "USHF", "ULEA", "UISETP", "USEL", "I2F", "F2I", "IMUL", "FLO", "POPC",
                             "PLOP3", "P2R", "R2P", "ISCADD", "VIMNMX", "IDP"}),
    ("control", {"BRA", "BSSY", "BSYNC", "CALL", "RET", "EXIT", "BAR", "WARPSYNC", "NOP", "YIELD", "BMOV", "BREAK",
                 "JMP", "ACQBULK", "PREEXIT", "DEPBAR", "MEMBAR", "ERRBAR", "CCTL"}),
]


def opcode(source):
    """The opcode's first word of a SASS line ("@!P0 FADD.FTZ R1, ..." -> "FADD")."""
    words = source.split()
    if words and words[0].startswith("@"):
        words = words[1:]
    return words[0].split(".")[0] if words else ""


def mix_class(op):
    for name, ops in MIX_CLASSES:
        if op in ops:
            return name
    return "other"


def source_mix(path):
    """{class: warp instructions executed} and their sum from a source-page export."""
    rows = read_csv_gz(path, '"Address","Source"', "SASS source table")
    head = rows[0]
    if "Instructions Executed" not in head:
        raise Bad(f"{path}: no 'Instructions Executed' column")
    src, ex = head.index("Source"), head.index("Instructions Executed")
    counts = {}
    for r in rows[1:]:
        if len(r) <= ex:
            continue
        n = num(r[ex])
        if n:
            c = mix_class(opcode(r[src]))
            counts[c] = counts.get(c, 0) + n
    return counts, sum(counts.values())


def mix_main(dirs):
    """The --mix table: per profiled kernel, warp instructions per updated node by class, and shares."""
    names = [c[0] for c in MIX_CLASSES] + ["other"]
    out = ["Warp instructions executed per 32 nodes updated (one warp's worth of nodes), by opcode class, with the "
           "share of all (ncu's source page, every executed SASS instruction); N from DIR:N or DIR/grid.txt, else the "
           "counts are the kernel's totals.\n",
           "| program | kernel | all | " + " | ".join(names) + " |", "|" + "---|" * (len(names) + 3)]
    for arg in dirs:
        d, _, n_text = arg.partition(":")
        safe_io.check_folder(d)
        n = int(n_text) if n_text.isdigit() else grid_of(d)
        for path in sorted(glob.glob(os.path.join(d, "*.source.csv.gz"))):
            case = os.path.basename(path)[: -len(".source.csv.gz")]
            with malformed(path):
                counts, total = source_mix(path)
            nodes = n * n if n else None
            per = (lambda x: f"{x * 32 / nodes:.4g}") if nodes else (lambda x: f"{x:.4g}")
            cells = [f"{per(counts.get(c, 0))} ({100 * counts.get(c, 0) / total:.1f}%)" if total else "" for c in names]
            out.append(f"| {os.path.basename(os.path.normpath(d))} | {case} | {per(total)} | " + " | ".join(cells) + " |")
    safe_io.write_stdout("\n".join(out) + "\n")
    return 0


def grid_of(d):
    """N of the profiled runs in DIR: DIR/grid.txt (profile_one writes it), else None."""
    path = os.path.join(d, "grid.txt")
    if os.path.lexists(path):
        return int(num(safe_io.read_text(path).strip()) or 0) or None
    return None


def full_issue(m):
    """Duration x issue slots busy, in the duration's unit: the kernel's time if its schedulers issued
    an instruction every cycle; "" where either is missing."""
    duration = m.get(("GPU Speed Of Light Throughput", "Duration"))
    busy = m.get(("Compute Workload Analysis", "Issue Slots Busy"))
    d, b = (num(duration[0]) if duration else None), (num(busy[0]) if busy else None)
    if d is None or b is None:
        return ""
    return f"{d * b / 100:.4g} {duration[1]}".strip()


@contextlib.contextmanager
def malformed(path):
    """A file whose table lacks a column or a value it must have: one line naming it."""
    try:
        yield
    except (KeyError, IndexError, ValueError) as e:
        raise Bad(f"{path}: not the ncu export it should be ({type(e).__name__}: {e})")


def main(argv):
    return safe_io.run("ncu_summary.py", body, argv)


def body(argv):
    if argv and argv[0] in ("-h", "--help"):
        safe_io.write_stdout(__doc__)
        return 0
    if not argv or argv == ["--mix"]:
        raise Bad("usage: " + __doc__.strip().splitlines()[2].strip())
    if argv[0] == "--mix":
        return mix_main(argv[1:])
    out = ["| program | kernel | block | " + " | ".join(d[0] for d in DETAILS) + " | thread instructions per thread | "
           "time at full issue | top stalls (cycles per issue) |", "|" + "---|" * (len(DETAILS) + 6)]
    for d in argv:
        safe_io.check_folder(d)
        for path in sorted(glob.glob(os.path.join(d, "*.details.csv.gz"))):
            case = os.path.basename(path)[: -len(".details.csv.gz")]
            with malformed(path):
                k = details(path)
                kernels = sorted(k.items(), key=lambda x: int(x[0][0]))
            rawpath = path.replace(".details.csv.gz", ".raw.csv.gz")
            with malformed(rawpath):
                r = raw(rawpath) if os.path.lexists(rawpath) else {}
            with malformed(path):
                for (kid, name), m in kernels:
                    cells = []
                    for _, section, metric in DETAILS:
                        v = m.get((section, metric))
                        cells.append("" if v is None else f"{v[0]} {v[1]}".strip())
                    executed = num((m.get(("Instruction Statistics", "Executed Instructions")) or ("",))[0])
                    threads = num((m.get(("Launch Statistics", "Threads")) or ("",))[0])
                    cells.append(f"{executed * 32 / threads:.4g}" if executed and threads else "")
                    cells.append(full_issue(m))
                    short = name.split("::")[-1].split("(")[0]
                    out.append(f"| {os.path.basename(os.path.normpath(d))} | {case}: {short} | {m['block']} | "
                               + " | ".join(cells) + f" | {stalls(r.get(kid, {}))} |")
    safe_io.write_stdout("\n".join(out) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
