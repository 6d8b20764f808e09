"""Left-to-right HMMs with 1-D Gaussian emissions: Baum-Welch training and the forward pass.

One HMM per skill and feature (thesis 3.5); training is hmmlearn's Baum-Welch from a
left-to-right start; scoring is a vectorised scaled forward pass over many sequences and
several HMM sets at once (tested to agree with its plain reference,
``forward_loglik_reference``, and with hmmlearn's ``score``).
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

N_STATES = 5
MIN_VAR = 2e-3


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
