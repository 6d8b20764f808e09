"""The virtual demonstrator end to end: sequence -> recording + labels + truth.

>>> from handlfd.synth import synthesize
>>> demo = synthesize("scenario1", seed=3, noise="realistic", hand_rate_hz=15)
>>> demo.labels.skills[:3]
('pick_up', 'move_with', 'place')
"""

from __future__ import annotations

import zlib
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

import handlfd
from handlfd.errors import HandlfdError
from handlfd.geometry import invert_transform, pq_from_transform, rot_z
from handlfd.recording import format as fmt
from handlfd.recording.csvtable import write_npz_atomic
from handlfd.recording.labels import Labels, Segment
from handlfd.recording.recording import Recording, write_recording
from handlfd.synth import sensor
from handlfd.synth.demonstrator import (
    _DOWN,
    CUBE_SIZE_M,
    MIN_SEPARATION_M,
    REFERENCE_CLEARANCE_M,
    WORKSPACE_X,
    WORKSPACE_Y,
    Demonstrator,
    Style,
    flat_pose,
)
from handlfd.synth.foreign import check_kinds, insertion_points, perform
from handlfd.synth.hand_model import HandModel
from handlfd.synth.noise import NoiseLevel, NoiseModel, noise_preset
from handlfd.synth.scenarios import (
    SCENARIOS,
    TEMPLATE_CONTEXTS,
    Step,
    ids_text,
    parse_sequence,
    scenario_name,
)
from handlfd.vocabulary import SkillConfig, default_skill_config

FloatArray = NDArray[np.float64]

TRUTH_FILE = "truth.npz"
DEFAULT_HAND_RATE_HZ = 15.0
DEFAULT_MARKER_RATE_HZ = 30.0
#: Template recordings keep at least this many hand samples (processing needs 30).
MIN_TEMPLATE_SAMPLES = 45


@dataclass(frozen=True)
class Truth:
    """What really happened, at every hand sample, in the reference frame.

    Attributes
    ----------
    t : ndarray, shape (T,)
        Hand sample times [s] (the recording's hand stamps).
    p_ref_tcp : ndarray, shape (T, 3)
        TCP position [m].
    q_ref_tcp : ndarray, shape (T, 4)
        TCP orientation, unit quaternion (x, y, z, w).
    aperture : ndarray, shape (T,)
        |index tip - thumb tip| [m].
    keypoints_ref : ndarray, shape (T, 21, 3)
        True hand keypoints [m].
    object_ids : ndarray, shape (K,)
        Marker ids of the objects.
    p_ref_obj : ndarray, shape (T, K, 3)
        Marker (top-face centre) positions [m].
    q_ref_obj : ndarray, shape (T, K, 4)
        Marker orientations (x, y, z, w).
    held : ndarray, shape (T,)
        Id of the object held, -1 for none.
    T_ref_cam : ndarray, shape (4, 4)
        The camera pose in the reference frame.
    """

    t: FloatArray
    p_ref_tcp: FloatArray
    q_ref_tcp: FloatArray
    aperture: FloatArray
    keypoints_ref: FloatArray
    object_ids: NDArray[np.int64]
    p_ref_obj: FloatArray
    q_ref_obj: FloatArray
    held: NDArray[np.int64]
    T_ref_cam: FloatArray

    def save(self, path: str | Path) -> None:
        """Write as ``.npz`` (no pickles) atomically."""
        write_npz_atomic(Path(path), {k: getattr(self, k) for k in self.__dataclass_fields__})

    @classmethod
    def load(cls, path: str | Path) -> Truth:
        with np.load(path, allow_pickle=False) as data:
            return cls(**{k: data[k] for k in cls.__dataclass_fields__})


