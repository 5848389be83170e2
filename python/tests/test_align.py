"""sins_align.align, simulate, limit and methods against the offline tool `sins-align`."""

import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

import sins_align
from conftest import binary, read_attitude_csv, write_imu_csv

LATITUDE = 34.0


def offline(tmp_path: Path, csv: Path, *args: str) -> dict:
    """`sins-align align --input CSV --latitude 34 --output ATT ARGS`, its rows as arrays."""
    out = tmp_path / f"att-{len(list(tmp_path.iterdir()))}.csv"
    run = subprocess.run(
        [binary("sins-align"), "align", "--input", str(csv), "--latitude", str(LATITUDE),
         "--output", str(out), *args],
        capture_output=True, text=True,
    )
    assert run.returncode == 0, run.stderr
    return read_attitude_csv(out)


def assert_bit_identical(result: sins_align.Alignment, rows: dict) -> None:
    """Every row and every column the same double (NaN where NaN)."""
    assert len(result) == len(rows["t"]) > 0
    ours = {
        "t": result.t,
        "pitch_deg": result.pitch_deg,
        "roll_deg": result.roll_deg,
        "yaw_deg": result.yaw_deg,
        "heading_deg": result.heading_deg,
        "qw": result.q[:, 0],
        "qx": result.q[:, 1],
        "qy": result.q[:, 2],
        "qz": result.q[:, 3],
        "sigma_pitch_deg": result.sigma_deg[:, 0],
        "sigma_roll_deg": result.sigma_deg[:, 1],
        "sigma_yaw_deg": result.sigma_deg[:, 2],
    }
    for name, column in ours.items():
        np.testing.assert_array_equal(column, rows[name], err_msg=name, strict=True)
    np.testing.assert_array_equal(result.status, rows["status"])


@pytest.fixture(scope="module")
def sway():
    return sins_align.simulate("sway", duration_s=60.0, seed=4, kind="rate")


@pytest.mark.parametrize("method", ["pkf", "trad", "akf"])
def test_align_equals_the_offline_tool_bit_for_bit(tmp_path, sway, method):
    csv = tmp_path / "imu.csv"
    write_imu_csv(csv, sway.t, sway.gyro, sway.accel, "rate")
    result = sins_align.align(sway.t, sway.gyro, sway.accel, LATITUDE, kind="rate", method=method)
    assert result.method == method
    assert_bit_identical(result, offline(tmp_path, csv, "--method", method))
    assert result.status[-1] in ("coarse", "aligned") and result.restarts == 0 and result.finding is None


def test_times_off_the_nanosecond_grid_are_taken_as_the_csv_reader_takes_them(tmp_path):
    sim = sins_align.simulate("sway", duration_s=40.0, seed=2)
    # A jittered clock, a NaN cell, a repeated time, a 0.5 s hole (a restart with a fault row).
    rng = np.random.default_rng(7)
    t = sim.t + rng.uniform(-1e-7, 1e-7, len(sim.t)) + 1.000000000123
    gyro, accel = sim.gyro.copy(), sim.accel.copy()
    gyro[1500, 1] = np.nan
    t[2000] = t[1999]
    keep = np.r_[0:3000, 3100:len(t)]
    t, gyro, accel = t[keep], gyro[keep], accel[keep]
    csv = tmp_path / "imu.csv"
    write_imu_csv(csv, t, gyro, accel, "increment")
    result = sins_align.align(t, gyro, accel, LATITUDE, kind="increment")
    assert_bit_identical(result, offline(tmp_path, csv))
    assert result.restarts >= 1 and "fault" in set(result.status) and result.rejected >= 2
    assert np.isnan(result.pitch_deg[result.status == "fault"]).any()


def test_a_configuration_as_text_or_file_equals_the_flags(tmp_path, sway):
    toml = '[method]\nname = "rls"\ntn = 150.0\n\n[service]\nprefix = "ignored"\n'
    path = tmp_path / "align.toml"
    path.write_text(toml)
    csv = tmp_path / "imu.csv"
    write_imu_csv(csv, sway.t, sway.gyro, sway.accel)
    rows = offline(tmp_path, csv, "--config", str(path))
    for config in (toml, path):
        result = sins_align.align(sway.t, sway.gyro, sway.accel, LATITUDE, config=config)
        assert result.method == "rls"
        assert_bit_identical(result, rows)
    # The argument overrides the file, as --method does.
    assert sins_align.align(sway.t, sway.gyro, sway.accel, LATITUDE, config=toml, method="oba").method == "oba"


def test_the_same_motion_in_frd_or_flu_axes_gives_the_same_attitude(sway):
    rfu = sins_align.align(sway.t, sway.gyro, sway.accel, LATITUDE)
    # RFU (right, forward, up) in FRD axes: (forward, right, down); in FLU: (forward, left, up).
    frd = lambda v: np.column_stack([v[:, 1], v[:, 0], -v[:, 2]])
    flu = lambda v: np.column_stack([v[:, 1], -v[:, 0], v[:, 2]])
    for name, convert in (("frd", frd), ("flu", flu)):
        other = sins_align.align(sway.t, convert(sway.gyro), convert(sway.accel), LATITUDE, body_frame=name)
        np.testing.assert_array_equal(other.q, rfu.q, err_msg=name)
    swapped = sins_align.align(sway.t, frd(sway.gyro), frd(sway.accel), LATITUDE)
    assert swapped.finding is not None or not np.array_equal(swapped.q, rfu.q)


