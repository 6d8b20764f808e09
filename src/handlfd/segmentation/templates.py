"""Tier 2 templates: one left-to-right Gaussian HMM per skill and feature (thesis 3.5, 3.7.2).

Pre-processing as the thesis: the features of the segment's *target object*
only, time normalised to the template length, values rescaled to [0, 1]
(fixed physical ranges, so that "fast" means the same in every recording),
optionally DTW-aligned to the template's mean. Training is Baum-Welch
(hmmlearn); scoring is a vectorised log-space forward pass over many
candidate segments at once (tested to agree with hmmlearn's ``score``).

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

FloatArray = NDArray[np.float64]

SCHEMA = "handlfd.templates/1"
TEMPLATE_LENGTH = 24
N_STATES = 5
MIN_VAR = 2e-3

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
class GaussianHMM1D:
    """A left-to-right HMM with 1-D Gaussian emissions (one feature of one skill)."""

    startprob: FloatArray
    transmat: FloatArray
    means: FloatArray
    vars: FloatArray

    def to_json(self) -> dict[str, Any]:
        return {
            k: np.asarray(getattr(self, k)).tolist()
            for k in ("startprob", "transmat", "means", "vars")
        }

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> GaussianHMM1D:
        return cls(
            *(
                np.asarray(data[k], dtype=np.float64)
                for k in ("startprob", "transmat", "means", "vars")
            )
        )


def forward_loglik(hmms: Sequence[GaussianHMM1D], X: FloatArray) -> FloatArray:
    """Log-likelihoods of many sequences under one HMM per feature, in one pass.

    Parameters
    ----------
    hmms : sequence of GaussianHMM1D, length F
    X : ndarray, shape (B, L, F)
        B sequences of length L, F features.

    Returns
    -------
    ndarray, shape (B, F)
        log P(x_f | hmm_f) for every sequence and feature.
    """
    B, L, F = X.shape
    means = np.stack([h.means for h in hmms])  # (F, N)
    var = np.stack([h.vars for h in hmms])
    start = np.stack([h.startprob for h in hmms])  # (F, N)
    trans = np.stack([h.transmat for h in hmms])  # (F, N, N)
    x = X.transpose(0, 2, 1)[..., None]  # (B, F, L, 1)
    log_b = -0.5 * (
        (x - means[None, :, None, :]) ** 2 / var[None, :, None, :]
        + np.log(2 * np.pi * var[None, :, None, :])
    )  # (B, F, L, N)
    # Scaled forward recursion in probability space (Rabiner 1989): at each step
    # the emission is shifted by its maximum and the state vector renormalised;
    # the logs of the shifts and norms add up to log P(x).
    shift = log_b.max(axis=-1)  # (B, F, L)
    b = np.exp(log_b - shift[..., None])
    alpha = start[None] * b[:, :, 0]
    norm = alpha.sum(axis=-1)
    loglik = shift[:, :, 0] + np.log(norm)
    alpha /= norm[..., None]
    for t in range(1, L):
        alpha = np.einsum("bfi,fij->bfj", alpha, trans) * b[:, :, t]
        norm = alpha.sum(axis=-1)
        loglik += shift[:, :, t] + np.log(np.maximum(norm, 1e-300))
        alpha /= np.maximum(norm, 1e-300)[..., None]
    return loglik


def _left_to_right(n: int, length: int) -> tuple[FloatArray, FloatArray]:
    start = np.zeros(n)
    start[0] = 1.0
    stay = 1.0 - n / length
    trans = np.zeros((n, n))
    for i in range(n):
        if i < n - 1:
            trans[i, i], trans[i, i + 1] = stay, 1.0 - stay
        else:
            trans[i, i] = 1.0
    return start, trans


def fit_hmm(
    sequences: Sequence[FloatArray], n_states: int = N_STATES, seed: int = 0
) -> GaussianHMM1D:
    """Baum-Welch (hmmlearn) for one feature: ``sequences`` of shape (L,) each."""
    from hmmlearn.hmm import GaussianHMM

    L = sequences[0].shape[0]
    start, trans = _left_to_right(n_states, L)
    # init_params="c": hmmlearn initialises only the covariances; the left-to-right
    # start and transitions and the means set here survive (the default "stmc"
    # would silently overwrite them).
    model = GaussianHMM(
        n_components=n_states,
        covariance_type="diag",
        n_iter=25,
        tol=1e-4,
        init_params="c",
        params="tmc",
        min_covar=MIN_VAR,
        random_state=seed,
    )
    model.startprob_ = start
    model.transmat_ = trans
    # Initial means along the chain: the mean sequence cut into n parts.
    chunks = np.array_split(np.mean(np.stack(sequences), axis=0), n_states)
    model.means_ = np.array([[c.mean()] for c in chunks])
    log = logging.getLogger("hmmlearn")
    level = log.level
    log.setLevel(logging.ERROR)  # "not converging" notes at the variance floor are expected
    try:
        model.fit(np.concatenate(sequences)[:, None], lengths=[L] * len(sequences))
    finally:
        log.setLevel(level)
    return GaussianHMM1D(
        startprob=np.asarray(model.startprob_, dtype=np.float64),
        transmat=np.asarray(model.transmat_, dtype=np.float64),
        means=np.asarray(model.means_[:, 0], dtype=np.float64),
        vars=np.maximum(np.asarray(model.covars_[:, 0, 0], dtype=np.float64), MIN_VAR),
    )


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

    # -- files ---------------------------------------------------------------
    def to_json(self) -> dict[str, Any]:
        return {
            "schema": SCHEMA,
            "length": self.length,
            "n_states": self.n_states,
            "features": list(self.features),
            "meta": self.meta,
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
        if not isinstance(data, dict) or data.get("schema") != SCHEMA:
            raise HandlfdError(f"{path} is not a handlfd template file (schema {SCHEMA}).")
        try:
            out = cls(
                length=int(data["length"]),
                n_states=int(data["n_states"]),
                features=tuple(data["features"]),
                meta=dict(data.get("meta", {})),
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
        return out


def default_templates_path() -> Path:
    from importlib import resources

    return Path(str(resources.files("handlfd.segmentation").joinpath("default_templates.json")))
