"""Fixtures: the release binaries, unique iceoryx2 prefixes, a live alignd."""

import os
import signal
import subprocess
import time
import uuid
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]


def binary(name: str) -> Path:
    """A release binary of the workspace: $SINS_ALIGN_BIN/NAME, default target/release/NAME."""
    directory = Path(os.environ.get("SINS_ALIGN_BIN", ROOT / "target" / "release"))
    path = directory / name
    if not path.is_file():
        if os.environ.get("SINS_ALIGN_REQUIRE_BINARIES"):
            pytest.fail(f"{path} is missing: cargo build --release --workspace")
        pytest.skip(f"{path} is missing: cargo build --release --workspace")
    return path


def write_imu_csv(path: Path, t, gyro, accel, kind: str = "rate") -> None:
    """The IMU CSV of the arrays, every float as repr (the shortest text that reads back the same)."""
    header = "t,gx,gy,gz,ax,ay,az" if kind == "rate" else "t,dtx,dty,dtz,dvx,dvy,dvz"
    with open(path, "w") as f:
        f.write(header + "\n")
        for k in range(len(t)):
            f.write(",".join(repr(float(v)) for v in (t[k], *gyro[k], *accel[k])) + "\n")


def read_attitude_csv(path: Path) -> dict:
    """The columns of an attitude CSV: floats, and the status as strings."""
    lines = [l for l in Path(path).read_text().splitlines() if l and not l.startswith("#")]
    names = lines[0].split(",")
    rows = [l.split(",") for l in lines[1:]]
    out = {}
    for j, name in enumerate(names):
        column = [r[j] for r in rows]
        out[name] = np.array(column) if name == "status" else np.array([float(v) for v in column])
    return out


@pytest.fixture
def prefix() -> str:
    """A service prefix of this test alone."""
    return f"pytest-{os.getpid()}-{uuid.uuid4().hex[:12]}"


class Daemon:
    """alignd on a prefix, stopped with SIGTERM (so that it releases its resources)."""

    def __init__(self, prefix: str, log: Path) -> None:
        self.prefix = prefix
        self.log = log
        self.proc = None

    def start(self) -> None:
        assert self.proc is None
        self.log_file = open(self.log, "a")
        self.proc = subprocess.Popen(
            [binary("alignd"), "run", "--latitude", "34", "--service-prefix", self.prefix],
            stdout=self.log_file,
            stderr=subprocess.STDOUT,
        )

    def stop(self) -> int:
        proc, self.proc = self.proc, None
        if proc is None:
            return 0
        proc.send_signal(signal.SIGTERM)
        try:
            code = proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            code = proc.wait()
        self.log_file.close()
        return code


@pytest.fixture
def alignd(prefix, tmp_path):
    daemon = Daemon(prefix, tmp_path / "alignd.log")
    daemon.start()
    yield daemon
    daemon.stop()


def replay(prefix: str, input_csv: Path, wait: bool = True):
    """sensor-replay play --input FILE --speed max on the prefix."""
    cmd = [binary("sensor-replay"), "--service-prefix", prefix, "play", "--input", str(input_csv), "--speed", "max"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if wait:
        out, err = proc.communicate(timeout=120)
        assert proc.returncode == 0, f"sensor-replay failed: {err}"
    return proc


def until(predicate, timeout_s: float = 30.0, what: str = "condition") -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"{what} not reached within {timeout_s} s")
        time.sleep(0.05)
