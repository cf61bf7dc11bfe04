#!/usr/bin/python3
"""report.py and plot_agreement.py against bad paths and real faults (unittest; CTest runs this
file with /usr/bin/python3).

Each case runs the script as a process of its own and checks what a user sees: the exit status
(2 for an argument or a path that cannot be used, 1 for a failure while writing, 130 when
interrupted), exactly one line on stderr and no traceback, and the disk afterwards: no partial
file, no folder the run created, every file that was there before byte for byte as it was.

The faults are real: a FIFO (os.mkfifo; the child has a timeout, so that a script that blocks on
it fails the test instead of hanging it), a full disk (a small tmpfs mounted here when running as
root where mount works; otherwise that case is skipped and says why), a file-size limit
(RLIMIT_FSIZE, set in the child), a read-only file system (a read-only tmpfs, or a folder without
write permission when not root), /proc, and SIGINT/SIGTERM sent by the child to itself while it
writes.
"""

import contextlib
import os
import resource
import shutil
import stat
import subprocess
import sys
import tempfile
import unittest

import h5py

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
SOURCE_DIR = os.environ.get("SPRINGBENCH_SOURCE_DIR", ROOT)
SCRIPTS = os.path.join(SOURCE_DIR, "scripts")
REPORT_PY = os.path.join(SCRIPTS, "report.py")
PLOT_PY = os.path.join(SCRIPTS, "plot_agreement.py")
PYTHON = "/usr/bin/python3"
sys.path.insert(0, HERE)
from test_report import find_binary  # noqa: E402

BINARY = find_binary()
MANIFEST = ".report_files"
PLOT_MANIFEST = ".plot_agreement_files"
TIMEOUT = 120


def file_size_limit(limit):
    """A preexec_fn that sets RLIMIT_FSIZE in the child: a write past `limit` bytes fails (EFBIG,
    or SIGXFSZ for a program that does not ignore it)."""
    def set_limit():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    return set_limit


def run(script, *args, preexec_fn=None, stdout=subprocess.PIPE, timeout=TIMEOUT):
    try:
        return subprocess.run([PYTHON, script, *args], stdout=stdout, stderr=subprocess.PIPE, text=True,
                              preexec_fn=preexec_fn, timeout=timeout)
    except subprocess.TimeoutExpired:
        raise AssertionError(f"{os.path.basename(script)} {' '.join(args)}: still running after {timeout} s "
                             "(blocked on its input?)")


def tree(folder):
    """Every file and folder under `folder`, hidden ones too: {relative path: bytes of a regular
    file, None for a folder, the file type of anything else (never opened: a FIFO would block)};
    {} if it does not exist."""
    out = {}
    for dirpath, dirnames, filenames in os.walk(folder):
        for d in dirnames:
            out[os.path.relpath(os.path.join(dirpath, d), folder)] = None
        for name in filenames:
            p = os.path.join(dirpath, name)
            mode = os.lstat(p).st_mode
            if stat.S_ISREG(mode):
                with open(p, "rb") as f:
                    out[os.path.relpath(p, folder)] = f.read()
            else:
                out[os.path.relpath(p, folder)] = stat.S_IFMT(mode)
    return out


def free_bytes(folder):
    st = os.statvfs(folder)
    return st.f_bavail * st.f_frsize


@contextlib.contextmanager
def mounted_tmpfs(test, size, read_only=False):
    """A tmpfs of `size` mounted on a fresh folder for the test, unmounted after; skips the test
    (with the reason) where that cannot be done."""
    if os.geteuid() != 0:
        test.skipTest("not root: cannot mount a small tmpfs for a real full or read-only disk")
    point = tempfile.mkdtemp(prefix="report_faults_mnt_")
    options = f"size={size}" + (",ro" if read_only else "")
    p = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", point], capture_output=True, text=True)
    if p.returncode != 0:
        os.rmdir(point)
        test.skipTest(f"mount -t tmpfs failed here: {p.stderr.strip()}")
    try:
        yield point
    finally:
        subprocess.run(["umount", point], check=True)
        os.rmdir(point)


def fill(folder, leave):
    """Fills the file system of `folder` so that about `leave` bytes stay free; the filler's path."""
    filler = os.path.join(folder, "filler")
    with open(filler, "wb") as f:
        f.write(b"\0" * max(0, free_bytes(folder) - leave))
    return filler


