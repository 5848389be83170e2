"""The attitude and status streams of a running ``alignd``, over iceoryx2 shared memory.

Needs the PyPI package ``iceoryx2==0.10.0`` (the same version as the Rust crate: the shared
memory's management segment carries it). ``alignd`` creates the services, so start it first;
a subscriber retries opening them until its ``open_timeout_s``.

::

    from sins_align.stream import AttitudeSubscriber

    with AttitudeSubscriber("sins-align") as attitude:
        for a in attitude.samples(timeout_s=5.0):
            if attitude.gap:
                print(f"{attitude.gap} samples lost before seq {a.seq}")
            print(a.seq, a.state_name, a.heading_deg)

Each sample is a copy (a ctypes :class:`AttitudeSample` / :class:`AlignStatus`, the byte layout
of the Rust ``#[repr(C)]`` wire types, checked against them at import); the shared-memory sample
is released as soon as it is copied. The payloads have no user header.

A consumer slower than the stream loses samples: ``P/attitude`` buffers 4096 samples per
subscriber (20 s at 200 Hz) and then overwrites the oldest (the publisher never blocks), as at
``sensor-replay --speed max``. The losses show as gaps in ``seq``:
:attr:`AttitudeSubscriber.gap` (lost just before the latest sample) and
:attr:`AttitudeSubscriber.lost` (in total). When ``alignd`` restarts, its answers' ``seq``
starts again at 0 (and ``restarts``, the alignment restarts, at the daemon's count): the
subscriber keeps receiving, counts a new stream (:attr:`AttitudeSubscriber.streams`) and does
not count it as a loss.
"""

from __future__ import annotations

import ctypes
import time
from typing import Generic, Iterator, Optional, Sequence, Type, TypeVar

from . import _native

try:
    import iceoryx2 as iox2
except ImportError as error:  # pragma: no cover - depends on the environment
    raise ImportError(
        "sins_align.stream needs the iceoryx2 Python bindings: pip install iceoryx2==0.10.0"
    ) from error

__all__ = [
    "AlignStatus",
    "AttitudeSample",
    "AttitudeSubscriber",
    "DEFAULT_PREFIX",
    "PIPELINE_STAGES",
    "STATES",
    "StatusSubscriber",
    "StreamError",
    "monotonic_ns",
]

#: The service prefix alignd uses unless told otherwise.
DEFAULT_PREFIX: str = _native.DEFAULT_PREFIX
#: The pipeline stages of :attr:`AlignStatus.queue` and the other load arrays, in their order.
PIPELINE_STAGES: tuple = tuple(_native.PIPELINE_STAGES)
#: The alignment states by their wire value.
STATES = ("initialising", "coarse", "aligned", "fault")

METHOD_LEN = 16
STAGES = 5


class StreamError(RuntimeError):
    """A stream cannot be opened or read (no alignd, a layout mismatch, iceoryx2 failed)."""


class AttitudeSample(ctypes.Structure):
    """One attitude answer (``sins_align::AttitudeSample``, 160 bytes, host byte order).

    Angles in deg; ``q_b_n`` body RFU → navigation ENU, scalar first. While ``state`` is
    initialising the attitude, ``q_b_n`` and ``sigma_deg`` are NaN.
    """

    _fields_ = [
        ("layout_version", ctypes.c_uint32),
        ("state", ctypes.c_uint32),  # 0 initialising, 1 coarse, 2 aligned, 3 fault
        ("seq", ctypes.c_uint64),  # own sequence number: 0, then +1 per answer
        ("imu_seq", ctypes.c_uint64),  # seq of the IMU sample answered
        ("imu_t_ns", ctypes.c_uint64),  # its sensor time, ns (end of its interval)
        ("imu_send_ns", ctypes.c_uint64),  # its publisher's CLOCK_MONOTONIC at send, ns
        ("q_b_n", ctypes.c_double * 4),  # w, x, y, z
        ("pitch_deg", ctypes.c_double),
        ("roll_deg", ctypes.c_double),
        ("yaw_deg", ctypes.c_double),  # counter-clockwise positive (PSINS)
        ("heading_deg", ctypes.c_double),  # clockwise from north
        ("sigma_deg", ctypes.c_double * 3),  # 1σ pitch, roll, yaw
        ("elapsed_s", ctypes.c_double),  # from the start of the first sample's interval
        ("restarts", ctypes.c_uint32),  # alignment restarts so far
        ("method", ctypes.c_uint8 * METHOD_LEN),  # ASCII, NUL padded
        ("reserved", ctypes.c_uint8 * 4),
    ]

    @staticmethod
    def type_name() -> str:
        """The iceoryx2 type name of the Rust type."""
        return "sins_align::AttitudeSample"

    @property
    def state_name(self) -> str:
        """``initialising``, ``coarse``, ``aligned`` or ``fault``."""
        return STATES[self.state] if self.state < len(STATES) else f"unknown({self.state})"

    @property
    def method_name(self) -> str:
        """The method name, up to the first NUL."""
        return bytes(self.method).split(b"\0", 1)[0].decode("ascii", errors="replace")

    @property
    def t(self) -> float:
        """The answered sample's sensor time, s (``imu_t_ns / 1e9``, as the offline tool's ``t``)."""
        return self.imu_t_ns / 1e9


