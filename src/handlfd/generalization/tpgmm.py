"""Task-parameterized Gaussian mixture models (Calinon 2016, "A tutorial on task-parameterized
movement learning and retrieval").

Every demonstration m is seen from P task frames (A_j^m, b_j^m), e.g. the segment's start
pose and the target object. In frame j a sample is xi_j = A_j^-1 (xi - b_j), with time as
the first, untransformed coordinate. One mixture of K Gaussians is learned jointly in all
frames (shared priors, one mean and covariance per component and frame) by EM where a
sample's responsibility multiplies its likelihoods in every frame. For new frames each
component's Gaussians are mapped to the world (A mu + b, A Sigma A^T) and multiplied
(product of Gaussians); Gaussian mixture regression on time then gives the trajectory.

Only numpy: no maintained package exists. Position only (orientation stays with the DMPs).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from handlfd.errors import HandlfdError

FloatArray = NDArray[np.float64]

REG = 1e-6  # covariance regularisation (added to the diagonal, scaled per dimension)


@dataclass(frozen=True)
class Frame:
    """A task frame: rotation (or any invertible linear map) ``A`` (D, D) and origin ``b`` (D,)."""

    A: FloatArray
    b: FloatArray

    def extended(self) -> tuple[FloatArray, FloatArray]:
        """The frame acting on (t, x): time passes unchanged."""
        d = self.b.size
        A = np.eye(d + 1)
        A[1:, 1:] = self.A
        return A, np.concatenate([[0.0], self.b])


def gaussian_product(
    means: list[FloatArray], covs: list[FloatArray]
) -> tuple[FloatArray, FloatArray]:
    """The (unnormalised) product of Gaussians: precision-weighted mean and covariance."""
    precisions = [np.linalg.inv(c) for c in covs]
    cov = np.linalg.inv(sum(precisions))
    mean = cov @ sum(P @ m for P, m in zip(precisions, means, strict=True))
    return mean, 0.5 * (cov + cov.T)


def _log_gauss(x: FloatArray, mean: FloatArray, cov: FloatArray) -> FloatArray:
    """log N(x | mean, cov) for rows of x (n, d)."""
    L = np.linalg.cholesky(cov)
    z = np.linalg.solve(L, (x - mean).T)
    return (
        -0.5 * np.sum(z * z, axis=0)
        - np.log(np.diag(L)).sum()
        - 0.5 * x.shape[1] * np.log(2 * np.pi)
    )


@dataclass
class TPGMM:
    """A learned TP-GMM: priors (K,), means (P, K, 1+D), covariances (P, K, 1+D, 1+D)."""

    priors: FloatArray
    means: FloatArray
    covs: FloatArray
    duration_s: float

    @property
    def n_frames(self) -> int:
        return int(self.means.shape[0])

    @classmethod
    def fit(
        cls,
        demos: list[tuple[FloatArray, FloatArray]],
        frames: list[list[Frame]],
        n_components: int = 5,
        n_iter: int = 100,
        tol: float = 1e-6,
    ) -> TPGMM:
        """Learn from demonstrations (t (n,), x (n, D)), each with its P frames."""
        if len(demos) != len(frames) or not demos:
            raise HandlfdError("TP-GMM needs one list of task frames per demonstration.")
        n_frames = len(frames[0])
        if any(len(f) != n_frames for f in frames):
            raise HandlfdError("every demonstration needs the same task frames.")
        duration = float(np.median([t[-1] - t[0] for t, _ in demos]))
        # Data per frame: (N, 1 + D), time normalised to the median duration.
        data = []
        for j in range(n_frames):
            rows = []
            for (t, x), fr in zip(demos, frames, strict=True):
                tt = (t - t[0]) / max(t[-1] - t[0], 1e-9) * duration
                local = np.linalg.solve(fr[j].A, (x - fr[j].b).T).T
                rows.append(np.column_stack([tt, local]))
            data.append(np.concatenate(rows))
        n, dim = data[0].shape
        if n < 2 * n_components * dim:
            raise HandlfdError(
                f"TP-GMM with {n_components} components needs at least {2 * n_components * dim} "
                f"samples; got {n}. Use fewer components or more demonstrations."
            )
        scale = np.array([np.var(d, axis=0) for d in data]) + 1e-12  # (P, dim)
        # Initialisation: equal time bins (Calinon's init_tensorGMM_timeBased).
        bins = np.minimum((data[0][:, 0] / duration * n_components).astype(int), n_components - 1)
        resp = np.zeros((n, n_components))
        resp[np.arange(n), bins] = 1.0
        previous = -np.inf
        for _ in range(n_iter):
            priors, means, covs = cls._m_step(data, resp, scale)
            log_p = np.log(priors)[None, :] + sum(
                np.column_stack(
                    [_log_gauss(data[j], means[j, k], covs[j, k]) for k in range(n_components)]
                )
                for j in range(n_frames)
            )
            top = log_p.max(axis=1, keepdims=True)
            log_lik = top[:, 0] + np.log(np.exp(log_p - top).sum(axis=1))
            resp = np.exp(log_p - log_lik[:, None])
            total = float(log_lik.mean())
            if total - previous < tol:
                break
            previous = total
        priors, means, covs = cls._m_step(data, resp, scale)
        return cls(priors, means, covs, duration)

    @staticmethod
    def _m_step(
        data: list[FloatArray], resp: FloatArray, scale: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        weights = resp.sum(axis=0) + 1e-12
        priors = weights / weights.sum()
        P, K, dim = len(data), resp.shape[1], data[0].shape[1]
        means = np.empty((P, K, dim))
        covs = np.empty((P, K, dim, dim))
        for j, d in enumerate(data):
            for k in range(K):
                w = resp[:, k] / weights[k]
                mu = w @ d
                diff = d - mu
                means[j, k] = mu
                covs[j, k] = (diff * w[:, None]).T @ diff + np.diag(REG * scale[j])
        return priors, means, covs

    def global_gaussians(self, frames: list[Frame]) -> tuple[FloatArray, FloatArray]:
        """Each component's product over the given frames: means (K, 1+D), covs (K, 1+D, 1+D)."""
        if len(frames) != self.n_frames:
            raise HandlfdError(f"this TP-GMM has {self.n_frames} task frames; got {len(frames)}.")
        K = self.priors.size
        mus, sigmas = [], []
        for k in range(K):
            ms, cs = [], []
            for j, fr in enumerate(frames):
                A, b = fr.extended()
                ms.append(A @ self.means[j, k] + b)
                cs.append(A @ self.covs[j, k] @ A.T)
            m, c = gaussian_product(ms, cs)
            mus.append(m)
            sigmas.append(c)
        return np.array(mus), np.array(sigmas)

    def reproduce(self, frames: list[Frame], n_samples: int = 100) -> tuple[FloatArray, FloatArray]:
        """Times (n,) and positions (n, D) for new task frames (GMR on time)."""
        mus, sigmas = self.global_gaussians(frames)
        t = np.linspace(0.0, self.duration_s, n_samples)
        K = self.priors.size
        log_h = np.column_stack(
            [
                np.log(self.priors[k])
                - 0.5 * (t - mus[k, 0]) ** 2 / sigmas[k, 0, 0]
                - 0.5 * np.log(2 * np.pi * sigmas[k, 0, 0])
                for k in range(K)
            ]
        )
        h = np.exp(log_h - log_h.max(axis=1, keepdims=True))
        h /= h.sum(axis=1, keepdims=True)
        x = np.zeros((n_samples, mus.shape[1] - 1))
        for k in range(K):
            gain = sigmas[k, 1:, 0] / sigmas[k, 0, 0]
            x += h[:, k : k + 1] * (mus[k, 1:][None, :] + np.outer(t - mus[k, 0], gain))
        return t, x

    def end_in(self, frames: list[Frame], j: int) -> FloatArray:
        """Where frame ``j`` alone puts the motion's end (D,): GMR at the last instant on its
        local Gaussians, mapped by the frame (the step's goal as the demonstrations place
        it relative to that frame, e.g. the grasp on the object)."""
        t = self.duration_s
        means, covs = self.means[j], self.covs[j]
        log_h = (
            np.log(self.priors)
            - 0.5 * (t - means[:, 0]) ** 2 / covs[:, 0, 0]
            - 0.5 * np.log(2 * np.pi * covs[:, 0, 0])
        )
        h = np.exp(log_h - log_h.max())
        h /= h.sum()
        local = sum(
            h[k] * (means[k, 1:] + (t - means[k, 0]) * covs[k, 1:, 0] / covs[k, 0, 0])
            for k in range(self.priors.size)
        )
        return np.asarray(frames[j].A @ local + frames[j].b)


