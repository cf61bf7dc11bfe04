#!/usr/bin/python3
"""Tests of scripts/perf_gate.py (fixtures in tests/python/fixtures/, made by make_fixtures.py) and,
when SPRINGBENCH_MICROBENCH names the springbench_microbench binary, the CI self-gate: a short
real run of the CPU benchmarks, a second run gated against it (it must pass).

    /usr/bin/python3 tests/python/test_perf_gate.py             # everything (the self-gate skips
                                                           # without SPRINGBENCH_MICROBENCH)
    SPRINGBENCH_MICROBENCH=build/bench/springbench_microbench \\
        /usr/bin/python3 tests/python/test_perf_gate.py SelfGate
"""
import contextlib
import io
import itertools
import json
import math
import os
import re
import subprocess
import sys
import tempfile
import time
import unittest

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
SCRIPTS = os.path.join(ROOT, "scripts")
sys.path.insert(0, SCRIPTS)
import perf_gate  # noqa: E402

GATE = os.path.join(SCRIPTS, "perf_gate.py")
FIX = os.path.join(HERE, "fixtures")
PYTHON = "/usr/bin/python3"


def fixture(name):
    return os.path.join(FIX, name)


def run_gate_process(*args):
    """perf_gate.py as CI runs it: a process of its own."""
    p = subprocess.run([PYTHON, GATE, *args], capture_output=True, text=True)
    return p.returncode, p.stdout, p.stderr


def run_gate(*args):
    """perf_gate.main in this process (fast): (exit status, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = perf_gate.main(list(args))
        except SystemExit as e:
            rc = e.code
    return rc, out.getvalue(), err.getvalue()


def brute_force_u_test(x, y):
    """U (by counting pairs) and P(U >= u), P(U <= u) by enumerating every split of the pooled
    values into m and n (the permutation distribution the exact method must reproduce); U of a
    split from the pairs it wins, counted with numpy broadcasting."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    m = len(x)
    u0 = float((x[:, None] > y[None, :]).sum() + 0.5 * (x[:, None] == y[None, :]).sum())
    both = np.concatenate([x, y])
    splits = np.array(list(itertools.combinations(range(len(both)), m)))
    chosen = np.zeros((len(splits), len(both)), bool)
    chosen[np.arange(len(splits))[:, None], splits] = True
    # wins[i, j]: value i beats value j (1), ties with it (1/2), or not (0).
    wins = (both[:, None] > both[None, :]) + 0.5 * (both[:, None] == both[None, :])
    # U of a split: the wins of the chosen values over the others.
    u = np.einsum("si,ij,sj->s", chosen.astype(float), wins, (~chosen).astype(float))
    return u0, float((u >= u0 - 1e-9).mean()), float((u <= u0 + 1e-9).mean())


