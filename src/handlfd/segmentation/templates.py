"""Tier 2 templates: one left-to-right Gaussian HMM per skill and feature (thesis 3.5, 3.7.2).

Pre-processing as the thesis: the features of the segment's *target object*
only, time normalised to the template length, values rescaled to [0, 1]
(fixed physical ranges, so that "fast" means the same in every recording),
optionally DTW-aligned to the template's mean. Training is Baum-Welch
(hmmlearn); scoring is a vectorised scaled forward pass over many candidate
segments and several templates at once (:mod:`~handlfd.segmentation.hmm`).

Templates are written as JSON (readable, and a template file from someone
else cannot run code, unlike a pickle).
"""

from __future__ import annotations

import json
import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from handlfd.errors import HandlfdError
from handlfd.processing.pipeline import Demonstration
from handlfd.segmentation.hmm import (
    N_STATES,
    GaussianHMM1D,
    fit_hmm,
    forward_loglik,
    forward_loglik_many,
)
from handlfd.segmentation.unknown import UnknownRule

FloatArray = NDArray[np.float64]

SCHEMA = "handlfd.templates/2"
#: Files of version 1 read as well: they have no rule for segments no skill explains.
SCHEMAS = ("handlfd.templates/1", SCHEMA)
TEMPLATE_LENGTH = 24

#: Segment features in the order of the skill config, with their [0, 1] scaling.
SEGMENT_FEATURES = (
    "hand_speed",
    "object_speed",
    "target_moving",
    "fingertip_distance",
    "proximity",
    "tcp_rise_fall",
    "tcp_in_object",
    "object_height",
)


def object_features(demo: Demonstration) -> FloatArray:
    """Per-sample features for every object as target, scaled to [0, 1]: (T, K, 8).

    hand speed / 0.6 m/s; object speed / 0.6 m/s; 1 when the object is the
    moving one; fingertip distance (already rescaled); proximity / 0.4 m;
    vertical TCP velocity mapped from [-0.3, 0.3] m/s; horizontal TCP
    distance in the object frame / 0.3 m; object height / 0.2 m.
    """
    X = np.repeat(hand_features(demo), demo.object_ids.size, axis=1)
    moving = demo.feature("moving_object")
    X[:, :, 1] = demo.obj_speed / 0.6
    X[:, :, 2] = moving[:, None] == demo.object_ids[None, :]
    X[:, :, 4] = demo.proximity / 0.4
    X[:, :, 6] = np.linalg.norm(demo.tcp_in_obj[:, :, :2], axis=-1) / 0.3
    X[:, :, 7] = demo.obj_height / 0.2
    return np.clip(np.nan_to_num(X, nan=1.0), 0.0, 1.0)


def hand_features(demo: Demonstration) -> FloatArray:
    """The features of :func:`object_features` a hand alone gives, in one slot: (T, 1, 8).

    For a demonstration without objects: hand speed, fingertip distance and the
    vertical TCP velocity as there; the object columns are 0 and carry no weight.
    """
    X = np.zeros((demo.t.size, 1, len(SEGMENT_FEATURES)))
    X[:, 0, 0] = np.linalg.norm(demo.v_ref_tcp, axis=1) / 0.6
    X[:, 0, 3] = demo.feature("fingertip_distance")
    X[:, 0, 5] = (demo.v_ref_tcp[:, 2] / 0.3 + 1.0) / 2.0
    return np.clip(np.nan_to_num(X, nan=1.0), 0.0, 1.0)


def resample(X: FloatArray, length: int = TEMPLATE_LENGTH) -> FloatArray:
    """Rows of X (n, F) linearly resampled to ``length`` rows (time normalisation)."""
    n = X.shape[0]
    if n == 1:
        return np.repeat(X, length, axis=0)
    src = np.linspace(0.0, 1.0, n)
    dst = np.linspace(0.0, 1.0, length)
    return np.stack([np.interp(dst, src, X[:, f]) for f in range(X.shape[1])], axis=1)


