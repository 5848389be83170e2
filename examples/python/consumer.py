#!/usr/bin/env python3
"""A Python INS consumer of the sins-align attitude stream (iceoryx2 0.10 Python bindings).

    pip install iceoryx2==0.10.0
    python3 consumer.py [--prefix P] [--count N] [--timeout-s S] [--csv] [--slow-ms MS]

Opens ``P/attitude`` (created by alignd, so start alignd first; the service is retried until
the timeout), prints ``ready`` on stderr once subscribed, then one line per attitude sample on
stdout: ``key=value`` words, or with ``--csv`` a header and CSV rows in full precision (every
float as Python's ``repr``, the shortest text that reads back to the same double).

It keeps going through what a real stream does:

* **gaps**: a consumer slower than the stream loses samples (``P/attitude`` buffers 4096 per
  subscriber, then overwrites the oldest; alignd never waits for a consumer). Each gap in
  ``seq`` is reported on stderr as ``gap: seq A -> B: N samples lost`` and the consumer carries
  on;
* **alignd restarts**: a new alignd's answers start again at ``seq`` 0, with its own
  ``restarts`` count (alignment restarts); reported as ``new stream: ...``, not as a loss
  (a new stream first seen at ``seq`` K > 0 has lost K).

It exits 0 once N answers are accounted for (received + lost, over every stream), and on
SIGINT/SIGTERM; 1 on a timeout (no sample for S seconds, or no service) or a layout mismatch.
The last stderr line is ``received R lost L streams K``. ``--slow-ms`` sleeps that long per
sample as it takes it from the buffer (a deliberately slow reader, for the tests: a burst
overflows its buffer whatever the machine's speed).

Each sample is copied out of shared memory and released at once (``sample.delete()``); every
wake-up takes all waiting samples first, then prints them, so the subscriber's buffer empties as
fast as Python can copy. ``AttitudeSample`` below mirrors the Rust ``#[repr(C)]``
wire type ``sins_align_client::AttitudeSample`` field by field (160 bytes, alignment 8, host
byte order, no user header); iceoryx2 checks the type name, size and alignment at open. The
package ``python/`` (``sins_align.stream``) has the same subscriber, with its layout checked
against the Rust type.
"""

import argparse
import ctypes
import sys
import time

import iceoryx2 as iox2

ATTITUDE_LAYOUT_VERSION = 1
STATES = {0: "initialising", 1: "coarse", 2: "aligned", 3: "fault"}
CSV_HEADER = (
    "t,pitch_deg,roll_deg,yaw_deg,heading_deg,qw,qx,qy,qz,status,"
    "sigma_pitch_deg,sigma_roll_deg,sigma_yaw_deg,seq,imu_seq,elapsed_s,restarts,method"
)


