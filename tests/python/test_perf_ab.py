#!/usr/bin/python3
"""Tests of scripts/perf_ab.sh, the A/B perf gate, on this machine for real: a scratch repository
holds this checkout's HEAD as one commit and, on top of it, the planted regression
(tests/python/fixtures/perf_ab_planted_regression.patch: cpu_omp computes every third row twice, about
25-35% more time per frame); perf_ab.sh builds both and must FAIL the planted commit against its
parent, and PASS the parent against itself. Restricted to cpu_omp at 64^2 (explicit and
semi-implicit Euler) to stay within a few minutes: two builds (the second, and any later run's,
mostly ccache hits) and three benchmark phases. Also: a bad ref, a bad option and programs that
refuse the options are one line and exit 2.

    /usr/bin/python3 tests/python/test_perf_ab.py
    /usr/bin/python3 tests/python/test_perf_ab.py PerfAbPlanted.test_same_commit_passes

CTest runs it alone (RUN_SERIAL, tests/CMakeLists.txt): its timings share no core with another test.
"""
import json
import os
import shutil
import subprocess
import sys
import tempfile
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
SCRIPTS = os.path.join(ROOT, "scripts")
SRC = ROOT
PERF_AB = os.path.join(SCRIPTS, "perf_ab.sh")
PATCH = os.path.join(HERE, "fixtures", "perf_ab_planted_regression.patch")
# The planted slow-down is in cpu_omp's row loop; these two one-pass integrators show it most.
FILTER = "^frame/cpu_omp/(explicit_euler|semi_implicit_euler)/64/"
GIT_ID = ["-c", "user.name=perf_ab test", "-c", "user.email=perf_ab@test.invalid", "-c", "commit.gpgsign=false"]


def git(*args, cwd):
    return subprocess.run(["git", *GIT_ID, *args], cwd=cwd, check=True, capture_output=True, text=True).stdout


def is_git_checkout():
    return subprocess.run(["git", "-C", SRC, "rev-parse", "--verify", "-q", "HEAD"], capture_output=True).returncode == 0


def run_perf_ab(*args, cwd):
    p = subprocess.run([PERF_AB, *args], cwd=cwd, capture_output=True, text=True)
    print(f"\n$ perf_ab.sh {' '.join(args)}  -> exit {p.returncode}\n{p.stdout}{p.stderr}", file=sys.stderr)
    return p


class PerfAbErrors(unittest.TestCase):
    """Bad input: one line on stderr, exit 2, before anything is built."""

    def check_error(self, args, needle, cwd=SRC):
        p = subprocess.run([PERF_AB, *args], cwd=cwd, capture_output=True, text=True)
        self.assertEqual(p.returncode, 2, (args, p.stdout, p.stderr))
        self.assertEqual(len(p.stderr.strip().splitlines()), 1, (args, p.stderr))
        self.assertTrue(p.stderr.startswith("perf_ab: error: "), p.stderr)
        self.assertIn(needle, p.stderr)

    @unittest.skipUnless(is_git_checkout(), "the source folder is not a git checkout")
    def test_bad_refs(self):
        self.check_error(["no-such-ref-xyz"], "BASE_REF 'no-such-ref-xyz' is not a commit")
        self.check_error(["HEAD", "no-such-ref-xyz"], "HEAD_REF 'no-such-ref-xyz' is not a commit")
        self.check_error(["HEAD", "HEAD", "HEAD"], "too many refs")

    def test_bad_options(self):
        self.check_error(["--bogus", "HEAD"], "unknown option '--bogus'")
        self.check_error(["--rounds", "2", "--reps", "2", "HEAD"], "the gate needs at least 9")
        self.check_error(["--rounds", "x", "HEAD"], "--rounds: 'x' is not a whole number")
        self.check_error(["--grids", "64,abc", "HEAD"], "--grids: 'abc' is not a grid size")
        self.check_error(["--binaries", "/nonexistent/a", "/nonexistent/b"], "is not an executable file")
        with tempfile.TemporaryDirectory() as d:
            self.check_error(["--out", d, "HEAD"], "exists already")
            self.check_error(["HEAD"], "not inside a git repository", cwd=d)

    def test_a_program_that_refuses_the_options(self):
        # /bin/false exits 1 without writing anything: no results is an error, not a pass.
        self.check_error(["--binaries", "/bin/false", "/bin/false"], "wrote no results")