class AlignStatus(ctypes.Structure):
    """The daemon's counters and health (``sins_align::AlignStatus``, 256 bytes), about once a second."""

    _fields_ = [
        ("layout_version", ctypes.c_uint32),
        ("state", ctypes.c_uint32),
        ("received", ctypes.c_uint64),
        ("accepted", ctypes.c_uint64),
        ("rejected_total", ctypes.c_uint64),
        ("rejected_non_finite", ctypes.c_uint64),
        ("rejected_out_of_range", ctypes.c_uint64),
        ("rejected_time_backwards", ctypes.c_uint64),
        ("rejected_bad_interval", ctypes.c_uint64),
        ("rejected_bad_layout", ctypes.c_uint64),
        ("gaps", ctypes.c_uint64),
        ("missing_samples", ctypes.c_uint64),
        ("published", ctypes.c_uint64),
        ("dropped", ctypes.c_uint64),
        ("restarts", ctypes.c_uint64),
        ("elapsed_s", ctypes.c_double),
        ("latency_p50_ns", ctypes.c_uint64),
        ("latency_p90_ns", ctypes.c_uint64),
        ("latency_p99_ns", ctypes.c_uint64),
        ("latency_max_ns", ctypes.c_uint64),
        ("latency_count", ctypes.c_uint64),
        ("publish_ns", ctypes.c_uint64),  # the daemon's CLOCK_MONOTONIC when it published this
        ("started_ns", ctypes.c_uint64),  # ... and when it started: changes with a new alignd
        ("queue", ctypes.c_uint32 * STAGES),
        ("queue_peak", ctypes.c_uint32 * STAGES),
        ("batch", ctypes.c_uint32 * STAGES),
        ("batch_peak", ctypes.c_uint32 * STAGES),
    ]

    @staticmethod
    def type_name() -> str:
        """The iceoryx2 type name of the Rust type."""
        return "sins_align::AlignStatus"

    @property
    def state_name(self) -> str:
        """``initialising``, ``coarse``, ``aligned`` or ``fault``."""
        return STATES[self.state] if self.state < len(STATES) else f"unknown({self.state})"

    def age_s(self, now_ns: Optional[int] = None) -> Optional[float]:
        """Seconds since the daemon published this status (None if unstamped or in the future)."""
        now = monotonic_ns() if now_ns is None else now_ns
        if self.publish_ns == 0 or now < self.publish_ns:
            return None
        return (now - self.publish_ns) / 1e9


def monotonic_ns() -> int:
    """``CLOCK_MONOTONIC`` in ns, the clock of ``send_ns``, ``publish_ns`` and ``started_ns``."""
    return time.clock_gettime_ns(time.CLOCK_MONOTONIC)


