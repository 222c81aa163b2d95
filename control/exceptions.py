"""Exceptions raised by :mod:`control`. Each message says what went wrong and what to do about it."""

from __future__ import annotations


class ControlError(Exception):
    """Base class of every error raised by :mod:`control`."""


class IKFailedError(ControlError):
    """An IK result was required to be a solution but is not (see :meth:`control.ik.IKResult.require`)."""

    def __init__(self, *, reason: str | None, position_error_m: float, orientation_error_rad: float) -> None:
        hints = {
            "out_of_reach": "move the target closer to the arm base or re-mount the arm",
            "joint_limits": "start from another configuration (e.g. robots.HOME_Q_RAD) or pick another yaw",
            "not_converged": "raise max_iters, loosen the tolerances or warm-start closer to the target",
        }
        hint = hints.get(reason or "", "check the target pose and the warm start")
        super().__init__(
            f"top-down IK failed ({reason}): residual {position_error_m * 1e3:.2f} mm, "
            f"{orientation_error_rad * 180 / 3.141592653589793:.2f} deg; {hint}."
        )
        self.reason = reason


class TrajectoryPlanningError(ControlError):
    """ruckig could not plan a joint segment; ``result_code`` is ruckig's ``Result`` value (or None).

    Common causes: a target velocity above the velocity limit, a target state that cannot be reached
    within the acceleration/jerk limits, or NaN in the input.
    """

    def __init__(self, message: str, *, result_code: int | None = None) -> None:
        code = "" if result_code is None else f" [ruckig result code {result_code}]"
        super().__init__(f"{message}{code}")
        self.result_code = result_code


class TrajectoryDiscontinuityError(ControlError):
    """A segment appended to a :class:`control.trajectory.JointTrajectory` does not start where the chain ends."""


class InterceptNotConvergedError(ControlError):
    """The fixed-point intercept of a moving target did not settle on an arrival time."""


class PickPlanningError(ControlError):
    """A pick could not be planned; ``reason`` says which kind of failure, the message where and why.

    Reasons: ``"unreachable"`` (a pose of the pick, i.e. the pregrasp, grasp, lift or drop, is out of the
    arm's reach, against a joint limit or needs a joint faster than its limit: pick earlier, i.e. further
    upstream, or choose another drop point), ``"intercept"`` (the object moves too fast for the arm to
    catch it), ``"trajectory"`` (ruckig could not plan a segment, or a swing would sag towards the belt),
    ``"stale_plan"`` (the plan was made from another arm state than the executor's: re-plan with
    ``now_s=data.time`` just before starting it).
    """

    def __init__(self, message: str, *, reason: str, stage: str | None = None) -> None:
        super().__init__(f"pick planning failed ({reason}{'' if stage is None else ', ' + stage}): {message}")
        self.reason = reason
        #: The part of the pick that failed: "pregrasp", "grasp", "lift", "drop", "transport", ... or None.
        self.stage = stage
