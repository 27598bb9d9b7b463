"""Task boundary states: start and goal configurations from the config.

The arm is given by joint angles or by an end-effector position, turned into
angles by two-link inverse kinematics of the *rigid* arm (flexible coordinates
are zero at rest). Angles follow the conventions of :mod:`madl.model.kinematics`:
theta_1 from the base heading, theta_2 from link 1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from madl.config.schema import ElbowBranch, TaskPointConfig
from madl.errors import ConfigError
from madl.model.model import Model

__all__ = ["TaskState", "two_link_ik", "point_state", "task_states"]


@dataclass(frozen=True)
class TaskState:
    """A rest configuration: q with v = 0.

    Attributes
    ----------
    q : (nq,)
    wheels_given
        Whether the wheel angles were specified (else 0 at the start, free at the goal).
    """

    q: np.ndarray
    wheels_given: bool

    def x(self, nv: int) -> np.ndarray:
        """State [q, 0] (nx,)."""
        return np.concatenate([self.q, np.zeros(nv)])


def two_link_ik(
    target: tuple[float, float],
    root: tuple[float, float],
    heading: float,
    lengths: tuple[float, float],
    elbow: ElbowBranch,
    field_path: str = "end_effector",
) -> tuple[float, float]:
    """Joint angles (theta_1 from ``heading``, theta_2 from link 1) placing the tip at ``target``.

    Parameters
    ----------
    target, root
        Tip target and joint-1 position in the world [m].
    heading
        Angle theta_1 is measured from [rad] (the base heading).
    lengths
        (L1, L2) [m].
    elbow
        POSITIVE gives theta_2 >= 0, NEGATIVE theta_2 <= 0.

    Raises
    ------
    ConfigError
        Target out of reach.
    """
    L1, L2 = lengths
    dx, dy = target[0] - root[0], target[1] - root[1]
    r2 = dx * dx + dy * dy
    c2 = (r2 - L1 * L1 - L2 * L2) / (2 * L1 * L2)
    if c2 > 1 + 1e-12 or c2 < -1 - 1e-12:
        reach = math.sqrt(r2)
        raise ConfigError(
            f"{field_path} = ({target[0]}, {target[1]}) m: out of reach, {reach:.4g} m from joint 1 "
            f"while the arm reaches between {abs(L1 - L2):.4g} and {L1 + L2:.4g} m"
        )
    c2 = min(1.0, max(-1.0, c2))
    t2 = math.acos(c2) * (1.0 if elbow is ElbowBranch.POSITIVE else -1.0)
    t1 = math.atan2(dy, dx) - math.atan2(L2 * math.sin(t2), L1 + L2 * math.cos(t2)) - heading
    t1 = math.atan2(math.sin(t1), math.cos(t1))
    return t1, t2


def point_state(model: Model, point: TaskPointConfig, which: str) -> TaskState:
    """Rest state of one task point (``which`` is 'start' or 'goal', for messages)."""
    lay = model.layout
    q = np.zeros(lay.nq)
    if not lay.fixed_base:
        pose = point.base
        q[0], q[1], q[2] = pose.x, pose.y, pose.heading
        if point.wheels is not None:
            q[lay.q_wheels] = point.wheels
        root, heading = (pose.x, pose.y), pose.heading
    else:
        root, heading = (0.0, 0.0), 0.0
    if point.joints is not None:
        q[lay.q_joints] = point.joints
    else:
        lengths = tuple(link.length for link in model.params.links)
        q[lay.q_joints] = two_link_ik(
            tuple(point.end_effector), root, heading, lengths, point.elbow, f"task.{which}.end_effector"
        )
    return TaskState(q=q, wheels_given=point.wheels is not None)


def task_states(model: Model) -> tuple[TaskState, TaskState, float]:
    """Start state, goal state and tf of the model's configured task."""
    cfg = model.config
    if cfg is None or cfg.task is None:
        raise ConfigError("task: this configuration has no [task] section (tf, start, goal)")
    return point_state(model, cfg.task.start, "start"), point_state(model, cfg.task.goal, "goal"), cfg.task.tf
