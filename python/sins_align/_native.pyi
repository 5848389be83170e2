"""Type stubs of the native module ``sins_align._native`` (Rust, PyO3). Use the wrappers in
``sins_align`` (keyword arguments, result classes); these are their building blocks."""

from typing import Any, Dict, List, Optional

import numpy as np
import numpy.typing as npt

DEFAULT_PREFIX: str
PIPELINE_STAGES: List[str]

def align(
    t: npt.NDArray[np.float64],
    gyro: npt.NDArray[np.float64],
    accel: npt.NDArray[np.float64],
    latitude_deg: float,
    height_m: Optional[float],
    rate_hz: Optional[float],
    kind: str,
    method: Optional[str],
    config_text: Optional[str],
    config_path: Optional[str],
    body_frame: str,
) -> Dict[str, Any]:
    """Keys: t (n,), angles_deg (n×4: pitch, roll, yaw, heading), q (n×4), sigma_deg (n×3),
    state (n,) uint8 codes, method, summary, received, accepted, rejected, gaps, restarts,
    finding (str or None). Raises ValueError."""

def simulate(
    scenario: str,
    duration_s: Optional[float],
    seed: int,
    rate_hz: Optional[float],
    kind: Optional[str],
) -> Dict[str, Any]:
    """Keys: t, gyro, accel, truth_deg, kind, latitude_deg, height_m, rate_hz, scenario."""

def limit(
    t: npt.NDArray[np.float64],
    latitude_deg: float,
    height_m: float,
    attitude_deg: List[float],
    mean_attitude_deg: List[float],
    gyro_bias_dph: float,
    accel_bias_ug: float,
    arw_dpsh: float,
    vrw_ugpshz: float,
) -> Dict[str, Any]:
    """Keys: t, rms_deg, bias_deg, floor_deg (n×3 each)."""

def methods() -> List[str]: ...
def wire_layout() -> Dict[str, Dict[str, Any]]:
    """{type name: {"size", "align", "layout_version", "fields": {field: offset}}}."""
