"""The camera's faults: what the thesis fought by hand, as switchable noise models.

Each component imitates a passage of the thesis (``shared/seed/thesis.md``):

``keypoint_noise``
    Per-keypoint Gaussian noise plus a per-sample offset of the whole hand,
    larger along the camera axis (depth). 3.4.3: "The noises-problem is the
    major challenge in the demonstration".
``deformation``
    Bursts in which a few keypoints jump several centimetres for a fraction
    of a second. 3.4.3: "if the hand has not been detected properly, this
    will result in an uncontrolled deformation of the hand"; 5.3: the
    estimator "was trained without holding an object".
``keypoint_nans``
    Keypoints the estimator did not return (NaN; the row keeps its stamp).
``marker_noise``
    Marker position noise, larger along the viewing ray, and small
    orientation noise. 3.6.1: the proximity feature "is one of the most
    unstable".
``marker_oscillation``
    A slow drift of each marker along the viewing ray. 3.7: "by recording
    the same object simply lying on the table ... the height has an
    oscillatory behaviour and the value can vary between 1.5 cm to 3.8 cm,
    depending on the ambient light".
``orientation_outliers``
    Occasional marker orientations far off (planar-marker pose ambiguity).
    3.4.1: Euler angles that "jump sporadically".
``marker_dropouts``
    Markers lost for up to seconds, more often while the hand shades or
    holds the object. 4.4: "if the shadow of the hand overlaps the marker,
    this will sometimes cause the marker to disappear for several seconds";
    3.3: "If one marker has not been detected, then the belonging block is 0".
``reference_dropouts``
    Rare, short losses of the reference marker 0.
``sparse_markers``
    Off in the presets: the hand as an optical motion-capture system sees it,
    with markers on a few keypoints only (the others are never estimated) and
    each marker lost for a while when the hand turns it away from the cameras.
``timing_jitter``
    Irregular sample stamps and skipped hand estimates (3.3: the hand
    stream has the fewest rows; the thesis's estimator ran at about 4 Hz).
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from typing import Literal

NoiseLevel = Literal["clean", "realistic", "harsh"]

COMPONENTS = (
    "keypoint_noise",
    "deformation",
    "keypoint_nans",
    "marker_noise",
    "marker_oscillation",
    "orientation_outliers",
    "marker_dropouts",
    "reference_dropouts",
    "timing_jitter",
    "sparse_markers",
)


@dataclass(frozen=True)
class NoiseModel:
    """Parameters of every fault; a component is off when its switch is False.

    Lengths in metres, angles in degrees, rates per second, durations in seconds.
    """

    keypoint_noise: bool = True
    keypoint_sigma_m: float = 0.003  # per keypoint, across the viewing ray
    keypoint_depth_sigma_m: float = 0.006  # per keypoint, along the camera axis
    hand_offset_sigma_m: float = 0.002  # whole-hand offset per sample (depth x2)

    deformation: bool = True
    deformation_rate_hz: float = 0.04
    deformation_duration_s: tuple[float, float] = (0.1, 0.4)
    deformation_jump_m: tuple[float, float] = (0.02, 0.05)
    deformation_keypoints: tuple[int, int] = (1, 4)

    keypoint_nans: bool = True
    keypoint_nan_prob: float = 0.01  # per sample: some keypoints missing
    hand_nan_prob: float = 0.003  # per sample: the whole hand missing

    marker_noise: bool = True
    marker_sigma_m: float = 0.001
    marker_depth_sigma_m: float = 0.003
    marker_rot_sigma_deg: float = 1.0

    marker_oscillation: bool = True
    oscillation_amplitude_m: tuple[float, float] = (0.001, 0.004)
    oscillation_frequency_hz: tuple[float, float] = (0.05, 0.3)

    orientation_outliers: bool = True
    orientation_outlier_prob: float = 0.01
    orientation_outlier_deg: tuple[float, float] = (20.0, 90.0)
    position_outlier_prob: float = 0.002
    position_outlier_m: tuple[float, float] = (0.02, 0.06)

    marker_dropouts: bool = True
    marker_miss_prob: float = 0.02  # single missed frames
    dropout_rate_hz: float = 0.03  # anywhere
    dropout_rate_near_hand_hz: float = 0.4  # while the hand shades or holds the object
    dropout_mean_s: float = 0.5
    dropout_max_s: float = 2.5

    reference_dropouts: bool = True
    reference_dropout_rate_hz: float = 0.01
    reference_dropout_mean_s: float = 0.3

    timing_jitter: bool = True
    hand_jitter_frac: float = 0.08  # std of stamp jitter / hand period
    hand_skip_prob: float = 0.02  # hand estimates skipped
    marker_jitter_s: float = 0.002

    sparse_markers: bool = False
    tracked_keypoints: tuple[int, ...] = (0, 2, 4, 5, 8, 9, 12, 17)
    """Keypoints with a marker (wrist, thumb MCP and tip, index MCP and tip, middle MCP and
    tip, pinky MCP); the others are NaN throughout."""
    keypoint_gap_rate_hz: float = 0.15  # per tracked keypoint
    keypoint_gap_mean_s: float = 0.3
    keypoint_gap_max_s: float = 1.5

    def without(self, *components: str) -> NoiseModel:
        """A copy with the named components switched off."""
        return self._switch(components, False)

    def plus(self, *components: str) -> NoiseModel:
        """A copy with the named components switched on (e.g. ``sparse_markers``)."""
        return self._switch(components, True)

    def _switch(self, components: tuple[str, ...], on: bool) -> NoiseModel:
        unknown = [c for c in components if c not in COMPONENTS]
        if unknown:
            raise ValueError(
                f"unknown noise component(s) {', '.join(unknown)}; known: {', '.join(COMPONENTS)}"
            )
        return replace(self, **{c: on for c in components})

    def enabled(self) -> tuple[str, ...]:
        return tuple(c for c in COMPONENTS if getattr(self, c))

    def as_dict(self) -> dict[str, object]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


def noise_preset(level: NoiseLevel) -> NoiseModel:
    """``clean``: exact values at jitter-free stamps; ``realistic``: a good recording
    session; ``harsh``: the conditions under which the thesis found "more than half
    of the recorded demonstrations are not usable" (5.3)."""
    if level == "clean":
        return NoiseModel().without(*COMPONENTS)
    if level == "realistic":
        return NoiseModel()
    if level == "harsh":
        return NoiseModel(
            keypoint_sigma_m=0.005,
            keypoint_depth_sigma_m=0.012,
            hand_offset_sigma_m=0.004,
            deformation_rate_hz=0.2,
            deformation_duration_s=(0.1, 0.6),
            deformation_jump_m=(0.03, 0.08),
            deformation_keypoints=(2, 8),
            keypoint_nan_prob=0.04,
            hand_nan_prob=0.02,
            marker_sigma_m=0.002,
            marker_depth_sigma_m=0.006,
            marker_rot_sigma_deg=2.5,
            oscillation_amplitude_m=(0.005, 0.012),
            orientation_outlier_prob=0.04,
            position_outlier_prob=0.01,
            marker_miss_prob=0.06,
            dropout_rate_hz=0.1,
            dropout_rate_near_hand_hz=0.8,
            dropout_mean_s=0.9,
            dropout_max_s=4.0,
            reference_dropout_rate_hz=0.04,
            reference_dropout_mean_s=0.6,
            hand_jitter_frac=0.15,
            hand_skip_prob=0.06,
            marker_jitter_s=0.004,
        )
    raise ValueError(f"unknown noise level {level!r}; use clean, realistic or harsh")
