"""Tier 2 templates: one left-to-right Gaussian HMM per skill and feature (thesis 3.5, 3.7.2).

Pre-processing as the thesis: the features of the segment's *target object*
only, time normalised to the template length, values rescaled to [0, 1]
(fixed physical ranges, so that "fast" means the same in every recording),
optionally DTW-aligned to the template's mean. Training is Baum-Welch
(hmmlearn); scoring is a vectorised scaled forward pass over many candidate
segments and several templates at once (tested to agree with its plain reference,
``forward_loglik_reference``, and with hmmlearn's ``score``).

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
from handlfd.segmentation.unknown import UnknownRule

FloatArray = NDArray[np.float64]

SCHEMA = "handlfd.templates/2"
#: Files of version 1 read as well: they have no rule for segments no skill explains.
SCHEMAS = ("handlfd.templates/1", SCHEMA)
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
    x = np.ascontiguousarray(np.transpose(X, (1, 2, 0)), dtype=np.float64)  # (L, F, B)
    return forward_loglik_many([hmms], x)[0].T


def forward_loglik_many(
    hmm_sets: Sequence[Sequence[GaussianHMM1D]],
    x: FloatArray,
    chunk: int = 1 << 17,
    steps: NDArray[np.int64] | None = None,
) -> FloatArray:
    """Log-likelihoods of sequences under the HMMs of several templates at once.

    Parameters
    ----------
    hmm_sets : S sequences of F GaussianHMM1D
        One HMM per feature of each template (all with the same number of states).
    x : ndarray, shape (L, F, B)
        B sequences of length L per feature, time first.
    chunk : int
        Work on about this many (template, feature, state, sequence) values at once (the
        arrays of one step stay in the cache).
    steps : ndarray of int, shape (B,), optional
        Sequence b is its first ``steps[b]`` rows only (1 to L; default all L): the rest
        is padding, and its log-likelihood is that after ``steps[b]`` steps.

    Returns
    -------
    ndarray, shape (S, F, B)
        log P(x[:, f, b] | hmm_sets[s][f]).

    Notes
    -----
    The scaled forward recursion in probability space (Rabiner 1989) of
    :func:`forward_loglik_reference`, with the states as the first axis and the sequences
    as the last, so that every step is a few long array operations, and without the
    transitions that are zero in every HMM (a left-to-right chain has two per state).
    The values are those of the reference, operation for operation.
    """
    if steps is not None:
        steps = np.asarray(steps)
        L, B = x.shape[0], x.shape[-1]
        ok = steps.shape == (B,) and np.issubdtype(steps.dtype, np.integer)
        if not ok or (B and (steps.min() < 1 or steps.max() > L)):
            raise ValueError(f"steps must be {B} integers from 1 to {L}, got {steps!r}")
    params = _stacked(hmm_sets)
    B = x.shape[-1]
    S, F = params[0].shape[1:3]
    out = np.empty((S, F, B))
    step = max(1, chunk // (S * F * params[0].shape[0]))
    for b0 in range(0, B, step):
        block = None if steps is None else steps[b0 : b0 + step]
        out[..., b0 : b0 + step] = _forward_block(x[..., b0 : b0 + step], *params, block)
    return out


#: The HMM parameters :func:`_stacked` made last, by the arrays they were made of.
_STACKED: dict[tuple[int, ...], tuple[tuple[FloatArray, ...], tuple[Any, ...]]] = {}
_HMM_ARRAYS = ("means", "vars", "startprob", "transmat")


def _stacked(hmm_sets: Sequence[Sequence[GaussianHMM1D]]) -> tuple[Any, ...]:
    """The parameters of :func:`_forward_block` for these HMMs: means, variances and start
    probabilities (N, S, F, 1), transitions (N, N, S, F, 1), and for each state the states
    that may lead to it. Kept for the next call with the same HMMs (a segmentation scores
    with one set many times): an HMM's arrays are read, never written."""
    arrays = tuple(getattr(h, k) for hmms in hmm_sets for h in hmms for k in _HMM_ARRAYS)
    key = (len(hmm_sets), *map(id, arrays))
    hit = _STACKED.get(key)
    if hit is not None and all(a is b for a, b in zip(hit[0], arrays, strict=True)):
        return hit[1]
    means, var, start, trans = (
        np.stack([np.stack([getattr(h, k) for h in hmms]) for hmms in hmm_sets])
        for k in _HMM_ARRAYS
    )  # (S, F, N), (S, F, N, N)
    N = means.shape[-1]
    params = (
        np.moveaxis(means, -1, 0)[..., None],  # (N, S, F, 1)
        np.moveaxis(var, -1, 0)[..., None],
        np.moveaxis(start, -1, 0)[..., None],
        np.moveaxis(trans, (-2, -1), (0, 1))[..., None],  # (N, N, S, F, 1)
        [[i for i in range(N) if np.any(trans[..., i, j] != 0)] for j in range(N)],
    )
    if len(_STACKED) >= 16:
        _STACKED.pop(next(iter(_STACKED)), None)
    _STACKED[key] = (arrays, params)
    return params


def _forward_block(x, m, v, p0, T, sources, steps=None):  # type: ignore[no-untyped-def]
    """:func:`forward_loglik_many` on one block of sequences: x (L, F, b) -> (S, F, b).

    ``m``, ``v``, ``p0``: (N, S, F, 1); ``T``: (N, N, S, F, 1); ``sources[j]``: the states
    that may lead to state j; ``steps`` (b,): how many steps of each sequence count
    (None: all)."""
    lc = np.log(2 * np.pi * v)
    b = np.empty(np.broadcast_shapes(m.shape, x.shape[1:]))  # (N, S, F, b)
    alpha, new, term = np.empty_like(b), np.empty_like(b), np.empty_like(b[0])

    def emission(t: int) -> FloatArray:
        """The emission probabilities of step t into b, each shifted by the largest."""
        np.subtract(x[t], m, out=b)
        np.square(b, out=b)
        np.divide(b, v, out=b)
        np.add(b, lc, out=b)
        np.multiply(b, -0.5, out=b)
        shift = b.max(axis=0)
        np.subtract(b, shift, out=b)
        np.exp(b, out=b)
        return shift

    shift = emission(0)
    np.multiply(p0, b, out=alpha)
    norm = alpha.sum(axis=0)
    loglik = shift + np.log(norm)
    alpha /= norm
    L = x.shape[0]
    if steps is not None:  # the log-likelihood of each sequence when its last step is done
        done = np.full_like(loglik, np.nan)
        ending = [np.flatnonzero(steps == n) for n in range(L + 1)]
        done[..., ending[1]] = loglik[..., ending[1]]
        L = int(steps.max())
    for t in range(1, L):
        shift = emission(t)
        for j, src in enumerate(sources):
            if not src:
                new[j] = 0.0
                continue
            np.multiply(alpha[src[0]], T[src[0], j], out=new[j])
            for i in src[1:]:
                new[j] += np.multiply(alpha[i], T[i, j], out=term)
        np.multiply(new, b, out=alpha)
        norm = np.maximum(alpha.sum(axis=0), 1e-300)
        loglik += shift + np.log(norm)
        alpha /= norm
        if steps is not None and ending[t + 1].size:
            done[..., ending[t + 1]] = loglik[..., ending[t + 1]]
    return loglik if steps is None else done


def forward_loglik_reference(hmms: Sequence[GaussianHMM1D], X: FloatArray) -> FloatArray:
    """:func:`forward_loglik` written plainly (the check of the fast one): X (B, L, F) -> (B, F)."""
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