class AttitudeSample(ctypes.Structure):
    """One attitude estimate; angles in deg, q_b_n body RFU -> nav ENU, scalar first."""

    _fields_ = [
        ("layout_version", ctypes.c_uint32),  # 0
        ("state", ctypes.c_uint32),  # 4: 0 initialising, 1 coarse, 2 aligned, 3 fault
        ("seq", ctypes.c_uint64),  # 8: own sequence number, 0 from each alignd start
        ("imu_seq", ctypes.c_uint64),  # 16: seq of the IMU sample answered
        ("imu_t_ns", ctypes.c_uint64),  # 24: its sensor time, ns
        ("imu_send_ns", ctypes.c_uint64),  # 32: its CLOCK_MONOTONIC send time, ns
        ("q_b_n", ctypes.c_double * 4),  # 40: w, x, y, z
        ("pitch_deg", ctypes.c_double),  # 72
        ("roll_deg", ctypes.c_double),  # 80
        ("yaw_deg", ctypes.c_double),  # 88: counter-clockwise positive
        ("heading_deg", ctypes.c_double),  # 96: clockwise from north
        ("sigma_deg", ctypes.c_double * 3),  # 104: 1-sigma pitch, roll, yaw
        ("elapsed_s", ctypes.c_double),  # 128: from the start of the first sample's interval
        ("restarts", ctypes.c_uint32),  # 136: alignment restarts of this alignd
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


def quiet_iceoryx2_config() -> None:
    """Loads iceoryx2's config once without its "No config file was loaded" warning.

    With no config file (the usual case) iceoryx2 warns and uses its defaults, which are what
    alignd uses; the lookup runs at level Error, then the level is Warn (IOX2_LOG_LEVEL
    overrides both).
    """
    iox2.set_log_level_from_env_or(iox2.LogLevel.Error)
    iox2.config.global_config()
    iox2.set_log_level_from_env_or(iox2.LogLevel.Warn)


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


def csv_row(a: AttitudeSample) -> str:
    # imu_t_ns / 1e9, a correctly rounded quotient: the offline tool's t of the same sample.
    floats = [a.imu_t_ns / 1e9, a.pitch_deg, a.roll_deg, a.yaw_deg, a.heading_deg, *a.q_b_n]
    sigma = list(a.sigma_deg)
    return ",".join(
        [*map(repr, floats), STATES.get(a.state, f"unknown({a.state})"), *map(repr, sigma)]
        + [str(a.seq), str(a.imu_seq), repr(a.elapsed_s), str(a.restarts), method_name(a)]
    )


def text_line(a: AttitudeSample) -> str:
    return (
        f"seq={a.seq} imu_seq={a.imu_seq} t={a.imu_t_ns / 1e9!r} "
        f"state={STATES.get(a.state, a.state)} pitch_deg={a.pitch_deg!r} "
        f"roll_deg={a.roll_deg!r} heading_deg={a.heading_deg!r} "
        f"sigma_yaw_deg={a.sigma_deg[2]!r} restarts={a.restarts} method={method_name(a)}"
    )


class Accounting:
    """Gaps and restarts from the answers' own `seq`."""

    def __init__(self) -> None:
        self.last_seq = None
        self.received = 0
        self.lost = 0
        self.streams = 0

    def take(self, a: AttitudeSample) -> None:
        if self.last_seq is None or a.seq <= self.last_seq:
            # The first answer, or seq back: a new alignd, whose answers start at seq 0 (the
            # old one's last answers, if any were lost, cannot be seen).
            self.streams += 1
            if self.last_seq is not None:
                print(
                    f"consumer.py: new stream: seq {self.last_seq} -> {a.seq} "
                    f"(alignd restarted; restarts={a.restarts})",
                    file=sys.stderr,
                    flush=True,
                )
            if self.last_seq is not None and a.seq > 0:
                self.lost += a.seq
                print(
                    f"consumer.py: gap: the new stream starts at seq {a.seq}: "
                    f"{a.seq} samples lost",
                    file=sys.stderr,
                    flush=True,
                )
        elif a.seq != self.last_seq + 1:
            missing = a.seq - self.last_seq - 1
            self.lost += missing
            print(
                f"consumer.py: gap: seq {self.last_seq} -> {a.seq}: {missing} samples lost",
                file=sys.stderr,
                flush=True,
            )
        self.last_seq = a.seq
        self.received += 1

    def accounted(self) -> int:
        return self.received + self.lost


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--prefix", default="sins-align", help="service prefix P")
    parser.add_argument(
        "--count", type=int, default=10, help="exit 0 once N answers are received or lost"
    )
    parser.add_argument(
        "--timeout-s", type=float, default=10.0, help="exit 1 after S seconds without a sample"
    )
    parser.add_argument("--csv", action="store_true", help="CSV rows in full precision")
    parser.add_argument(
        "--slow-ms", type=float, default=0.0, help="sleep MS per sample (a slow consumer)"
    )
    args = parser.parse_args()

    quiet_iceoryx2_config()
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
    if args.csv:
        print(CSV_HEADER, flush=True)
    print("ready", file=sys.stderr, flush=True)

    seen = Accounting()
    status = 0
    last_sample_at = time.monotonic()
    stopped = False
    while seen.accounted() < args.count and not stopped:
        try:
            notifications, result = waitset.wait_and_process_with_timeout(
                iox2.Duration.from_millis(100)
            )
        except iox2.WaitSetRunError as error:
            print(f"consumer.py: waiting on {name}: {error!r}", file=sys.stderr)
            status = 1
            break
        if result in (iox2.WaitSetRunResult.Interrupt, iox2.WaitSetRunResult.TerminationRequest):
            break
        for attachment in notifications:
            if attachment.has_event_from(guard):
                listener.try_wait()  # consume the notifications
        # Take everything iceoryx2 holds first, notified or not (several samples may share one
        # notification): each payload is copied out of shared memory and its sample released at
        # once, so the subscriber's buffer empties as fast as Python can copy. Then work.
        batch = []
        while True:
            sample = subscriber.receive()
            if sample is None:
                break
            batch.append(AttitudeSample.from_buffer_copy(sample.payload().contents))
            sample.delete()
            if args.slow_ms > 0:
                # A slow reader: it takes each sample that long, so a burst overflows its buffer.
                time.sleep(args.slow_ms / 1e3)
        for a in batch:
            if seen.accounted() >= args.count:
                break
            if a.layout_version != ATTITUDE_LAYOUT_VERSION:
                print(
                    f"consumer.py: layout_version {a.layout_version}, "
                    f"expected {ATTITUDE_LAYOUT_VERSION}",
                    file=sys.stderr,
                )
                status, stopped = 1, True
                break
            seen.take(a)
            print(csv_row(a) if args.csv else text_line(a))
            last_sample_at = time.monotonic()
        sys.stdout.flush()
        if not stopped and time.monotonic() - last_sample_at > args.timeout_s:
            print(
                f"consumer.py: no sample on {name} for {args.timeout_s} s "
                f"(after {seen.received} samples)",
                file=sys.stderr,
            )
            status = 1
            break
    sys.stdout.flush()
    print(
        f"consumer.py: received {seen.received} lost {seen.lost} streams {seen.streams}",
        file=sys.stderr,
    )
    # Release the ports now rather than at interpreter exit.
    for port in (guard, waitset, listener, subscriber):
        port.delete()
    return status


if __name__ == "__main__":
    sys.exit(main())