class Case(unittest.TestCase):
    def assert_refused(self, p, status, *words):
        """Exit status, one line on stderr naming the problem, no traceback."""
        self.assertEqual(p.returncode, status, p.stderr)
        self.assertNotIn("Traceback", p.stderr)
        self.assertEqual(len(p.stderr.strip().splitlines()), 1, p.stderr)
        for w in words:
            self.assertIn(w, p.stderr)

    def assert_no_partial_files(self, folder):
        partial = [name for name in tree(folder) if ".partial-" in name]
        self.assertEqual(partial, [], f"partial files left in {folder}")


class WithInput(Case):
    """A class's input file, made once by the built springbench (make_input: the command with
    the file's path last), and a fresh folder for each test."""

    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.mkdtemp(prefix="report_faults_")
        cls.input = os.path.join(cls.tmp, "input.h5")
        subprocess.run([BINARY, *cls.make_input, cls.input], check=True, capture_output=True, timeout=TIMEOUT)
        # matplotlib's first import on a machine builds its font cache and says so on stderr: done
        # here, not in a child under a file-size limit.
        subprocess.run([PYTHON, "-c", "import matplotlib.pyplot"], check=True, capture_output=True, timeout=TIMEOUT)

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.tmp, ignore_errors=True)

    def setUp(self):
        self.dir = tempfile.mkdtemp(dir=self.tmp)


