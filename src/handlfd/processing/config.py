"""Settings of the processing stage, with their units, saved beside every result."""

from __future__ import annotations

import math
import numbers
from dataclasses import asdict, dataclass, fields
from typing import Any, Literal

from handlfd.errors import ConfigError

#: The highest output rate [Hz]: above it the smoothers' banded equations are numerically
#: singular at the usual cut-offs (the penalty grows with (rate / cut-off)^(2 order)).
MAX_RATE_HZ = 1000.0
#: The lowest smoother cut-off [Hz]: a slower one fits one straight line through the whole
#: demonstration (and its penalty overflows).
MIN_CUTOFF_HZ = 0.01

# What each numeric setting is called in a refusal (the options of ``handlfd process``
# where it has one) and the values it may take: (lowest, highest, lowest allowed itself);
# finite, but for ``max_gap_s`` (inf: every gap is filled).
_LIMITS: dict[str, tuple[str, float, float, bool]] = {
    "rate_hz": ("the output rate (process --rate)", 0.0, MAX_RATE_HZ, False),
    "tcp_cutoff_hz": (
        "the fingertips' cut-off (process --tcp-cutoff)",
        MIN_CUTOFF_HZ,
        math.inf,
        True,
    ),
    "hand_cutoff_hz": ("the keypoints' cut-off (hand_cutoff_hz)", MIN_CUTOFF_HZ, math.inf, True),
    "orientation_cutoff_hz": (
        "the orientation cut-off (process --orientation-cutoff)",
        MIN_CUTOFF_HZ,
        math.inf,
        True,
    ),
    "adaptive_speed_m_s": ("adaptive_speed_m_s", 0.0, math.inf, False),
    "adaptive_range": ("adaptive_range", 1.0, math.inf, True),
    "shape_cutoff_hz": ("shape_cutoff_hz", MIN_CUTOFF_HZ, math.inf, True),
    "hand_outlier_m": ("hand_outlier_m", 0.0, math.inf, False),
    "smoother_order": ("smoother_order", 2, 6, True),
    "object_cutoff_hz": (
        "the objects' cut-off (process --object-cutoff)",
        MIN_CUTOFF_HZ,
        math.inf,
        True,
    ),
    "align_gap_s": ("align_gap_s", 0.0, math.inf, False),
    "max_gap_s": ("the longest gap filled (process --max-gap)", 0.0, math.inf, True),
    "bone_tolerance_m": ("bone_tolerance_m", 0.0, math.inf, False),
    "hand_near_m": ("hand_near_m", 0.0, math.inf, False),
    "static_motion_m": ("static_motion_m", 0.0, math.inf, True),
    "hand_fill_gap_s": ("hand_fill_gap_s", 0.0, math.inf, True),
    "aperture_hysteresis_m": ("aperture_hysteresis_m", 0.0, math.inf, True),
    "object_speed_threshold": ("object_speed_threshold", 0.0, math.inf, True),
}
_UNITS = {"hz": "Hz", "m_s": "m/s", "m": "m", "s": "s"}
_CHOICES = {
    "hand_filter": ("adaptive", "butterworth"),
    "hand_model": ("palm", "keypoints"),
}