class UTest(unittest.TestCase):
    """The Mann-Whitney U-test against values computed by hand."""

    def test_complete_separation_3_3(self):
        # Every new value above every baseline value: U = 9 = m n; one split of C(6,3) = 20 does it.
        u, p, method = perf_gate.mann_whitney_u([4, 5, 6], [1, 2, 3], "greater")
        self.assertEqual((u, method), (9.0, "exact"))
        self.assertAlmostEqual(p, 1 / 20, places=15)
        self.assertAlmostEqual(perf_gate.mann_whitney_u([4, 5, 6], [1, 2, 3], "two-sided")[1], 2 / 20, places=15)
        self.assertAlmostEqual(perf_gate.mann_whitney_u([4, 5, 6], [1, 2, 3], "less")[1], 1.0, places=15)

    def test_complete_separation_9_9(self):
        # The smallest one-sided p with 9 repetitions each: 1 / C(18, 9) = 1 / 48620.
        u, p, _ = perf_gate.mann_whitney_u(np.arange(10, 19), np.arange(9), "greater")
        self.assertEqual(u, 81.0)
        self.assertAlmostEqual(p, 1 / 48620, delta=1e-15)

    def test_textbook_example_exact_and_normal(self):
        # scipy.stats.mannwhitneyu's documented example: U1 = 17 (pairs: 19 beats 11,12,17; 22
        # beats all 4; 16 beats 11,12; 29 all 4; 24 all 4 = 3+4+2+4+4). Exact: P(U >= 17) counts
        # the splits of C(9,4) = 126 with U = 20, 19, 18, 17: 1 + 1 + 2 + 3 = 7, so the two-sided
        # p = 14/126 = 1/9. Normal: mu = 10, sigma^2 = 5*4*10/12 = 50/3, z = (7 - 0.5)/sqrt(50/3)
        # = 1.592168..., p = 2 (1 - Phi(z)) = 0.1113468865.
        males, females = [19, 22, 16, 29, 24], [20, 11, 17, 12]
        u, p, method = perf_gate.mann_whitney_u(males, females, "two-sided")
        self.assertEqual((u, method), (17.0, "exact"))
        self.assertAlmostEqual(p, 1 / 9, places=14)
        u, p, method = perf_gate.mann_whitney_u(males, females, "two-sided", method="normal")
        self.assertEqual(method, "normal")
        self.assertAlmostEqual(p, 0.11134688653314041, places=12)
        self.assertAlmostEqual(perf_gate.mann_whitney_u(males, females, "greater", method="normal")[1],
                               0.11134688653314041 / 2, places=12)

    def test_ties_use_the_normal_approximation_with_tie_correction(self):
        # x = 1 2 2 4, y = 2 3 4 5 6. Pooled ranks: 1 -> 1; the three 2s -> 3; 3 -> 5; the two 4s ->
        # 6.5; 5 -> 8; 6 -> 9. R_x = 1 + 3 + 3 + 6.5 = 13.5, U_x = 13.5 - 4*5/2 = 3.5 (pairs: 0 +
        # 0.5 + 0.5 + 2.5). mu = 10; ties t = 3, 2: sum(t^3 - t) = 30, over N(N-1) = 72: 0.416667;
        # sigma^2 = 20/12 (10 - 0.416667) = 15.972222; "less": z = (10 - 3.5 - 0.5)/3.996526 =
        # 1.501304, p = 1 - Phi(z) = 0.066638.
        u, p, method = perf_gate.mann_whitney_u([1, 2, 2, 4], [2, 3, 4, 5, 6], "less")
        self.assertEqual((u, method), (3.5, "normal"))
        z = 6.0 / math.sqrt(20 / 12 * (10 - 30 / 72))
        self.assertAlmostEqual(z, 1.501304, places=5)
        self.assertAlmostEqual(p, 0.5 * math.erfc(z / math.sqrt(2)), places=14)
        self.assertAlmostEqual(p, 0.066638, places=5)
        # Greater is the other tail: z = (3.5 - 10 - 0.5)/sigma.
        p_greater = perf_gate.mann_whitney_u([1, 2, 2, 4], [2, 3, 4, 5, 6], "greater")[1]
        self.assertAlmostEqual(p_greater, 0.5 * math.erfc((-7.0 / math.sqrt(20 / 12 * (10 - 30 / 72))) / math.sqrt(2)), places=14)

    def test_all_equal_gives_p_one(self):
        self.assertEqual(perf_gate.mann_whitney_u([2, 2, 2], [2, 2, 2], "greater")[1], 1.0)

    def test_exact_matches_enumeration(self):
        rng = np.random.default_rng(7)
        for m, n in [(3, 3), (4, 5), (6, 6), (5, 8), (9, 9)]:
            x = rng.normal(size=m) + 0.7
            y = rng.normal(size=n)
            u, ge, le = brute_force_u_test(x, y)
            self.assertEqual(perf_gate.mann_whitney_u(x, y, "greater")[0], u)
            self.assertAlmostEqual(perf_gate.mann_whitney_u(x, y, "greater")[1], ge, places=12)
            self.assertAlmostEqual(perf_gate.mann_whitney_u(x, y, "less")[1], le, places=12)
            self.assertAlmostEqual(perf_gate.mann_whitney_u(x, y, "two-sided")[1], min(1.0, 2 * min(ge, le)), places=12)

    def test_distribution_is_symmetric_and_sums_to_one(self):
        d = perf_gate.exact_u_distribution(9, 9)
        self.assertEqual(len(d), 82)
        self.assertAlmostEqual(d.sum(), 1.0, places=12)
        np.testing.assert_allclose(d, d[::-1], rtol=0, atol=1e-15)