@unittest.skipIf(BINARY is None, "springbench is not built (set SPRINGBENCH_BINARY)")
class ReportFaults(WithInput):
    make_input = ["run", "--render", "off", "--backend", "cpu_naive,cpu_omp", "--grid", "8", "--frames", "4",
                  "--warmup", "1", "--threads", "2", "--quiet", "--out"]

    @property
    def sweep(self):
        return self.input

    def report(self, *args, **kw):
        return run(REPORT_PY, self.sweep, *args, **kw)

    def good_report(self, out):
        p = self.report("--out", out)
        self.assertEqual(p.returncode, 0, p.stderr)
        return tree(out)

    # ---- The output folder

    def test_out_is_an_existing_file(self):
        out = os.path.join(self.dir, "REPORT")
        with open(out, "w") as f:
            f.write("the user's\n")
        p = self.report("--out", out)
        self.assert_refused(p, 2, out, "a regular file, not a folder")
        with open(out) as f:
            self.assertEqual(f.read(), "the user's\n")

    def test_out_cannot_be_created(self):
        p = self.report("--out", "/proc/rep")
        self.assert_refused(p, 2, "/proc/rep", "cannot create the folder")
        self.assertFalse(os.path.exists("/proc/rep"))
        a_file = os.path.join(self.dir, "file")
        open(a_file, "w").close()
        p = self.report("--out", os.path.join(a_file, "sub", "r"))
        self.assert_refused(p, 2, "cannot create the folder", "Not a directory")
        self.assertEqual(tree(self.dir), {"file": b""})

    def test_out_on_a_read_only_file_system(self):
        if os.geteuid() == 0:
            with mounted_tmpfs(self, "64k", read_only=True) as ro:
                p = self.report("--out", os.path.join(ro, "r"))
                self.assert_refused(p, 2, "Read-only file system")
                self.assertEqual(tree(ro), {})
        else:
            os.chmod(self.dir, 0o555)
            try:
                p = self.report("--out", os.path.join(self.dir, "r"))
                self.assert_refused(p, 2, "Permission denied")
            finally:
                os.chmod(self.dir, 0o755)
            self.assertEqual(tree(self.dir), {})

    def test_the_users_files_are_never_replaced(self):
        # A folder with the user's own REPORT.md and runs.csv and no manifest of report.py's.
        out = os.path.join(self.dir, "mine")
        os.makedirs(out)
        for name in ("REPORT.md", "runs.csv"):
            with open(os.path.join(out, name), "w") as f:
                f.write(f"the user's {name}\n")
        before = tree(out)
        p = self.report("--out", out)
        self.assert_refused(p, 2, "report.py did not write it", "not replaced")
        self.assertTrue(any(os.path.join(out, name) in p.stderr for name in ("REPORT.md", "runs.csv")), p.stderr)
        self.assertEqual(tree(out), before)

    def test_a_file_its_manifest_does_not_list_is_not_replaced(self):
        out = os.path.join(self.dir, "r")
        self.good_report(out)
        with open(os.path.join(out, MANIFEST)) as f:
            listed = f.read().splitlines()
        with open(os.path.join(out, MANIFEST), "w") as f:  # as if runs.csv were the user's
            f.write("\n".join(n for n in listed if n != "runs.csv") + "\n")
        before = tree(out)
        p = self.report("--out", out)
        self.assert_refused(p, 2, os.path.join(out, "runs.csv"), "report.py did not write it")
        self.assertEqual(tree(out), before)

    def test_regenerating_into_its_own_folder(self):
        out = os.path.join(self.dir, "r")
        first = self.good_report(out)
        with open(os.path.join(out, "notes.txt"), "w") as f:
            f.write("the user's notes\n")
        os.remove(os.path.join(out, "table1.csv"))
        p = self.report("--out", out)
        self.assertEqual(p.returncode, 0, p.stderr)
        again = tree(out)
        self.assertEqual(again.pop("notes.txt"), b"the user's notes\n")
        self.assertEqual(set(again), set(first))
        self.assertEqual(again["table1.csv"], first["table1.csv"])
        self.assert_no_partial_files(out)

    # ---- Faults while writing

    def test_full_disk_leaves_no_folder_and_no_partial_file(self):
        with mounted_tmpfs(self, "256k") as disk:
            filler = fill(disk, 32 * 1024)
            before = tree(disk)
            p = self.report("--out", os.path.join(disk, "r", "report"))
            self.assert_refused(p, 1, "No space left on device")
            self.assertEqual(tree(disk), before)  # no r/, no r/report/, no 0-byte table1.csv
            os.remove(filler)

    def test_full_disk_keeps_the_earlier_report_whole(self):
        with mounted_tmpfs(self, "2m") as disk:
            out = os.path.join(disk, "r")
            self.good_report(out)
            fill(disk, 32 * 1024)
            before = tree(disk)
            p = self.report("--out", out, "--title", "a new title")
            self.assert_refused(p, 1, "No space left on device")
            self.assertEqual(tree(disk), before)

    def test_file_size_limit(self):
        out = os.path.join(self.dir, "r")
        p = self.report("--out", out, preexec_fn=file_size_limit(16 * 1024))
        self.assert_refused(p, 1, "File too large")
        self.assertEqual(tree(self.dir), {})
        self.good_report(out)
        before = tree(self.dir)
        p = self.report("--out", out, "--title", "a new title", preexec_fn=file_size_limit(16 * 1024))
        self.assert_refused(p, 1, "File too large")
        self.assertEqual(tree(self.dir), before)

    def test_interrupted_while_writing(self):
        # The child sends itself the signal when it draws its second plot: files are half made.
        for signal_name in ("SIGINT", "SIGTERM"):
            with self.subTest(signal=signal_name):
                out = os.path.join(self.dir, "r_" + signal_name)
                code = ("import os, signal, sys\n"
                        f"sys.path.insert(0, {SCRIPTS!r})\n"
                        "import report\n"
                        "from springbench_report import cli\n"
                        "draw = cli.plot_integrators\n"
                        "def interrupted(*args):\n"
                        f"    os.kill(os.getpid(), signal.{signal_name})\n"
                        "    return draw(*args)\n"
                        "cli.plot_integrators = interrupted\n"
                        f"sys.exit(report.main([{self.sweep!r}, '--out', {out!r}]))\n")
                p = subprocess.run([PYTHON, "-c", code], capture_output=True, text=True, timeout=TIMEOUT)
                self.assert_refused(p, 130, "interrupted")
                self.assertEqual(tree(self.dir), {})

    def test_full_standard_output(self):
        out = os.path.join(self.dir, "r")
        with open("/dev/full", "w") as full:
            p = self.report("--out", out, stdout=full)
        self.assert_refused(p, 1, "cannot write to standard output")
        self.assertTrue(os.path.isfile(os.path.join(out, "REPORT.md")))  # the report itself is whole

    # ---- Inputs that are not sweep files

    def test_a_folder_or_a_fifo_as_input(self):
        fifo = os.path.join(self.dir, "fifo.h5")
        os.mkfifo(fifo)
        folder = os.path.join(self.dir, "folder.h5")
        os.mkdir(folder)
        out = os.path.join(self.dir, "r")
        for args, words in (([fifo], (fifo, "a FIFO, not a regular file")),
                            ([folder], (folder, "a folder, not a regular file")),
                            ([self.sweep, "--notes", fifo], ("--notes", "a FIFO")),
                            ([self.sweep, "--section", folder], ("--section", "a folder")),
                            ([self.sweep, "--scaling", fifo], ("--scaling", "a FIFO")),
                            ([self.sweep, "--paper", fifo], ("--paper", "a FIFO"))):
            with self.subTest(args=args):
                p = run(REPORT_PY, *args, "--out", out, timeout=30)
                self.assert_refused(p, 2, *words)
                self.assertFalse(os.path.exists(out))

    def test_an_empty_or_foreign_hdf5_file(self):
        empty = os.path.join(self.dir, "empty.h5")
        h5py.File(empty, "w").close()
        foreign = os.path.join(self.dir, "foreign.h5")
        with h5py.File(foreign, "w") as f:
            f.attrs["instrument"] = "a spectrometer"
            f.create_dataset("runs/x", data=[1.0, 2.0])
        out = os.path.join(self.dir, "r")
        for path in (empty, foreign):
            with self.subTest(path=os.path.basename(path)):
                p = run(REPORT_PY, path, "--out", out)
                self.assert_refused(p, 2, path, "not a springbench sweep file")
                self.assertFalse(os.path.exists(out))

    def test_bad_arguments_are_one_line(self):
        for args in ([], [self.sweep], [self.sweep, "--out", self.dir, "--no-such-option"]):
            with self.subTest(args=args):
                self.assert_refused(run(REPORT_PY, *args), 2, "see --help")
        self.assert_refused(run(REPORT_PY, self.sweep, "--out", ""), 2, "--out: the path is empty")
        paper = os.path.join(self.dir, "paper.csv")
        with open(paper, "w") as f:
            f.write("table,grid\n1,x\n")
        self.assert_refused(run(REPORT_PY, self.sweep, "--paper", paper, "--out", os.path.join(self.dir, "r")), 2,
                            "--paper", "not a table of the paper's numbers")
        notes = os.path.join(self.dir, "notes.md")
        with open(notes, "wb") as f:
            f.write(b"\xff\xfe not text")
        self.assert_refused(run(REPORT_PY, self.sweep, "--notes", notes, "--out", os.path.join(self.dir, "r")), 2,
                            "--notes", "not UTF-8 text")
        self.assertEqual(sorted(tree(self.dir)), ["notes.md", "paper.csv"])