# -- a model of a task from several demonstrations -------------------------------------------


def segment_data(demo: Any, seg: Any) -> tuple[FloatArray, FloatArray, list[Frame]]:
    """Times, TCP positions and task frames (start pose; target object at rest) of a segment."""
    from handlfd.generalization.dmp import segment_span
    from handlfd.geometry import matrix_from_quat
    from handlfd.skills.program import REST_SPEED_M_S, upright_pose_from_quat

    t = demo.t
    a, b = segment_span(t, seg)
    p = demo.p_ref_tcp[a : b + 1]
    frames = [Frame(matrix_from_quat(demo.q_ref_tcp[a]), p[0].copy())]
    ids = [int(i) for i in demo.object_ids]
    if seg.object is not None and int(seg.object) in ids:
        k = ids.index(int(seg.object))
        # The object where it rests: for a step that carries it (move_with) where it stood,
        # so the frame can be predicted from a task program's forward model too.
        speed = np.nan_to_num(demo.obj_speed[: b + 1, k], nan=np.inf)
        still = np.flatnonzero(speed < REST_SPEED_M_S)
        r = int(still[-1]) if still.size else b
        if np.all(np.isfinite(demo.p_ref_obj[r, k])):
            T = upright_pose_from_quat(demo.p_ref_obj[r, k], demo.q_ref_obj[r, k])
            frames.append(Frame(T[:3, :3], T[:3, 3]))
    return t[a : b + 1] - t[a], p, frames


