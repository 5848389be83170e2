#!/usr/bin/env python3
"""A Python INS consumer of the sins-align attitude stream (iceoryx2 0.10 Python bindings).

    pip install iceoryx2==0.10.0
    python3 consumer.py [--prefix P] [--count N] [--timeout-s S]

Opens ``P/attitude`` (created by alignd, so start alignd first; the service is retried until
the timeout), prints ``ready`` once subscribed, then one line per attitude sample, and exits 0
after N samples. Exits 1 on a timeout (no sample for S seconds, or no service), a layout
mismatch, or a gap in the attitude sequence numbers. SIGINT/SIGTERM end it with exit 0.

``AttitudeSample`` below mirrors the Rust ``#[repr(C)]`` wire type
``sins_align_client::AttitudeSample`` field by field (160 bytes, alignment 8, host byte order);
iceoryx2 checks the type name, size and alignment when the service is opened.
"""

import argparse
import ctypes
import sys
import time

import iceoryx2 as iox2

ATTITUDE_LAYOUT_VERSION = 1
STATES = {0: "initialising", 1: "coarse", 2: "aligned", 3: "fault"}


class AttitudeSample(ctypes.Structure):
    """One attitude estimate; angles in deg, q_b_n body RFU -> nav ENU, scalar first."""

    _fields_ = [
        ("layout_version", ctypes.c_uint32),  # 0
        ("state", ctypes.c_uint32),  # 4: 0 initialising, 1 coarse, 2 aligned, 3 fault
        ("seq", ctypes.c_uint64),  # 8: own sequence number
        ("imu_seq", ctypes.c_uint64),  # 16: seq of the IMU sample answered
        ("imu_t_ns", ctypes.c_uint64),  # 24: its sensor time, ns
        ("imu_send_ns", ctypes.c_uint64),  # 32: its CLOCK_MONOTONIC send time, ns
        ("q_b_n", ctypes.c_double * 4),  # 40: w, x, y, z
        ("pitch_deg", ctypes.c_double),  # 72
        ("roll_deg", ctypes.c_double),  # 80
        ("yaw_deg", ctypes.c_double),  # 88: counter-clockwise positive
        ("heading_deg", ctypes.c_double),  # 96: clockwise from north
        ("sigma_deg", ctypes.c_double * 3),  # 104: 1-sigma pitch, roll, yaw
        ("elapsed_s", ctypes.c_double),  # 128: time since the alignment started
        ("restarts", ctypes.c_uint32),  # 136
        ("method", ctypes.c_uint8 * 16),  # 140: ASCII, NUL padded
        ("reserved", ctypes.c_uint8 * 4),  # 156
    ]

    @staticmethod
    def type_name() -> str:
        """The iceoryx2 type name of the Rust type."""
        return "sins_align::AttitudeSample"


assert ctypes.sizeof(AttitudeSample) == 160, ctypes.sizeof(AttitudeSample)
assert ctypes.alignment(AttitudeSample) == 8


def method_name(sample: AttitudeSample) -> str:
    raw = bytes(sample.method)
    return raw.split(b"\0", 1)[0].decode("ascii", errors="replace")


def open_service(node, name, timeout_s):
    """Opens the pub/sub and event services `name`, retrying until alignd has created them."""
    service_name = iox2.ServiceName.new(name)
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            service = (
                node.service_builder(service_name).publish_subscribe(AttitudeSample).open()
            )
            event = node.service_builder(service_name).event().open()
            return service, event
        except (iox2.PublishSubscribeOpenError, iox2.EventOpenError) as error:
            if time.monotonic() >= deadline:
                raise TimeoutError(
                    f"cannot open {name} within {timeout_s} s ({error!r}): is alignd running?"
                ) from error
            time.sleep(0.05)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--prefix", default="sins-align", help="service prefix P")
    parser.add_argument("--count", type=int, default=10, help="exit 0 after N samples")
    parser.add_argument(
        "--timeout-s", type=float, default=10.0, help="exit 1 after S seconds without a sample"
    )
    args = parser.parse_args()

    iox2.set_log_level_from_env_or(iox2.LogLevel.Warn)
    node = iox2.NodeBuilder.new().create(iox2.ServiceType.Ipc)
    name = f"{args.prefix}/attitude"
    try:
        service, event = open_service(node, name, args.timeout_s)
    except TimeoutError as error:
        print(f"consumer.py: {error}", file=sys.stderr)
        return 1
    subscriber = service.subscriber_builder().create()
    listener = event.listener_builder().create()
    waitset = iox2.WaitSetBuilder.new().create(iox2.ServiceType.Ipc)
    guard = waitset.attach_notification(listener)
    print("ready", flush=True)

    received = 0
    last_seq = None
    last_sample_at = time.monotonic()
    while received < args.count:
        try:
            notifications, result = waitset.wait_and_process_with_timeout(
                iox2.Duration.from_millis(100)
            )
        except iox2.WaitSetRunError as error:
            print(f"consumer.py: waiting on {name}: {error!r}", file=sys.stderr)
            return 1
        if result in (iox2.WaitSetRunResult.Interrupt, iox2.WaitSetRunResult.TerminationRequest):
            break
        for attachment in notifications:
            if attachment.has_event_from(guard):
                listener.try_wait()  # consume the notifications
        # Drain everything, notified or not: several samples may share one notification.
        while received < args.count:
            sample = subscriber.receive()
            if sample is None:
                break
            a = sample.payload().contents
            if a.layout_version != ATTITUDE_LAYOUT_VERSION:
                print(
                    f"consumer.py: layout_version {a.layout_version}, "
                    f"expected {ATTITUDE_LAYOUT_VERSION}",
                    file=sys.stderr,
                )
                return 1
            if last_seq is not None and a.seq != last_seq + 1:
                print(f"consumer.py: seq {last_seq} -> {a.seq}: samples lost", file=sys.stderr)
                return 1
            last_seq = a.seq
            print(
                f"seq={a.seq} imu_seq={a.imu_seq} t={a.imu_t_ns / 1e9:.3f} "
                f"state={STATES.get(a.state, a.state)} pitch_deg={a.pitch_deg:.6f} "
                f"roll_deg={a.roll_deg:.6f} heading_deg={a.heading_deg:.6f} "
                f"sigma_yaw_deg={a.sigma_deg[2]:.6f} method={method_name(a)}"
            )
            received += 1
            last_sample_at = time.monotonic()
        if time.monotonic() - last_sample_at > args.timeout_s:
            print(
                f"consumer.py: no sample on {name} for {args.timeout_s} s "
                f"(after {received} samples)",
                file=sys.stderr,
            )
            return 1
    sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
