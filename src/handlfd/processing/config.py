"""Settings of the processing stage, with their units, saved beside every result."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Literal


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

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)