@dataclass(frozen=True)
class Synthesized:
    """A synthesized demonstration: the recording, its true segments and the truth."""

    recording: Recording
    labels: Labels
    truth: Truth
    meta: dict[str, Any] = field(default_factory=dict)
    demonstrator: Demonstrator | None = field(default=None, repr=False, compare=False)
    """The continuous-time motion (true poses at any time); not written to disk."""

    def hand_only(self) -> Recording:
        """The recording with no marker seen (a hand alone), its meta.json giving the
        camera's up direction, as the mocap importer writes it for a hand alone."""
        rec = self.recording
        streams = ("marker_t", "marker_p", "frame_t", "frame_p", "frame_q")  # none seen
        unseen = {k: np.full_like(getattr(rec, k), np.nan) for k in streams}
        up = invert_transform(self.truth.T_ref_cam)[:3, :3] @ [0.0, 0.0, 1.0]
        return replace(rec, **unseen, labels=None, meta={**rec.meta, "camera_up": up.tolist()})

    def write(self, folder: str | Path) -> Path:
        """Write the recording folder with ``labels.json``, ``meta.json`` and ``truth.npz``."""
        folder = Path(folder)
        write_recording(self.recording, folder, labels=self.labels, meta=self.meta)
        self.truth.save(folder / TRUTH_FILE)
        return folder


def _layout(rng: np.random.Generator, ids: Sequence[int]) -> dict[int, FloatArray]:
    """Cubes at random, non-overlapping table positions."""
    for _ in range(200):
        xy: list[FloatArray] = []
        for _ in ids:
            for _ in range(200):
                c = np.array([rng.uniform(*WORKSPACE_X), rng.uniform(*WORKSPACE_Y)])
                if np.linalg.norm(c) < REFERENCE_CLEARANCE_M:
                    continue
                if all(np.linalg.norm(c - o) >= MIN_SEPARATION_M + 0.02 for o in xy):
                    xy.append(c)
                    break
        if len(xy) == len(ids):
            return {
                i: flat_pose(c, CUBE_SIZE_M, rng.uniform(-np.pi / 4, np.pi / 4))
                for i, c in zip(ids, xy, strict=True)
            }
    raise HandlfdError("too many objects for the table; use at most 7.")


def _too_few_objects(what: str, explicit: Sequence[int], roles: int, ids: Sequence[int]) -> str:
    """The sentence for --objects with fewer cubes than ``what`` (a scenario, or 'the
    sequence') moves: ``roles`` cubes it does not name besides the ``explicit`` ones."""
    need = len(explicit) + roles
    named = f" ({roles} besides {ids_text(explicit)}, which it names)" if explicit else ""
    return (
        f"{what} handles {need} cubes{named} but --objects gives {len(ids)} "
        f"({ids_text(ids)}); give at least {need} marker ids, e.g. --objects "
        + ",".join(
            map(str, sorted({*explicit, *[i for i in range(1, 8) if i not in explicit][:roles]}))
        )
        + ", or leave --objects out."
    )


def _resolve_objects(
    rng: np.random.Generator,
    steps: Sequence[Step],
    objects: Sequence[int] | None,
    what: str = "the sequence",
) -> tuple[list[int], dict[str, int]]:
    explicit = sorted({r for s in steps for r in (s.obj, s.onto) if isinstance(r, int)})
    roles = sorted({r for s in steps for r in (s.obj, s.onto) if isinstance(r, str)})
    if objects is not None:
        ids = sorted(set(objects))
        if any(not 1 <= i <= 7 for i in ids):
            raise HandlfdError("object marker ids must be in 1..7.")
        missing = [i for i in explicit if i not in ids]
        if missing:
            raise HandlfdError(f"the sequence names object(s) {missing} not in --objects {ids}.")
    else:
        n = max(3, len(explicit) + len(roles))
        pool = [i for i in range(1, 8) if i not in explicit]
        extra = rng.choice(pool, size=n - len(explicit), replace=False).tolist()
        ids = sorted(explicit + [int(i) for i in extra])
    free = [i for i in ids if i not in explicit]
    if len(free) < len(roles):
        raise HandlfdError(_too_few_objects(what, explicit, len(roles), ids))
    chosen = rng.permutation(free)[: len(roles)]
    return ids, {r: int(i) for r, i in zip(roles, chosen, strict=True)}


