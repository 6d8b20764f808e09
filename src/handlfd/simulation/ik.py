"""Inverse kinematics of the TCP with mink (differential IK, QP solver daqp)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from handlfd.errors import HandlfdError
from handlfd.simulation.scene import arm_home, arm_joints

FloatArray = NDArray[np.float64]

POS_TOL_M = 1e-3
ROT_TOL_RAD = np.radians(1.0)
WRIST_LIMIT_RAD = np.radians(150.0)


class UnreachableError(HandlfdError):
    """A TCP pose the arm cannot reach (or only beyond its joint limits)."""


@dataclass
class IKSolver:
    """Sequential IK for TCP poses on a model that contains the arm (site ``tcp``)."""

    model: object
    max_iterations: int = 60
    dt: float = 0.05

    def __post_init__(self) -> None:
        import mink
        import mujoco

        self._mink = mink
        self._mujoco = mujoco
        self.configuration = mink.Configuration(self.model)
        self.task = mink.FrameTask(
            "tcp", "site", position_cost=1.0, orientation_cost=0.5, lm_damping=1e-4
        )
        self.posture = mink.PostureTask(self.model, cost=1e-3)
        self.limits = [mink.ConfigurationLimit(self.model)]
        self.joints = arm_joints(self.model)
        self.arm_qpos = np.array([self.model.joint(j).qposadr[0] for j in self.joints])
        self.home = arm_home(self.model, self.joints)
        q = self.configuration.q.copy()
        q[self.arm_qpos] = self.home
        self.configuration.update(q)
        self.posture.set_target(q)
        self.flipped = False

    @property
    def q_arm(self) -> FloatArray:
        return self.configuration.q[self.arm_qpos].copy()

    def set_arm(self, q_arm: FloatArray) -> None:
        q = self.configuration.q.copy()
        q[self.arm_qpos] = q_arm
        self.configuration.update(q)

    def tcp_pose(self) -> FloatArray:
        """Current TCP pose (4, 4) in the world (reference) frame."""
        data = self.configuration.data
        T = np.eye(4)
        T[:3, :3] = data.site("tcp").xmat.reshape(3, 3)
        T[:3, 3] = data.site("tcp").xpos
        return T

    def solve(self, T_target: FloatArray) -> tuple[FloatArray, float, float]:
        """Move the arm to ``T_target`` from the current configuration.

        Returns the arm joints and the remaining position [m] and rotation [rad] errors.
        """
        mink = self._mink
        target = mink.SE3.from_rotation_and_translation(
            mink.SO3.from_matrix(T_target[:3, :3]), T_target[:3, 3]
        )
        self.task.set_target(target)
        pos_err = rot_err = np.inf
        for _ in range(self.max_iterations):
            err = self.task.compute_error(self.configuration)
            pos_err, rot_err = float(np.linalg.norm(err[:3])), float(np.linalg.norm(err[3:]))
            if pos_err < POS_TOL_M * 0.1 and rot_err < ROT_TOL_RAD * 0.1:
                break
            vel = mink.solve_ik(
                self.configuration,
                [self.task, self.posture],
                self.dt,
                "daqp",
                damping=1e-3,
                limits=self.limits,
            )
            self.configuration.integrate_inplace(vel, self.dt)
        err = self.task.compute_error(self.configuration)
        return self.q_arm, float(np.linalg.norm(err[:3])), float(np.linalg.norm(err[3:]))

    def solve_path(self, T_path: FloatArray, what: str, times: FloatArray) -> FloatArray:
        """Joint trajectory (n, 7) for TCP poses (n, 4, 4); raises on an unreachable pose.

        The parallel gripper is symmetric: a pose turned by pi about the TCP z axis
        grasps the same way. The branch is kept while it works and the wrist (joint
        7, whose axis is the TCP z) stays within +-150 deg of its centre; otherwise
        the other branch is taken (a half turn of joint 7 alone). Every sample
        starts from the previous solution: no jumps between IK branches.
        """
        from handlfd.geometry import rot_z

        flip = rot_z(np.pi)
        out = np.zeros((T_path.shape[0], len(self.joints)))
        for i, T in enumerate(T_path):
            target = T.copy()
            if self.flipped:
                target[:3, :3] = T[:3, :3] @ flip
            start = self.q_arm
            q, e_p, e_r = self.solve(target)
            if e_p > POS_TOL_M or e_r > ROT_TOL_RAD or abs(q[-1]) > WRIST_LIMIT_RAD:
                other = T.copy()
                if not self.flipped:
                    other[:3, :3] = T[:3, :3] @ flip
                q_start = start.copy()
                q_start[-1] = start[-1] - np.pi if start[-1] > 0 else start[-1] + np.pi
                self.set_arm(q_start)
                q2, e_p2, e_r2 = self.solve(other)
                if e_p2 + 0.05 * e_r2 < e_p + 0.05 * e_r or abs(q[-1]) > WRIST_LIMIT_RAD:
                    q, e_p, e_r = q2, e_p2, e_r2
                    self.flipped = not self.flipped
                else:
                    self.set_arm(q)
            if e_p > POS_TOL_M * 5 or e_r > ROT_TOL_RAD * 5:
                p = T[:3, 3]
                raise UnreachableError(
                    f"{what}: the TCP pose at t = {times[i]:.2f} s "
                    f"(position {p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f} m) is out of the arm's reach "
                    f"(left {1000 * e_p:.1f} mm / "
                    f"{np.degrees(e_r):.1f} deg off); move the robot base (--base) or the object."
                )
            out[i] = q
        return out
