"""Shared helpers of the bipo_motion tests: the test data, the motion-* tools, skipping."""
import os
import subprocess
import sys
import tempfile
import unittest

import numpy as np

SKIP = 77  # CTest's SKIP_RETURN_CODE for these tests

SOURCE_DIR = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
BIN_DIR = os.environ.get("BIPO_BIN_DIR", os.path.join(SOURCE_DIR, "build", "bin"))


def data_dir():
    """$BIPO_TEST_DATA, else $BIPO_TEST_DATA_DEFAULT (set by CTest), else ../shared/data."""
    for d in (os.environ.get("BIPO_TEST_DATA"), os.environ.get("BIPO_TEST_DATA_DEFAULT")):
        if d:
            return d
    return os.path.join(SOURCE_DIR, "..", "shared", "data")


def samples_dir():
    return os.path.join(data_dir(), "humanml3d-samples")


SAMPLE_IDS = ["012314", "011673", "M010655"]


def require_data(*parts):
    """Exits with 77 (skipped) unless data_dir()/parts exists."""
    p = os.path.join(data_dir(), *parts)
    if not os.path.exists(p):
        print(f"skipped: test data '{p}' is absent (set BIPO_TEST_DATA to the shared data folder)")
        sys.exit(SKIP)
    return p


def tool(name, *args, input=None, check=True):
    """Runs build/bin/<name> and returns the CompletedProcess (stdout bytes)."""
    exe = os.path.join(BIN_DIR, name)
    if not os.path.exists(exe):
        raise unittest.SkipTest(f"{exe} is not built")
    p = subprocess.run([exe, *args], input=input, capture_output=True)
    if check and p.returncode != 0:
        raise AssertionError(f"{name} {' '.join(args)} failed: {p.stderr.decode()}")
    return p


class TempDirCase(unittest.TestCase):
    def setUp(self):
        self._tmp = tempfile.TemporaryDirectory()
        self.tmp = self._tmp.name

    def tearDown(self):
        self._tmp.cleanup()

    def path(self, name):
        return os.path.join(self.tmp, name)

    def assertBytesEqual(self, a, b):
        a, b = np.asarray(a), np.asarray(b)
        self.assertEqual(a.dtype, b.dtype)
        self.assertEqual(a.shape, b.shape)
        self.assertEqual(a.tobytes(), b.tobytes())


def main():
    """unittest.main that ends with one summary line CTest can read, exit 0 / 1."""
    prog = unittest.main(exit=False, verbosity=2)
    r = prog.result
    print(f"bipo_motion tests: {r.testsRun} run, {len(r.failures)} failures, {len(r.errors)} errors, "
          f"{len(r.skipped)} skipped")
    sys.exit(0 if r.wasSuccessful() else 1)
