"""Fixtures: the tunnelrecon binary (the oracle the package must agree with),
the small preset's twin and its CLI run, made once per session."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "scripts"))


def binary() -> Path:
    b = Path(os.environ.get("TUNNELRECON_BIN", REPO / "target" / "release" / "tunnelrecon"))
    if not b.is_file():
        pytest.fail(f"no tunnelrecon binary at {b}: cargo build --release -p tunnelrecon, or set TUNNELRECON_BIN")
    return b


def cli(*args, check=True):
    """Run the binary quietly; returns (exit code, stdout, stderr)."""
    p = subprocess.run([str(binary()), "-q", *map(str, args)], capture_output=True, text=True)
    if check and p.returncode != 0:
        raise AssertionError(f"tunnelrecon {' '.join(map(str, args))}: exit {p.returncode}: {p.stderr}")
    return p.returncode, p.stdout, p.stderr


@pytest.fixture(scope="session")
def small(tmp_path_factory):
    """The small preset (seed 1) and the CLI's run of it: (sim dir, run dir)."""
    d = tmp_path_factory.mktemp("small")
    cli("simulate", "--preset", "small", "--out", d / "sim")
    cli("run", d / "sim" / "survey.toml", "--out", d / "run")
    return d / "sim", d / "run"
