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


class Emulator:
    """`rfog emulate ...` running as a subprocess; `lines` are what it printed on start."""

    def __init__(self, rfog, args, expect_lines):
        self.proc = subprocess.Popen(
            [str(rfog), "emulate", *args],
            cwd=REPO,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
        )
        self.lines = []
        for _ in range(expect_lines):
            line = self.proc.stdout.readline()
            if not line:
                self.stop()
                raise RuntimeError(f"rfog emulate {' '.join(args)} exited early")
            self.lines.append(line.strip())

    def address(self, prefix):
        """The address printed on the line starting with `prefix`."""
        for line in self.lines:
            if line.startswith(prefix):
                return line.rsplit(" ", 1)[1]
        raise KeyError(prefix)

    def stop(self):
        self.proc.terminate()
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()


@pytest.fixture
def emulate(rfog_bin):
    """Starts `rfog emulate` subprocesses; all are stopped at the end of the test."""
    started = []

    def start(args, expect_lines=1):
        e = Emulator(rfog_bin, args, expect_lines)
        started.append(e)
        return e

    yield start
    for e in started:
        e.stop()
