"""sins_align.stream against a live alignd fed by sensor-replay (unique prefixes, cleaned up)."""

import ctypes

import numpy as np
import pytest

iox2 = pytest.importorskip("iceoryx2")

import sins_align  # noqa: E402
from sins_align import stream  # noqa: E402
from conftest import replay, until, write_imu_csv  # noqa: E402


def test_the_ctypes_structures_have_the_rust_layout():
    assert stream.layout_mismatches() == []
    rust = sins_align._native.wire_layout()
    for cls in (stream.AttitudeSample, stream.AlignStatus):
        want = rust[cls.__name__]
        assert (ctypes.sizeof(cls), ctypes.alignment(cls)) == (want["size"], want["align"])
        assert {name: getattr(cls, name).offset for name, _ in cls._fields_} == want["fields"]
    assert (rust["AttitudeSample"]["size"], rust["AlignStatus"]["size"]) == (160, 256)


def test_a_structure_that_differs_from_rust_is_reported():
    class Shifted(ctypes.Structure):
        _fields_ = [(n, t) for n, t in stream.AttitudeSample._fields_ if n != "imu_send_ns"]

    Shifted.__name__ = "AttitudeSample"
    problems = stream.layout_mismatches([Shifted])
    assert any("imu_send_ns" in p for p in problems) and any("size 152" in p for p in problems), problems


def simulated(tmp_path, name, duration_s, seed):
    sim = sins_align.simulate("sway", duration_s=duration_s, seed=seed)
    csv = tmp_path / f"{name}.csv"
    write_imu_csv(csv, sim.t, sim.gyro, sim.accel, sim.kind)
    return sim, csv


def drain(subscriber, until_seq, timeout_s=30.0):
    """Samples until the one with seq `until_seq`."""
    got = []
    while not got or got[-1].seq != until_seq:
        sample = subscriber.receive(timeout_s)
        assert sample is not None, f"no sample for {timeout_s} s after {len(got)}"
        got.append(sample)
    return got


def test_streamed_answers_equal_the_python_alignment_and_survive_an_alignd_restart(alignd, tmp_path):
    sim, csv = simulated(tmp_path, "first", 20.0, 3)
    with stream.AttitudeSubscriber(alignd.prefix) as attitude, stream.StatusSubscriber(alignd.prefix) as status:
        assert attitude.publishers() == 1
        replay(alignd.prefix, csv)
        n = len(sim.t)
        got = drain(attitude, n - 1)
        assert [a.seq for a in got] == list(range(n)) and [a.imu_seq for a in got] == list(range(n))
        assert (attitude.lost, attitude.streams) == (0, 1)
        # Streamed equals the Python alignment of the same arrays, bit for bit.
        offline = sins_align.align(sim.t, sim.gyro, sim.accel, 34.0, kind=sim.kind)
        answered = [a for a in got if a.state_name != "initialising"]
        assert len(answered) == len(offline) > 0
        np.testing.assert_array_equal([a.t for a in answered], offline.t)
        np.testing.assert_array_equal([list(a.q_b_n) for a in answered], offline.q)
        np.testing.assert_array_equal([a.heading_deg for a in answered], offline.heading_deg)
        np.testing.assert_array_equal([list(a.sigma_deg) for a in answered], offline.sigma_deg)
        assert [a.state_name for a in answered] == list(offline.status)
        assert got[-1].method_name == "pkf" and got[0].state_name == "initialising"
        first = status.receive(10.0)
        assert first is not None and first.layout_version == stream.LAYOUT_VERSIONS["AlignStatus"]
        until(lambda: (status.receive(2.0) or first).accepted == n, what="status accepted == n")

        # A new alignd: seq starts again at 0, the subscribers carry on.
        assert alignd.stop() == 0
        alignd.start()
        sim2, csv2 = simulated(tmp_path, "second", 8.0, 4)
        replay(alignd.prefix, csv2)
        got2 = drain(attitude, len(sim2.t) - 1)
        assert got2[0].seq == 0 and attitude.streams == 2 and attitude.lost == 0
        assert [a.seq for a in got2] == list(range(len(sim2.t)))
        assert got2[-1].restarts == 0
        until(lambda: (status.receive(2.0) or first).started_ns != first.started_ns, what="a status of the new alignd")
        assert status.daemons == 2 and status.new_daemon


def test_a_consumer_slower_than_the_stream_sees_exactly_its_losses_in_seq(alignd, tmp_path):
    sim, csv = simulated(tmp_path, "long", 30.0, 5)
    n = len(sim.t)  # 6000 answers, more than the 4096 the service buffers per subscriber
    with stream.AttitudeSubscriber(alignd.prefix) as attitude:
        proc = replay(alignd.prefix, csv, wait=False)
        first = attitude.receive(30.0)
        assert first is not None and first.seq == 0
        # Read nothing more until the whole stream has been published.
        assert proc.wait(timeout=120) == 0, proc.stderr.read()
        rest = drain(attitude, n - 1)
        received = 1 + len(rest)
        assert attitude.lost > 0 and received + attitude.lost == n, (received, attitude.lost)
        assert received <= 4096 + 1
        seqs = [first.seq] + [a.seq for a in rest]
        assert all(b > a for a, b in zip(seqs, seqs[1:]))
        assert sum(b - a - 1 for a, b in zip(seqs, seqs[1:])) == attitude.lost


def test_no_alignd_is_a_stream_error_naming_the_service(prefix):
    with pytest.raises(stream.StreamError, match=f"{prefix}/attitude"):
        stream.AttitudeSubscriber(prefix, open_timeout_s=0.2)