def resample_segments(
    X: FloatArray,
    starts: NDArray[np.int64],
    ends: NDArray[np.int64],
    length: int = TEMPLATE_LENGTH,
) -> FloatArray:
    """Many segments of X at once, each as :func:`resample` gives it.

    Parameters
    ----------
    X : ndarray, shape (T, ...)
        Samples, time first.
    starts, ends : ndarray of int, shape (P,)
        First and last row (inclusive) of each segment.

    Returns
    -------
    ndarray, shape (P, length, ...)
        ``resample(X[starts[p] : ends[p] + 1], length)`` for every p: the same linear
        interpolation as ``np.interp``, value for value (the segments of one length
        share their sample positions).
    """
    starts = np.asarray(starts, dtype=np.int64)
    n = np.asarray(ends, dtype=np.int64) - starts + 1
    dst = np.linspace(0.0, 1.0, length)
    sizes, which = np.unique(n, return_inverse=True)
    before = np.zeros((sizes.size, length), dtype=np.int64)  # the sample at or before dst
    x0, x1 = np.zeros((sizes.size, length)), np.ones((sizes.size, length))
    on_sample = np.ones((sizes.size, length), dtype=bool)  # dst falls on a sample
    for u, size in enumerate(sizes.tolist()):
        if size == 1:
            continue
        src = np.linspace(0.0, 1.0, size)
        j = np.searchsorted(src, dst, side="right") - 1
        on_sample[u] = (j == size - 1) | (src[j] == dst)
        j_next = np.minimum(j + 1, size - 1)
        before[u], x0[u] = j, src[j]
        x1[u] = np.where(on_sample[u], src[j] + 1.0, src[j_next])  # no 0/0 where unused
    rows = starts[:, None] + before[which]  # (P, length)
    # Columns first, so that every operation runs along all segments at once.
    cols = X.reshape(X.shape[0], -1).T  # (C, T)
    y0 = cols[:, rows]  # (C, P, length)
    y1 = cols[:, np.minimum(rows + 1, (starts + n - 1)[:, None])]
    x0p, x1p = x0[which], x1[which]
    slope = (y1 - y0) / (x1p - x0p)
    out = np.where(on_sample[which], y0, slope * (dst - x0p) + y0)
    return np.moveaxis(out, 0, -1).reshape(*rows.shape, *X.shape[1:])


def dtw_align(X: FloatArray, reference: FloatArray) -> FloatArray:
    """Warp X (L, F) onto the time axis of ``reference`` (L, F) by DTW (dtaidistance, C).

    Each reference step takes the mean of the X rows aligned to it.
    """
    from dtaidistance import dtw_ndim

    path = dtw_ndim.warping_path(
        np.ascontiguousarray(X, dtype=np.float64),
        np.ascontiguousarray(reference, dtype=np.float64),
        use_c=True,
    )
    out = np.zeros_like(reference)
    count = np.zeros(reference.shape[0])
    for i, j in path:
        out[j] += X[i]
        count[j] += 1
    return out / np.maximum(count, 1)[:, None]


@dataclass
class SkillTemplate:
    """The HMMs of one skill (one per feature), its mean sequence and duration statistics."""

    hmms: list[GaussianHMM1D]
    mean_sequence: FloatArray  # (L, F)
    duration_mean_s: float
    duration_std_s: float
    n_examples: int
    typical_loglik: FloatArray | None = (
        None  # (F,) median per-sample log-likelihood of its examples
    )


