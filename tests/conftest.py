"""Shared fixtures for pernav's cross-process and interop tests.

The binaries come from `cargo build --release` (scripts/test builds them first); set
PERNAV_BIN_DIR to test another build.
"""

import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BIN_DIR = Path(os.environ.get("PERNAV_BIN_DIR", ROOT / "target" / "release"))


def binary(name: str) -> Path:
    path = BIN_DIR / name
    if not path.exists():
        pytest.fail(f"{path} is missing: run `cargo build --release --workspace` first")
    return path


@pytest.fixture(scope="session")
def cdr_tool():
    """Runs `pernav_cdr MODE TYPE` on `text` and returns its stdout."""
    tool = binary("pernav_cdr")

    def run(mode: str, ros_type: str, text: str) -> str:
        done = subprocess.run(
            [tool, mode, ros_type], input=text, capture_output=True, text=True, timeout=60
        )
        assert done.returncode == 0, done.stderr
        return done.stdout

    return run
