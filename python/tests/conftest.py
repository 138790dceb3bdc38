"""Shared fixtures: the CLI binary the Python results are compared with."""

import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def stopgo_bin() -> str:
    """The `stopgo` CLI: $STOPGO_BIN, else target/release/stopgo (built if missing)."""
    b = os.environ.get("STOPGO_BIN")
    if b:
        return b
    p = ROOT / "target" / "release" / "stopgo"
    if not p.exists():
        subprocess.run(["cargo", "build", "--release", "-p", "stopgo"], cwd=ROOT, check=True)
    return str(p)


def cli(stopgo_bin: str, *args: str) -> str:
    r = subprocess.run([stopgo_bin, *args], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return r.stdout
