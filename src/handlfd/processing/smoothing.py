"""Gap-aware robust smoothing (Garcia's SMOOTHN idea) and zero-phase low-pass filters.

Garcia (2010, "Robust smoothing of gridded data in one and higher dimensions
with missing values") minimises the penalised least squares

    sum_i w_i (y_i - z_i)^2 + s * ||L z||^2,

``L`` the second-difference operator with reflective ends, with weights 0 for
missing values and robust (bisquare) weights that down-weight outliers,
solved in the DCT basis where ``L`` is diagonal. Here:

- :func:`smoothn` is that algorithm on a uniform grid (DCT, iterative
  weighted solution), the slow, obviously-correct reference;
- :func:`whittaker` solves the same problem directly as a banded linear system
  for observations at *arbitrary* times, linked to a uniform output grid by
  linear interpolation. It needs no resampling of jittered, gappy streams and
  is what the pipeline uses. On a uniform grid both give the same answer (a
  test checks it).

The smoothing strength is given as a cut-off frequency [Hz]: the penalty's
frequency response is ``1 / (1 + s (2 - 2 cos w)^2)``, which is 1/2 at the
cut-off.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from handlfd.errors import HandlfdError
from handlfd.processing.lapack import banded_cholesky_solver
from handlfd.processing.running import median

FloatArray = NDArray[np.float64]

#: Bisquare tuning constant (Garcia 2010, after Tukey): 4.685 robust scales.
BISQUARE_C = 4.685


def penalty_for_cutoff(cutoff_hz: float, grid_dt_s: float, order: int = 2) -> float:
    """Penalty ``s`` whose response ``1 / (1 + s (2 - 2 cos w)^order)`` is 1/2 at ``cutoff_hz``."""
    w = 2.0 * np.pi * cutoff_hz * grid_dt_s
    if not 0.0 < w < np.pi:
        raise HandlfdError(
            f"cut-off {cutoff_hz} Hz must lie between 0 and the grid's Nyquist frequency "
            f"{0.5 / grid_dt_s:.3g} Hz."
        )
    return float(1.0 / (2.0 - 2.0 * np.cos(w)) ** order)


def _difference_penalty_bands(
    n: int, order: int, row_weights: FloatArray | None = None
) -> FloatArray:
    """Upper bands (order + 1, n) of ``D^T D``, ``D`` the (n - order) x n difference of that order.

    Eilers' (2003) penalty; order 3 penalises the third derivative (a quintic
    smoothing spline, the optimal smoother for a white-jerk motion prior).
    """
    coef = np.array([1.0])
    for _ in range(order):
        coef = np.convolve(coef, [1.0, -1.0])
    bands = np.zeros((order + 1, n))
    m = n - order
    for a in range(order + 1):
        for b in range(a, order + 1):
            # rows r of D touch columns r + a and r + b with coef[a] * coef[b]
            contrib = coef[a] * coef[b] * (1.0 if row_weights is None else row_weights[:m])
            bands[order - (b - a), b : b + m] += contrib
    return bands


def _laplacian_squared_bands(n: int) -> FloatArray:
    """Upper bands (3, n) of ``L^T L``, ``L`` the second difference with reflective ends.

    ``L = D^T D`` with ``D`` the (n-1) x n first difference: tridiagonal
    (1, -2, 1) inside, -1 / 1 at the two ends. Its eigenvectors are the DCT-II
    basis with eigenvalues ``-2 + 2 cos(k pi / n)`` (the basis of SMOOTHN).
    """
    main = np.full(n, -2.0)
    main[0] = main[-1] = -1.0
    off = np.ones(n - 1)
    # (L^T L) = L @ L for symmetric L; compute its bands.
    L = np.zeros((3, n))
    L[0, 1:] = off  # upper
    L[1] = main
    bands = np.zeros((3, n))  # rows: 2nd upper, 1st upper, diagonal
    # diagonal: sum_k L_ik^2
    d = main**2
    d[:-1] += off**2
    d[1:] += off**2
    bands[2] = d
    # first upper: (L L)_{i,i+1} = L_ii L_i,i+1 + L_i,i+1 L_i+1,i+1
    bands[1, 1:] = main[:-1] * off + off * main[1:]
    # second upper: L_i,i+1 L_i+1,i+2
    bands[0, 2:] = off[:-1] * off[1:]
    return bands


#: The last penalty bands made, by (n, order, penalty weights' bytes): the hand's smoothing
#: fits many keypoint groups on one grid with one penalty (read only).
_BANDS: dict[tuple[int, int, bytes | None], FloatArray] = {}


def _penalty_bands(n: int, order: int, row_weights: FloatArray | None) -> FloatArray:
    """The upper bands of the penalty of that ``order`` on an ``n``-point grid (order 2:
    :func:`_laplacian_squared_bands`, else :func:`_difference_penalty_bands`), kept for the
    next fit on the same grid (a read-only array)."""
    key = (n, order, None if row_weights is None else np.asarray(row_weights).tobytes())
    bands = _BANDS.get(key)
    if bands is None:
        bands = (
            _laplacian_squared_bands(n)
            if order == 2
            else _difference_penalty_bands(n, order, row_weights)
        )
        bands.flags.writeable = False
        if len(_BANDS) >= 8:
            _BANDS.pop(next(iter(_BANDS)), None)
        _BANDS[key] = bands
    return bands


def _chi_median(d: int) -> float:
    """Median of the norm of a d-dimensional standard normal (Wilson-Hilferty)."""
    return float(np.sqrt(d * (1.0 - 2.0 / (9.0 * d)) ** 3))


def _grow_runs(
    seed: NDArray[np.bool_], candidate: NDArray[np.bool_], t: FloatArray
) -> NDArray[np.bool_]:
    """Extend ``seed`` into time-adjacent ``candidate`` samples (in time order)."""
    order = np.argsort(t, kind="stable")
    s, c = seed[order], candidate[order]
    s = _carried_forward(s, c)
    s = _carried_forward(s[::-1], c[::-1])[::-1]
    out = np.empty_like(s)
    out[order] = s
    return out


def _carried_forward(s: NDArray[np.bool_], c: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """``s[i] |= s[i - 1] and c[i]`` for i = 1, 2, ... at once: True from each True of ``s``
    on through the candidates ``c`` that follow it without a break."""
    i = np.arange(s.size)
    last_seed = np.maximum.accumulate(np.where(s, i, -1))
    last_break = np.maximum.accumulate(np.where(c, -1, i))
    return s | ((last_seed >= 0) & (last_break <= last_seed))


def _interp_weights(
    t_obs: FloatArray, t0: float, dt: float, n: int
) -> tuple[NDArray[np.int64], FloatArray]:
    """Left grid index and right weight of each observation (linear interpolation)."""
    x = (t_obs - t0) / dt
    j = np.clip(np.floor(x).astype(np.int64), 0, n - 2)
    f = np.clip(x - j, 0.0, 1.0)
    return j, f


@dataclass(frozen=True)
class SmoothResult:
    """Output of :func:`whittaker`.

    Attributes
    ----------
    z : ndarray, shape (n_grid, d)
        The smooth signal on the grid.
    weights : ndarray, shape (n_obs,)
        Final robust weight of each observation (0: rejected as an outlier
        or missing).
    residual : ndarray, shape (n_obs,)
        Norm of the residual of each observation to the fit (computed when asked for).
    """

    z: FloatArray
    weights: FloatArray
    _system: _PenalisedSystem = field(repr=False, compare=False)
    _z_grid: FloatArray = field(repr=False, compare=False)

    @property
    def residual(self) -> FloatArray:
        return np.linalg.norm(self._system.y - self._system.fitted(self._z_grid), axis=1)


def whittaker(
    t_obs: FloatArray,
    y_obs: FloatArray,
    t_grid: FloatArray,
    cutoff_hz: float | FloatArray,
    *,
    weights: FloatArray | None = None,
    robust: bool = True,
    robust_cutoff_hz: float | None = None,
    robust_scale_floor: float = 0.0,
    iterations: int = 5,
    order: int = 2,
    penalty_weights: FloatArray | None = None,
) -> SmoothResult:
    """Robust penalised least squares fit of observations at arbitrary times.

    Parameters
    ----------
    t_obs : ndarray, shape (n_obs,)
        Observation times [s]; any order, may be irregular.
    y_obs : ndarray, shape (n_obs,) or (n_obs, d)
        Observations; rows with a NaN are missing (weight 0). Components of a
        row share one robust weight (a 3D point is an outlier as a whole).
    t_grid : ndarray, shape (n_grid,)
        Uniform output grid [s] (at least 3 points).
    cutoff_hz : float or ndarray, shape (d,)
        Cut-off frequency [Hz] of the smoother, one for all components or one
        each; the penalty is scaled by the observation density so that the
        cut-off means the same for sparse and dense streams.
    weights : ndarray, shape (n_obs,), optional
        Prior weights in [0, 1].
    robust : bool
        Find outliers first: bisquare re-weighting of the residual norms of a
        fit at ``robust_cutoff_hz``; the final fit at ``cutoff_hz`` uses those
        weights. Fitting the outlier search less smoothly keeps the lag of a
        fast motion from being taken for outliers.
    robust_cutoff_hz : float, optional
        Cut-off of the outlier search (default 2.5 x the largest ``cutoff_hz``,
        at most 0.45 x the grid rate).
    robust_scale_floor : float
        Lower bound of the robust scale (the residual size that counts as
        normal), in the units of ``y``; keeps clean data from being over-trimmed.
    iterations : int
        Robust re-weighting iterations.
    order : int
        2: Garcia's penalty (second differences, reflective ends; equals
        :func:`smoothn` on a uniform grid); 3 or more: Eilers' difference
        penalty of that order (sharper cut-off).
    penalty_weights : ndarray, shape (n_grid,), optional
        Local multipliers of the penalty (order >= 3): above 1 smooths more
        there, below 1 less (an adaptive smoother).
    """
    t_obs = np.asarray(t_obs, dtype=np.float64)
    y = np.asarray(y_obs, dtype=np.float64)
    one_d = y.ndim == 1
    if one_d:
        y = y[:, None]
    d = y.shape[1]
    n = t_grid.size
    if n < 3:
        raise HandlfdError("the output time base needs at least 3 samples.")
    dt = float((t_grid[-1] - t_grid[0]) / (n - 1))
    cutoffs = np.broadcast_to(np.asarray(cutoff_hz, dtype=np.float64), (d,))
    valid = np.all(np.isfinite(y), axis=1) & np.isfinite(t_obs)
    w0 = np.where(valid, 1.0 if weights is None else np.clip(weights, 0.0, 1.0), 0.0)
    y = np.where(valid[:, None], y, 0.0)
    if penalty_weights is not None and order < 3:
        raise ValueError("penalty_weights need order >= 3")
    system = _PenalisedSystem(t_obs, y, float(t_grid[0]), dt, n, w0, order, penalty_weights)
    w = w0.copy()
    if robust:
        rc = _robust_cutoff(robust_cutoff_hz, cutoffs, dt)
        w = _robust_weights(system, w0, rc, robust_scale_floor, iterations)
    z = np.zeros((n, d))
    for cutoff in sorted(set(cutoffs.tolist())):  # np.unique's order (it imports numpy.ma)
        cols = [c for c in range(d) if cutoffs[c] == cutoff]
        z[:, cols] = system.solve(w, float(cutoff), cols)
    return SmoothResult(z[:, 0] if one_d else z, w, system, z)


class _PenalisedSystem:
    """The banded normal equations of :func:`whittaker`'s fit: observations ``y`` (n_obs, d)
    at times ``t_obs``, linked to the ``n``-point grid from ``t0`` by linear interpolation,
    and the difference penalty of that ``order``."""

    def __init__(
        self,
        t_obs: FloatArray,
        y: FloatArray,
        t0: float,
        dt: float,
        n: int,
        w0: FloatArray,
        order: int,
        penalty_weights: FloatArray | None,
    ) -> None:
        self.t_obs, self.y, self.dt, self.n, self.order = t_obs, y, dt, n, order
        self.j, self.f = _interp_weights(t_obs, t0, dt, n)
        self.j1 = self.j + 1
        self.g = 1 - self.f  # the left grid point's weight
        self.g2, self.f2 = self.g**2, self.f**2
        self.density = max(float(np.count_nonzero(w0)), 1.0) / n
        self.bands = _penalty_bands(n, order, penalty_weights)
        self.ub = max(order, 2)  # index of the diagonal in upper banded storage

    def solve(self, w: FloatArray, cutoff: float, cols: list[int]) -> FloatArray:
        """The grid values (n, len(cols)) of columns ``cols`` fitted with weights ``w``."""
        j, j1, f, g, n, ub, y = self.j, self.j1, self.f, self.g, self.n, self.ub, self.y
        # The penalty's bands fill every row of the banded storage (ub + 1 of them).
        ab = self.bands * (penalty_for_cutoff(cutoff, self.dt, self.order) * self.density)
        ab[ub] += np.bincount(j, w * self.g2, n) + np.bincount(j1, w * self.f2, n)
        wg, wf = w * g, w * f
        ab[ub - 1, 1:] += np.bincount(j, wg * f, n)[:-1]
        ab[ub] += 1e-12  # keeps the system definite where a long gap leaves only the penalty
        # Every column's right-hand side in one bincount a side: bin (grid point, column)
        # sums the observations in their order, as a bincount of each column would.
        c = len(cols)
        yc = y if c == y.shape[1] and cols == list(range(c)) else y[:, cols]
        at = np.arange(c)
        rhs = np.bincount((j[:, None] * c + at).ravel(), (wg[:, None] * yc).ravel(), n * c)
        rhs += np.bincount((j1[:, None] * c + at).ravel(), (wf[:, None] * yc).ravel(), n * c)
        rhs = rhs.reshape(n, c)
        # LAPACK's banded Cholesky solver, as scipy.linalg.solveh_banded calls it (without
        # its checks and copies: ab and rhs are this call's own).
        _, z, info = banded_cholesky_solver()(ab, rhs, lower=0, overwrite_ab=1, overwrite_b=1)
        if info > 0:
            raise HandlfdError(
                f"the smoother cannot fit a {1.0 / self.dt:.4g} Hz time base at a {cutoff:g} Hz "
                "cut-off (its equations are numerically singular); lower the output rate "
                "(process --rate) or raise the cut-off."
            )
        if info < 0:
            raise ValueError(f"illegal value in argument {-info} of LAPACK's dpbsv")
        return z

    def fitted(self, z: FloatArray) -> FloatArray:
        """The grid values ``z`` (n, d) interpolated at the observation times."""
        return z[self.j] * self.g[:, None] + z[self.j1] * self.f[:, None]


def _robust_cutoff(robust_cutoff_hz: float | None, cutoffs: FloatArray, dt: float) -> float:
    """The outlier search's cut-off [Hz]: ``robust_cutoff_hz``, by default 2.5 x the largest
    of ``cutoffs`` (at most 0.45 x the grid rate); below 0.9 x the Nyquist frequency."""
    nyquist = 0.5 / dt
    rc = robust_cutoff_hz or min(2.5 * float(cutoffs.max()), 0.45 / dt)
    return min(rc, 0.9 * nyquist)


def _robust_weights(
    system: _PenalisedSystem,
    w0: FloatArray,
    robust_cutoff_hz: float,
    robust_scale_floor: float,
    iterations: int,
) -> FloatArray:
    """The weights of the final fit: bisquare re-weighting of the residual norms of fits at
    ``robust_cutoff_hz``, the inliers then back at their prior weight ``w0``."""
    y, d = system.y, system.y.shape[1]
    w = w0.copy()
    for _ in range(iterations):
        z = system.solve(w, robust_cutoff_hz, list(range(d)))
        residual = np.linalg.norm(y - system.fitted(z), axis=1)
        r = residual[w0 > 0]
        if r.size == 0:
            break
        scale = max(float(median(r)) / _chi_median(d), robust_scale_floor, 1e-12)
        u = residual / (BISQUARE_C * scale)
        w_new = w0 * np.where(u < 1.0, (1.0 - u**2) ** 2, 0.0)
        # Outliers come in bursts: grow each rejected run into neighbours that
        # are off by more than half the threshold.
        w_new = np.where(_grow_runs(w_new == 0, u > 0.5, system.t_obs), 0.0, w_new)
        if np.allclose(w_new, w, atol=1e-3):
            w = w_new
            break
        w = w_new
    # The final fit keeps the inliers at full weight: down-weighting normal
    # samples would smooth more than the cut-off says.
    return np.where(w > 0, w0, 0.0)


def smoothn(
    y: FloatArray,
    s: float,
    *,
    weights: FloatArray | None = None,
    robust: bool = False,
    iterations: int = 200,
    tol: float = 1e-10,
) -> FloatArray:
    """Garcia's SMOOTHN on a uniform grid (DCT), the reference implementation.

    Parameters
    ----------
    y : ndarray, shape (n,)
        Signal; NaN marks missing values (weight 0).
    s : float
        Smoothing parameter (the penalty ``s`` above).
    weights : ndarray, shape (n,), optional
        Weights in [0, 1].
    robust : bool
        Bisquare re-weighting of outliers (Garcia's robust variant, without
        the leverage correction).
    iterations : int
        Iterations of the weighted fixed point ``z <- IDCT(G * DCT(W (y - z) + z))``.
    """
    from scipy.fft import dct, idct  # the reference only: the pipeline needs no FFT

    y = np.asarray(y, dtype=np.float64)
    n = y.size
    valid = np.isfinite(y)
    w0 = np.where(valid, 1.0 if weights is None else weights, 0.0)
    y0 = np.where(valid, y, 0.0)
    lam = -2.0 + 2.0 * np.cos(np.arange(n) * np.pi / n)
    gamma = 1.0 / (1.0 + s * lam**2)
    z = np.full(n, np.sum(w0 * y0) / max(np.sum(w0), 1e-12))
    w = w0.copy()
    for _outer in range(4 if robust else 1):
        for _ in range(iterations):
            z_new = idct(gamma * dct(w * (y0 - z) + z, norm="ortho"), norm="ortho")
            if np.max(np.abs(z_new - z)) < tol:
                z = z_new
                break
            z = z_new
        if robust:
            r = np.abs(y0 - z)[w0 > 0]
            scale = max(float(median(r)) * 1.4826, 1e-12)
            u = np.abs(y0 - z) / (BISQUARE_C * scale)
            w = w0 * np.where(u < 1.0, (1.0 - u**2) ** 2, 0.0)
    return z


def butter_lowpass(x: FloatArray, cutoff_hz: float, fs_hz: float, order: int = 4) -> FloatArray:
    """Zero-phase Butterworth low-pass (``sosfiltfilt``) along axis 0.

    Raises
    ------
    HandlfdError
        When the signal is too short for the filter (``sosfiltfilt`` needs more
        than ``3 * (2 * n_sections + 1)`` samples) or contains NaN (fill gaps first).
    """
    from scipy.signal import butter, sosfiltfilt

    x = np.asarray(x, dtype=np.float64)
    if not 0 < cutoff_hz < fs_hz / 2:
        raise HandlfdError(
            f"low-pass cut-off {cutoff_hz} Hz must be between 0 and half the sample rate "
            f"({fs_hz / 2:.3g} Hz)."
        )
    sos = butter(order, cutoff_hz, fs=fs_hz, output="sos")
    padlen = 3 * (2 * sos.shape[0] + 1)
    if x.shape[0] <= padlen:
        raise HandlfdError(
            f"the stream has {x.shape[0]} samples, too short for an order-{order} zero-phase "
            f"filter (needs more than {padlen}); record longer or lower the order."
        )
    if not np.all(np.isfinite(x)):
        raise HandlfdError("the low-pass filter got missing values; fill the gaps first.")
    return sosfiltfilt(sos, x, axis=0)
