"""Shared test set-up: MPI as root, a private kernel cache, small helpers."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
CASES = REPO / "cases"
SHARED_REFERENCES = REPO.parent / "shared" / "references"

# OpenMPI refuses root without these; CI runs as root.
os.environ.setdefault("OMPI_ALLOW_RUN_AS_ROOT", "1")
os.environ.setdefault("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
os.environ.setdefault("OMPI_MCA_rmaps_base_oversubscribe", "1")


def sphfsi(*args: str, check: bool = False, timeout: float = 1800) -> subprocess.CompletedProcess:
    """Run the real CLI in a subprocess, as a user would."""
    exe = Path(sys.executable).with_name("sphfsi")
    proc = subprocess.run([str(exe), *args], capture_output=True, text=True, timeout=timeout,
                          cwd=REPO)
    if check and proc.returncode != 0:
        raise AssertionError(f"sphfsi {' '.join(args)} failed ({proc.returncode}):\n"
                             f"{proc.stdout}\n{proc.stderr}")
    return proc


@pytest.fixture
def run_cli():
    return sphfsi
