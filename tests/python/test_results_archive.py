#!/usr/bin/python3
"""results/ stays a small archive (unittest; CTest runs this file with /usr/bin/python3).

- Size: the tracked files under results/ take at most 20 MiB.
- NoCopies: no two files hold the same bytes. A file that two reports wrote alike is kept once;
  the other path is a relative symbolic link to it, inside results/.
- NoCode: no source code, scripts or patches (by name, and by a first line or lines that only code
  has), no profiler databases (Nsight Compute, Nsight Systems), and every .gz file unpacks whole.
- MainOutput: what scripts/main.sh writes lies outside results/, in a folder git ignores, so the
  README's main command leaves `git status` clean.
"""

import gzip
import hashlib
import os
import re
import subprocess
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.environ.get("SPRINGBENCH_SOURCE_DIR", os.path.dirname(os.path.dirname(HERE)))
RESULTS = os.path.join(ROOT, "results")
LIMIT_BYTES = 20 * 1024 * 1024

CODE_SUFFIXES = (".c", ".cc", ".cpp", ".cxx", ".cu", ".cuh", ".h", ".hh", ".hpp", ".py", ".sh", ".bash", ".cmake",
                 ".patch", ".diff", ".glsl", ".comp", ".vert", ".frag", ".pl", ".rb", ".js", ".ipynb", ".sbatch",
                 ".ptx", ".cubin", ".fatbin", ".o", ".a", ".so")
CODE_NAMES = ("CMakeLists.txt", "Makefile", "makefile", "sass.txt", "sass.txt.gz")
PROFILER_SUFFIXES = (".ncu-rep", ".nsys-rep", ".qdrep", ".qdstrm", ".nvvp", ".sqlite")
CODE_LINE = re.compile(r"^(#include\s*[<\"]|diff --git |--- a/|\+\+\+ b/|#!\s*/|int main\s*\(|def \w+\(.*\):\s*$|"
                       r"import \w+\s*$|from \w+ import )", re.M)


def tracked_files():
    """(path relative to the root, is a symbolic link) of every file under results/: git's list in a
    checkout, else every file in the folder (a source tree without .git)."""
    try:
        out = subprocess.run(["git", "-C", ROOT, "ls-files", "-z", "--", "results"], capture_output=True,
                             check=True).stdout.decode()
        paths = [p for p in out.split("\0") if p]
    except (OSError, subprocess.CalledProcessError):
        paths = []
        for d, _, names in os.walk(RESULTS):
            paths += [os.path.relpath(os.path.join(d, n), ROOT) for n in names]
    return sorted((p, os.path.islink(os.path.join(ROOT, p))) for p in paths)


class Size(unittest.TestCase):
    def test_at_most_20_mib(self):
        files = tracked_files()
        self.assertGreater(len(files), 0)
        sizes = {p: os.lstat(os.path.join(ROOT, p)).st_size for p, _ in files}
        total = sum(sizes.values())
        biggest = sorted(sizes.items(), key=lambda kv: -kv[1])[:5]
        self.assertLessEqual(total, LIMIT_BYTES, f"results/ holds {total} bytes, over {LIMIT_BYTES} (20 MiB); the "
                             f"largest: {biggest}. Keep the report, CSVs, plots, a few pictures, the commands and "
                             "small inputs (results/README.md)")


class NoCopies(unittest.TestCase):
    def test_no_two_files_hold_the_same_bytes(self):
        seen = {}
        for p, link in tracked_files():
            if link:
                continue
            with open(os.path.join(ROOT, p), "rb") as f:
                digest = hashlib.sha256(f.read()).hexdigest()
            self.assertFalse(digest in seen, f"{p} holds the same bytes as {seen.get(digest)}: keep one, and make "
                                             "the other a relative symbolic link to it")
            seen[digest] = p

    def test_links_point_to_a_kept_file_inside_results(self):
        files = dict(tracked_files())
        for p, link in files.items():
            if not link:
                continue
            target = os.readlink(os.path.join(ROOT, p))
            self.assertFalse(os.path.isabs(target), f"{p} -> {target}: links are relative")
            resolved = os.path.normpath(os.path.join(os.path.dirname(p), target))
            self.assertTrue(resolved.startswith("results/"), f"{p} -> {target}: outside results/")
            self.assertIn(resolved, files, f"{p} -> {target}: not a file results/ keeps")
            self.assertFalse(files[resolved], f"{p} -> {target}: a link to a link; point at the file")


class NoCode(unittest.TestCase):
    def test_no_source_code_scripts_or_patches(self):
        for p, link in tracked_files():
            name = os.path.basename(p)
            bare = name[:-3] if name.endswith(".gz") else name
            self.assertFalse(bare.endswith(CODE_SUFFIXES) or name in CODE_NAMES,
                             f"{p}: code does not belong in results/ (scripts/ or tools/, or the history)")
            if link or name.endswith((".gz", ".png", ".h5", ".xz")):
                continue
            with open(os.path.join(ROOT, p), "rb") as f:
                head = f.read(1 << 16)
            if b"\0" in head:
                continue
            m = CODE_LINE.search(head.decode("utf-8", "replace"))
            self.assertIsNone(m, f"{p}: a line that only code has ({m.group(0).strip() if m else ''!r})")

    def test_no_profiler_databases(self):
        for p, _ in tracked_files():
            self.assertFalse(p.endswith(PROFILER_SUFFIXES),
                             f"{p}: a profiler's database; keep its text summary (scripts/ncu_summary.py)")

    def test_every_gzipped_file_unpacks_whole(self):
        count = 0
        for p, _ in tracked_files():
            if p.endswith(".gz"):
                with gzip.open(os.path.join(ROOT, p), "rb") as f:
                    while f.read(1 << 20):
                        pass
                count += 1
        self.assertGreater(count, 0)


class MainOutput(unittest.TestCase):
    def test_main_writes_into_an_ignored_folder_outside_results(self):
        with open(os.path.join(ROOT, "scripts", "main.sh"), encoding="utf-8") as f:
            m = re.search(r'^out="([^"$]+)/\$\(hostname\)', f.read(), re.M)
        self.assertIsNotNone(m, "scripts/main.sh: no out=\"DIR/$(hostname)-...\" line")
        folder = m.group(1)
        self.assertNotEqual(folder.split("/")[0], "results", "main.sh must not write into results/")
        if not os.path.isdir(os.path.join(ROOT, ".git")) and not os.path.isfile(os.path.join(ROOT, ".git")):
            self.skipTest("not a git checkout: nothing to ask git about")
        example = f"{folder}/host-20270101T000000Z/sweep.h5"
        r = subprocess.run(["git", "-C", ROOT, "check-ignore", "-q", "--no-index", example])
        self.assertEqual(r.returncode, 0, f"git does not ignore {example}: add /{folder}/ to .gitignore")


if __name__ == "__main__":
    unittest.main()
