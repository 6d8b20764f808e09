"""The plain baseline the processing is measured against (``benchmarks/bench_processing.py``).

The baseline is what a careful first script does (the thesis's filtering
without its manual clean-up): reference frame from the plain mean of marker 0,
every stream linearly interpolated over its gaps onto the time base, then a
zero-phase Butterworth low-pass (2 Hz), no outlier handling.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from handlfd.geometry import apply_transform, invert_transform, transform_from_pq
from handlfd.mapping import tcp_frame_from_keypoints
from handlfd.processing.quality import Estimate
from handlfd.processing.rotations import average_quat
from handlfd.processing.smoothing import butter_lowpass
from handlfd.recording import Recording
from handlfd.recording.format import INDEX_MCP, INDEX_TIP, REFERENCE_MARKER, THUMB_TIP

FloatArray = NDArray[np.float64]


def _fill_linear(t_grid: FloatArray, t: FloatArray, x: FloatArray) -> FloatArray:
    """Linear interpolation over gaps (and constant extrapolation) onto the grid."""
    flat = x.reshape(x.shape[0], -1)
    out = np.empty((t_grid.size, flat.shape[1]))
    for c in range(flat.shape[1]):
        ok = np.isfinite(flat[:, c])
        out[:, c] = np.interp(t_grid, t[ok], flat[ok, c]) if ok.any() else np.nan
    return out.reshape(t_grid.size, *x.shape[1:])


def baseline_process(rec: Recording, t_grid: FloatArray, cutoff_hz: float = 2.0) -> Estimate:
    """The plain baseline: linear gap filling + zero-phase Butterworth, no outlier handling."""
    fs = 1.0 / float(t_grid[1] - t_grid[0])
    seen = rec.frame_seen[:, REFERENCE_MARKER]
    p0 = rec.frame_p[seen, REFERENCE_MARKER].mean(axis=0)
    q0 = average_quat(rec.frame_q[seen, REFERENCE_MARKER])
    T_ref_cam = invert_transform(transform_from_pq(p0, q0))
    kp_ref = apply_transform(T_ref_cam, rec.keypoints)
    pts = {}
    for k in (INDEX_MCP, INDEX_TIP, THUMB_TIP):
        pts[k] = butter_lowpass(_fill_linear(t_grid, rec.hand_t, kp_ref[:, k]), cutoff_hz, fs)
    p_tcp, R_tcp, _ = tcp_frame_from_keypoints(pts[INDEX_MCP], pts[INDEX_TIP], pts[THUMB_TIP])
    ids = np.array(rec.object_ids, dtype=np.int64)
    p_obj = np.full((t_grid.size, ids.size, 3), np.nan)
    for j, m in enumerate(ids):
        s = rec.frame_seen[:, m]
        T = T_ref_cam @ transform_from_pq(rec.frame_p[s, m], rec.frame_q[s, m])
        p_obj[:, j] = butter_lowpass(
            _fill_linear(t_grid, rec.frame_t[s, m], T[:, :3, 3]), cutoff_hz, fs
        )
    return Estimate(t_grid, p_tcp, R_tcp, ids, p_obj)


__all__ = ["baseline_process"]
