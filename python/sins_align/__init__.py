"""sins-align from Python: SINS inertial-frame coarse alignment on a swaying base.

- :func:`align` aligns IMU samples given as numpy arrays with the library's own code, the same
  numbers as ``sins-align align`` on the same samples, bit for bit;
- :func:`simulate` is ``sins-align simulate`` into arrays (IMU samples and the true attitude);
- :func:`limit` is the theoretical accuracy limit of a stationary alignment;
- :func:`methods` lists the methods;
- :mod:`sins_align.stream` subscribes to a running ``alignd``'s attitude and status streams
  (needs the PyPI package ``iceoryx2==0.10.0``).

Frames and units: body Right-Forward-Up (or the ``body_frame`` given), navigation East-North-Up;
angles in degrees (PSINS Euler convention: C_b^n = Rz(yaw)·Rx(pitch)·Ry(roll), yaw
counter-clockwise, heading = (−yaw) mod 360); q = q_b^n, scalar first; times in seconds.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Optional, Sequence, Tuple, Union

import numpy as np

from . import _native

__all__ = [
    "Alignment",
    "Limit",
    "Simulation",
    "STATES",
    "align",
    "limit",
    "methods",
    "simulate",
]

#: The alignment states by their wire value (``status`` codes 0..3).
STATES: Tuple[str, ...] = ("initialising", "coarse", "aligned", "fault")


@dataclass(frozen=True)
class Alignment:
    """The answers of one alignment, a row per update as ``sins-align align --output`` writes them.

    Every array has one entry per row. Rows of state ``fault`` without an estimate (the answer
    after a gap that restarted the alignment) carry NaN angles, quaternion and sigma.
    """

    #: Sensor time of the sample each row answers, s (its ``t_ns / 1e9``).
    t: np.ndarray
    pitch_deg: np.ndarray
    roll_deg: np.ndarray
    #: Counter-clockwise positive (PSINS).
    yaw_deg: np.ndarray
    #: Clockwise from north, (−yaw) mod 360.
    heading_deg: np.ndarray
    #: q_b^n (body → ENU), n×4, scalar first (w, x, y, z).
    q: np.ndarray
    #: 1σ of pitch, roll, yaw, deg, n×3.
    sigma_deg: np.ndarray
    #: The state of each row: ``initialising``, ``coarse``, ``aligned`` or ``fault``.
    status: np.ndarray
    #: The same as codes 0..3 (:data:`STATES`).
    status_code: np.ndarray
    #: The method that ran.
    method: str
    #: The input policy's counters as one line (received, accepted, rejected by reason, gaps, restarts).
    summary: str
    received: int
    accepted: int
    rejected: int
    gaps: int
    #: Alignment restarts (gaps beyond the bridging limit, clock faults, rate changes).
    restarts: int
    #: What the plausibility monitor found (data in deg/s or g, not a moored IMU), else None;
    #: every row from then on is ``fault`` (``sins-align align`` exits 1 on such data).
    finding: Optional[str] = None

    def __len__(self) -> int:
        return len(self.t)


@dataclass(frozen=True)
class Simulation:
    """A simulated run, the samples ``sins-align simulate`` writes to ``imu.csv``."""

    #: Sample times (end of each interval), s.
    t: np.ndarray
    #: n×3, body RFU: rad (``kind == "increment"``) or rad/s (``"rate"``).
    gyro: np.ndarray
    #: n×3, body RFU: m/s (increment) or m/s² (rate).
    accel: np.ndarray
    #: ``"increment"`` or ``"rate"``.
    kind: str
    latitude_deg: float
    height_m: float
    rate_hz: float
    #: The true [pitch, roll, yaw] at each sample time, deg, n×3.
    truth_deg: np.ndarray
    #: Every parameter of the run as ``scenario.toml`` holds it.
    scenario: str = field(repr=False)

    @property
    def truth_heading_deg(self) -> np.ndarray:
        """The true heading at each sample time, deg in [0, 360)."""
        return np.mod(-self.truth_deg[:, 2], 360.0)


@dataclass(frozen=True)
class Limit:
    """The theoretical accuracy limit at each time (docs/alignment.md §8), deg, [pitch, roll, yaw] per row."""

    t: np.ndarray
    #: sqrt(bias² + floor²).
    rms_deg: np.ndarray
    #: The bias-driven error (eq. 24) at the attitude.
    bias_deg: np.ndarray
    #: The white-noise floor (eq. 25).
    floor_deg: np.ndarray


PathOrText = Union[str, "os.PathLike[str]"]


def _as_samples(name: str, a: object, n: int) -> np.ndarray:
    out = np.ascontiguousarray(a, dtype=np.float64)
    if out.shape != (n, 3):
        raise ValueError(f"{name} has shape {out.shape}; expected ({n}, 3) like t's {n} samples")
    return out


def align(
    t: Sequence[float],
    gyro: object,
    accel: object,
    latitude_deg: float,
    *,
    height_m: Optional[float] = None,
    kind: str = "rate",
    method: Optional[str] = None,
    config: Optional[PathOrText] = None,
    body_frame: str = "rfu",
    rate_hz: Optional[float] = None,
) -> Alignment:
    """Aligns IMU samples with the library's input policy, method and lifecycle.

    The same numbers as ``sins-align align --input F --latitude L [--height H] [--method M]
    [--config C] --output A.csv`` on a CSV ``F`` of the same samples, bit for bit: the arrays go
    through the library's own CSV reader (times to the nanosecond, ``t_ns = round(t * 1e9)``;
    each interval the time since the latest earlier sample, the first sample's the second's).
    The GIL is released while it runs.

    Args:
        t: sample times, s, at the end of each sample's interval (n,).
        gyro: n×3 angular rate, rad/s (``kind="rate"``), or angle increment, rad
            (``kind="increment"``), in ``body_frame`` axes.
        accel: n×3 specific force, m/s², or velocity increment, m/s.
        latitude_deg: site latitude, deg north (overrides the configuration's).
        height_m: site height, m (default: the configuration's, else 0).
        kind: ``"rate"`` or ``"increment"``.
        method: ``trad``, ``rls``, ``akf``, ``oba`` or ``pkf`` (default: the configuration's,
            else ``pkf``).
        config: the configuration of ``sins-align align --config``: a :class:`str` is TOML
            text, a :class:`os.PathLike` (e.g. :class:`pathlib.Path`) a TOML file; the
            daemon's own sections (``[service]``, ``[pipeline]``, ``[status]``, ``[record]``)
            are skipped, unknown keys are errors. The arguments override it, as the flags do.
        body_frame: the axes of ``gyro`` and ``accel``: ``rfu`` (right, forward, up), ``frd``
            (forward, right, down) or ``flu`` (forward, left, up); converted to RFU.
        rate_hz: IMU rate, Hz (default: the configuration's, else learned from the samples).

    Raises:
        ValueError: a bad argument, configuration or sample time (naming the sample index).
    """
    t_arr = np.ascontiguousarray(t, dtype=np.float64)
    if t_arr.ndim != 1:
        raise ValueError(f"t has shape {t_arr.shape}; expected one time per sample")
    n = len(t_arr)
    g = _as_samples("gyro", gyro, n)
    a = _as_samples("accel", accel, n)
    config_text: Optional[str] = None
    config_path: Optional[str] = None
    if isinstance(config, str):
        config_text = config
    elif config is not None:
        config_path = os.fspath(config)
    out = _native.align(
        t_arr,
        g,
        a,
        float(latitude_deg),
        None if height_m is None else float(height_m),
        None if rate_hz is None else float(rate_hz),
        kind,
        method,
        config_text,
        config_path,
        body_frame,
    )
    codes = out["state"]
    angles = out["angles_deg"]
    return Alignment(
        t=out["t"],
        pitch_deg=angles[:, 0],
        roll_deg=angles[:, 1],
        yaw_deg=angles[:, 2],
        heading_deg=angles[:, 3],
        q=out["q"],
        sigma_deg=out["sigma_deg"],
        status=np.array(STATES)[codes],
        status_code=codes,
        method=out["method"],
        summary=out["summary"],
        received=out["received"],
        accepted=out["accepted"],
        rejected=out["rejected"],
        gaps=out["gaps"],
        restarts=out["restarts"],
        finding=out["finding"],
    )


def simulate(
    scenario: str,
    duration_s: float = 600.0,
    seed: int = 1,
    rate_hz: float = 200.0,
    *,
    kind: Optional[str] = None,
) -> Simulation:
    """The samples of ``sins-align simulate --scenario S --duration D --seed N --rate R``.

    Args:
        scenario: ``static``, ``sway``, ``sway-linear``, ``sway-heavy`` or ``sea`` (a sea state
            drawn from ``seed``).
        duration_s: length of the run, s.
        seed: noise seed (for ``sea`` also the seed of the sea state).
        rate_hz: sample rate, Hz.
        kind: ``"increment"`` (the scenarios' default) or ``"rate"`` (``--rates``).
    """
    if seed < 0:
        raise ValueError(f"seed {seed} must be >= 0")
    out = _native.simulate(scenario, float(duration_s), int(seed), float(rate_hz), kind)
    return Simulation(
        t=out["t"],
        gyro=out["gyro"],
        accel=out["accel"],
        kind=out["kind"],
        latitude_deg=out["latitude_deg"],
        height_m=out["height_m"],
        rate_hz=out["rate_hz"],
        truth_deg=out["truth_deg"],
        scenario=out["scenario"],
    )


def limit(
    latitude_deg: float,
    t: Union[float, Sequence[float]],
    *,
    attitude_deg: Sequence[float] = (0.0, 0.0, 0.0),
    mean_attitude_deg: Optional[Sequence[float]] = None,
    height_m: float = 0.0,
    gyro_bias_dph: float = 0.01,
    accel_bias_ug: float = 100.0,
    arw_dpsh: float = 0.001,
    vrw_ugpshz: float = 10.0,
) -> Limit:
    """The accuracy limit of any stationary self-alignment after ``t`` s (docs/alignment.md §8).

    The error an ideal estimator shows: the bias-driven misalignment (eq. 24; the same bias on
    each axis, projected through ``mean_attitude_deg``, default ``attitude_deg``) expressed at
    ``attitude_deg`` ([pitch, roll, yaw], deg), and the white-noise floor of the angle and
    velocity random walks (eq. 25). The defaults are the public scenarios' sensor,
    imuerrset(0.01 deg/h, 100 ug, 0.001 deg/sqrt(h), 10 ug/sqrt(Hz)).
    """
    times = np.atleast_1d(np.asarray(t, dtype=np.float64))
    att = [float(x) for x in attitude_deg]
    mean = att if mean_attitude_deg is None else [float(x) for x in mean_attitude_deg]
    if len(att) != 3 or len(mean) != 3:
        raise ValueError("attitude_deg and mean_attitude_deg are [pitch, roll, yaw], deg")
    out = _native.limit(
        np.ascontiguousarray(times),
        float(latitude_deg),
        float(height_m),
        att,
        mean,
        float(gyro_bias_dph),
        float(accel_bias_ug),
        float(arw_dpsh),
        float(vrw_ugpshz),
    )
    return Limit(t=out["t"], rms_deg=out["rms_deg"], bias_deg=out["bias_deg"], floor_deg=out["floor_deg"])


def methods() -> list:
    """The method names, as ``sins-align methods`` prints them: trad, rls, akf, oba, pkf."""
    return list(_native.methods())