@unittest.skipIf(BINARY is None, "springbench is not built (set SPRINGBENCH_BINARY)")
class PlotAgreementFaults(WithInput):
    make_input = ["agree", "--backend", "cpu_naive", "--integrator", "rk4", "--grid", "8", "--frames", "10", "--out"]

    @property
    def agree(self):
        return self.input

    def plot(self, *args, **kw):
        return run(PLOT_PY, self.agree, *args, **kw)

    def test_out_is_an_existing_file_or_cannot_be_created(self):
        out = os.path.join(self.dir, "plots")
        with open(out, "w") as f:
            f.write("the user's\n")
        self.assert_refused(self.plot("--out", out), 2, out, "a regular file, not a folder")
        with open(out) as f:
            self.assertEqual(f.read(), "the user's\n")
        self.assert_refused(self.plot("--out", "/proc/rep"), 2, "/proc/rep", "cannot create the folder")

    def test_the_users_agreement_md_is_never_replaced(self):
        out = os.path.join(self.dir, "plots")
        os.makedirs(out)
        with open(os.path.join(out, "agreement.md"), "w") as f:
            f.write("the user's table\n")
        before = tree(out)
        self.assert_refused(self.plot("--out", out), 2, os.path.join(out, "agreement.md"), "did not write it")
        self.assertEqual(tree(out), before)

    def test_regenerating_into_its_own_folder(self):
        out = os.path.join(self.dir, "plots")
        self.assertEqual(self.plot("--out", out).returncode, 0)
        first = tree(out)
        self.assertIn(PLOT_MANIFEST, first)
        p = self.plot("--out", out)
        self.assertEqual(p.returncode, 0, p.stderr)
        self.assertEqual(tree(out), first)

    def test_file_size_limit(self):
        out = os.path.join(self.dir, "plots")
        self.assert_refused(self.plot("--out", out, preexec_fn=file_size_limit(8 * 1024)), 1, "File too large")
        self.assertEqual(tree(self.dir), {})

    def test_full_disk(self):
        with mounted_tmpfs(self, "128k") as disk:
            fill(disk, 8 * 1024)
            before = tree(disk)
            self.assert_refused(self.plot("--out", os.path.join(disk, "plots")), 1, "No space left on device")
            self.assertEqual(tree(disk), before)

    def test_a_fifo_or_a_folder_as_input(self):
        fifo = os.path.join(self.dir, "fifo.h5")
        os.mkfifo(fifo)
        out = os.path.join(self.dir, "plots")
        self.assert_refused(run(PLOT_PY, fifo, "--out", out, timeout=30), 2, "a FIFO, not a regular file")
        self.assert_refused(run(PLOT_PY, self.dir, "--out", out), 2, "a folder, not a regular file")
        self.assertFalse(os.path.exists(out))


if __name__ == "__main__":
    unittest.main()
