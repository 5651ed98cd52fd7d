"""The extension's type stubs match the extension (mypy.stubtest)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest


def test_stubs_match_the_extension():
    pytest.importorskip("mypy")
    allow = Path(__file__).with_name("stubtest_allowlist.txt")
    r = subprocess.run(
        [sys.executable, "-m", "mypy.stubtest", "xsycon_env._core", "--allowlist", str(allow)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stdout + r.stderr