@dataclass
class Templates:
    """All skill templates (scikit-learn style: ``fit`` then ``score``)."""

    length: int = TEMPLATE_LENGTH
    n_states: int = N_STATES
    features: tuple[str, ...] = SEGMENT_FEATURES
    skills_: dict[str, SkillTemplate] = field(default_factory=dict)
    meta: dict[str, Any] = field(default_factory=dict)
    unknown: UnknownRule | None = None
    """When a segment is no skill (:mod:`handlfd.segmentation.unknown`); None: never."""

    def fit(
        self, examples: Mapping[str, Sequence[tuple[FloatArray, float]]], seed: int = 0
    ) -> Templates:
        """Train from ``{skill: [(segment features (n, F), duration s), ...]}``."""
        self.skills_ = {}
        for skill, items in examples.items():
            if len(items) < 2:
                raise HandlfdError(
                    f"skill {skill!r} has {len(items)} labelled segment(s); templates need at "
                    "least 2 (the thesis used 9): add labelled recordings of it."
                )
            seqs = np.stack([resample(X, self.length) for X, _ in items])  # (n, L, F)
            hmms = [fit_hmm(list(seqs[:, :, f]), self.n_states, seed) for f in range(seqs.shape[2])]
            durations = np.array([d for _, d in items])
            self.skills_[skill] = SkillTemplate(
                hmms=hmms,
                mean_sequence=seqs.mean(axis=0),
                duration_mean_s=float(durations.mean()),
                duration_std_s=float(max(durations.std(), 0.25 * durations.mean(), 0.2)),
                n_examples=len(items),
                # How well the skill's own examples fit it: scores are relative to this,
                # so that a tight template does not draw samples from a loose one.
                typical_loglik=np.median(forward_loglik(hmms, seqs), axis=0) / self.length,
            )
        return self

    @property
    def skill_names(self) -> tuple[str, ...]:
        return tuple(self.skills_)

    def score(
        self, skill: str, X: FloatArray, *, dtw: bool = False, relative: bool = False
    ) -> FloatArray:
        """Per-sample log-likelihood of segments (B, L, F) per feature: (B, F).

        ``relative``: minus the skill's typical value (how well its own examples fit).
        """
        tpl = self.skills_[skill]
        if dtw:
            X = np.stack([dtw_align(x, tpl.mean_sequence) for x in X])
        ll = forward_loglik(tpl.hmms, X) / self.length
        if relative and tpl.typical_loglik is not None:
            ll = ll - tpl.typical_loglik
        return ll

    def score_skills(
        self,
        skills: Sequence[str],
        X: FloatArray,
        *,
        columns: Sequence[int] | None = None,
        relative: bool = False,
        steps: NDArray[np.int64] | None = None,
    ) -> FloatArray:
        """:meth:`score` of segments under several skills' templates in one pass.

        Parameters
        ----------
        skills : sequence of str, length S
        X : ndarray, shape (B, L, C)
            Segments; their C columns are the template features ``columns`` (default
            all, in order).
        steps : ndarray of int, shape (B,), optional
            Segment b is its first ``steps[b]`` rows (the rest padding), scored per row
            of those.

        Returns
        -------
        ndarray, shape (S, B, C)
            ``score(skill, X)`` (its columns) for each skill, without DTW.
        """
        columns = list(range(len(self.features))) if columns is None else list(columns)
        tpls = [self.skills_[s] for s in skills]
        x = np.ascontiguousarray(np.transpose(X, (1, 2, 0)), dtype=np.float64)  # (L, C, B)
        hmms = [[t.hmms[c] for c in columns] for t in tpls]
        ll = forward_loglik_many(hmms, x, steps=steps)
        ll = ll / (self.length if steps is None else steps)
        ll = ll.transpose(0, 2, 1)
        if relative:
            for s, t in enumerate(tpls):
                if t.typical_loglik is not None:
                    ll[s] = ll[s] - t.typical_loglik[columns]
        return ll

    # -- files ---------------------------------------------------------------
    def to_json(self) -> dict[str, Any]:
        return {
            "schema": SCHEMA,
            "length": self.length,
            "n_states": self.n_states,
            "features": list(self.features),
            "meta": self.meta,
            "unknown": None if self.unknown is None else self.unknown.to_json(),
            "skills": {
                name: {
                    "n_examples": t.n_examples,
                    "duration_mean_s": t.duration_mean_s,
                    "duration_std_s": t.duration_std_s,
                    "mean_sequence": np.round(t.mean_sequence, 6).tolist(),
                    "typical_loglik": None
                    if t.typical_loglik is None
                    else t.typical_loglik.tolist(),
                    "hmms": {f: h.to_json() for f, h in zip(self.features, t.hmms, strict=True)},
                }
                for name, t in self.skills_.items()
            },
        }

    def save(self, path: str | Path) -> Path:
        from handlfd.recording.csvtable import write_text_atomic

        path = Path(path)
        write_text_atomic(path, json.dumps(self.to_json(), indent=1) + "\n")
        return path

    @classmethod
    def load(cls, path: str | Path) -> Templates:
        path = Path(path)
        if path.is_dir():
            path = path / "templates.json"
        if not path.is_file():
            raise HandlfdError(
                f"template file {path} does not exist; train templates with "
                "`handlfd templates train` or leave --templates out for the defaults."
            )
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise HandlfdError(f"{path} is not a valid template JSON file ({exc}).") from None
        if not isinstance(data, dict) or data.get("schema") not in SCHEMAS:
            raise HandlfdError(f"{path} is not a handlfd template file (schema {SCHEMA}).")
        try:
            out = cls(
                length=int(data["length"]),
                n_states=int(data["n_states"]),
                features=tuple(data["features"]),
                meta=dict(data.get("meta", {})),
                unknown=None
                if data.get("unknown") is None
                else UnknownRule.from_json(data["unknown"]),
            )
            for name, item in data["skills"].items():
                out.skills_[name] = SkillTemplate(
                    hmms=[GaussianHMM1D.from_json(item["hmms"][f]) for f in out.features],
                    mean_sequence=np.asarray(item["mean_sequence"], dtype=np.float64),
                    duration_mean_s=float(item["duration_mean_s"]),
                    duration_std_s=float(item["duration_std_s"]),
                    n_examples=int(item["n_examples"]),
                    typical_loglik=None
                    if item.get("typical_loglik") is None
                    else np.asarray(item["typical_loglik"], dtype=np.float64),
                )
        except (KeyError, TypeError, ValueError) as exc:
            raise HandlfdError(
                f"{path} is malformed ({exc!r}); train the templates again."
            ) from None
        if out.unknown is None and str(path) not in _WARNED:
            _WARNED.add(str(path))
            logging.getLogger("handlfd").warning(
                "%s has no threshold for motions no skill explains (trained before it was "
                "stored): no segment is marked unknown; train the templates again to have it.",
                path,
            )
        return out


_WARNED: set[str] = set()


def default_templates_path() -> Path:
    from importlib import resources

    return Path(str(resources.files("handlfd.segmentation").joinpath("default_templates.json")))
