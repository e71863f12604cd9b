"""Shared fixtures of the Python tests: the `rfog` binary and the repository's paths."""

import os
import pathlib
import subprocess

import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def rfog_bin() -> pathlib.Path:
    """The release `rfog` binary (`RFOG_BIN` overrides; `scripts/test` builds it)."""
    path = pathlib.Path(os.environ.get("RFOG_BIN", REPO / "target" / "release" / "rfog"))
    if not path.is_file():
        pytest.fail(f"no rfog binary at {path}: run `cargo build --release` or set RFOG_BIN")
    return path


@pytest.fixture(scope="session")
def run_rfog(rfog_bin):
    """Runs `rfog ARGS...` from the repository root and returns the finished process."""

    def run(*args: str, check: bool = True) -> subprocess.CompletedProcess:
        done = subprocess.run(
            [str(rfog_bin), *args], cwd=REPO, capture_output=True, text=True, timeout=120
        )
        if check and done.returncode != 0:
            pytest.fail(f"rfog {' '.join(args)} exited {done.returncode}: {done.stderr}")
        return done

    return run