@dataclass(frozen=True)
class TaskStep:
    """One step of a task model: its skill, object, TP-GMM and the model's error [m] on
    its own demonstrations (:func:`fit_best`)."""

    skill: str
    object: int | None
    model: TPGMM
    training_error_m: float


@dataclass(frozen=True)
class TaskModel:
    """A TP-GMM per step of a task (``handlfd learn``), in program order; iterates and
    indexes like its steps."""

    steps: tuple[TaskStep, ...]
    recordings: tuple[str, ...] = ()

    def __len__(self) -> int:
        return len(self.steps)

    def __iter__(self) -> Any:
        return iter(self.steps)

    def __getitem__(self, i: int) -> TaskStep:
        return self.steps[i]

    @property
    def task(self) -> list[tuple[str, int | None]]:
        """The (skill, object) of every step."""
        return [(s.skill, s.object) for s in self.steps]


def learn_task_model(runs: list[tuple[Any, Any, Any]]) -> TaskModel:
    """A TP-GMM per step from demonstrations ``(name, demo, labels)`` of one task.

    Every demonstration must show the same (skill, object) sequence; each step's model has
    the frames of :func:`segment_data` and its number of components chosen on the data.
    """
    if len(runs) < 2:
        raise HandlfdError("learn needs at least two demonstrations of the task; got one.")
    first = [(s.skill, s.object) for s in runs[0][2]]
    for name, _, labels in runs[1:]:
        seq = [(s.skill, s.object) for s in labels]
        if seq != first:
            raise HandlfdError(
                f"{name} shows another task than {runs[0][0]}: "
                + " -> ".join(f"{s}({o})" for s, o in seq)
                + " vs "
                + " -> ".join(f"{s}({o})" for s, o in first)
                + ". learn needs demonstrations of the same skills on the same objects."
            )
    steps = []
    for i, (skill, obj) in enumerate(first):
        data = [segment_data(demo, labels.segments[i]) for _, demo, labels in runs]
        frames = [d[2] for d in data]
        if len({len(f) for f in frames}) != 1:
            raise HandlfdError(f"step {i + 1} ({skill}): object {obj} is not seen in every demo.")
        model, error = fit_best([(d[0], d[1]) for d in data], frames)
        steps.append(TaskStep(skill, obj, model, error))
    return TaskModel(tuple(steps), tuple(str(name) for name, _, _ in runs))


