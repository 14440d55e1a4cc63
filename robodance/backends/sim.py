"""The MuJoCo backend: the robot's MJCF scene stepped in simulated time (or in real time, when a
viewer shows it), driven through the same :class:`~robodance.backends.base.Backend` interface as
the servos.

Simulation works in joint angles: the config's ``direction`` and ``zero_offset`` (servo tick
conventions) do not apply. Each config joint maps to its MJCF joint and the position actuator
that drives it (``robodance.robot.model.load_model``, which also checks the model against the
config); the actuators model the servo (gain, force range, lag), see ``sim/robodancer/README.md``.

Torque off (before :meth:`SimBackend.arm`, and after ``stop("relax")``) disables the config
joints' actuators, so the arms fall under gravity against the joints' damping, as an unpowered
servo back-drives. Actuators of joints the config does not list (legs, a gripper) hold the
reference keyframe throughout. The
Dynamixel virtual bus uses this class as its digital twin: the constructor and the Backend
methods are a stable interface.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from robodance._types import F64
from robodance.backends.base import Connects, JointState
from robodance.errors import PlayFailed, UsageError
from robodance.io import PathLike
from robodance.robot.config import RobotConfig, StopPolicy

if TYPE_CHECKING:
    import mujoco

    from robodance.robot.model import RobotModel

__all__ = ["SimBackend"]

log = logging.getLogger(__name__)


class SimBackend(Connects):
    """A robot simulated in MuJoCo.

    Args:
        robot: The robot config; its MJCF must have every config joint and an actuator for each.
        realtime: True when the simulation is shown live (a viewer): the play loop then paces
            itself on the wall clock. False: :meth:`advance` runs as fast as it can.
        model_path: MJCF file to load instead of the config's scene (or robot-only MJCF).

    Attributes:
        model, data: The MuJoCo model and data (for rendering and viewers).
        robot_model: The model with its index maps (config joint -> qpos, dof, actuator).
        path: The MJCF file loaded.

    Raises:
        ConfigError: The MJCF does not load, or does not match the config (a joint or actuator
            missing), with a one-line message naming the file.
    """

    def __init__(
        self, robot: RobotConfig, *, realtime: bool = False, model_path: PathLike | None = None
    ) -> None:
        import mujoco

        from robodance.robot.model import load_model

        self.robot = robot
        if model_path is not None:
            rm = load_model(
                dataclasses.replace(robot, mjcf=Path(model_path).resolve()), scene=False, support=False
            )
        else:
            rm = load_model(robot, scene=True)  # the scene file, or one derived (floor, light, front camera)
        self.robot_model: RobotModel = rm
        self.path: Path = rm.path
        self.model: mujoco.MjModel = rm.model
        self.data: mujoco.MjData = mujoco.MjData(self.model)
        self.name = f"sim {robot.name}"
        self.joint_names = robot.joint_names
        self.realtime = realtime
        self._qpos = rm.qpos_adr
        self._dof = rm.dof_adr
        self._act = rm.actuator_ids
        self._stopped: StopPolicy | None = None
        self._closed = False
        self._debt = 0.0  # s of requested time not yet stepped (dt not a multiple of timestep)
        self._home_key = rm.keyframe
        self._held = rm.held_actuators
        self._held_ctrl = rm.held_ctrl
        # Torque off switches off the config's actuators only (their gains are zeroed): actuators
        # of joints the config does not list (legs, grippers) keep holding the reference pose.
        self._gain = self.model.actuator_gainprm[self._act].copy()
        self._bias = self.model.actuator_biasprm[self._act].copy()
        self._torque = True
        self._root = self._floating_root()
        self._ref_z = 0.0
        self._ref_axis = np.array([0.0, 0.0, 1.0])
        self._allowed: set[int] = set()
        self.reset()
        self._reference_contacts()

    # -- state -------------------------------------------------------------------------------

    @property
    def time(self) -> float:
        """Simulated time, s."""
        return float(self.data.time)

    @property
    def torque_enabled(self) -> bool:
        return self._torque

    def set_torque(self, on: bool) -> None:
        """Enable (hold the present goal) or disable (go limp) every config joint's actuator."""
        m = self.model
        if on:
            m.actuator_gainprm[self._act] = self._gain
            m.actuator_biasprm[self._act] = self._bias
        else:
            m.actuator_gainprm[self._act] = 0.0
            m.actuator_biasprm[self._act] = 0.0
        self._torque = on

    def reset(self, positions: F64 | None = None) -> None:
        """Back to time 0 at ``positions`` (J,) rad (default: the home pose), at rest, torque off.

        The MJCF's ``home`` keyframe (if any) sets the rest of the state; the config's home
        pose (or ``positions``) sets the config joints.
        """
        import mujoco

        m, d = self.model, self.data
        if self._home_key >= 0:
            mujoco.mj_resetDataKeyframe(m, d, self._home_key)
            d.time = 0.0
        else:
            mujoco.mj_resetData(m, d)
        q = self.robot.home if positions is None else np.asarray(positions, dtype=np.float64)
        if q.shape != (self.robot.num_joints,):
            raise UsageError(f"reset positions must have shape ({self.robot.num_joints},), got {q.shape}")
        d.qpos[self._qpos] = q
        d.qvel[:] = 0.0
        d.ctrl[self._act] = q
        d.ctrl[self._held] = self._held_ctrl
        self.set_torque(False)
        self._debt = 0.0
        self._stopped = None
        mujoco.mj_forward(m, d)

    # -- Backend -----------------------------------------------------------------------------

    def connect(self) -> None:
        """Nothing to open; torque stays off (as on the servos) until :meth:`arm`."""
        log.debug(
            "simulating %s from %s (timestep %.4f s)", self.robot.name, self.path, self.model.opt.timestep
        )

    def arm(self, hold: F64) -> None:
        self.data.ctrl[self._act] = np.asarray(hold, dtype=np.float64)
        self.set_torque(True)
        self._stopped = None

    def send(self, positions: F64) -> None:
        self.data.ctrl[self._act] = positions

    def advance(self, dt: float) -> None:
        import mujoco

        if dt < 0:
            raise ValueError(f"dt must be >= 0, got {dt}")
        self._debt += dt
        steps = int(self._debt / self.model.opt.timestep + 1e-9)
        if steps > 0:
            mujoco.mj_step(self.model, self.data, nstep=steps)
            self._debt -= steps * self.model.opt.timestep

    def read_state(self) -> JointState:
        if self._torque and self._stopped is None:
            self._check_upright()
        d = self.data
        return JointState(
            positions=d.qpos[self._qpos].copy(),
            velocities=d.qvel[self._dof].copy(),
            efforts=d.actuator_force[self._act].copy(),
            errors=self._errors(),
        )

    def stop(self, policy: StopPolicy) -> None:
        if policy == "hold":
            self.data.ctrl[self._act] = self.data.qpos[self._qpos]
            self.set_torque(True)
        elif policy == "relax":
            self.set_torque(False)
        else:
            raise UsageError(f"stop policy must be 'hold' or 'relax', got {policy!r}")
        self._stopped = policy

    def close(self) -> None:
        if self._closed:
            return
        try:
            if self._stopped is None:
                self.stop(self.robot.stop_policy)
        finally:
            self._closed = True

    # -- helpers -----------------------------------------------------------------------------

    def _floating_root(self) -> int:
        """The body of the robot's free joint (its base), or -1 for a robot fixed to the world."""
        import mujoco

        m = self.model
        for j in range(m.njnt):
            if int(m.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_FREE):
                return int(m.jnt_bodyid[j])
        return -1

    def _reference_contacts(self) -> None:
        """What may touch the floor: the geoms of the bodies that touch it at the reference pose
        (after 0.2 s of settling with every actuator holding), and the base's height and up axis."""
        import mujoco

        m, d = self.model, self.data
        saved = (d.qpos.copy(), d.qvel.copy(), d.ctrl.copy(), d.time)
        self.set_torque(True)
        d.ctrl[self._act] = d.qpos[self._qpos]
        mujoco.mj_step(m, d, nstep=max(1, round(0.2 / m.opt.timestep)))
        bodies = set()
        for c in d.contact[: d.ncon]:
            b1, b2 = int(m.geom_bodyid[c.geom1]), int(m.geom_bodyid[c.geom2])
            if (b1 == 0) != (b2 == 0):
                bodies.add(b2 if b1 == 0 else b1)
        self._allowed = {g for g in range(m.ngeom) if int(m.geom_bodyid[g]) in bodies}
        if self._root >= 0:
            self._ref_z = float(d.xpos[self._root, 2])
            self._ref_axis = d.xmat[self._root].reshape(3, 3)[:, 2].copy()
        d.qpos[:], d.qvel[:], d.ctrl[:], d.time = saved
        self.set_torque(False)
        mujoco.mj_forward(m, d)

    def _check_upright(self) -> None:
        """:class:`PlayFailed` when the base leans past ``max_tilt``, falls, or something other
        than the feet (or stand) touches the floor."""
        import mujoco

        m, d = self.model, self.data
        name = self.robot.name
        if self._root >= 0:
            axis = d.xmat[self._root].reshape(3, 3)[:, 2]
            tilt = math.acos(max(-1.0, min(1.0, float(axis @ self._ref_axis))))
            if tilt > self.robot.max_tilt:
                raise PlayFailed(
                    f"{name} leaned {math.degrees(tilt):.0f}° (limit {math.degrees(self.robot.max_tilt):.0f}°, "
                    f"[robot] max_tilt) at t={self.time:.2f} s in simulation: the dance failed"
                )
            if float(d.xpos[self._root, 2]) < 0.5 * self._ref_z:
                raise PlayFailed(f"{name} fell over at t={self.time:.2f} s in simulation: the dance failed")
        for c in d.contact[: d.ncon]:
            b1, b2 = int(m.geom_bodyid[c.geom1]), int(m.geom_bodyid[c.geom2])
            if (b1 == 0) == (b2 == 0):
                continue
            g = int(c.geom2 if b1 == 0 else c.geom1)
            if g not in self._allowed:
                body = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, int(m.geom_bodyid[g])) or f"body {g}"
                raise PlayFailed(
                    f"{name}'s {body} touched the floor at t={self.time:.2f} s in simulation "
                    "(only its feet or stand may): the dance failed"
                )

    def _errors(self) -> tuple[str, ...]:
        """MuJoCo's instability warnings, as hardware-like errors (the play loop then stops)."""
        import mujoco

        w = self.data.warning
        bad = [name for name, code in (("bad qacc", mujoco.mjtWarning.mjWARN_BADQACC),
                                       ("bad qpos", mujoco.mjtWarning.mjWARN_BADQPOS),
                                       ("bad qvel", mujoco.mjtWarning.mjWARN_BADQVEL))
               if w[int(code)].number > 0]  # fmt: skip
        if bad:
            return (
                f"simulation of {self.robot.name} became unstable ({', '.join(bad)}) at t={self.time:.3f} s",
            )
        return ()