@dataclass(frozen=True)
class ProcessingConfig:
    """How ``handlfd process`` turns a recording into a demonstration.

    Frequencies in Hz, lengths in metres, durations in seconds.
    """

    rate_hz: float = 30.0
    """Rate of the uniform output time base."""
    hand_filter: Literal["adaptive", "butterworth"] = "adaptive"
    """``adaptive``: the speed-adaptive penalised smoother (default, measured better);
    ``butterworth``: gaps filled, then the thesis's zero-phase Butterworth low-pass."""
    tcp_cutoff_hz: float = 1.7
    """Smoother cut-off for the fingertips (TCP position, aperture)."""
    hand_cutoff_hz: float = 1.7
    """Smoother cut-off for the other keypoints (index MCP: the approach axis; keep it
    equal to ``tcp_cutoff_hz`` or the axis tilts when B and the TCP lag differently)."""
    orientation_cutoff_hz: float = 1.0
    """Smoother cut-off for the TCP orientation (on the sign-continuous quaternions)."""
    adaptive_speed_m_s: float = 0.2
    """Speed-adaptive hand smoothing: at this TCP speed the cut-off is the nominal one;
    slower, the smoother averages more (noise), faster, less (lag), by (v0 / v)^2."""
    adaptive_range: float = 16.0
    """Largest factor the adaptive smoother changes the penalty by, either way (1: off)."""
    hand_model: Literal["palm", "keypoints"] = "palm"
    """``palm``: the hand as a palm pose and a shape in the palm frame, with a temporal
    deformation test there and the shape denoised in its principal components
    (:mod:`handlfd.processing.hand_shape`; default, measured better); ``keypoints``: every
    keypoint smoothed on its own (also used when the palm is not seen)."""
    shape_cutoff_hz: float = 1.0
    """Smoother cut-off for the hand's shape in the palm frame (fingers bending) at 5 mm of
    noise; scaled by each recording's own noise (sigma^(-1/3))."""
    hand_outlier_m: float = 0.025
    """A keypoint this far (at least) from its running median in the palm frame is a
    deformation (the threshold grows with the recording's own spread)."""
    hand_robust: bool = False
    """Reject keypoint outliers in time as well (bisquare on the residuals). Off by
    default: bursts are contiguous and fast motions look like outliers; the bone test
    and the penalty do better (measured in benchmarks/bench_processing.py)."""
    smoother_order: int = 3
    """Difference order of the hand smoother's penalty (3: white-jerk prior, quintic spline)."""
    object_cutoff_hz: float = 2.0
    """Smoother cut-off for moving objects."""
    align_gap_s: float = 0.1
    """An observation further than this from a sample does not count as seen there."""
    max_gap_s: float = 2.0
    """Gaps up to this long are filled by the smoother; longer ones stay missing
    (objects resting while unseen, or carried by the hand, are filled from those facts)."""
    bone_tolerance_m: float = 0.015
    """A bone may deviate this much from its median length before its keypoint is suspect
    (the threshold grows with the recording's own bone-length noise)."""
    hand_near_m: float = 0.10
    """An object can move only while the TCP is this close (touched, pushed or held)."""
    static_motion_m: float = 0.015
    """An object that stays within this of its resting place did not move."""
    hand_fill_gap_s: float = 0.25
    """Gaps in a moving object's marker longer than this are filled from the hand."""
    aperture_hysteresis_m: float = 0.005
    """Half-width of the hysteresis band of the open/closed gripper state."""
    object_speed_threshold: float = 0.01
    """Object speeds below this [m/s] count as zero (thesis 3.6.2)."""
    camera_up: tuple[float, float, float] | None = None
    """Up in the camera frame for a recording without any marker (default: ``meta.json``'s
    ``camera_up``, else -y: a level camera)."""
    axis_remap: str | None = None
    """Camera axis remap applied while reading ('thesis' for eq. 3.1)."""

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in _LIMITS:
                _check_range(f.name, value)
            elif f.name in _CHOICES and value not in _CHOICES[f.name]:
                raise ConfigError(
                    f"{f.name} must be one of {', '.join(_CHOICES[f.name])}, got {value!r}."
                )
        up = self.camera_up
        if up is not None and not (
            len(up) == 3 and all(math.isfinite(v) for v in up) and any(v != 0 for v in up)
        ):
            raise ConfigError(f"camera_up must be three finite numbers, not all 0; got {up}.")

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def _check_range(name: str, value: Any) -> None:
    """``value`` of setting ``name`` within its :data:`_LIMITS` (one sentence otherwise)."""
    label, low, high, closed = _LIMITS[name]
    unit = next((u for suffix, u in _UNITS.items() if name.endswith("_" + suffix)), "")
    unit = " " + unit if unit else ""
    is_int = name == "smoother_order"
    ok = isinstance(value, numbers.Real) and not isinstance(value, bool) and not math.isnan(value)
    if ok and is_int:
        ok = float(value).is_integer()
    if ok:
        ok = (low <= value if closed else low < value) and value <= high
        ok = ok and (math.isfinite(value) or name == "max_gap_s")  # inf: fill every gap
    if ok:
        return
    if is_int:
        need = f"a whole number from {low:g} to {high:g}"
    elif math.isinf(high):
        finite = "" if name == "max_gap_s" else "finite "
        need = f"a {finite}number {'of at least' if closed else 'above'} {low:g}{unit}"
    else:
        between = "from {:g} to {:g}" if closed else "above {:g} and at most {:g}"
        need = "a number " + between.format(low, high) + unit
    raise ConfigError(f"{label} must be {need}, got {value}{unit}.")