def layout_mismatches(structures: Optional[Sequence[type]] = None) -> list:
    """Where ctypes structures differ from the Rust wire type of their class name (size,
    alignment, field names and offsets, from ``_native.wire_layout()``); empty when they agree.
    Default: :class:`AttitudeSample` and :class:`AlignStatus`."""
    rust = _native.wire_layout()
    problems = []
    for cls in structures or (AttitudeSample, AlignStatus):
        name = cls.__name__
        want = rust[name]
        if ctypes.sizeof(cls) != want["size"]:
            problems.append(f"{name}: size {ctypes.sizeof(cls)}, Rust {want['size']}")
        if ctypes.alignment(cls) != want["align"]:
            problems.append(f"{name}: alignment {ctypes.alignment(cls)}, Rust {want['align']}")
        for field_name, offset in want["fields"].items():
            ours = getattr(cls, field_name, None)
            got = None if ours is None else ours.offset
            if got != offset:
                problems.append(f"{name}.{field_name}: offset {got}, Rust {offset}")
        extra = [f[0] for f in cls._fields_ if f[0] not in want["fields"]]
        if extra:
            problems.append(f"{name}: fields {extra} are not in the Rust type")
    return problems


_MISMATCHES = layout_mismatches()
if _MISMATCHES:  # pragma: no cover - a build of mismatched sources
    raise ImportError("sins_align.stream: the ctypes wire types differ from Rust's: " + "; ".join(_MISMATCHES))

#: The layout version each wire type carries in its first field.
LAYOUT_VERSIONS = {name: v["layout_version"] for name, v in _native.wire_layout().items()}

_CONFIG_LOADED = False


def load_iceoryx2_config() -> None:
    """Loads iceoryx2's global configuration once, without its "No config file was loaded" warning.

    iceoryx2 looks for ``./config/iceoryx2.toml``, ``$HOME/.config/iceoryx2/iceoryx2.toml`` and
    ``/etc/iceoryx2/iceoryx2.toml``; with none (the usual case: the defaults are what alignd
    uses) it warns. The lookup runs at log level Error (or ``IOX2_LOG_LEVEL``), then the level
    is set to Warn (or ``IOX2_LOG_LEVEL``). Every subscriber calls this before it makes a node.
    """
    global _CONFIG_LOADED
    if _CONFIG_LOADED:
        return
    iox2.set_log_level_from_env_or(iox2.LogLevel.Error)
    iox2.config.global_config()
    iox2.set_log_level_from_env_or(iox2.LogLevel.Warn)
    _CONFIG_LOADED = True


T = TypeVar("T", AttitudeSample, AlignStatus)


