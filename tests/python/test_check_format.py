#!/usr/bin/python3
"""Tests of scripts/check_format.sh in a scratch git repository holding the project's .clang-format:
it names a C++ or CUDA file clang-format 14 would change and exits 1, passes formatted ones, and
--fix formats them. Skips where clang-format 14 is not installed."""
import os
import shutil
import subprocess
import tempfile
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))


def clang_format_14():
    for name in ("clang-format-14", "clang-format"):
        path = shutil.which(name)
        if path and "version 14." in subprocess.run([path, "--version"], capture_output=True, text=True).stdout:
            return path
    return None


@unittest.skipUnless(clang_format_14(), "clang-format 14 is not installed")
class CheckFormat(unittest.TestCase):
    def setUp(self):
        self.d = tempfile.TemporaryDirectory()
        r = self.d.name
        os.makedirs(os.path.join(r, "scripts"))
        shutil.copy(os.path.join(ROOT, "scripts", "check_format.sh"), os.path.join(r, "scripts"))
        shutil.copy(os.path.join(ROOT, ".clang-format"), r)
        with open(os.path.join(r, "good.cpp"), "w") as f:
            f.write("int add(int a, int b) { return a + b; }\n")
        with open(os.path.join(r, "bad.cu"), "w") as f:
            f.write("__global__ void k(float *p){p[threadIdx.x]=0;}\n")
        subprocess.run(["git", "init", "-q", r], check=True)
        subprocess.run(["git", "-C", r, "add", "."], check=True)

    def tearDown(self):
        self.d.cleanup()

    def check(self, *args):
        return subprocess.run(["bash", os.path.join(self.d.name, "scripts", "check_format.sh"), *args],
                              capture_output=True, text=True)

    def test_names_the_unformatted_file_and_fails(self):
        p = self.check()
        self.assertEqual(p.returncode, 1, p.stderr)
        self.assertIn("not formatted: bad.cu", p.stderr)
        self.assertNotIn("good.cpp", p.stderr)

    def test_fix_formats_and_then_the_check_passes(self):
        self.assertEqual(self.check("--fix").returncode, 0)
        with open(os.path.join(self.d.name, "bad.cu")) as f:
            self.assertEqual(f.read(), "__global__ void k(float* p) { p[threadIdx.x] = 0; }\n")
        p = self.check()
        self.assertEqual(p.returncode, 0, p.stderr)
        self.assertIn("2 C++ and CUDA sources formatted", p.stdout)


if __name__ == "__main__":
    unittest.main()