def _run_steps(
    demo: Demonstrator,
    rng: np.random.Generator,
    steps: Sequence[Step],
    roles: dict[str, int],
    foreign: Sequence[str] = (),
) -> None:
    after = insertion_points([s.skill for s in steps], len(foreign), rng) if foreign else []

    def ref(r: int | str | None) -> int | None:
        return roles[r] if isinstance(r, str) else r

    last_touched: int | None = None
    for i, step in enumerate(steps):
        obj = ref(step.obj)
        if step.skill in ("pick_up", "push", "locate") and obj is None:
            candidates = [i for i in demo.objects if i != last_touched] or list(demo.objects)
            if step.skill == "pick_up":  # only a cube with nothing on it
                candidates = [i for i in candidates if i not in demo.on_top.values()] or candidates
            obj = int(rng.choice(candidates))
        if step.skill == "pick_up":
            demo.pick_up(obj)
        elif step.skill == "move_with":
            demo.move_with()
        elif step.skill == "place":
            demo.place()
        elif step.skill == "stack":
            onto = ref(step.onto)
            if onto is None:
                others = [i for i in demo.objects if i != demo.held]
                onto = int(rng.choice(others))
            demo.stack(None, onto)
        elif step.skill == "move_to":
            demo.move_to()
        elif step.skill == "push":
            demo.push(obj)
        elif step.skill == "locate" and step.style == "touch":
            demo.touch(obj)
        elif step.skill == "locate":
            demo.locate(obj)
        else:  # a user-defined skill has no script
            raise HandlfdError(
                f"the synthesizer has no script for skill {step.skill!r}; it can demonstrate "
                "pick_up, move_with, place, stack, move_to, push and locate."
            )
        last_touched = demo.segments[-1].object
        for kind in (k for k, at in zip(foreign, after, strict=True) if at == i):
            perform(demo, kind)  # a motion that is no skill (handlfd.synth.foreign)


def _check_arguments(
    hand_rate_hz: float,
    marker_rate_hz: float,
    speed: float | None,
    hand_scale: float | None,
    camera_distance_m: float | None,
    camera_elevation_deg: float | None,
) -> None:
    """Raise a :class:`HandlfdError` naming the first argument outside its range."""
    if hand_scale is not None and not 0.5 <= hand_scale <= 1.6:
        raise HandlfdError(f"hand scale {hand_scale} is outside 0.5..1.6.")
    if camera_distance_m is not None and not 0.3 <= camera_distance_m <= 2.5:
        raise HandlfdError(f"camera distance {camera_distance_m} m is outside 0.3..2.5 m.")
    if camera_elevation_deg is not None and not 10.0 <= camera_elevation_deg <= 90.0:
        raise HandlfdError(f"camera elevation {camera_elevation_deg} deg is outside 10..90.")
    if not 1.0 <= hand_rate_hz <= 120.0:
        raise HandlfdError(f"hand rate {hand_rate_hz} Hz is outside 1..120 Hz.")
    if not 5.0 <= marker_rate_hz <= 240.0:
        raise HandlfdError(f"marker rate {marker_rate_hz} Hz is outside 5..240 Hz.")
    if speed is not None and not 0.2 <= speed <= 3.0:
        raise HandlfdError(f"speed factor {speed} is outside 0.2..3.")


def _demonstrator(
    rng: np.random.Generator,
    steps: Sequence[Step],
    scene: dict[int, FloatArray],
    speed: float | None,
    hand_scale: float | None,
) -> tuple[HandModel, Style, Demonstrator, float]:
    """Draw the hand, the style and the start pose, and the demonstrator at its start.

    Returns the hand model, the style, the demonstrator (its clock at the lead-in) and
    the lead-in time [s] before the first skill.
    """
    scale = rng.uniform(0.85, 1.15)
    hand = HandModel(
        scale=scale if hand_scale is None else float(hand_scale), other_curl=rng.uniform(0.3, 0.8)
    )
    a_min, a_max = hand.aperture_range()
    style = Style(
        speed=float(speed if speed is not None else rng.uniform(0.5, 1.5)),
        open_aperture=float(rng.uniform(0.08, min(0.12, 0.93 * a_max))),
        hold_aperture=CUBE_SIZE_M + float(rng.uniform(0.005, 0.011)),
        closed_aperture=float(max(rng.uniform(0.01, 0.02), a_min + 0.002)),
        comfort_yaw=float(rng.uniform(-np.pi, np.pi)),
    )
    low_start = steps[0].skill == "move_to"
    home = np.array(
        [
            rng.uniform(0.22, 0.38),
            rng.uniform(-0.1, 0.1),
            rng.uniform(0.05, 0.09) if low_start else rng.uniform(0.2, 0.3),
        ]
    )
    R0 = rot_z(style.comfort_yaw) @ _DOWN
    demo = Demonstrator(
        rng=rng,
        style=style,
        objects={i: T.copy() for i, T in scene.items()},
        start_position=home,
        start_rotation=R0,
        start_aperture=style.open_aperture * float(rng.uniform(0.6, 0.9)),
    )
    lead = float(rng.uniform(0.3, 1.0))
    demo.now = demo.xy_free_at = lead
    return hand, style, demo, lead


