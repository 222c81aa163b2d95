"""Finger commands of the parallel gripper: open to a width, close with a force-limited ramp, detect settling.

The fingers are position actuators with a force limit (:mod:`robots.gripper`); their control targets are
the finger joint positions (m of inward travel, 0 = fully open). Closing follows the verified friction
grasp recipe: ramp the target at :data:`robots.CLOSE_RAMP_MPS` to full closure plus
:data:`robots.CLOSE_OVERSHOOT_M` (:data:`robots.FINGER_CTRL_MAX_M`), so the position error on an object
exceeds ``force limit / kp`` and the grip ends at the force limit; the grasp is closed when both fingers
have moved under :data:`SETTLE_SPEED_MPS` for :data:`SETTLE_WINDOW_S`.

Commands are functions of time (``update(t)`` writes the control for sim time ``t``), so a ramp does
not depend on how often ``update`` is called.
"""

from __future__ import annotations

from typing import Final, Literal

import mujoco
import numpy as np

from robots import CLOSE_RAMP_MPS, FINGER_CTRL_MAX_M, MAX_OPENING_M, RobotNames, finger_ctrl_for_opening

#: A finger slower than this (m/s, joint speed) counts as still.
SETTLE_SPEED_MPS: Final[float] = 0.002
#: Both fingers must stay still this long (s) for the grasp to count as closed.
SETTLE_WINDOW_S: Final[float] = 0.030

FingerMode = Literal["hold", "open", "close"]


class FingerCommand:
    """Control targets of both finger actuators of one robot, as a function of sim time.

    Args:
        model, data: The compiled model holding the robot and its state.
        robot: Names of the robot's elements (``robots.add_robot``).

    Until the first command the targets stay where ``data.ctrl`` has them.
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, robot: RobotNames) -> None:
        self.model, self.data = model, data
        self.actuator_ids = np.array([model.actuator(a).id for a in robot.finger_actuators])
        self.dof_adr = np.array([model.joint(j).dofadr[0] for j in robot.finger_joints])
        self.qpos_adr = np.array([model.joint(j).qposadr[0] for j in robot.finger_joints])
        self._mode: FingerMode = "hold"
        self._t0 = float(data.time)
        self._ctrl0 = float(data.ctrl[self.actuator_ids[0]])
        self._ctrl_target = self._ctrl0
        self._quiet_since: float | None = None
        self._moved = False

    # --- commands ---------------------------------------------------------------------------------------
    @property
    def mode(self) -> FingerMode:
        """``"hold"`` (no command yet), ``"open"`` or ``"close"``."""
        return self._mode

    def open(self, opening_m: float = MAX_OPENING_M, *, t_s: float) -> None:
        """From ``t_s`` on, hold the pads ``opening_m`` apart (m; clipped to [0, MAX_OPENING_M]).

        The target jumps there at once: the actuators' force limit bounds how fast the fingers move.
        """
        if not np.isfinite(opening_m):
            raise ValueError(f"opening_m must be finite, got {opening_m!r}")
        self._mode, self._t0 = "open", float(t_s)
        self._ctrl_target = finger_ctrl_for_opening(min(max(float(opening_m), 0.0), MAX_OPENING_M))
        self._ctrl0 = self._ctrl_target
        self._reset_settle()

    def close(self, *, t_s: float) -> None:
        """From ``t_s`` on, ramp the targets at CLOSE_RAMP_MPS from where they are to FINGER_CTRL_MAX_M."""
        self._ctrl0 = self.ctrl_at(t_s)
        self._mode, self._t0 = "close", float(t_s)
        self._ctrl_target = FINGER_CTRL_MAX_M
        self._reset_settle()

    def ctrl_at(self, t_s: float) -> float:
        """Control target (m, both fingers) at sim time ``t_s``."""
        if self._mode != "close":
            return self._ctrl_target
        return min(self._ctrl0 + CLOSE_RAMP_MPS * max(float(t_s) - self._t0, 0.0), self._ctrl_target)

    @property
    def ramp_end_s(self) -> float:
        """Sim time (s) at which the current ramp reaches its target (the command's start when not closing)."""
        if self._mode != "close":
            return self._t0
        return self._t0 + (self._ctrl_target - self._ctrl0) / CLOSE_RAMP_MPS

    def update(self, t_s: float) -> None:
        """Write the control targets for sim time ``t_s`` into ``data.ctrl`` (call before each mj_step)."""
        self.data.ctrl[self.actuator_ids] = self.ctrl_at(t_s)

    # --- state --------------------------------------------------------------------------------------------
    def _reset_settle(self) -> None:
        self._quiet_since = None
        self._moved = False

    def opening_m(self, data: mujoco.MjData | None = None) -> float:
        """Current distance between the pad inner faces (m)."""
        d = self.data if data is None else data
        q = d.qpos[self.qpos_adr]
        return float(MAX_OPENING_M - q[0] - q[1])

    def is_settled(self, data: mujoco.MjData | None = None) -> bool:
        """Whether both fingers have moved slower than SETTLE_SPEED_MPS for SETTLE_WINDOW_S (call every step).

        The window is tracked across calls on ``data.time``. While closing, it only counts once the fingers
        have moved since the close began (or the ramp has ended), so fingers at rest before the ramp
        reaches them do not read as a closed grasp.
        """
        d = self.data if data is None else data
        t = float(d.time)
        speed = float(np.max(np.abs(d.qvel[self.dof_adr])))
        if speed >= SETTLE_SPEED_MPS:
            self._quiet_since = None
            if t >= self._t0:
                self._moved = True
            return False
        if self._quiet_since is None:
            self._quiet_since = t
        quiet = t - self._quiet_since >= SETTLE_WINDOW_S - 1e-9
        if self._mode == "close":
            return quiet and (self._moved or t >= self.ramp_end_s)
        return quiet
