"""The hand as a palm pose and a shape in the palm frame: denoised by what a hand can do.

Smoothing each keypoint on its own leaves every estimator's independent noise
in the fingertips (the TCP is two of them). A hand is not 21 free points:

1. **Palm pose.** The wrist and the MCPs (and the thumb's CMC) hardly move
   against each other. A template of them (their Procrustes mean) is fitted to
   every sample (weighted Kabsch), a point more than :data:`PALM_OUTLIER_M` off
   the fit dropped: the palm pose ``(R, o)``. Where half or more of a sample's
   points are off, or all but three, its own points cannot tell which are the
   palm (three fit many wrong poses): the pose interpolated between the samples
   beside it picks them, or the sample has no pose (bridged by the smoothing).
2. **Temporal test in the palm frame.** In the palm frame a keypoint moves only
   as its finger bends: slowly against the estimator's faults. A keypoint more
   than ``max(hand_outlier_m, 4 robust std)`` away from its running median over
   +-0.5 s (at least two samples each side, for 4 Hz streams) is a deformation
   the bone test missed (neighbours displaced together keep their bone). The
   median of a monotonic motion is the motion itself: fingers closing on a
   cube are not touched.
3. **Smoothing of the shape.** Every keypoint's palm-frame coordinates with the
   speed-adaptive smoother at ``shape_cutoff_hz``, scaled by the recording's own
   shape noise against :data:`SHAPE_NOISE_REF_M` (``sigma^(-1/3)``, the order-3
   penalty's optimum: a low-noise tracker keeps fast finger motion, a noisy one is
   smoothed harder).
4. **Shape space.** The smoothed finger coordinates vary along a few directions
   (the fingers' synergies). Their principal components, in units of the noise the
   smoothing left (the estimator's, from second differences, times what the
   smoother passes of white noise), are shrunk by ``max(0, 1 - 1 / eigenvalue)``
   (each component's Wiener gain): what only the noise explains goes, while a brief
   real motion (fingers closing once) stands far above the smoothed noise and stays.
5. **Pose again.** The pose is fitted once more to every keypoint against the
   denoised shape (21 points, not 6: a steadier rotation), twice, and steps 3-4
   repeated.
6. **Palm smoothing.** The palm origin with the speed-adaptive smoother, per camera
   axis with cut-offs scaled by that axis's noise (``sigma^(-1/3)``, the noise read
   off the palm points' residuals to their rigid fit: depth is noisier than the
   image plane); the palm rotation at the orientation cut-off scaled the same way by
   the noise it puts on a fingertip; the keypoints rebuilt as ``o + R @ shape``.

Measured in ``benchmarks/bench_processing.py``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from handlfd.geometry import matrix_from_quat, quat_from_matrix, slerp_matrices
from handlfd.processing.rotations import quat_continuity
from handlfd.processing.running import median, running_median
from handlfd.processing.smoothing import whittaker
from handlfd.recording.format import MIDDLE_MCP, N_KEYPOINTS, PINKY_MCP, RING_MCP, WRIST

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: The keypoints that move together as the palm: wrist, thumb CMC, the four MCPs.
PALM = (WRIST, 1, 5, MIDDLE_MCP, RING_MCP, PINKY_MCP)
#: A palm keypoint this far [m] off the fitted palm is not used for its pose.
PALM_OUTLIER_M = 0.02
#: A palm point this near [m] the pose the samples beside predict is the palm's, where the
#: sample's own points split (:func:`palm_frames`).
PALM_PRIOR_M = 0.03
#: The palm points a pose is fitted to span at least this much [m] across their widest line.
PALM_MIN_SPREAD_M = 0.01
#: Weight of the palm points borrowed from the nearest full pose (a seen one weighs 1).
BORROWED_WEIGHT = 0.1
#: A keypoint seen in fewer samples than this share takes no part in the palm or shape.
MIN_SEEN_SHARE = 0.3
#: Samples with every shape keypoint seen that the principal components need at least.
MIN_SHAPE_SAMPLES = 20
TEMPORAL_WINDOW_S = 0.5
TEMPORAL_SIGMAS = 4.0
POSE_REFITS = 2
#: The shape's noise [m] (per coordinate) at which it is smoothed at ``shape_cutoff_hz``
#: (and the palm's rotation at the orientation cut-off, for the noise it puts on a fingertip
#: FINGERTIP_LEVER_M from the palm).
SHAPE_NOISE_REF_M = 0.005
FINGERTIP_LEVER_M = 0.1


@dataclass(frozen=True)
class PalmFrames:
    """Per-sample palm poses: ``x = R @ local + o``; NaN where too few palm points."""

    R: FloatArray  # (N, 3, 3)
    o: FloatArray  # (N, 3)
    template: FloatArray  # (len(palm), 3) the palm's shape in its own frame
    palm: tuple[int, ...]
    rejected: int  # palm observations left out of their pose fit


def placed(template: FloatArray, R: FloatArray, o: FloatArray) -> FloatArray:
    """The template's points (m, 3) where each pose (N, 3, 3), (N, 3) puts them: (N, m, 3)."""
    return np.einsum("nij,mj->nmi", R, template) + o[:, None]


