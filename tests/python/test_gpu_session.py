#!/usr/bin/python3
"""scripts/gpu_session.sh's refusals, before any program runs: a usage error is one line and
exit 2, a phase folder that exists is never written into, and the phases that need a GPU refuse a
machine without one. (The cpu phase runs from the bundle in test_bundle.py.)

The scaling phase runs with stand-ins for the installed tree (SPRINGBENCH_PREFIX: a springbench
that lists a host of FAKE_GPUS GPUs and logs each command it is given), nvidia-smi and Python:
the commands of each step (the grids, the GPU counts up to the host's), the sweep times, and the
one-line SKIP of a host with one GPU, named alone and under all."""
import csv
import os
import shutil
import subprocess
import tempfile
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
SCRIPT = os.path.join(os.path.dirname(os.path.dirname(HERE)), "scripts", "gpu_session.sh")


class Refusals(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.mkdtemp(prefix="gpu_session_")
        # A PATH with the usual tools and no nvidia-smi.
        self.bin = os.path.join(self.tmp, "bin")
        os.makedirs(self.bin)
        for tool in ("bash", "cat", "dirname", "readlink", "mkdir", "sed", "grep", "head", "awk", "env"):
            path = shutil.which(tool)
            if path:
                os.symlink(path, os.path.join(self.bin, tool))

    def tearDown(self):
        shutil.rmtree(self.tmp, ignore_errors=True)

    def run_script(self, *args, **env):
        e = {"PATH": self.bin}
        e.update(env)
        return subprocess.run(["bash", SCRIPT, *args], capture_output=True, text=True, env=e, timeout=60)

    def assert_one_line_exit_2(self, p, text):
        self.assertEqual(p.returncode, 2, p.stdout + p.stderr)
        self.assertEqual(p.stdout, "")
        self.assertEqual(len(p.stderr.strip().splitlines()), 1, p.stderr)
        self.assertIn(text, p.stderr)

    def test_usage_errors(self):
        out = os.path.join(self.tmp, "out")
        self.assert_one_line_exit_2(self.run_script(OUT=out), "usage: OUT=DIR gpu_session.sh tests|")
        p = self.run_script("cpu", "bogus", OUT=out)
        self.assert_one_line_exit_2(p, "unknown phase 'bogus'")
        self.assert_one_line_exit_2(self.run_script("cpu"), "set OUT to the folder to write into")
        self.assert_one_line_exit_2(self.run_script("cpu", OUT=out, BUDGET="ten"), "BUDGET: 'ten' is not a number")
        self.assertFalse(os.path.exists(out), "nothing is written for a usage error")

    def test_an_existing_phase_folder_is_never_written_into(self):
        out = os.path.join(self.tmp, "out")
        os.makedirs(os.path.join(out, "cpu"))
        with open(os.path.join(out, "cpu", "scaling_t1.h5"), "w") as f:
            f.write("an earlier run\n")
        p = self.run_script("sweep", "cpu", OUT=out)
        self.assert_one_line_exit_2(p, f"{out}/cpu exists already (never overwritten)")
        self.assertEqual(sorted(os.listdir(out)), ["cpu"])
        with open(os.path.join(out, "cpu", "scaling_t1.h5")) as f:
            self.assertEqual(f.read(), "an earlier run\n")

    def test_the_gpu_phases_need_a_gpu(self):
        out = os.path.join(self.tmp, "out")
        for phase in ("tests", "sweep", "roofline", "render", "baseline", "profile", "scaling", "all"):
            with self.subTest(phase=phase):
                p = self.run_script(phase, OUT=out)
                self.assert_one_line_exit_2(p, "no NVIDIA GPU visible")
        # A stand-in nvidia-smi that lists no GPU is no GPU either.
        smi = os.path.join(self.bin, "nvidia-smi")
        with open(smi, "w") as f:
            f.write("#!/bin/sh\nexit 0\n")
        os.chmod(smi, 0o755)
        self.assert_one_line_exit_2(self.run_script("tests", OUT=out), "no NVIDIA GPU visible")
        self.assertFalse(os.path.exists(out))


# A springbench that answers as one on a host of $FAKE_GPUS GPUs would (cuda_multi's
# cuda_device_count in its list; no cuda_multi with FAKE_NO_MULTI set), logs every command into
# $FAKE_LOG, and "writes" its --out file.
FAKE_SPRINGBENCH = r"""#!/bin/bash
echo "springbench $*" >>"$FAKE_LOG"
case $1 in
  --version) echo "springbench 0.1.0 (stand-in)" ;;
  list)
    echo "backends:"
    echo "  cuda_naive   available     naive CUDA"
    [ -n "${FAKE_NO_MULTI:-}" ] || echo "  cuda_multi   available     one cloth in row slabs over GPUs"
    echo "  gl_tf        available     transform feedback"
    echo "  cpu_omp      available     OpenMP"
    if [ -z "${FAKE_NO_MULTI:-}" ]; then
      echo
      echo "what cuda_multi runs on:"
      echo "  cuda_device_count ${FAKE_GPUS:-1}"
    fi ;;
  plan) echo '{"runs":[{"backend":"cuda_naive","n":64},{"backend":"gl_tf","n":64},{"backend":"cpu_omp","n":64}]}' ;;
  *)
    out="" prev=""
    for a in "$@"; do [ "$prev" = --out ] && out=$a; prev=$a; done
    [ -z "$out" ] || echo "$*" >>"$out" ;;
esac
exit 0
"""
# nvidia-smi: -L lists $FAKE_SMI_GPUS (else $FAKE_GPUS) GPUs.
FAKE_NVIDIA_SMI = r"""#!/bin/bash
if [ "${1:-}" = -L ]; then
  for ((i = 0; i < ${FAKE_SMI_GPUS:-${FAKE_GPUS:-1}}; i++)); do echo "GPU $i: NVIDIA H100 80GB HBM3 (UUID: GPU-$i)"; done
else
  echo "stand-in nvidia-smi"
fi
"""
# A Python that has every module it is asked for, and logs what it runs.
FAKE_PYTHON = r"""#!/bin/bash
[ "${1:-}" = -c ] && exit 0
echo "python $*" >>"$FAKE_LOG"
"""
TOOLS = ("bash", "cat", "dirname", "readlink", "mkdir", "sed", "grep", "head", "awk", "env", "timeout", "paste",
         "cut", "tr", "date", "wc", "sort", "rm", "basename", "gzip", "sleep", "nproc")


def executable(path, text):
    with open(path, "w") as f:
        f.write(text)
    os.chmod(path, 0o755)


class StandIns(unittest.TestCase):
    """A phase run against the stand-ins for the installed tree, nvidia-smi and Python."""

    def setUp(self):
        self.tmp = tempfile.mkdtemp(prefix="gpu_session_stand_ins_")
        self.bin = os.path.join(self.tmp, "bin")
        os.makedirs(self.bin)
        for tool in TOOLS:
            path = shutil.which(tool)
            if path:
                os.symlink(path, os.path.join(self.bin, tool))
        executable(os.path.join(self.bin, "nvidia-smi"), FAKE_NVIDIA_SMI)
        # The installed tree: bin/springbench, bin/springbench_env.sh and the scripts it finds Python with.
        self.prefix = os.path.join(self.tmp, "prefix")
        os.makedirs(os.path.join(self.prefix, "bin"))
        scripts = os.path.join(self.prefix, "share", "springbench", "scripts")
        os.makedirs(scripts)
        executable(os.path.join(self.prefix, "bin", "springbench"), FAKE_SPRINGBENCH)
        executable(os.path.join(self.prefix, "bin", "springbench_env.sh"), "# stand-in: sets nothing\n")
        shutil.copy(os.path.join(os.path.dirname(SCRIPT), "find_python.sh"), scripts)
        self.python = os.path.join(self.tmp, "python")
        executable(self.python, FAKE_PYTHON)
        self.log = os.path.join(self.tmp, "commands.log")
        self.out = os.path.join(self.tmp, "out")

    def tearDown(self):
        shutil.rmtree(self.tmp, ignore_errors=True)

    def run_session(self, *phases, **env):
        e = {"PATH": self.bin, "SPRINGBENCH_PREFIX": self.prefix, "PYTHON": self.python, "FAKE_LOG": self.log,
             "OUT": self.out, "NCU": os.path.join(self.tmp, "no-ncu"), "CPU_THREADS": "1"}
        e.update(env)
        return subprocess.run(["bash", SCRIPT, *phases], capture_output=True, text=True, env=e, timeout=300)

    def commands(self, prefix):
        """The logged commands that start with `prefix`, as argument lists."""
        if not os.path.exists(self.log):
            return []
        with open(self.log) as f:
            return [line.split() for line in f if line.startswith(prefix)]


class ScalingPhase(StandIns):
    def multi_runs(self):
        """(grid, slabs, out file) of each cuda_multi run, checking the options every one has."""
        runs = []
        for c in self.commands("springbench run --backend cuda_multi"):
            opt = {c[i]: c[i + 1] for i in range(2, len(c) - 1) if c[i].startswith("--")}
            self.assertEqual((opt["--integrator"], opt["--render"], opt["--final-states-max"]),
                             ("semi_implicit_euler", "off", "0"), c)
            self.assertIn("--quiet", c)
            self.assertNotIn("--gpus", c)
            runs.append((opt["--grid"], int(opt["--slabs"]), os.path.relpath(opt["--out"], self.out)))
        return runs

    def sweep_times(self):
        with open(os.path.join(self.out, "scaling", "sweep_times.csv"), newline="") as f:
            return list(csv.DictReader(f))

    def test_four_gpus_run_the_counts_up_to_four(self):
        p = self.run_session("scaling", FAKE_GPUS="4")
        self.assertEqual(p.returncode, 0, p.stdout + p.stderr)
        self.assertIn("gpu_session: every step passed", p.stdout)
        strong = "2048,8192,16384"
        self.assertEqual(self.multi_runs(), [
            (strong, 1, "scaling/strong.h5"), (strong, 2, "scaling/strong.h5"), (strong, 4, "scaling/strong.h5"),
            # 4096^2 per GPU; 8192^2 on 4 GPUs is strong.h5's run, not run twice.
            ("4096", 1, "scaling/weak.h5"), ("5793", 2, "scaling/weak.h5")])
        with open(os.path.join(self.out, "scaling", "weak.log")) as f:
            self.assertIn("weak 4 GPU(s) 8192^2: strong.h5's run at 4 GPU(s), not run twice", f.read())
        # The sweeps: the default sweep's GPU backends (no CPU backend), one GPU, then all.
        sweeps = self.commands("springbench run --backend cuda_naive,gl_tf ")
        self.assertEqual([(c[c.index("--gpus") + 1], os.path.basename(c[c.index("--out") + 1])) for c in sweeps],
                         [("1", "sweep_gpus1.h5"), ("all", "sweep_gpusall.h5")])
        for c in sweeps:
            self.assertEqual(c[c.index("--final-states-max") + 1], "0")
        times = self.sweep_times()
        self.assertEqual([(t["gpus_option"], t["gpus"], t["exit_status"], t["file"]) for t in times],
                         [("1", "1", "0", "sweep_gpus1.h5"), ("all", "4", "0", "sweep_gpusall.h5")])
        for t in times:
            self.assertGreaterEqual(float(t["wall_s"]), 0.0)
        self.assertIn("target at most 1/6 on 8 GPUs: not measured: the target is for 8 GPUs", p.stdout)
        # report.py over both files into scaling/report.
        report = self.commands("python ")
        self.assertEqual(len(report), 1)
        self.assertTrue(report[0][1].endswith("/share/springbench/scripts/report.py"))
        self.assertEqual([os.path.relpath(a, self.out) for a in report[0][2:4]],
                         ["scaling/strong.h5", "scaling/weak.h5"])
        self.assertEqual(os.path.relpath(report[0][report[0].index("--out") + 1], self.out), "scaling/report")
        with open(os.path.join(self.out, "scaling", "gpus.txt")) as f:
            self.assertEqual(f.read(), "4 GPUs (springbench list's cuda_device_count); runs on 1 2 4\n")

    def test_eight_gpus_and_the_knobs(self):
        p = self.run_session("scaling", FAKE_GPUS="8")
        self.assertEqual(p.returncode, 0, p.stdout + p.stderr)
        runs = self.multi_runs()
        self.assertEqual([r[1] for r in runs if r[2] == "scaling/strong.h5"], [1, 2, 4, 8])
        self.assertEqual([(r[0], r[1]) for r in runs if r[2] == "scaling/weak.h5"],
                         [("4096", 1), ("5793", 2), ("11585", 8)])
        self.assertRegex(p.stdout, r"scaling: the sweep took [0-9.]+ s on 1 GPU and [0-9.]+ s on 8 \(--gpus all\): "
                                   r"[0-9.]+ of it; target at most 1/6 on 8 GPUs: (met|missed)")
        shutil.rmtree(self.out)
        os.remove(self.log)
        p = self.run_session("scaling", FAKE_GPUS="8", SCALING_GPUS="2,8,16", SCALING_GRIDS="1024",
                             SCALING_WEAK_GRID="512")
        self.assertEqual(p.returncode, 0, p.stdout + p.stderr)
        self.assertEqual(self.multi_runs(), [("1024", 2, "scaling/strong.h5"), ("1024", 8, "scaling/strong.h5"),
                                             ("724", 2, "scaling/weak.h5"), ("1448", 8, "scaling/weak.h5")])

    def test_bad_knobs_are_one_line_and_exit_2(self):
        for knob, value in (("SCALING_GPUS", "1,two"), ("SCALING_GRIDS", "2048,"), ("SCALING_WEAK_GRID", "0")):
            with self.subTest(knob=knob):
                p = self.run_session("scaling", FAKE_GPUS="8", **{knob: value})
                self.assertEqual(p.returncode, 2, p.stdout + p.stderr)
                self.assertEqual(p.stdout, "")
                self.assertEqual(len(p.stderr.strip().splitlines()), 1, p.stderr)
                self.assertIn(f"{knob}: '{value}'", p.stderr)
                self.assertFalse(os.path.exists(self.out))

    def test_one_gpu_named_alone_is_a_skipped_step(self):
        p = self.run_session("scaling", FAKE_GPUS="1")
        self.assertEqual(p.returncode, 1, p.stdout + p.stderr)
        why = "SKIP: 1 GPU(s) visible here (springbench list's cuda_device_count); the scaling phase needs 2 or more"
        with open(os.path.join(self.out, "scaling", "SKIP")) as f:
            self.assertEqual(f.read(), why + "\n")
        self.assertIn("gpu_session: scaling: " + why, p.stdout)
        self.assertIn("0 step(s) failed, 1 skipped", p.stdout)
        self.assertEqual(self.commands("springbench run"), [])
        self.assertEqual(self.commands("python"), [])

    def test_one_gpu_under_all_is_not_a_skipped_step(self):
        p = self.run_session("all", FAKE_GPUS="1")
        with open(os.path.join(self.out, "scaling", "SKIP")) as f:
            self.assertEqual(len(f.read().splitlines()), 1)
        steps = p.stdout[p.stdout.index("=== steps"):].splitlines()
        self.assertEqual(len([s for s in steps if s.startswith("scaling ") and "SKIP: 1 GPU(s)" in s]), 1, p.stdout)
        # Every other phase ran (their stand-in steps fail); the count of skipped steps is theirs.
        skipped = len([s for s in steps if " skipped: " in s])
        self.assertRegex(p.stdout, rf"gpu_session: [0-9]+ step\(s\) failed, {skipped} skipped")
        self.assertEqual(self.commands("springbench run --backend cuda_multi"), [])
        self.assertEqual([c for c in self.commands("springbench run") if "--gpus" in c], [])

    def test_without_cuda_multi_the_gpus_come_from_nvidia_smi(self):
        p = self.run_session("scaling", FAKE_GPUS="2", FAKE_NO_MULTI="1")
        self.assertEqual(p.returncode, 1, p.stdout + p.stderr)  # the scaling runs are a skipped step
        self.assertIn("strong and weak scaling", p.stdout)
        self.assertIn("skipped: cuda_multi not available here", p.stdout)
        self.assertEqual(self.multi_runs(), [])
        self.assertEqual([(t["gpus_option"], t["gpus"]) for t in self.sweep_times()], [("1", "1"), ("all", "2")])
        with open(os.path.join(self.out, "scaling", "gpus.txt")) as f:
            self.assertEqual(f.read(), "2 GPUs (nvidia-smi -L); runs on 1 2\n")
        # CUDA_VISIBLE_DEVICES names one of nvidia-smi's two: one GPU, nothing to scale.
        shutil.rmtree(self.out)
        p = self.run_session("scaling", FAKE_GPUS="2", FAKE_NO_MULTI="1", CUDA_VISIBLE_DEVICES="1")
        self.assertIn("SKIP: 1 GPU(s) visible here (nvidia-smi -L and CUDA_VISIBLE_DEVICES)", p.stdout)

    def test_out_of_budget_every_step_is_skipped_and_said(self):
        p = self.run_session("scaling", FAKE_GPUS="2", BUDGET="5")
        self.assertEqual(p.returncode, 1, p.stdout + p.stderr)
        self.assertEqual(self.commands("springbench run"), [])
        self.assertIn("skipped: out of time", p.stdout)
        self.assertIn("scaling report", p.stdout)  # no file to report on: said, not run
        self.assertEqual([(t["gpus_option"], t["exit_status"], t["wall_s"]) for t in self.sweep_times()],
                         [("1", "skipped", ""), ("all", "skipped", "")])


class RooflinePhase(StandIns):
    def timer_runs_and_tables(self, **env):
        p = self.run_session("roofline", FAKE_GPUS="1", **env)
        self.assertEqual(p.returncode, 0, p.stdout + p.stderr)
        runs = []
        for c in self.commands("springbench run --backend"):
            out = os.path.relpath(c[c.index("--out") + 1], self.out)
            if os.path.basename(out).startswith("timer_"):
                self.assertEqual((c[c.index("--grid") + 1], c[c.index("--frames") + 1], c[c.index("--render") + 1]),
                                 ("64,2048", "60", "off"), c)
                runs.append((c[3], c[c.index("--diagnostics-every") + 1], out))
        with open(self.log) as f:
            tables = [l.split() for l in f if l.startswith("python ") and "compare_sweeps.py" in l]
        self.assertEqual([t[-1] for t in tables], ["timer.md", "timer_same_setting.md"])
        pairs = [[t[i + 1] for i in range(len(t)) if t[i] == "--pairs"] for t in tables]
        return runs, pairs

    def expect_rounds(self, rounds, runs, pairs):
        # The stand-in's default sweep has cuda_naive, gl_tf and cpu_omp: its GPU backends, and reversed;
        # each round runs both orders, every 1000 then every 1.
        expected = []
        for r in rounds:
            for order, backends in (("forward", "cuda_naive,gl_tf"), ("reverse", "gl_tf,cuda_naive")):
                expected += [(backends, e, f"roofline/timer_{order}{r}_every{e}.h5") for e in ("1000", "1")]
        self.assertEqual(runs, expected)
        f, r = "timer_forward", "timer_reverse"
        self.assertEqual(pairs[0], [f"forward{k}={f}{k}_every1000.h5,{f}{k}_every1.h5" for k in rounds] +
                         [f"reverse{k}={r}{k}_every1000.h5,{r}{k}_every1.h5" for k in rounds])
        # Each round beside the next, per order and setting.
        self.assertEqual(pairs[1], [f"{o}{k - 1}-{k}/every{e}=timer_{o}{k - 1}_every{e}.h5,timer_{o}{k}_every{e}.h5"
                                    for o in ("forward", "reverse") for e in ("1000", "1") for k in rounds[1:]])

    def test_the_timer_runs_both_orders_in_three_rounds_and_tables_them(self):
        self.expect_rounds([1, 2, 3], *self.timer_runs_and_tables())

    def test_timer_rounds_sets_the_rounds_and_refuses_what_is_not_a_count(self):
        self.expect_rounds([1, 2], *self.timer_runs_and_tables(TIMER_ROUNDS="2"))
        for bad in ("0", "x", "100", "-1"):
            shutil.rmtree(self.out, ignore_errors=True)
            p = self.run_session("roofline", FAKE_GPUS="1", TIMER_ROUNDS=bad)
            self.assertEqual(p.returncode, 2, (bad, p.stdout + p.stderr))
            self.assertIn("TIMER_ROUNDS", p.stderr)


if __name__ == "__main__":
    unittest.main()