# A stand-in for springbench_microbench (--binaries): writes Google Benchmark JSON for the names of
# its spec that the filter matches, each repetition at the spec's time times a small jitter (or
# times "slow" in the calls listed in "slow_calls"), and logs each call: the orchestration of
# perf_ab.sh, deterministic and in a second.
FAKE = r"""#!/usr/bin/python3
import json, random, re, sys
spec = json.load(open(sys.argv[0] + ".json"))
args = dict(a.split("=", 1) for a in sys.argv[1:] if a.startswith("--benchmark_") and "=" in a)
with open(spec["log"], "a") as f:
    f.write(spec["side"] + " " + args["--benchmark_filter"] + "\n")
calls = sum(1 for l in open(spec["log"]) if l.split()[0] == spec["side"])
rng = random.Random(calls * 7 + len(spec["side"]))
out = []
for name, t in spec["names"].items():
    full = name + "/manual_time"
    if not re.search(args["--benchmark_filter"], full):
        continue
    k = spec.get("slow", {}).get(name, 1.0) if calls in spec.get("slow_calls", []) or spec.get("always_slow") else 1.0
    for i in range(int(args["--benchmark_repetitions"])):
        out.append({"name": full, "run_name": full, "run_type": "iteration", "repetitions": 2, "repetition_index": i,
                    "iterations": 100, "real_time": t * k * (1 + 0.02 * rng.random()), "cpu_time": t, "time_unit": "ms"})
json.dump({"context": {"fake": spec["side"]}, "benchmarks": out}, open(args["--benchmark_out"], "w"))
"""


class PerfAbOrchestration(unittest.TestCase):
    """perf_ab.sh --binaries with stand-in programs: interleaving, one-sided benchmarks, confirmation."""

    NAMES = {"frame/cpu_omp/rk4/64": 0.1, "frame/gl_tf/rk4/64": 0.5}

    def setUp(self):
        self.dir = tempfile.mkdtemp(prefix="perf_ab_fake_")
        self.log = os.path.join(self.dir, "calls.log")

    def tearDown(self):
        shutil.rmtree(self.dir, ignore_errors=True)

    def fake(self, side, **spec):
        path = os.path.join(self.dir, "fake_" + side)
        with open(path, "w") as f:
            f.write(FAKE)
        os.chmod(path, 0o755)
        with open(path + ".json", "w") as f:
            json.dump({"side": side, "log": self.log, "names": dict(self.NAMES), **spec}, f)
        return path

    def run_ab(self, a, b, *args):
        p = subprocess.run([PERF_AB, "--binaries", a, b, "--backends", "cpu_omp,gl_tf,new_one",
                            "--integrators", "rk4", *args], capture_output=True, text=True)
        with open(self.log) as f:
            calls = [l.split(" ", 1) for l in f.read().splitlines()]
        return p, calls

    def test_interleaved_and_one_sided_benchmarks_listed(self):
        b_spec = {"names": {**self.NAMES, "frame/new_one/rk4/64": 0.2}}
        p, calls = self.run_ab(self.fake("a"), self.fake("b", **b_spec))
        self.assertEqual(p.returncode, 0, p.stdout + p.stderr)
        # Six rounds (the default), the order alternating: A B, B A, A B, ...
        self.assertEqual("".join(side for side, _ in calls), "abba" * 3)
        self.assertIn("added (not in the baseline, not compared): frame/new_one/rk4/64/manual_time", p.stdout)
        self.assertRegex(p.stdout, r"(?m)^perf_gate: 2 compared, 0 regression\(s\).*1 added.* -- pass$")
        self.assertRegex(p.stdout, r"(?m)^perf_ab: pass: no regression")

    def test_a_flag_that_does_not_reproduce_passes(self):
        # B is 40% slower in its first phase only (its calls 1-6): noise, as far as the gate can tell.
        b = self.fake("b", slow={"frame/cpu_omp/rk4/64": 1.4}, slow_calls=list(range(1, 7)))
        p, calls = self.run_ab(self.fake("a"), b)
        self.assertEqual(p.returncode, 0, p.stdout + p.stderr)
        self.assertIn("REGRESSION: frame/cpu_omp/rk4/64/manual_time", p.stdout)  # the first gate's
        self.assertRegex(p.stdout, r"(?m)^perf_ab: pass: what the first gate flagged did not reproduce")
        # The confirmation measured the flagged benchmark alone, interleaved again.
        self.assertEqual([f for _, f in calls[12:]], ["^(frame/cpu_omp/rk4/64)(/|$)"] * 12)
        self.assertEqual("".join(side for side, _ in calls[12:]), "abba" * 3)
        # Without the confirmation the first gate decides.
        os.remove(self.log)
        p, _ = self.run_ab(self.fake("a"), b, "--confirm", "0")
        self.assertEqual(p.returncode, 1, p.stdout)

    def test_a_flag_that_reproduces_once_passes(self):
        # B is 40% slower in its first phase and the first confirmation (its calls 1-12): a slow
        # stretch of the machine can span two phases; the second confirmation clears it.
        b = self.fake("b", slow={"frame/cpu_omp/rk4/64": 1.4}, slow_calls=list(range(1, 13)))
        p, calls = self.run_ab(self.fake("a"), b)
        self.assertEqual(p.returncode, 0, p.stdout + p.stderr)
        self.assertEqual(p.stdout.count("REGRESSION: frame/cpu_omp/rk4/64/manual_time"), 2, p.stdout)
        self.assertIn("perf_ab: confirmation 2 of 2: measuring the 1 flagged benchmark(s) again", p.stdout)
        self.assertRegex(p.stdout, r"(?m)^perf_ab: pass: what the first gate flagged did not reproduce")
        self.assertEqual(len(calls), 36)

    def test_a_regression_that_reproduces_fails(self):
        b = self.fake("b", slow={"frame/gl_tf/rk4/64": 1.3}, always_slow=True)
        out = os.path.join(self.dir, "out")
        p, calls = self.run_ab(self.fake("a"), b, "--out", out)
        self.assertEqual(p.returncode, 1, p.stdout + p.stderr)
        self.assertRegex(p.stdout, r"(?m)^REGRESSION: frame/gl_tf/rk4/64/manual_time: old 5\d\d\.\d us, new 6\d\d\.\d us, \+")
        self.assertRegex(p.stdout, r"(?m)^perf_ab: FAIL: 1 regression\(s\) .*reproduced in 2 confirmation\(s\): frame/gl_tf/rk4/64$")
        self.assertEqual(len(calls), 36)
        self.assertEqual(sorted(os.listdir(out)), ["base.json", "confirm1-base.json", "confirm1-gate.txt",
                                                   "confirm1-head.json", "confirm2-base.json", "confirm2-gate.txt",
                                                   "confirm2-head.json", "gate.txt", "head.json"])