def _sample_times(
    rng: np.random.Generator,
    model: NoiseModel,
    hand_rate_hz: float,
    marker_rate_hz: float,
    lead: float,
    t_end: float,
) -> tuple[FloatArray, FloatArray]:
    """The marker and hand sample times [s] of the recording, with the model's jitter."""
    jitter = model.timing_jitter
    t_marker = sensor.sample_times(
        rng, marker_rate_hz, 0.0, t_end, model.marker_jitter_s if jitter else 0.0, 0.0
    )
    t_marker[0] = 0.0  # the first recorded sample defines t = 0
    t_hand_start = float(rng.uniform(0.0, min(0.1, lead / 2)))
    t_hand = sensor.sample_times(
        rng,
        hand_rate_hz,
        t_hand_start,
        t_end,
        model.hand_jitter_frac / hand_rate_hz if jitter else 0.0,
        model.hand_skip_prob if jitter else 0.0,
    )
    t_hand = np.unique(np.round(t_hand, 6))
    return t_marker, t_hand


def _truth(
    rng: np.random.Generator,
    demo: Demonstrator,
    hand: HandModel,
    ids: Sequence[int],
    t_hand: FloatArray,
    camera_distance_m: float | None,
    camera_elevation_deg: float | None,
) -> Truth:
    """What really happened at the hand samples, and the camera pose drawn for it."""
    T_ref_tcp = demo.hand_poses(t_hand)
    keypoints_ref = hand.keypoints_for_tcp(T_ref_tcp, demo.aperture(t_hand))
    aperture = np.linalg.norm(
        keypoints_ref[:, fmt.INDEX_TIP] - keypoints_ref[:, fmt.THUMB_TIP], axis=1
    )
    obj_ids = np.array(ids, dtype=np.int64)
    T_obj = demo.object_poses(t_hand, T_ref_tcp)
    p_obj = np.stack([T_obj[i][:, :3, 3] for i in ids], axis=1)
    q_obj = np.stack([pq_from_transform(T_obj[i])[1] for i in ids], axis=1)
    held = _held_at(demo, t_hand)
    T_ref_cam = sensor.camera_pose(
        rng, np.array([0.27, 0.0, 0.05]), camera_distance_m, camera_elevation_deg
    )
    p_tcp, q_tcp = pq_from_transform(T_ref_tcp)
    return Truth(
        t=t_hand,
        p_ref_tcp=p_tcp,
        q_ref_tcp=q_tcp,
        aperture=aperture,
        keypoints_ref=keypoints_ref,
        object_ids=obj_ids,
        p_ref_obj=p_obj,
        q_ref_obj=q_obj,
        held=held,
        T_ref_cam=T_ref_cam,
    )


def _camera_view(
    rng: np.random.Generator,
    model: NoiseModel,
    demo: Demonstrator,
    truth: Truth,
    t_marker: FloatArray,
) -> Recording:
    """The recording the camera makes of the truth: noisy keypoints and marker poses."""
    T_cam_ref = invert_transform(truth.T_ref_cam)
    t_hand = truth.t
    kp_cam = sensor.to_camera(T_cam_ref, truth.keypoints_ref)
    kp_obs = sensor.observe_hand(rng, model, t_hand, kp_cam)
    n_m = t_marker.size
    marker_t = np.full((n_m, fmt.N_MARKERS), np.nan)
    marker_p = np.full((n_m, fmt.N_MARKERS, 3), np.nan)
    marker_q = np.full((n_m, fmt.N_MARKERS, 4), np.nan)
    T_tcp_m = demo.hand_poses(t_marker)
    T_obj_m = demo.object_poses(t_marker, T_tcp_m)
    held_m = _held_at(demo, t_marker)
    T_obj_m[fmt.REFERENCE_MARKER] = np.broadcast_to(np.eye(4), (n_m, 4, 4)).copy()
    for m, T_ref_m in sorted(T_obj_m.items()):
        near = sensor.near_hand_mask(T_tcp_m[:, :3, 3], T_ref_m[:, :3, 3], held_m == m)
        p, q, visible = sensor.observe_marker(
            rng,
            model,
            t_marker,
            T_cam_ref @ T_ref_m,
            near,
            is_reference=m == fmt.REFERENCE_MARKER,
        )
        marker_t[visible, m] = t_marker[visible]
        marker_p[visible, m] = p[visible]
        marker_q[visible, m] = q[visible]

    return Recording(
        hand_t=t_hand,
        keypoint_t=np.repeat(t_hand[:, None], fmt.N_KEYPOINTS, axis=1),
        keypoints=kp_obs,
        marker_t=marker_t,
        marker_p=marker_p,
        frame_t=marker_t.copy(),
        frame_p=marker_p.copy(),
        frame_q=marker_q,
    )


