"""Shared helpers of the Python tests: the rfog binary and emulators started from it."""

import os
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def rfog_bin() -> str:
    """The rfog binary: $RFOG_BIN, else target/release/rfog (built by `cargo build --release`)."""
    path = Path(os.environ.get("RFOG_BIN", REPO / "target" / "release" / "rfog"))
    if not path.exists():
        pytest.fail(f"{path} does not exist: run `cargo build --release` first")
    return str(path)


class Emulator:
    """`rfog emulate ...` running as a subprocess; `lines` are what it printed on start."""

    def __init__(self, args, expect_lines):
        self.proc = subprocess.Popen(
            [rfog_bin(), "emulate", *args],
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
def emulate():
    """Starts emulators; all are stopped at the end of the test."""
    started = []

    def start(args, expect_lines=1):
        e = Emulator(args, expect_lines)
        started.append(e)
        return e

    yield start
    for e in started:
        e.stop()
