#!/usr/bin/python3
"""scripts/gpu_session.sh's refusals, before any program runs: a usage error is one line and
exit 2, a phase folder that exists is never written into, and the phases that need a GPU refuse a
machine without one. (The cpu phase runs from the bundle in test_bundle.py.)"""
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
        for phase in ("tests", "sweep", "roofline", "render", "baseline", "profile", "all"):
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


if __name__ == "__main__":
    unittest.main()
