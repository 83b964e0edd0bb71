"""The stubs of ttmr._core match the compiled module (mypy's stubtest) and type-check."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

import ttmr

pytest.importorskip("mypy")

PACKAGE = Path(ttmr.__file__).parent


def test_stubtest_passes():
    done = subprocess.run(
        [sys.executable, "-m", "mypy.stubtest", "ttmr._core"], capture_output=True, text=True
    )
    assert done.returncode == 0, done.stdout + done.stderr


def test_package_type_checks_strictly():
    assert (PACKAGE / "py.typed").is_file()
    done = subprocess.run(
        [sys.executable, "-m", "mypy", "--strict", "-p", "ttmr"], capture_output=True, text=True
    )
    assert done.returncode == 0, done.stdout + done.stderr
