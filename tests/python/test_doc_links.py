#!/usr/bin/python3
"""The documentation's links: every relative link in README.md and docs/*.md names a file or folder
of the repository (tracked, or new and not ignored by git), every #anchor names a heading of the
page it points to, no link points at files that results/ does not keep (HDF5 files, Nsight Compute
reports, logs/ and profile/ folders), and README.md stays short."""
import html
import os
import re
import subprocess
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.abspath(os.environ.get("SPRINGBENCH_SOURCE_DIR", os.path.dirname(os.path.dirname(HERE))))
README_MAX_LINES = 250

INLINE_LINK = re.compile(r"!?\[(?:[^\[\]]|\[[^\[\]]*\])*\]\(\s*<?([^)\s>]*)>?(?:\s+\"[^\"]*\")?\s*\)")
REFERENCE_LINK = re.compile(r"^\s{0,3}\[[^\]]+\]:\s*<?(\S+?)>?(?:\s+.*)?$")
CODE_SPAN = re.compile(r"(`+)(?:(?!\1).)+?\1")
HEADING = re.compile(r"^\s{0,3}(#{1,6})\s+(.*?)\s*#*\s*$")
EXTERNAL = re.compile(r"^[a-zA-Z][a-zA-Z0-9+.-]*:")  # http:, https:, mailto:, ...


def documentation_pages():
    pages = [os.path.join(ROOT, "README.md")]
    docs = os.path.join(ROOT, "docs")
    if os.path.isdir(docs):
        pages += sorted(os.path.join(docs, f) for f in os.listdir(docs) if f.endswith(".md"))
    return pages


def prose_lines(path, keep_code_spans=False):
    """(line number, text) of the lines outside fenced code blocks, with code spans removed
    unless asked to keep them."""
    fence = None
    with open(path, encoding="utf-8") as f:
        for number, line in enumerate(f, 1):
            stripped = line.lstrip()
            if fence is None and (stripped.startswith("```") or stripped.startswith("~~~")):
                fence = stripped[:3]
                continue
            if fence is not None:
                if stripped.startswith(fence):
                    fence = None
                continue
            line = line.rstrip("\n")
            yield number, line if keep_code_spans else CODE_SPAN.sub("", line)


def links(path):
    for number, line in prose_lines(path):
        for m in INLINE_LINK.finditer(line):
            yield number, m.group(1)
        m = REFERENCE_LINK.match(line)
        if m:
            yield number, m.group(1)


def slug(heading):
    """The anchor GitHub gives a heading: its text as rendered, lower case, without punctuation
    but hyphens and underscores, spaces as hyphens."""
    text = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", heading)  # a link's text
    text = re.sub(r"<[^>]+>", "", text)  # inline HTML tags; entities such as &lt; stay text
    text = html.unescape(text.replace("`", "").replace("*", ""))
    return re.sub(r"[^\w\- ]", "", text.strip().lower()).replace(" ", "-")


def anchors(path):
    seen = {}
    out = set()
    for _, line in prose_lines(path, keep_code_spans=True):
        m = HEADING.match(line)
        if not m:
            continue
        base = slug(m.group(2))
        count = seen.get(base, 0)
        seen[base] = count + 1
        out.add(base if count == 0 else f"{base}-{count}")
    return out


def repository_paths():
    """Files of the repository relative to ROOT (tracked, or new and not ignored), and the folders
    that hold them; None where ROOT is not a git checkout (then the file system decides)."""
    try:
        listed = subprocess.run(["git", "-C", ROOT, "ls-files", "--cached", "--others", "--exclude-standard", "-z"],
                                check=True, capture_output=True).stdout.decode("utf-8")
    except (OSError, subprocess.CalledProcessError):
        return None
    files = {p for p in listed.split("\0") if p and os.path.exists(os.path.join(ROOT, p))}
    folders = {""}
    for p in files:
        parts = p.split("/")[:-1]
        for i in range(1, len(parts) + 1):
            folders.add("/".join(parts[:i]))
    return files | folders


class DocumentationLinks(unittest.TestCase):
    def setUp(self):
        self.pages = documentation_pages()
        self.in_repository = repository_paths()

    def exists(self, relative):
        if self.in_repository is not None:
            return relative.rstrip("/") in self.in_repository
        return os.path.exists(os.path.join(ROOT, relative))

    def each_local_link(self):
        for page in self.pages:
            for number, target in links(page):
                if not target or EXTERNAL.match(target):
                    continue
                path, _, anchor = target.partition("#")
                where = f"{os.path.relpath(page, ROOT)}:{number}: {target}"
                resolved = page if not path else os.path.normpath(os.path.join(os.path.dirname(page), path))
                yield where, path, resolved, anchor

    def test_every_link_names_a_path_of_the_repository(self):
        broken = []
        for where, path, resolved, _ in self.each_local_link():
            if not path:
                continue
            relative = os.path.relpath(resolved, ROOT)
            if relative.startswith(".."):
                broken.append(f"{where}: outside the repository")
            elif not self.exists(relative):
                broken.append(f"{where}: no such file or folder in the repository")
        self.assertEqual(broken, [], "\n" + "\n".join(broken))

    def test_every_anchor_names_a_heading(self):
        broken = []
        headings = {}
        for where, _, resolved, anchor in self.each_local_link():
            if not anchor or not resolved.endswith(".md") or not os.path.isfile(resolved):
                continue
            if resolved not in headings:
                headings[resolved] = anchors(resolved)
            if anchor not in headings[resolved]:
                broken.append(f"{where}: no heading #{anchor} in {os.path.relpath(resolved, ROOT)}")
        self.assertEqual(broken, [], "\n" + "\n".join(broken))

    def test_no_link_to_what_results_does_not_keep(self):
        # results/ keeps each run's reports, notes, commands, CSVs and plots; its large HDF5
        # files, profiler reports and logs may go, so the documentation does not link to them.
        unkept = []
        for where, path, resolved, _ in self.each_local_link():
            relative = os.path.relpath(resolved, ROOT).replace(os.sep, "/")
            if not relative.startswith("results/"):
                continue
            parts = relative.split("/")
            if relative.endswith((".h5", ".ncu-rep")) or "logs" in parts or "profile" in parts:
                unkept.append(where)
        self.assertEqual(unkept, [], "\n" + "\n".join(unkept))

    def test_readme_is_short(self):
        with open(os.path.join(ROOT, "README.md"), encoding="utf-8") as f:
            lines = f.read().splitlines()
        self.assertLessEqual(len(lines), README_MAX_LINES,
                             f"README.md has {len(lines)} lines; reference belongs in docs/")

    def test_the_checker_sees_links_and_anchors(self):
        # The parsing itself: a link in prose is found, one in code is not, and GitHub's anchors.
        sample = os.path.join(HERE, "fixtures", "doc_links_sample.md")
        found = [t for _, t in links(sample)]
        self.assertEqual(found, ["other.md#a-heading", "../README.md", "#the-sample", "ref.md"])
        self.assertEqual(anchors(sample), {"the-sample", "sweepsk", "plans-and-shards-run---shard", "cpu_omp",
                                           "the-sample-1"})


if __name__ == "__main__":
    unittest.main()
