"""The report's vocabulary: the paper's table layout, the backends' order and labels, and the
formatting of numbers and markdown that every part shares."""

import os
import re

HERE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))  # scripts/
DEFAULT_PAPER_CSV = os.path.join(HERE, "paper_tables.csv")

# The paper's five integrators (Table 3's columns, in its order) and the one-pass approximations.
INTEGRATORS = ["explicit_euler", "semi_implicit_euler", "midpoint", "rk4", "verlet"]
APPROXIMATIONS = ["midpoint_frozen", "rk4_frozen"]
INTEGRATOR_TITLES = {
    "explicit_euler": "explicit Euler",
    "semi_implicit_euler": '"implicit" Euler',
    "midpoint": "midpoint",
    "rk4": "RK4",
    "verlet": "Verlet",
    "midpoint_frozen": "midpoint_frozen (approximation)",
    "rk4_frozen": "rk4_frozen (approximation)",
}
TABLE_INTEGRATOR = "explicit_euler"  # Tables 1 and 2, as in the paper

TABLE1 = [("a", "cpu_naive"), ("b", "cpu_omp")]
TABLE2 = [("a", "cpu_omp"), ("b", "cuda_naive"), ("c", "cuda_smem"), ("d", "gl_tf")]
TABLE2_EXTRA = ("e", "gl_compute")  # shown beside gl_tf when the input has it
# The hook for the measured pass-through cost of transform feedback: runs stored under this label
# (any integrator; explicit_euler preferred), or sweep attributes gl_tf_passthrough_ms_<N>
# (ms per frame at grid N). Any other sweep attribute whose name starts with gl_tf_passthrough is
# listed verbatim. Shown as a Table 2 column only when present.
PASSTHROUGH_LABEL = "gl_tf_passthrough"
PASSTHROUGH_ATTR = re.compile(r"gl_tf_passthrough_ms_(\d+)")

BACKEND_ORDER = ["cpu_naive", "cpu_omp", "cpu_f64", "cuda_naive", "cuda_smem", "gl_tf", "gl_compute"]
GPU_BACKENDS = {"cuda_naive", "cuda_smem", "gl_tf", "gl_compute"}
CUDA_BACKENDS = ["cuda_naive", "cuda_smem"]
READBACK = "+readback"
# The CUDA backends' render paths (--render-path) and the renderers (--renderer): a run's label is
# its backend's name, then "+external" or "+readback" for a path other than interop, then
# "+compute" for the compute renderer (bench/driver/sweep.hpp, run_label).
RENDER_PATHS = ["interop", "external", "readback"]
COMPUTE = "+compute"
# The backends whose ordering is compared with the paper's (interop paths only).
ORDERED_BACKENDS = ["cpu_naive", "cpu_omp", "cuda_naive", "cuda_smem", "gl_tf", "gl_compute"]


class ReportError(Exception):
    pass


def base_of(label):
    return label.split("+", 1)[0]


def label_key(label):
    base, _, suffix = label.partition("+")
    rank = BACKEND_ORDER.index(base) if base in BACKEND_ORDER else len(BACKEND_ORDER)
    return (rank, base, suffix)


def integrator_key(name):
    order = INTEGRATORS + APPROXIMATIONS
    return (order.index(name) if name in order else len(order), name)


def fmt_ms(x):
    if x is None:
        return ""
    if abs(x) >= 1000:
        return f"{x:.0f}"
    return f"{x:.4g}"


def fmt_ratio(x):
    if x is None:
        return ""
    return f"{x:.0f}" if abs(x) >= 1000 else f"{x:.3g}"


def fmt_pct(x):
    if x is None:
        return ""
    return f"{100 * x:.1f}%" if abs(x) >= 0.01 else f"{100 * x:.2g}%"


def csv_num(x):
    return "" if x is None else repr(float(x))


def md_escape(text):
    return str(text).replace("|", "\\|").replace("\r", " ").replace("\n", "<br>")


def grid_name(n):
    return f"{n}²"


def ratio(a, b):
    if a is None or b is None or b == 0:
        return None
    return a / b