def _labels(demo: Demonstrator, t_hand: FloatArray, name: str, seed: int) -> Labels:
    """The demonstrator's segments, the first and last cut to the hand samples."""
    segs = list(demo.segments)
    segs[0] = Segment(segs[0].skill, segs[0].object, float(t_hand[0]), segs[0].end, segs[0].extra)
    last = segs[-1]
    segs[-1] = Segment(last.skill, last.object, last.start, float(t_hand[-1]), last.extra)
    return Labels(tuple(segs), recording=f"synth {name} seed {seed}")


def _meta(
    name: str,
    seed: int,
    model: NoiseModel,
    hand_rate_hz: float,
    marker_rate_hz: float,
    style: Style,
    hand: HandModel,
    ids: list[int],
) -> dict[str, Any]:
    """The provenance written to ``meta.json``."""
    return {
        "source": "handlfd.synth",
        "handlfd_version": handlfd.__version__,
        "sequence": name,
        "scenario": name if name in SCENARIOS else None,
        "seed": int(seed),
        "noise": next(
            (n for n in ("clean", "realistic", "harsh") if noise_preset(n) == model), "custom"
        ),
        "noise_components": list(model.enabled()),
        "hand_rate_hz": float(hand_rate_hz),
        "marker_rate_hz": float(marker_rate_hz),
        "speed": style.speed,
        "hand_scale": hand.scale,
        "aperture_open_m": style.open_aperture,
        "aperture_hold_m": style.hold_aperture,
        "aperture_closed_m": style.closed_aperture,
        "objects": ids,
        "frame": "camera (OpenCV optical); truth.npz is in the reference frame of marker 0",
    }


def synthesize(
    sequence: str,
    *,
    seed: int = 0,
    noise: NoiseLevel | NoiseModel = "realistic",
    hand_rate_hz: float = DEFAULT_HAND_RATE_HZ,
    marker_rate_hz: float = DEFAULT_MARKER_RATE_HZ,
    speed: float | None = None,
    objects: Sequence[int] | None = None,
    config: SkillConfig | None = None,
    hand_scale: float | None = None,
    camera_distance_m: float | None = None,
    camera_elevation_deg: float | None = None,
    foreign: Sequence[str] = (),
) -> Synthesized:
    """Synthesize one demonstration.

    Parameters
    ----------
    sequence : str
        A scenario name (``scenario1`` .. ``scenario4``) or a skill sequence
        (see :mod:`handlfd.synth.scenarios`).
    seed : int
        Seed of every random draw: same arguments, same recording.
    noise : "clean", "realistic", "harsh" or NoiseModel
        The camera's faults (:mod:`handlfd.synth.noise`).
    hand_rate_hz : float
        Hand estimator rate [Hz] (the thesis's gave about 4 Hz).
    marker_rate_hz : float
        Marker tracker rate [Hz].
    speed : float, optional
        Demonstrator speed factor; drawn from [0.5, 1.5] when None.
    objects : sequence of int, optional
        Marker ids of the cubes on the table; drawn when None (3 cubes).
    hand_scale : float, optional
        Size of the demonstrator's hand against the model hand (drawn from [0.85, 1.15]).
    camera_distance_m, camera_elevation_deg : float, optional
        The camera's distance from the table centre [m] and its elevation above the table
        [deg] (drawn from 0.55-0.95 m, 35-70 deg). Fixing any of these leaves every other
        draw of the seed as it was.
    foreign : sequence of str
        Motions that are no skill (:data:`~handlfd.synth.foreign.FOREIGN_KINDS`) inserted
        after ``move_to`` steps; none by default (the recording of the seed unchanged).
    """
    _check_arguments(
        hand_rate_hz, marker_rate_hz, speed, hand_scale, camera_distance_m, camera_elevation_deg
    )
    check_kinds(tuple(foreign))
    model = noise_preset(noise) if isinstance(noise, str) else noise
    config = config or default_skill_config()
    steps = parse_sequence(sequence, config)
    # Every draw comes from this one generator, in a fixed order: the helpers below are
    # called in the order of their draws. The sequence enters the seed so that scenarios
    # of one seed differ.
    rng = np.random.default_rng([seed, zlib.crc32(sequence.strip().encode())])
    what = scenario_name(sequence) or "the sequence"
    ids, roles = _resolve_objects(rng, steps, objects, what)
    scene = _layout(rng, ids)
    hand, style, demo, lead = _demonstrator(rng, steps, scene, speed, hand_scale)
    _run_steps(demo, rng, steps, roles, tuple(foreign))
    t_end = demo.end_time() + float(rng.uniform(0.1, 0.4))
    t_marker, t_hand = _sample_times(rng, model, hand_rate_hz, marker_rate_hz, lead, t_end)
    truth = _truth(rng, demo, hand, ids, t_hand, camera_distance_m, camera_elevation_deg)
    recording = _camera_view(rng, model, demo, truth, t_marker)
    name = sequence.strip()
    labels = _labels(demo, t_hand, name, seed)
    meta = _meta(name, seed, model, hand_rate_hz, marker_rate_hz, style, hand, ids)
    if foreign:
        meta["foreign"] = list(foreign)
    recording = Recording(**{**recording.__dict__, "labels": labels, "meta": meta})
    return Synthesized(recording, labels, truth, meta, demo)