def fit_best(
    demos: list[tuple[FloatArray, FloatArray]],
    frames: list[list[Frame]],
    components: range = range(2, 7),
) -> tuple[TPGMM, float]:
    """The TP-GMM (and its error [m]) that reproduces its own demonstrations best.

    Error: mean end-point distance + path RMS over normalised time. Few demonstrations of
    varying pace can trap EM with many components, so the count is chosen on the data.
    """
    best: tuple[float, TPGMM] | None = None
    for k in components:
        try:
            model = TPGMM.fit(demos, frames, n_components=k)
        except HandlfdError:
            break  # too few samples for this many components
        err = float(
            np.mean(
                [
                    np.linalg.norm(g[-1] - x[-1]) + path_rms(g, x)
                    for (_, x), fr in zip(demos, frames, strict=True)
                    for g in [model.reproduce(fr, n_samples=200)[1]]
                ]
            )
        )
        if best is None or err < best[0]:
            best = (err, model)
    if best is None:
        raise HandlfdError("too few samples for a TP-GMM: record longer or more demonstrations.")
    return best[1], best[0]


def path_rms(p: FloatArray, ref: FloatArray, n: int = 100) -> float:
    """RMS distance [m] between two paths over normalised time."""
    s = np.linspace(0.0, 1.0, n)

    def resample(x: FloatArray) -> FloatArray:
        u = np.linspace(0.0, 1.0, len(x))
        return np.stack([np.interp(s, u, x[:, i]) for i in range(x.shape[1])], axis=1)

    return float(np.sqrt(np.mean(np.sum((resample(p) - resample(ref)) ** 2, axis=1))))


MODEL_SCHEMA = "handlfd.tpgmm/1"


def save_task_model(folder: Path, task_model: TaskModel) -> None:
    """``folder/model.json`` (steps, components, errors) and ``folder/tpgmm.npz`` (arrays)."""
    arrays: dict[str, FloatArray] = {}
    manifest = []
    for i, step in enumerate(task_model):
        model = step.model
        arrays[f"step{i}_priors"] = model.priors
        arrays[f"step{i}_means"] = model.means
        arrays[f"step{i}_covs"] = model.covs
        manifest.append(
            {
                "skill": step.skill,
                "object": step.object,
                "frames": ["segment start", "target object"][: model.n_frames],
                "components": int(model.priors.size),
                "duration_s": model.duration_s,
                "training_error_m": round(float(step.training_error_m), 6),
            }
        )
    np.savez_compressed(folder / "tpgmm.npz", **arrays)
    doc = {"schema": MODEL_SCHEMA, "recordings": list(task_model.recordings), "steps": manifest}
    (folder / "model.json").write_text(json.dumps(doc, indent=2) + "\n")