class _Subscriber(Generic[T]):
    """A subscriber of one pub/sub service and the same-named event service (alignd notifies)."""

    _payload: Type[T]
    _suffix: str

    def __init__(self, prefix: str = DEFAULT_PREFIX, *, open_timeout_s: float = 10.0) -> None:
        load_iceoryx2_config()
        self.service_name = f"{prefix}/{self._suffix}"
        self._node = iox2.NodeBuilder.new().create(iox2.ServiceType.Ipc)
        name = iox2.ServiceName.new(self.service_name)
        deadline = time.monotonic() + open_timeout_s
        while True:
            try:
                service = self._node.service_builder(name).publish_subscribe(self._payload).open()
                event = self._node.service_builder(name).event().open()
                break
            except (iox2.PublishSubscribeOpenError, iox2.EventOpenError) as error:
                if time.monotonic() >= deadline:
                    raise StreamError(
                        f"cannot open {self.service_name} within {open_timeout_s} s ({error!r}): "
                        "is alignd running with this prefix?"
                    ) from error
                time.sleep(0.05)
        self._service = service
        self._subscriber = service.subscriber_builder().create()
        self._listener = event.listener_builder().create()
        self._waitset = iox2.WaitSetBuilder.new().create(iox2.ServiceType.Ipc)
        self._guard = self._waitset.attach_notification(self._listener)
        self._interrupted = False

    def __enter__(self):
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Releases the ports and the node (also done when the object is collected)."""
        for name in ("_guard", "_waitset", "_listener", "_subscriber", "_service", "_node"):
            obj = self.__dict__.pop(name, None)
            delete = getattr(obj, "delete", None)
            if delete is not None:
                delete()

    @property
    def interrupted(self) -> bool:
        """SIGINT or SIGTERM arrived while waiting (iceoryx2 handles them): stop reading."""
        return self._interrupted

    def publishers(self) -> int:
        """Publishers on the service now (0: no alignd serves the prefix)."""
        return self._service.dynamic_config.number_of_publishers

    def _take(self) -> Optional[T]:
        """The next sample, copied out of shared memory and released at once, or None."""
        sample = self._subscriber.receive()
        if sample is None:
            return None
        try:
            copy = self._payload.from_buffer_copy(sample.payload().contents)
        finally:
            sample.delete()
        version = LAYOUT_VERSIONS[self._payload.__name__]
        if copy.layout_version != version:
            raise StreamError(
                f"{self.service_name}: layout_version {copy.layout_version}, expected {version}"
            )
        self._account(copy)
        return copy

    def _account(self, sample: T) -> None:
        pass

    def receive(self, timeout_s: Optional[float] = None) -> Optional[T]:
        """The next sample, waiting up to ``timeout_s`` (None: forever); None on a timeout or a signal."""
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while True:
            sample = self._take()
            if sample is not None:
                return sample
            if self._interrupted:
                return None
            wait = 0.1 if deadline is None else min(0.1, deadline - time.monotonic())
            if wait <= 0:
                return None
            try:
                notifications, result = self._waitset.wait_and_process_with_timeout(
                    iox2.Duration.from_secs_f64(wait)
                )
            except iox2.WaitSetRunError as error:
                raise StreamError(f"waiting on {self.service_name}: {error!r}") from error
            for attachment in notifications:
                if attachment.has_event_from(self._guard):
                    self._listener.try_wait()  # consume the notifications
            if result in (iox2.WaitSetRunResult.Interrupt, iox2.WaitSetRunResult.TerminationRequest):
                self._interrupted = True

    def samples(self, timeout_s: Optional[float] = None) -> Iterator[T]:
        """Every sample as it comes; ends after ``timeout_s`` without one, or on SIGINT/SIGTERM."""
        while True:
            sample = self.receive(timeout_s)
            if sample is None:
                return
            yield sample

    def __iter__(self) -> Iterator[T]:
        return self.samples()


class AttitudeSubscriber(_Subscriber[AttitudeSample]):
    """Subscribes to ``P/attitude``: one :class:`AttitudeSample` per IMU sample alignd accepted."""

    _payload = AttitudeSample
    _suffix = "attitude"

    def __init__(self, prefix: str = DEFAULT_PREFIX, *, open_timeout_s: float = 10.0) -> None:
        super().__init__(prefix, open_timeout_s=open_timeout_s)
        self._last_seq: Optional[int] = None
        #: Samples lost just before the latest one (a gap in ``seq``), 0 when none.
        self.gap = 0
        #: Samples lost in total (gaps in ``seq`` within each stream).
        self.lost = 0
        #: Streams seen: 1 from the first sample, +1 each time ``seq`` goes back (a new alignd).
        self.streams = 0
        #: The latest sample began a new stream (alignd restarted: ``seq`` back to 0).
        self.new_stream = False

    def _account(self, sample: AttitudeSample) -> None:
        last = self._last_seq
        self.new_stream = last is None or sample.seq <= last
        if self.new_stream:
            self.streams += 1
            self.gap = 0
        else:
            self.gap = sample.seq - last - 1
            self.lost += self.gap
        self._last_seq = sample.seq


class StatusSubscriber(_Subscriber[AlignStatus]):
    """Subscribes to ``P/status``: the daemon's :class:`AlignStatus`, about once a second.

    The service keeps the last status for a late subscriber, so the first one may be old
    (:meth:`AlignStatus.age_s`); ``started_ns`` changes when a new alignd publishes.
    """

    _payload = AlignStatus
    _suffix = "status"

    def __init__(self, prefix: str = DEFAULT_PREFIX, *, open_timeout_s: float = 10.0) -> None:
        super().__init__(prefix, open_timeout_s=open_timeout_s)
        self._started_ns: Optional[int] = None
        #: Daemon runs seen (``started_ns`` values), 1 from the first status.
        self.daemons = 0
        #: The latest status came from another alignd run than the one before.
        self.new_daemon = False

    def _account(self, sample: AlignStatus) -> None:
        self.new_daemon = sample.started_ns != self._started_ns
        if self.new_daemon:
            self.daemons += 1
        self._started_ns = sample.started_ns