def _held_at(demo: Demonstrator, t: FloatArray) -> NDArray[np.int64]:
    """Id of the object held at each time (-1: none)."""
    held = np.full(t.shape, -1, dtype=np.int64)
    for obj, t0, t1 in demo.held_intervals:
        held[(t >= t0) & (t < t1)] = obj
    return held


def synthesize_templates(
    out: str | Path,
    *,
    per_skill: int = 9,
    seed: int = 0,
    noise: NoiseLevel | NoiseModel = "realistic",
    hand_rate_hz: float | None = None,
    skills: Sequence[str] | None = None,
    progress: Any = None,
) -> list[Path]:
    """Labelled recordings for template training: ``per_skill`` per skill (thesis 3.7: 9).

    Each recording is a short sequence containing the skill
    (:data:`~handlfd.synth.scenarios.TEMPLATE_CONTEXTS`), written to
    ``out/<skill>/<skill>_<k>/``. Seeds derive from ``seed`` so template sets
    never share seeds with benchmark recordings of other seeds. With
    ``hand_rate_hz`` None, every recording draws its rate from 4-30 Hz.
    """
    out = Path(out)
    names = list(skills) if skills is not None else list(TEMPLATE_CONTEXTS)
    unknown = [s for s in names if s not in TEMPLATE_CONTEXTS]
    if unknown:
        raise HandlfdError(f"no template script for {', '.join(unknown)}.")
    root = np.random.SeedSequence([seed, 0x7E3A])
    children = root.spawn(len(names) * per_skill)
    paths: list[Path] = []
    for si, skill in enumerate(names):
        contexts = TEMPLATE_CONTEXTS[skill]
        for k in range(per_skill):
            ss = children[si * per_skill + k]
            sub_seed = int(ss.generate_state(1)[0])
            rate = hand_rate_hz
            if rate is None:
                rate = float(np.exp(np.random.default_rng(ss).uniform(np.log(4), np.log(30))))
            context = contexts[k % len(contexts)]
            demo = synthesize(context, seed=sub_seed, noise=noise, hand_rate_hz=rate)
            if demo.recording.n_hand_samples < MIN_TEMPLATE_SAMPLES:
                # Too short for processing at this rate: the same demonstration, sampled faster.
                rate = float(np.ceil(MIN_TEMPLATE_SAMPLES / demo.recording.duration)) + 1.0
                demo = synthesize(context, seed=sub_seed, noise=noise, hand_rate_hz=rate)
            path = demo.write(out / skill / f"{skill}_{k}")
            paths.append(path)
            if progress is not None:
                progress()
    return paths


__all__ = ["TRUTH_FILE", "Synthesized", "Truth", "synthesize", "synthesize_templates"]
