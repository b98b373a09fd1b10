"""Shared fixtures: the repository, and the Rust binaries the Python results are compared with
(built by cargo on first use; a no-op when fresh)."""

import json
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def _binary(package: str, name: str) -> Path:
    subprocess.run(["cargo", "build", "--release", "-q", "-p", package, "--bin", name], cwd=REPO, check=True)
    return REPO / "target" / "release" / name


@pytest.fixture(scope="session")
def puma_sim() -> Path:
    return _binary("sim", "puma-sim")


@pytest.fixture(scope="session")
def sim_run(puma_sim, tmp_path_factory):
    """`puma-sim run D`'s folder, run once for the session."""
    out = tmp_path_factory.mktemp("sim-D")
    subprocess.run([str(puma_sim), "run", "D", "--out", str(out)], check=True, capture_output=True)
    return out


def read_json(path: Path) -> dict:
    return json.loads(Path(path).read_text())