def test_simulate_gives_the_samples_of_sins_align_simulate(tmp_path):
    out = tmp_path / "sim"
    run = subprocess.run(
        [binary("sins-align"), "simulate", "--scenario", "sea", "--seed", "3", "--duration", "20",
         "--rate", "100", "--out", str(out)],
        capture_output=True, text=True,
    )
    assert run.returncode == 0, run.stderr
    lines = (out / "imu.csv").read_text().splitlines()
    comment = [l for l in lines if l.startswith("#") and "latitude_deg=" in l][0]
    data = np.array([[float(x) for x in l.split(",")] for l in lines if l and l[0].isdigit()])
    sim = sins_align.simulate("sea", duration_s=20, seed=3, rate_hz=100)
    site = dict(w.split("=") for w in comment.lstrip("# ").split())
    assert sim.kind == "increment"
    assert (float(site["latitude_deg"]), float(site["rate_hz"])) == (sim.latitude_deg, sim.rate_hz)
    np.testing.assert_array_equal(sim.t, data[:, 0])
    np.testing.assert_array_equal(sim.gyro, data[:, 1:4])
    np.testing.assert_array_equal(sim.accel, data[:, 4:7])
    assert sim.scenario.strip() in (out / "scenario.toml").read_text()
    truth = np.array([[float(x) for x in l.split(",")] for l in (out / "truth.csv").read_text().splitlines()[1:]])
    at = np.searchsorted(sim.t, truth[1:, 0])
    np.testing.assert_allclose(sim.truth_deg[at], truth[1:, 1:], atol=1e-9)


def test_the_alignment_error_is_within_a_few_sigma_and_near_the_limit():
    sim = sins_align.simulate("sway", duration_s=300.0, seed=1)
    result = sins_align.align(sim.t, sim.gyro, sim.accel, sim.latitude_deg, kind=sim.kind)
    truth = sim.truth_deg[np.searchsorted(sim.t, result.t[-1])]
    error = np.array([result.pitch_deg[-1], result.roll_deg[-1], result.yaw_deg[-1]]) - truth
    assert (np.abs(error) < 4 * result.sigma_deg[-1]).all(), (error, result.sigma_deg[-1])
    limit = sins_align.limit(sim.latitude_deg, 300.0, attitude_deg=(1.0, -2.0, 30.0))
    assert (np.abs(error) < 4 * limit.rms_deg[0] + 1e-3).all()


def test_limit_is_the_reference_value_and_rms_combines_bias_and_floor():
    l = sins_align.limit(34.0, [60.0, 600.0], attitude_deg=(1.0, -2.0, 30.0))
    arcsec = 1.0 / 3600.0
    assert abs(l.floor_deg[1, 2] / arcsec - 41.0) < 1.0
    assert abs(l.bias_deg[1, 2] / arcsec - 52.2) < 0.5
    np.testing.assert_allclose(l.rms_deg, np.hypot(l.bias_deg, l.floor_deg))
    assert l.floor_deg[0, 2] > l.floor_deg[1, 2]


def test_methods_are_those_of_the_offline_tool():
    listed = subprocess.run([binary("sins-align"), "methods"], capture_output=True, text=True).stdout.split()
    assert sins_align.methods() == listed and "pkf" in listed


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda s: sins_align.align(s.t, s.gyro[:-1], s.accel, 34.0), "gyro has shape"),
        (lambda s: sins_align.align(s.t, s.gyro, s.accel, 95.0), "latitude"),
        (lambda s: sins_align.align(s.t, s.gyro, s.accel, 34.0, method="ekf"), "unknown method 'ekf'"),
        (lambda s: sins_align.align(s.t, s.gyro, s.accel, 34.0, kind="rates"), "kind"),
        (lambda s: sins_align.align(s.t, s.gyro, s.accel, 34.0, body_frame="ned"), "unknown body frame"),
        (lambda s: sins_align.align(s.t, s.gyro, s.accel, 34.0, config="[method]\nnom = 1\n"), "nom"),
        (lambda s: sins_align.align(-s.t, s.gyro, s.accel, 34.0), "sample 0 (t)"),
        (lambda s: sins_align.align(s.t[:1], s.gyro[:1], s.accel[:1], 34.0), "single row"),
        (lambda s: sins_align.simulate("calm"), "unknown scenario"),
        (lambda s: sins_align.simulate("sway", duration_s=-1), "duration_s"),
        (lambda s: sins_align.limit(34.0, 0.0), "t = 0"),
    ],
)
def test_bad_input_is_a_value_error_naming_it(sway, call, message):
    with pytest.raises(ValueError) as error:
        call(sway)
    assert message in str(error.value), str(error.value)


def test_the_gil_is_released_while_aligning():
    sim = sins_align.simulate("sway", duration_s=120.0, seed=1)
    done = threading.Event()

    def work():
        sins_align.align(sim.t, sim.gyro, sim.accel, 34.0, kind=sim.kind)
        done.set()

    # While the alignment runs in another thread, this one keeps running Python code; with the
    # GIL held it would get the interpreter only at the switch interval before the call starts.
    old = sys.getswitchinterval()
    sys.setswitchinterval(1e-4)
    try:
        worker = threading.Thread(target=work)
        worker.start()
        spins = 0
        while not done.is_set():
            spins += 1
        worker.join()
    finally:
        sys.setswitchinterval(old)
    assert spins > 100_000, spins