def load_task_model(folder: Path) -> TaskModel:
    """A saved task model (:func:`save_task_model`)."""
    try:
        doc = json.loads((folder / "model.json").read_text())
        arrays = np.load(folder / "tpgmm.npz")
    except (OSError, ValueError) as exc:
        raise HandlfdError(
            f"{folder}: not a handlfd TP-GMM model ({exc}); run handlfd learn."
        ) from None
    if doc.get("schema") != MODEL_SCHEMA:
        raise HandlfdError(f"{folder}/model.json: not a handlfd TP-GMM model (schema).")
    steps = []
    try:
        for i, step in enumerate(doc["steps"]):
            model = TPGMM(
                arrays[f"step{i}_priors"],
                arrays[f"step{i}_means"],
                arrays[f"step{i}_covs"],
                float(step["duration_s"]),
            )
            obj = step["object"]
            steps.append(
                TaskStep(
                    str(step["skill"]),
                    None if obj is None else int(obj),
                    model,
                    float(step["training_error_m"]),
                )
            )
    except (KeyError, TypeError, ValueError) as exc:
        raise HandlfdError(
            f"{folder}: a damaged TP-GMM model ({exc!r} missing or bad); run handlfd learn again."
        ) from None
    return TaskModel(tuple(steps), tuple(str(r) for r in doc.get("recordings", [])))


def program_frames(program: Any, starts: list[FloatArray]) -> list[list[Frame]]:
    """Task frames of every step of a (relocated) program: the given start poses (4, 4) and
    the step's object where the program's forward model has it after the step."""
    out = []
    for s, start, poses in zip(program.steps, starts, program.pose_history()[1:], strict=True):
        frames = [Frame(start[:3, :3], start[:3, 3])]
        if s.object is not None and s.object in poses:
            frames.append(Frame(poses[s.object][:3, :3], poses[s.object][:3, 3]))
        out.append(frames)
    return out


def tpgmm_motions(task_model: TaskModel, program: Any, rate_hz: float = 30.0) -> Any:
    """A motion source for the executor from a task model (``handlfd learn``).

    Step ``i``'s TP-GMM reproduces the path for the frames of this execution (its start pose;
    the step's object where the program's forward model has it after the step); the path is
    blended onto the executor's start, its orientation slerped from the start's to the goal's.
    Its end point is the model's, the human's: the executor bends the path onto its own goal
    (the robot's grasp is squared up for two rigid fingers, approached from above). With an
    object frame the source also says how far the end misses the step's goal as the
    demonstrations place it on the object (:meth:`TPGMM.end_in`); the executor corrects or
    replaces a motion that misses by more than a centimetre.
    """
    from scipy.spatial.transform import Rotation, Slerp

    after = program.pose_history()[1:]

    def source(i: int, start: FloatArray, goal: FloatArray) -> Any:
        if i >= len(task_model):
            return None
        model = task_model[i].model
        step = program.steps[i]
        frames = [Frame(start[:3, :3], start[:3, 3])]
        if step.object is not None and step.object in after[i]:
            T = after[i][step.object]
            frames.append(Frame(T[:3, :3], T[:3, 3]))
        if len(frames) < model.n_frames:
            return None
        n = max(3, int(round(model.duration_s * rate_hz)) + 1)
        t, x = model.reproduce(frames[: model.n_frames], n_samples=n)
        s = np.linspace(0.0, 1.0, n)
        b = (s**3 * (10 - 15 * s + 6 * s**2))[:, None]
        x = x + (1 - b) * (start[:3, 3] - x[0])
        rot = Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([start[:3, :3], goal[:3, :3]])))
        T = np.tile(np.eye(4), (n, 1, 1))
        T[:, :3, :3] = rot(b[:, 0]).as_matrix()
        T[:, :3, 3] = x
        if model.n_frames < 2:
            return t, T
        # How far the end misses the step's goal: where the object's frame puts the end.
        return t, T, float(np.linalg.norm(x[-1] - model.end_in(frames, model.n_frames - 1)))

    return source
