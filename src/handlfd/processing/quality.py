"""How good is a processed demonstration? Errors against ground truth.

The plain baseline it is compared with is :func:`handlfd.benches.processing.baseline_process`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from handlfd.geometry import matrix_from_quat
from handlfd.processing.running import percentile

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Estimate:
    """The part of a processed demonstration that is compared with the truth."""

    t: FloatArray  # (T,)
    p_ref_tcp: FloatArray  # (T, 3)
    R_ref_tcp: FloatArray  # (T, 3, 3)
    object_ids: NDArray[np.int64]  # (K,)
    p_ref_obj: FloatArray  # (T, K, 3)


def _interp_rows(t_new: FloatArray, t: FloatArray, x: FloatArray) -> FloatArray:
    flat = x.reshape(x.shape[0], -1)
    out = np.full((t_new.size, flat.shape[1]), np.nan)
    for c in range(flat.shape[1]):
        ok = np.isfinite(flat[:, c])
        if ok.sum() >= 2:
            out[:, c] = np.interp(t_new, t[ok], flat[ok, c], left=np.nan, right=np.nan)
    return out.reshape(t_new.size, *x.shape[1:])


def errors_against_truth(est: Estimate, truth: Any) -> dict[str, float]:
    """Error figures of an estimate at the truth's sample times.

    Returns a dict with TCP position error median / p95 [mm], TCP approach-axis
    (z) angle error median / p95 [deg], object position error median / p95
    [mm], the largest orientation step between consecutive samples [deg], and
    the share of truth samples the estimate covers.
    """
    t = truth.t
    inside = (t >= est.t[0]) & (t <= est.t[-1])
    p = _interp_rows(t[inside], est.t, est.p_ref_tcp)
    z = _interp_rows(t[inside], est.t, est.R_ref_tcp[:, :, 2])
    z /= np.linalg.norm(z, axis=1, keepdims=True)
    z_true = matrix_from_quat(truth.q_ref_tcp[inside])[:, :, 2]
    e_p = np.linalg.norm(p - truth.p_ref_tcp[inside], axis=1) * 1000
    e_z = np.degrees(np.arccos(np.clip(np.sum(z * z_true, axis=1), -1, 1)))
    obj_err = []
    ids = [int(i) for i in est.object_ids]
    for k, marker in enumerate(truth.object_ids):
        if int(marker) not in ids:
            continue
        po = _interp_rows(t[inside], est.t, est.p_ref_obj[:, ids.index(int(marker))])
        obj_err.append(np.linalg.norm(po - truth.p_ref_obj[inside, k], axis=1) * 1000)
    e_o = np.concatenate(obj_err) if obj_err else np.array([np.nan])
    steps = np.degrees(
        np.arccos(
            np.clip(
                (
                    np.trace(
                        np.einsum("nji,njk->nik", est.R_ref_tcp[:-1], est.R_ref_tcp[1:]),
                        axis1=1,
                        axis2=2,
                    )
                    - 1
                )
                / 2,
                -1,
                1,
            )
        )
    )

    def stat(x: FloatArray, q: float) -> float:
        x = x[np.isfinite(x)]
        return float(percentile(x, q)) if x.size else float("nan")

    return {
        "tcp_median_mm": stat(e_p, 50),
        "tcp_p95_mm": stat(e_p, 95),
        "tcp_z_angle_median_deg": stat(e_z, 50),
        "tcp_z_angle_p95_deg": stat(e_z, 95),
        "object_median_mm": stat(e_o, 50),
        "object_p95_mm": stat(e_o, 95),
        "max_orientation_step_deg": float(np.nanmax(steps))
        if np.isfinite(steps).any()
        else float("nan"),
        "coverage": float(np.mean(np.isfinite(e_p))) * float(inside.mean()),
        "object_coverage": float(np.mean(np.isfinite(e_o))),
    }


def estimate_of(demo: Any) -> Estimate:
    """The comparable part of a :class:`~handlfd.processing.Demonstration`."""
    R = np.full((demo.t.size, 3, 3), np.nan)
    ok = np.all(np.isfinite(demo.q_ref_tcp), axis=1)
    R[ok] = matrix_from_quat(demo.q_ref_tcp[ok])
    return Estimate(demo.t, demo.p_ref_tcp, R, demo.object_ids, demo.p_ref_obj)


__all__ = ["Estimate", "errors_against_truth", "estimate_of"]