def kabsch(
    template: FloatArray, points: FloatArray, w: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Rigid fits ``points ~ R @ template + o`` per sample, weighted (Kabsch).

    Parameters
    ----------
    template : ndarray, shape (m, 3) or (N, m, 3)
        The shape to place, one for all samples or one each.
    points : ndarray, shape (N, m, 3)
        The observations (NaN where the weight is 0).
    w : ndarray, shape (N, m)
        Weights; every sample needs three or more points with weight > 0.

    Returns
    -------
    R : ndarray, shape (N, 3, 3)
    o : ndarray, shape (N, 3)
    """
    A = np.broadcast_to(template, points.shape)
    Y = np.nan_to_num(points)
    wsum = w.sum(axis=1, keepdims=True)
    ca = np.einsum("nm,nmi->ni", w, A) / wsum
    cb = np.einsum("nm,nmi->ni", w, Y) / wsum
    H = np.einsum("nm,nmi,nmj->nij", w, A - ca[:, None], Y - cb[:, None])
    U, _, Vt = np.linalg.svd(H)
    V = np.swapaxes(Vt, 1, 2)
    d = np.sign(np.linalg.det(V @ np.swapaxes(U, 1, 2)))
    D = np.broadcast_to(np.eye(3), H.shape).copy()
    D[:, 2, 2] = np.where(d == 0, 1.0, d)
    R = V @ D @ np.swapaxes(U, 1, 2)
    return R, cb - np.einsum("nij,nj->ni", R, ca)


def _spread(template: FloatArray, w: FloatArray) -> FloatArray:
    """Per sample, the second-largest RMS extent [m] of the template points it has (w > 0)."""
    sw = np.maximum(w.sum(axis=1, keepdims=True), 1e-12)
    mean = (w @ template) / sw
    X = template[None] - mean[:, None]
    cov = np.einsum("nm,nmi,nmj->nij", w, X, X) / sw[..., None]
    return np.sqrt(np.maximum(np.linalg.eigvalsh(cov)[:, 1], 0.0))


def palm_frames(kp: FloatArray) -> PalmFrames | None:
    """Robust palm poses of hand keypoints (N, 21, 3); None when the palm is not seen."""
    seen = np.all(np.isfinite(kp), axis=2)
    palm = tuple(k for k in PALM if seen[:, k].mean() >= MIN_SEEN_SHARE)
    if len(palm) < 3:
        return None
    pts = kp[:, palm]
    ok = seen[:, palm]
    full = np.flatnonzero(ok.all(axis=1))
    if full.size < 3:
        return None
    template = pts[full[full.size // 2]] - pts[full[full.size // 2]].mean(axis=0)
    for _ in range(3):  # the Procrustes mean
        R, o = kabsch(template, pts[full], np.ones((full.size, len(palm))))
        aligned = np.einsum("nji,nmj->nmi", R, pts[full] - o[:, None])
        template = median(aligned, axis=0)
        template -= template.mean(axis=0)
    w = ok.astype(np.float64)
    rejected = 0
    last = None  # the last fit, while its weights are still the final ones
    for _ in range(len(palm) - 3):  # drop the worst point of a sample while it is off
        fit = w.sum(axis=1) >= 3
        R, o = kabsch(template, pts[fit], w[fit])
        pred = placed(template, R, o)
        res = np.linalg.norm(np.nan_to_num(pts[fit]) - pred, axis=2) * w[fit]
        worst = np.argmax(res, axis=1)
        off = res[np.arange(worst.size), worst] > PALM_OUTLIER_M
        if not off.any():
            last = fit, R, o
            break
        rows = np.flatnonzero(fit)[off]
        w[rows, worst[off]] = 0.0
        rejected += int(off.sum())
    # Half or more of a sample's palm points off its fit, or all but three: which points
    # are the palm, its own cannot tell (three fit many wrong poses within 2 cm); the poses
    # beside it can (below).
    kept, seen_n = w.sum(axis=1), ok.sum(axis=1)
    split = (seen_n > 0) & ((2 * kept <= seen_n) | ((kept == 3) & (seen_n > 3)))
    w[split] = 0.0
    rejected += int(kept[split].sum())  # less those the poses beside take back (below)
    # Three or more points, and not in a row (the MCPs alone are: the turn about their line
    # would be anyone's guess).
    fit = (w.sum(axis=1) >= 3) & (_spread(template, w) > PALM_MIN_SPREAD_M)
    R_all = np.full((kp.shape[0], 3, 3), np.nan)
    o_all = np.full((kp.shape[0], 3), np.nan)
    if last is not None:  # each sample's fit is its own: those of the last fit stand
        keep = fit[last[0]]
        R_all[fit], o_all[fit] = last[1][keep], last[2][keep]
    else:
        R_all[fit], o_all[fit] = kabsch(template, pts[fit], w[fit])
    rejected -= _split_by_neighbours(template, pts, ok, np.flatnonzero(split), R_all, o_all, fit)
    # Two points, or points in a row: the turn the seen points leave open is borrowed from
    # the nearest sample with a full pose (its missing points, placed on the seen ones'
    # centroid, join the fit with a small weight).
    weak = ~fit & (w.sum(axis=1) >= 2)
    good = np.flatnonzero(fit)
    if weak.any() and good.size:
        rows = np.flatnonzero(weak)
        near = good[np.clip(np.searchsorted(good, rows), 0, good.size - 1)]
        before = good[np.clip(np.searchsorted(good, rows) - 1, 0, good.size - 1)]
        near = np.where(np.abs(before - rows) < np.abs(near - rows), before, near)
        ww = w[rows]
        c_seen = np.einsum("nm,nmi->ni", ww, np.nan_to_num(pts[rows])) / ww.sum(1, keepdims=True)
        c_tpl = (ww @ template) / ww.sum(1, keepdims=True)
        borrowed = np.einsum("nij,nmj->nmi", R_all[near], template[None] - c_tpl[:, None])
        borrowed += c_seen[:, None]
        aug = np.where(ww[..., None] > 0, pts[rows], borrowed)
        R_all[rows], o_all[rows] = kabsch(template, aug, np.where(ww > 0, 1.0, BORROWED_WEIGHT))
    return PalmFrames(R_all, o_all, template, palm, rejected)


def _split_by_neighbours(
    template: FloatArray,
    pts: FloatArray,
    seen: BoolArray,
    rows: NDArray[np.int64],
    R_all: FloatArray,
    o_all: FloatArray,
    good: BoolArray,
) -> int:
    """Poses, in place, for the samples ``rows`` whose palm points split (half or more off
    their own fit): the pose interpolated between the good samples beside each predicts
    where the palm is; the points within :data:`PALM_PRIOR_M` of it, three or more and not
    in a row, are fitted, kept when none is :data:`PALM_OUTLIER_M` off. Else no pose.
    Returns how many points the kept poses were fitted to."""
    at = np.flatnonzero(good)
    if rows.size == 0 or at.size == 0:
        return 0
    k = np.searchsorted(at, rows)
    before, after = at[np.clip(k - 1, 0, at.size - 1)], at[np.clip(k, 0, at.size - 1)]
    s = np.clip((rows - before) / np.maximum(after - before, 1), 0.0, 1.0)
    R_pred = slerp_matrices(R_all[before], R_all[after], s)
    o_pred = o_all[before] + s[:, None] * (o_all[after] - o_all[before])
    pred = placed(template, R_pred, o_pred)
    obs = np.nan_to_num(pts[rows])
    near = seen[rows] & (np.linalg.norm(obs - pred, axis=2) <= PALM_PRIOR_M)
    w = near.astype(np.float64)
    use = (w.sum(axis=1) >= 3) & (_spread(template, w) > PALM_MIN_SPREAD_M)
    if not use.any():
        return 0
    R, o = kabsch(template, pts[rows[use]], w[use])
    fitted = placed(template, R, o)
    res = np.linalg.norm(obs[use] - fitted, axis=2) * w[use]
    agree = res.max(axis=1) <= PALM_OUTLIER_M
    R_all[rows[use][agree]], o_all[rows[use][agree]] = R[agree], o[agree]
    return int(w[use][agree].sum())


def to_palm(frames: PalmFrames, kp: FloatArray) -> FloatArray:
    """Keypoints (N, 21, 3) in the palm frame of their sample."""
    return np.einsum("nji,nkj->nki", frames.R, kp - frames.o[:, None])


def temporal_outliers(t: FloatArray, local: FloatArray, floor_m: float) -> BoolArray:
    """Keypoints far from their running median in the palm frame: (N, 21) bool."""
    n = local.shape[0]
    dt = float(median(np.diff(t))) if n > 1 else 1.0
    half = max(2, int(round(TEMPORAL_WINDOW_S / dt)))
    flat = local.reshape(n, -1).copy()
    rows = np.arange(n)
    for c in range(flat.shape[1]):  # gaps bridged for the running median only
        ok = np.isfinite(flat[:, c])
        if ok.any() and not ok.all():
            flat[~ok, c] = np.interp(rows[~ok], rows[ok], flat[ok, c])
    around = running_median(flat, half).reshape(local.shape)
    dev = np.linalg.norm(local - around, axis=2)
    out = np.zeros(dev.shape, dtype=bool)
    for k in range(N_KEYPOINTS):
        d = dev[:, k]
        ok = np.isfinite(d)
        if ok.sum() < 5:
            continue
        sigma = 1.4826 * float(median(d[ok]))
        out[:, k] = ok & (d > max(floor_m, TEMPORAL_SIGMAS * sigma))
    return out


def noise_std(x: FloatArray) -> FloatArray:
    """Per-column white-noise std of rows of samples (N, d), from second differences (MAD)."""
    d2 = np.diff(x, n=2, axis=0)
    mad = median(np.abs(d2 - median(d2, axis=0)), axis=0)
    return np.maximum(1.4826 * mad / np.sqrt(6.0), 1e-6)


def refit_poses(frames: PalmFrames, kp: FloatArray, shape: FloatArray) -> PalmFrames:
    """Poses fitted to every usable keypoint against its sample's denoised shape."""
    target = np.nan_to_num(shape)
    target[:, frames.palm] = frames.template
    w = (np.all(np.isfinite(kp), axis=2) & np.all(np.isfinite(shape), axis=2)).astype(float)
    fit = (w.sum(axis=1) >= 6) & np.all(np.isfinite(frames.o), axis=1)
    R, o = frames.R.copy(), frames.o.copy()
    if fit.any():
        R[fit], o[fit] = kabsch(target[fit], kp[fit], w[fit])
    return PalmFrames(R, o, frames.template, frames.palm, frames.rejected)


def shape_keypoints(seen: BoolArray, palm: tuple[int, ...]) -> list[int]:
    """The keypoints outside the palm seen often enough to take part in the shape."""
    return [k for k in range(N_KEYPOINTS) if k not in palm and seen[:, k].mean() >= MIN_SEEN_SHARE]


def smooth_shape(
    t: FloatArray,
    local: FloatArray,
    grid: FloatArray,
    cutoff_hz: float,
    smoothing: dict[str, Any],
) -> FloatArray:
    """Every keypoint's palm-frame coordinates (N, 21, 3) smoothed onto ``grid``.

    Keypoints seen at the same samples share one system of equations: they are fitted
    together (one factorisation, the same numbers as one by one).
    """
    out = np.full((grid.size, N_KEYPOINTS, 3), np.nan)
    seen = np.all(np.isfinite(local), axis=2)
    together: dict[bytes, list[int]] = {}
    for k in range(N_KEYPOINTS):
        if seen[:, k].sum() >= 3:
            together.setdefault(seen[:, k].tobytes(), []).append(k)
    for ks in together.values():
        obs = seen[:, ks[0]]
        y = local[obs][:, ks].reshape(int(obs.sum()), 3 * len(ks))
        z = whittaker(t[obs], y, grid, cutoff_hz, **smoothing).z
        out[:, ks] = z.reshape(grid.size, len(ks), 3)
    return out


def shrink_shape(shape: FloatArray, keypoints: list[int], noise: FloatArray) -> FloatArray:
    """The smoothed shape (T, 21, 3) of ``keypoints`` denoised in its principal components.

    ``noise`` (3 x len(keypoints),): the std of what is left of the estimator's noise
    in each coordinate after the smoothing. In units of it, each component's variance
    ``lambda`` is shrunk by the Wiener gain ``max(0, 1 - 1 / lambda)``: smoothing first
    keeps a brief real motion (fingers closing once) far above the noise that remains.
    """
    n = shape.shape[0]
    X = shape[:, keypoints].reshape(n, -1)
    full = np.all(np.isfinite(X), axis=1)
    if full.sum() < MIN_SHAPE_SAMPLES:
        return shape
    mean = X[full].mean(axis=0)
    Z = (X[full] - mean) / noise
    # The components from the (3k, 3k) scatter matrix: its eigenvalues are the squared
    # singular values of Z (6x faster than the SVD of the long matrix; the same to 1e-13).
    lam, V = np.linalg.eigh(Z.T @ Z)
    gain = np.clip(1.0 - full.sum() / np.maximum(lam, 1e-12), 0.0, 1.0)
    X[full] = mean + ((Z @ V) * gain) @ V.T * noise
    out = shape.copy()
    out[:, keypoints] = X.reshape(n, len(keypoints), 3)
    return out


def _at_samples(t: FloatArray, grid: FloatArray, shape: FloatArray) -> FloatArray:
    """A grid shape (T, 21, 3) interpolated at the sample times ``t``: (N, 21, 3)."""
    flat = shape.reshape(grid.size, -1)
    return np.stack([np.interp(t, grid, flat[:, c]) for c in range(flat.shape[1])], axis=1).reshape(
        t.size, N_KEYPOINTS, 3
    )


def smooth_palm_and_shape(
    t: FloatArray,
    kp: FloatArray,
    grid: FloatArray,
    *,
    cutoff_hz: float,
    rotation_cutoff_hz: float,
    shape_cutoff_hz: float,
    max_cutoff_hz: float,
    outlier_floor_m: float,
    penalty_weights: FloatArray | None,
    R_ref_cam: FloatArray,
    order: int = 3,
) -> tuple[FloatArray, BoolArray, int] | None:
    """The hand on ``grid`` from keypoints (N, 21, 3) in the reference frame.

    ``penalty_weights``: the speed-adaptive penalty multipliers on ``grid``.

    Returns the smoothed keypoints (T, 21, 3) (NaN where a keypoint is never seen),
    the observations the temporal test removed (N, 21), and the palm observations
    left out of their pose; None when the palm is not seen well enough (then smooth
    keypoint by keypoint).
    """
    frames = palm_frames(kp)
    if frames is None:
        return None
    local = to_palm(frames, kp)
    removed = temporal_outliers(t, local, outlier_floor_m)
    kp = np.where(removed[..., None], np.nan, kp)
    local[removed] = np.nan
    members = shape_keypoints(np.all(np.isfinite(kp), axis=2), frames.palm)
    smoothing: dict[str, Any] = {
        "robust": False,
        "order": order,
        "penalty_weights": penalty_weights,
    }
    noise = _raw_noise(local, members)
    shape_cutoff_hz = _shape_cutoff(noise, shape_cutoff_hz, max_cutoff_hz)
    shape, frames = _denoised_shape(
        t, kp, local, frames, grid, members, noise, shape_cutoff_hz, smoothing
    )
    ok = np.all(np.isfinite(frames.o), axis=1)
    if ok.sum() < 3:
        return None
    o_s = _smooth_palm_origin(t, kp, frames, ok, grid, cutoff_hz, R_ref_cam, smoothing)
    R_s = _smooth_palm_rotation(t, frames, ok, grid, rotation_cutoff_hz, max_cutoff_hz, smoothing)
    return o_s[:, None] + np.einsum("nij,nkj->nki", R_s, shape), removed, frames.rejected


def _raw_noise(local: FloatArray, members: list[int]) -> FloatArray | None:
    """The white-noise std of the shape keypoints' palm-frame coordinates (3 x len(members),),
    from the samples that see all of them; None when too few do."""
    X = local[:, members].reshape(local.shape[0], -1)
    full = np.all(np.isfinite(X), axis=1)
    return noise_std(X[full]) if full.sum() >= MIN_SHAPE_SAMPLES else None


def _shape_cutoff(noise: FloatArray | None, shape_cutoff_hz: float, max_cutoff_hz: float) -> float:
    """The shape's cut-off [Hz] for this recording's shape noise (:func:`_raw_noise`)."""
    # The shape's cut-off is the one for SHAPE_NOISE_REF_M noise, scaled as the order-3
    # penalty's optimum with the recording's own noise: a clean tracker keeps fast fingers.
    if noise is not None:
        shape_cutoff_hz *= (SHAPE_NOISE_REF_M / float(median(noise))) ** (1.0 / 3.0)
    return float(np.clip(shape_cutoff_hz, 0.5, max_cutoff_hz))


def _denoised_shape(
    t: FloatArray,
    kp: FloatArray,
    local: FloatArray,
    frames: PalmFrames,
    grid: FloatArray,
    members: list[int],
    noise: FloatArray | None,
    shape_cutoff_hz: float,
    smoothing: dict[str, Any],
) -> tuple[FloatArray, PalmFrames]:
    """The shape (T, 21, 3) smoothed and shrunk, the poses refitted to it :data:`POSE_REFITS`
    times (steps 3-5), the palm keypoints at the template; and the last poses. ``noise``:
    :func:`_raw_noise` of ``local``."""
    # What the smoother leaves of white noise (its variance ratio), measured on the spot.
    white = np.random.default_rng(0).normal(size=t.size)
    kept = float(np.var(whittaker(t, white, grid, shape_cutoff_hz, **smoothing).z) / np.var(white))
    for refit in range(POSE_REFITS + 1):
        shape = smooth_shape(t, local, grid, shape_cutoff_hz, smoothing)
        if refit:  # the poses, so the palm-frame coordinates, have changed
            noise = _raw_noise(local, members)
        if noise is not None:
            shape = shrink_shape(shape, members, noise * np.sqrt(kept))
        if refit == POSE_REFITS:
            break
        target = _at_samples(t, grid, shape)
        target[~np.all(np.isfinite(local), axis=2)] = np.nan
        frames = refit_poses(frames, kp, target)
        local = to_palm(frames, kp)
    shape[:, list(frames.palm)] = frames.template[None]
    return shape, frames


def _smooth_palm_origin(
    t: FloatArray,
    kp: FloatArray,
    frames: PalmFrames,
    ok: BoolArray,
    grid: FloatArray,
    cutoff_hz: float,
    R_ref_cam: FloatArray,
    smoothing: dict[str, Any],
) -> FloatArray:
    """The palm origin (T, 3) smoothed onto ``grid`` from the samples ``ok`` (step 6)."""
    # The palm origin per camera axis, each with the cut-off its noise calls for: the
    # estimator's noise along that axis, read off the palm points' residuals to their
    # rigid fit (pure noise, whatever the hand does).
    o_cam = frames.o[ok] @ R_ref_cam
    fitted = placed(frames.template, frames.R[ok], frames.o[ok])
    residual = (kp[ok][:, list(frames.palm)] - fitted).reshape(-1, 3) @ R_ref_cam
    residual = residual[np.all(np.isfinite(residual), axis=1)]
    sigma = (
        np.maximum(1.4826 * median(np.abs(residual), axis=0), 1e-4) if residual.size else np.ones(3)
    )
    cutoffs = cutoff_hz * (sigma / np.exp(np.mean(np.log(sigma)))) ** (-1.0 / 3.0)
    return whittaker(t[ok], o_cam, grid, cutoffs, **smoothing).z @ R_ref_cam.T


def _smooth_palm_rotation(
    t: FloatArray,
    frames: PalmFrames,
    ok: BoolArray,
    grid: FloatArray,
    rotation_cutoff_hz: float,
    max_cutoff_hz: float,
    smoothing: dict[str, Any],
) -> FloatArray:
    """The palm rotation (T, 3, 3) smoothed onto ``grid`` from the samples ``ok`` (step 6)."""
    q = quat_continuity(quat_from_matrix(frames.R[ok]))
    # The palm's rotation at the cut-off its noise calls for, judged by the noise it puts
    # on a fingertip (a quaternion component's noise is half the angle's, in radians).
    tip_noise = 2.0 * float(median(noise_std(q))) * FINGERTIP_LEVER_M
    rotation_cutoff_hz *= (SHAPE_NOISE_REF_M / max(tip_noise, 1e-6)) ** (1.0 / 3.0)
    rotation_cutoff_hz = float(np.clip(rotation_cutoff_hz, 0.5, max_cutoff_hz))
    q_s = whittaker(t[ok], q, grid, rotation_cutoff_hz, **smoothing).z
    return matrix_from_quat(q_s / np.linalg.norm(q_s, axis=1, keepdims=True))