@unittest.skipUnless(is_git_checkout(), "the source folder is not a git checkout (perf_ab.sh builds commits)")
@unittest.skipUnless(shutil.which("cmake") and shutil.which("ninja"), "cmake or ninja is not installed")
class PerfAbPlanted(unittest.TestCase):
    """The real thing: two commits built and timed interleaved on this machine."""

    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.mkdtemp(prefix="perf_ab_test_")
        cls.repo = os.path.join(cls.tmp, "repo")
        os.makedirs(cls.repo)
        # HEAD's committed tree (what CI tests), not the working tree's edits.
        archive = subprocess.run(["git", "-C", SRC, "archive", "HEAD"], check=True, capture_output=True).stdout
        subprocess.run(["tar", "-x", "-C", cls.repo], input=archive, check=True)
        git("init", "-q", cwd=cls.repo)
        git("add", "-A", cwd=cls.repo)
        git("commit", "-q", "-m", "base: this checkout's HEAD", cwd=cls.repo)
        git("apply", PATCH, cwd=cls.repo)
        git("commit", "-q", "-a", "-m", "planted: cpu_omp computes every third row twice", cwd=cls.repo)
        # One scratch folder for every run: the base is built once.
        cls.work = os.path.join(cls.tmp, "work")

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.tmp, ignore_errors=True)

    def perf_ab(self, *refs, out=None):
        args = ["--work", self.work, "--filter", FILTER, "--grids", "64"]
        if out:
            args += ["--out", out]
        return run_perf_ab(*args, *refs, cwd=self.repo)

    def test_build_only_hands_over_both_programs(self):
        # The GPU path: both sides built here, timed elsewhere with --binaries.
        d = os.path.join(self.tmp, "bundle")
        p = run_perf_ab("--work", self.work, "--build-only", d, "HEAD~1", "HEAD", cwd=self.repo)
        self.assertEqual(p.returncode, 0, p.stderr)
        for side in ("base", "head"):
            prog = os.path.join(d, "springbench_microbench_" + side)
            self.assertTrue(os.access(prog, os.X_OK), prog)
            q = subprocess.run([prog, "--backends", "cpu_omp", "--grids", "64", "--benchmark_list_tests=true"],
                               capture_output=True, text=True)
            self.assertIn("frame/cpu_omp/semi_implicit_euler/64/manual_time", q.stdout)
        with open(os.path.join(d, "commits.txt")) as f:
            text = f.read()
        for ref in ("HEAD~1", "HEAD"):
            self.assertIn(git("rev-parse", ref, cwd=self.repo).strip(), text)
        # The two programs differ (the planted patch), and a second call never overwrites them.
        with open(os.path.join(d, "springbench_microbench_base"), "rb") as a, \
                open(os.path.join(d, "springbench_microbench_head"), "rb") as b:
            self.assertNotEqual(a.read(), b.read())
        p = run_perf_ab("--work", self.work, "--build-only", d, "HEAD~1", "HEAD", cwd=self.repo)
        self.assertEqual(p.returncode, 2)
        self.assertIn("exists already", p.stderr)

    # The gate is a statistical test, so it catches the planted slow-down in most runs, not in all:
    # 8 of 10 single runs on the CI VM with one confirmation phase (results/perf-ab-power-20261221;
    # one CI run failed on such a miss), and the second confirmation phase can only lower that. The
    # test asks for a failure in one of up to PLANTED_ATTEMPTS independent runs, so that CI checks
    # the gate can see it without failing on the odd run a load pattern hides it in (0.3^4 ~ 1% at
    # 7 in 10); a gate that cannot see it fails all four.
    PLANTED_ATTEMPTS = 4

    def test_planted_regression_fails(self):
        verdicts = []
        for attempt in range(1, self.PLANTED_ATTEMPTS + 1):
            out = os.path.join(self.tmp, f"planted-{attempt}")
            p = self.perf_ab("HEAD~1", "HEAD", out=out)
            verdicts.append(next((l for l in p.stdout.splitlines() if l.startswith("perf_ab: FAIL") or
                                  l.startswith("perf_ab: pass")), f"exit {p.returncode}"))
            if p.returncode != 0:
                break
        print(f"planted regression: {len(verdicts)} attempt(s): " + " | ".join(verdicts), file=sys.stderr)
        self.assertEqual(p.returncode, 1, f"the planted cpu_omp slow-down passed the A/B gate "
                                          f"{self.PLANTED_ATTEMPTS} times: " + " | ".join(verdicts))
        self.assertRegex(p.stdout, r"(?m)^perf_ab: FAIL: \d regression\(s\) of B = HEAD")
        first = [l for l in p.stdout.splitlines() if l.startswith("REGRESSION: frame/cpu_omp/")]
        self.assertTrue(first, p.stdout)
        for l in first:
            self.assertRegex(l, r"^REGRESSION: frame/cpu_omp/(explicit|semi_implicit)_euler/64/manual_time: "
                                r"old .*, new .*, \+\d+\.\d%, p = ")
        # The confirmation ran and its report was kept beside the first one.
        self.assertTrue(os.path.isfile(os.path.join(out, "confirm1-gate.txt")), os.listdir(out))
        for name in ("base.json", "head.json", "gate.txt"):
            self.assertTrue(os.path.isfile(os.path.join(out, name)), name)
        # Each side has 6 rounds x 2 repetitions of each benchmark (the defaults).
        with open(os.path.join(out, "gate.txt")) as f:
            self.assertRegex(f.read(), r"frame/cpu_omp/semi_implicit_euler/64/manual_time .* 12/12 ")

    def test_same_commit_passes(self):
        p = self.perf_ab("HEAD~1", "HEAD~1")
        self.assertEqual(p.returncode, 0, "the A/B gate failed a commit against itself")
        # Both benchmarks were gated. Under load the first gate may flag one, which the confirmation
        # phase (the gate as CI runs it) must then clear: either way the verdict is a pass.
        self.assertRegex(p.stdout, r"(?m)^perf_gate: 2 compared, ")
        self.assertRegex(p.stdout, r"(?m)^perf_ab: pass: ")
        # Only the two commits were ever built in the shared scratch folder (one commit, once).
        shas = {git("rev-parse", r, cwd=self.repo).strip() for r in ("HEAD~1", "HEAD")}
        built = {d for d in os.listdir(self.work) if os.path.isfile(os.path.join(self.work, d, "built"))}
        self.assertIn(git("rev-parse", "HEAD~1", cwd=self.repo).strip(), built)
        self.assertLessEqual(built, shas)
        # The worktrees the builds used are gone again.
        self.assertEqual(git("worktree", "list", "--porcelain", cwd=self.repo).count("worktree "), 1)


if __name__ == "__main__":
    unittest.main()