class Gate(unittest.TestCase):
    """The gate on fixture files (see tests/python/fixtures/make_fixtures.py for what each holds)."""

    def test_planted_20_percent_slowdown_fails(self):
        rc, out, _ = run_gate_process(fixture("baseline.json"), fixture("slow20.json"))
        self.assertEqual(rc, 1, out)
        lines = [l for l in out.splitlines() if l.startswith("REGRESSION")]
        self.assertEqual(len(lines), 1, out)
        m = re.match(r"REGRESSION: frame/cpu_naive/rk4/64/manual_time: old ([\d.]+) ms, new ([\d.]+) ms, "
                     r"\+(\d+\.\d)%, p = ([\d.e-]+)$", lines[0])
        self.assertTrue(m, lines[0])
        old, new, change, p = map(float, m.groups())
        self.assertAlmostEqual(new / old - 1, change / 100, places=2)
        self.assertGreater(change, 17)
        self.assertLess(change, 23)
        self.assertLess(p, 0.001)

    def test_threshold_option(self):
        rc, out, _ = run_gate("--threshold", "25%", fixture("baseline.json"), fixture("slow20.json"))
        self.assertEqual(rc, 0, out)
        rc, out, _ = run_gate("--threshold", "0.25", fixture("baseline.json"), fixture("slow20.json"))
        self.assertEqual(rc, 0, out)

    def test_noise_within_the_threshold_passes(self):
        # Includes a benchmark 6% slower with every repetition: significant, but under 10%.
        rc, out, _ = run_gate(fixture("baseline.json"), fixture("noise.json"))
        self.assertEqual(rc, 0, out)
        self.assertIn("0 regression(s)", out)
        row = [l for l in out.splitlines() if "cuda_naive/rk4/2048" in l][0]
        self.assertIn("ok", row)

    def test_improvement_passes_and_is_listed(self):
        rc, out, _ = run_gate(fixture("baseline.json"), fixture("improved.json"))
        self.assertEqual(rc, 0, out)
        self.assertRegex(out, r"improvement: frame/cuda_naive/rk4/2048/manual_time: old .* -2\d\.\d%, p = ")
        self.assertNotIn("REGRESSION", out)

    def test_added_and_missing_are_listed_and_pass(self):
        rc, out, _ = run_gate(fixture("baseline.json"), fixture("added_missing.json"))
        self.assertEqual(rc, 0, out)
        self.assertIn("added (not in the baseline, not compared): frame/cuda_smem/rk4/2048/manual_time", out)
        self.assertIn("missing (in the baseline, not in the new run): frame/gl_tf/midpoint/1024/manual_time", out)
        # --fail-on-missing makes the missing one fail (for a CI job that must run them all).
        rc, _, err = run_gate("--fail-on-missing", fixture("baseline.json"), fixture("added_missing.json"))
        self.assertEqual(rc, 1, err)

    def test_errored_benchmark_is_listed_not_compared(self):
        rc, out, _ = run_gate(fixture("baseline.json"), fixture("errored.json"))
        self.assertEqual(rc, 0, out)
        self.assertIn("error in the new run (not compared): frame/cpu_omp/verlet/32/manual_time: init: out of memory", out)
        rc, _, _ = run_gate("--fail-on-missing", fixture("baseline.json"), fixture("errored.json"))
        self.assertEqual(rc, 1)

    def test_a_benchmark_labelled_diverged_is_an_error_not_a_time(self):
        with tempfile.TemporaryDirectory() as d:
            def write(name, label):
                bench = [{"name": "b", "run_name": "b", "run_type": "iteration", "repetition_index": i,
                          "real_time": 1.0 + 0.01 * i, "cpu_time": 1.0, "time_unit": "ms", "label": label}
                         for i in range(9)]
                with open(os.path.join(d, name), "w") as f:
                    json.dump({"context": {}, "benchmarks": bench}, f)
                return os.path.join(d, name)
            old, new = write("old.json", "block=8x8 diverged"), write("new.json", "block=8x8")
            rc, out, _ = run_gate(old, new)
            self.assertEqual(rc, 0, out)
            self.assertIn("error in the baseline run (not compared): b: labelled diverged", out)
            self.assertNotIn("  b:", out.replace("error in the baseline run (not compared): b:", ""))
            # Nothing was compared: a pass, with a warning, except for a job that must gate.
            self.assertIn("nothing was compared", out)
            rc, out, _ = run_gate("--fail-on-missing", old, new)
            self.assertEqual(rc, 1, out)
            # A label that merely contains the word elsewhere is a label.
            rc, out, _ = run_gate(write("old2.json", "diverged=no block=8x8"), new)
            self.assertNotIn("error in", out)

    def test_time_units_are_converted(self):
        # The same times written in us/ns/s instead of ms/us/ns: no change at all.
        rc, out, _ = run_gate(fixture("baseline.json"), fixture("units.json"))
        self.assertEqual(rc, 0, out)
        for line in out.splitlines():
            if line.startswith("  frame/"):
                self.assertIn(" +0.0% ", line)
        base = perf_gate.load_run(fixture("baseline.json"))
        self.assertAlmostEqual(float(np.median(base.times["frame/cpu_naive/rk4/64/manual_time"])), 2.4e-3, delta=0.05e-3)
        self.assertAlmostEqual(float(np.median(base.times["frame/cpu_omp/verlet/32/manual_time"])), 150e-6, delta=3e-6)
        self.assertAlmostEqual(float(np.median(base.times["frame/gl_tf/midpoint/1024/manual_time"])), 0.042, delta=0.001)
        # Gating a file against itself in reverse units is also unchanged.
        rc, out, _ = run_gate(fixture("units.json"), fixture("baseline.json"))
        self.assertEqual(rc, 0, out)

    def test_both_conditions_are_needed(self):
        with tempfile.TemporaryDirectory() as d:
            def write(name, times, unit="ms"):
                path = os.path.join(d, name)
                bench = [{"name": "b", "run_name": "b", "run_type": "iteration", "repetition_index": i,
                          "real_time": t, "cpu_time": t, "time_unit": unit} for i, t in enumerate(times)]
                with open(path, "w") as f:
                    json.dump({"context": {}, "benchmarks": bench}, f)
                return path
            # The median doubles but the samples overlap almost entirely: not significant.
            old = write("old.json", [1, 1, 1, 1, 1, 2, 2, 2, 2])
            new = write("new.json", [1, 1, 1, 1, 2, 2, 2, 2, 2])
            rc, out, _ = run_gate(old, new)
            self.assertEqual(rc, 0, out)
            self.assertIn("+100.0%", out)
            # Significant (complete separation) but only 5% slower: under the threshold.
            old = write("old2.json", [1.00, 1.001, 1.002, 1.003, 1.004, 1.005, 1.006, 1.007, 1.008])
            new = write("new2.json", [1.05, 1.051, 1.052, 1.053, 1.054, 1.055, 1.056, 1.057, 1.058])
            rc, out, _ = run_gate(old, new)
            self.assertEqual(rc, 0, out)
            # Both: 12% slower, complete separation.
            new = write("new3.json", [1.12, 1.121, 1.122, 1.123, 1.124, 1.125, 1.126, 1.127, 1.128])
            rc, out, _ = run_gate(old, new)
            self.assertEqual(rc, 1, out)
            # Two-sided: p doubles (2/48620), still a regression.
            rc, out, _ = run_gate("--alternative", "two-sided", old, new)
            self.assertEqual(rc, 1, out)
            self.assertIn("p = 4.11e-05", out)

    def test_malformed_file_is_a_clear_one_line_error(self):
        for name, what in (("malformed.json", "not valid JSON"),
                           ("not_benchmark.json", "not a Google Benchmark JSON file"),
                           ("does_not_exist.json", "no such file")):
            rc, out, err = run_gate_process(fixture("baseline.json"), fixture(name))
            self.assertEqual(rc, 2, (name, out, err))
            self.assertEqual(len(err.strip().splitlines()), 1, err)
            self.assertIn(what, err)
            self.assertIn(name, err)
            self.assertTrue(err.startswith("perf_gate: error: "), err)
            # And as the baseline.
            rc, _, err = run_gate(fixture(name), fixture("baseline.json"))
            self.assertEqual(rc, 2, err)

    def test_truncated_or_overwritten_file_is_a_one_line_error(self):
        with open(fixture("baseline.json"), "rb") as fh:
            data = fh.read()
        with tempfile.TemporaryDirectory() as d:
            cases = {"truncated.json": (data[:len(data) // 2], "not valid JSON"),
                     "overwritten.json": (data[:200] + bytes(range(128, 256)) * 4 + data[712:], "not UTF-8 text"),
                     "nested.json": (b"[" * 100000 + b"]" * 100000, "not valid JSON")}
            for name, (content, what) in cases.items():
                path = os.path.join(d, name)
                with open(path, "wb") as fh:
                    fh.write(content)
                for args in ((fixture("baseline.json"), path), (path, fixture("baseline.json"))):
                    rc, out, err = run_gate_process(*args)
                    self.assertEqual(rc, 2, (name, out, err))
                    self.assertEqual(len(err.strip().splitlines()), 1, err)
                    self.assertTrue(err.startswith(f"perf_gate: error: {path}: "), err)
                    self.assertIn(what, err)

    def test_bad_entries_are_errors(self):
        with tempfile.TemporaryDirectory() as d:
            cases = [
                ({"name": "b", "run_type": "iteration", "real_time": 1, "time_unit": "minutes"}, "unknown time_unit"),
                ({"name": "b", "run_type": "iteration", "real_time": "fast", "time_unit": "ms"}, "real_time"),
                ({"run_type": "iteration"}, "not a benchmark entry"),
            ]
            for entry, what in cases:
                path = os.path.join(d, "bad.json")
                with open(path, "w") as f:
                    json.dump({"benchmarks": [entry] * 9}, f)
                rc, _, err = run_gate(fixture("baseline.json"), path)
                self.assertEqual(rc, 2, err)
                self.assertIn(what, err)
                self.assertEqual(len(err.strip().splitlines()), 1, err)

    def test_too_few_repetitions_is_said_clearly(self):
        rc, _, err = run_gate(fixture("baseline.json"), fixture("few_reps.json"))
        self.assertEqual(rc, 2)
        self.assertIn("has 3 repetition(s)", err)
        self.assertIn("needs at least 9", err)
        self.assertIn("--benchmark_repetitions=9", err)
        self.assertEqual(len(err.strip().splitlines()), 1, err)
        rc, _, err = run_gate(fixture("baseline.json"), fixture("aggregates_only.json"))
        self.assertEqual(rc, 2)
        self.assertIn("only aggregate entries", err)
        # With --min-repetitions 3 the file is usable.
        rc, out, err = run_gate("--min-repetitions", "3", fixture("baseline.json"), fixture("few_reps.json"))
        self.assertIn(rc, (0, 1), err)

    def test_bad_options(self):
        for args in (["--threshold", "abc"], ["--alpha", "2"], ["--alternative", "less"], ["only_one.json"]):
            rc, _, err = run_gate(*args, *([fixture("baseline.json")] * (2 if len(args) != 1 else 0)))
            self.assertEqual(rc, 2, (args, err))
            self.assertEqual(len(err.strip().splitlines()), 1, err)

    def test_merge_joins_repetitions(self):
        with tempfile.TemporaryDirectory() as d:
            out = os.path.join(d, "merged.json")
            p = subprocess.run([PYTHON, GATE, "merge", out, fixture("few_reps.json"), fixture("few_reps.json"),
                                fixture("few_reps.json")], capture_output=True, text=True)
            self.assertEqual(p.returncode, 0, p.stderr)
            run = perf_gate.load_run(out)
            self.assertEqual({len(t) for t in run.times.values()}, {9})
            with open(out) as f:
                doc = json.load(f)
            idx = [b["repetition_index"] for b in doc["benchmarks"] if b["run_name"] == "frame/cpu_naive/rk4/64/manual_time"]
            self.assertEqual(idx, list(range(9)))
            rc, out_text, err = run_gate(fixture("baseline.json"), out)
            self.assertIn(rc, (0, 1), err)
            p = subprocess.run([PYTHON, GATE, "merge", out, fixture("malformed.json")], capture_output=True, text=True)
            self.assertEqual(p.returncode, 2)


MICROBENCH = os.environ.get("SPRINGBENCH_MICROBENCH", "")


class CommittedBaselines(unittest.TestCase):
    """Every results/baselines/<card>.json is one the gate can use, made by one commit, with the
    .md beside it naming the same card and commit (a baseline with a diverged or failed benchmark,
    too few repetitions, a lowered SM clock or no provenance must not land)."""

    DIR = os.path.join(ROOT, "results", "baselines")

    def baselines(self):
        return sorted(os.path.join(self.DIR, f) for f in os.listdir(self.DIR) if f.endswith(".json"))

    def test_each_baseline_is_valid_and_described(self):
        paths = self.baselines()
        self.assertTrue(paths, "no baseline committed")
        for path in paths:
            with self.subTest(baseline=os.path.basename(path)):
                run = perf_gate.load_run(path)
                perf_gate.check_repetitions(run, 9)
                self.assertEqual(run.errors, {}, "a benchmark failed or diverged")
                self.assertTrue(run.times)
                commit = run.context.get("springbench_commit", "")
                self.assertRegex(commit, r"^[0-9a-f]{12}$", "no commit, or built from a dirty tree")
                with open(path) as f:
                    doc = json.load(f)
                # The card's file name is its nvidia-smi name, as make_gpu_baseline.sh writes it.
                card = doc["context"]["gpu"].split(",")[0].strip()
                slug = re.sub(r"[^a-z0-9]+", "-", card.lower()).strip("-")
                self.assertEqual(os.path.basename(path), slug + ".json")
                clocks = {b.get("sm_clock_mhz") for b in doc["benchmarks"] if b.get("run_type") == "iteration"}
                self.assertNotIn(None, clocks, "a repetition without sm_clock_mhz")
                self.assertEqual(len(clocks), 1, f"the SM clock changed between repetitions: {sorted(clocks)}")
                with open(path[:-5] + ".md") as f:
                    md = f.read()
                self.assertIn(f"- card: {card}\n", md)
                self.assertIn(f"commit {commit} ", md)
                self.assertIn("make_gpu_baseline.sh", md)
                self.assertIn("; finished\n", md)


class MakeBaselineRefusesDirtyBuilds(unittest.TestCase):
    """make_gpu_baseline.sh reads the program's commit first and refuses one built from a dirty tree,
    which CommittedBaselines would refuse only after the GPU time was spent. A stand-in nvidia-smi
    and springbench_microbench (shell scripts) let it run here; past the check the stand-in lists no
    benchmark, so the script's next error says the check was passed."""

    SCRIPT = os.path.join(SCRIPTS, "make_gpu_baseline.sh")

    def run_script(self, version_line, **env):
        with tempfile.TemporaryDirectory() as tmp:
            smi = os.path.join(tmp, "nvidia-smi")
            with open(smi, "w") as f:
                f.write('#!/bin/sh\necho "NVIDIA Test Card, 1.0, 1 MiB, 00000000:00:00.0"\n')
            mb = os.path.join(tmp, "springbench_microbench")
            with open(mb, "w") as f:
                f.write('#!/bin/sh\n[ "$1" = --version ] && { %s; exit 0; }\nexit 0\n' % version_line)
            for path in (smi, mb):
                os.chmod(path, 0o755)
            out = os.path.join(tmp, "out")
            e = dict(os.environ, PATH=tmp + os.pathsep + os.environ["PATH"], OUT=out, MICROBENCH=mb, PYTHON=PYTHON)
            e.pop("BASELINE_ALLOW_DIRTY", None)
            e.update(env)
            p = subprocess.run(["bash", self.SCRIPT], capture_output=True, text=True, env=e, timeout=60)
            written = sorted(os.listdir(out)) if os.path.isdir(out) else []
            return p, written

    def test_a_dirty_build_is_refused_before_anything_runs(self):
        p, written = self.run_script("echo 'springbench_microbench 0.1.0 (0123456789ab-dirty)'")
        self.assertEqual(p.returncode, 2, p.stderr)
        self.assertEqual(len(p.stderr.strip().splitlines()), 1, p.stderr)
        self.assertIn("0123456789ab-dirty", p.stderr)
        self.assertIn("uncommitted changes", p.stderr)
        self.assertEqual(written, [], "nothing is written for a refused build")

    def test_a_clean_build_and_an_allowed_dirty_one_pass_the_check(self):
        for version, env in (("0123456789ab", {}), ("0123456789ab-dirty", {"BASELINE_ALLOW_DIRTY": "1"})):
            with self.subTest(version=version):
                p, _ = self.run_script(f"echo 'springbench_microbench 0.1.0 ({version})'", **env)
                self.assertEqual(p.returncode, 2, p.stderr)
                self.assertIn("no benchmark selected", p.stderr)
                self.assertNotIn("uncommitted", p.stderr)

    def test_a_program_that_does_not_say_its_commit_is_refused(self):
        p, _ = self.run_script("echo 'something else'")
        self.assertEqual(p.returncode, 2, p.stderr)
        self.assertIn("does not say which commit", p.stderr)


@unittest.skipUnless(MICROBENCH, "SPRINGBENCH_MICROBENCH is not set (the CTest test perf_self_gate sets it)")
class SelfGate(unittest.TestCase):
    """The whole path on this machine's CPU: springbench_microbench --short twice, gated.

    Two shared, noisy cores: the test runs alone (CTest RUN_SERIAL), OpenMP threads sleep rather
    than spin while they wait (OMP_WAIT_POLICY=passive, unless set), and a regression the gate
    finds must reproduce: the benchmarks it names are measured again, baseline and new side by
    side (one benchmark at a time), up to CONFIRMATIONS times, and the test fails only for a
    benchmark that regresses every time. A confirmation measures each side in PROCESSES processes
    of a few repetitions, interleaved and in alternating order, merged into one file a side: the
    repetitions of one process share its threads' placement on the cores, which can hold a whole
    process slow on a shared machine. The binary is the same on both sides, so a regression here
    is noise or a broken path; a real one reproduces.
    """

    CONFIRMATIONS = 3
    PROCESSES = 3  # per side and confirmation, 3 repetitions each: the gate's 9

    def setUp(self):
        self.dir = tempfile.mkdtemp(prefix="perf_self_gate_")
        self.env = dict(os.environ)
        self.env.setdefault("OMP_WAIT_POLICY", "passive")

    def test_the_program_says_its_commit(self):
        # What make_gpu_baseline.sh reads to refuse a dirty build (MakeBaselineRefusesDirtyBuilds).
        p = subprocess.run([MICROBENCH, "--version"], capture_output=True, text=True)
        self.assertEqual(p.returncode, 0, p.stderr)
        self.assertRegex(p.stdout, r"^springbench_microbench \S+ \([0-9a-f]{12}(-dirty)?\)\n$")

    def microbench(self, out, *args):
        cmd = [MICROBENCH, "--short", f"--benchmark_out={out}", "--benchmark_out_format=json", *args]
        p = subprocess.run(cmd, capture_output=True, text=True, env=self.env)
        self.assertEqual(p.returncode, 0, f"{' '.join(cmd)}: exit {p.returncode}\n{p.stderr[-3000:]}")
        return out

    def test_bad_option_is_one_line(self):
        for args in (["--bogus"], ["--grids", "2"], ["--integrators", "nope"], ["--backends", "nope"],
                     ["--benchmark_nonsense=1"], ["--benchmark_repetitions=abc"], ["--warmup"]):
            p = subprocess.run([MICROBENCH, *args], capture_output=True, text=True, env=self.env)
            self.assertEqual(p.returncode, 2, (args, p.stderr))
            self.assertEqual(len(p.stderr.strip().splitlines()), 1, (args, p.stderr))
            self.assertTrue(p.stderr.startswith("springbench_microbench: error: "), p.stderr)

    def test_a_grid_that_diverges_within_its_run_has_no_timings(self):
        # The paper scenario run on to 400 frames: explicit Euler blows up before the end of an
        # episode (the sweep measures it at frame 164-235), the other integrators do not.
        with open(os.path.join(ROOT, "bench", "scenarios", "paper.json")) as f:
            sc = json.load(f)
        sc["frames"] = 400
        path = os.path.join(self.dir, "long.json")
        with open(path, "w") as f:
            json.dump(sc, f)
        out = os.path.join(self.dir, "d.json")
        p = subprocess.run([MICROBENCH, "--backends", "cpu_naive", "--grids", "16", "--integrators",
                            "explicit_euler,semi_implicit_euler", "--scenario", path, "--benchmark_repetitions=1",
                            "--benchmark_min_time=0.2", f"--benchmark_out={out}", "--benchmark_out_format=json"],
                           capture_output=True, text=True, env=self.env)
        self.assertEqual(p.returncode, 1, p.stderr)
        self.assertRegex(p.stderr, r"frame/cpu_naive/explicit_euler/16: diverged by frame \d+ of an episode")
        with open(out) as f:
            by_name = {b["run_name"]: b for b in json.load(f)["benchmarks"]}
        self.assertTrue(by_name["frame/cpu_naive/explicit_euler/16/manual_time"].get("error_occurred"))
        self.assertFalse(by_name["frame/cpu_naive/semi_implicit_euler/16/manual_time"].get("error_occurred", False))

    def test_short_run_gated_against_a_baseline_of_the_same_run(self):
        t0 = time.monotonic()
        base = self.microbench(os.path.join(self.dir, "baseline.json"))
        new = self.microbench(os.path.join(self.dir, "new.json"))
        t_runs = time.monotonic() - t0

        # What the program wrote: every benchmark, 9 repetitions, the counters.
        with open(new) as f:
            doc = json.load(f)
        reps = [b for b in doc["benchmarks"] if b["run_type"] == "iteration"]
        names = sorted({b["run_name"] for b in reps})
        expected = sorted(f"frame/{b}/{i}/{n}/manual_time" for b in ("cpu_naive", "cpu_omp")
                          for i in ("explicit_euler", "semi_implicit_euler", "midpoint", "rk4", "verlet")
                          for n in (32, 64))
        self.assertEqual(names, expected)
        for b in reps:
            self.assertEqual(b["time_unit"], "ms")
            self.assertGreater(b["real_time"], 0)
            self.assertGreater(b["node_updates_per_s"], 0)
            self.assertGreater(b["bytes_per_frame"], 0)
            self.assertGreater(b["bytes_per_s"], 0)
            # The counters are consistent with the time: nodes x substeps / real_time.
            n = int(b["run_name"].split("/")[3])
            self.assertAlmostEqual(b["node_updates_per_s"] * b["real_time"] * 1e-3 / (n * n), 1.0, places=6)
            self.assertAlmostEqual(b["bytes_per_s"] * b["real_time"] * 1e-3 / b["bytes_per_frame"], 1.0, places=6)
        for name in names:
            self.assertEqual(sum(1 for b in reps if b["run_name"] == name), 9)
        # Every timed frame is a frame of the scenario's own run: hundreds of frames per
        # benchmark went through several fresh episodes, and none of them blew up (explicit Euler
        # on the paper scenario does by frame ~240 when run on).
        self.assertEqual(doc["context"]["episode_frames"], "110")
        for b in reps:
            self.assertNotIn("diverged", b.get("label", ""))
            self.assertFalse(b.get("error_occurred", False), b)
        # No repetition timed more frames than its episodes hold (100 measured frames each after the
        # untimed warm-up), and the fast benchmarks went through fresh episodes. How many a slow
        # benchmark gets depends on the machine's speed (on two loaded cores, RK4 at 32^2 fits one
        # episode in its minimum time), so that is asserted of the set, not of each.
        for b in reps:
            self.assertLessEqual(b["iterations"], b["episodes"] * 100, b["run_name"])
        self.assertTrue(any(b["episodes"] >= 2 for b in reps), "no benchmark started a second episode")

        rc, out, err = run_gate_process(base, new)
        self.assertIn(rc, (0, 1), f"gate error: {err}\n{out}")
        print(f"\nself-gate: two runs {t_runs:.1f} s\n{out}", file=sys.stderr)
        regressed = [l.split(": ")[1] for l in out.splitlines() if l.startswith("REGRESSION: ")]
        for attempt in range(1, self.CONFIRMATIONS + 1):
            if not regressed:
                break
            still = []
            for k, name in enumerate(regressed):
                bench = name[: -len("/manual_time")] if name.endswith("/manual_time") else name
                flt = "--benchmark_filter=^" + re.escape(bench) + "(/|$)"
                parts = {"base": [], "new": []}
                for i in range(self.PROCESSES):
                    for side in (("new", "base") if (attempt + k + i) % 2 else ("base", "new")):
                        part = os.path.join(self.dir, f"confirm{attempt}_{k}_{side}{i}.json")
                        parts[side].append(self.microbench(part, flt, "--benchmark_repetitions=3"))
                merged = {}
                for side, paths in parts.items():
                    merged[side] = os.path.join(self.dir, f"confirm{attempt}_{k}_{side}.json")
                    rc, out, err = run_gate_process("merge", merged[side], *paths)
                    self.assertEqual(rc, 0, f"merge error: {err}\n{out}")
                rc, out, err = run_gate_process(merged["base"], merged["new"])
                self.assertIn(rc, (0, 1), f"gate error: {err}\n{out}")
                print(f"self-gate: confirmation {attempt} of {name}: {'regressed again' if rc else 'passed'}\n"
                      + "\n".join(l for l in out.splitlines() if "frame/" in l), file=sys.stderr)
                if rc == 1:
                    still.append(name)
            regressed = still
        print(f"self-gate: {time.monotonic() - t0:.1f} s in all", file=sys.stderr)
        self.assertEqual(regressed, [], "a regression of the binary against itself reproduced "
                         f"{self.CONFIRMATIONS + 1} times: the gate or the benchmarks are unstable")


if __name__ == "__main__":
    unittest.main()
