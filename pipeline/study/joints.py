"""``robot`` and ``[joints]``: a robot study's robot file and per-joint waypoints.

The shared inputs (``t_v``, ``t_s``) stay in ``[inputs]``; each joint's limits come from the
robot file (:mod:`pipeline.robot.robots`) and its shapes are designed.  Several via poses: their
times in ``[via_points]`` (``t_v = [1.2, 2.4]``, shared by the joints, axes allowed as in any
``[via_points]``) and one pose per via time in ``[joints]``::

    [via_points]
    t_v = [1.2, 2.4]
    [joints]
    q0 = [...]                       # one position per joint
    via = [[...], [...]]             # one pose per via time, one position per joint each
    final = [...]
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..robot.robots import RobotError, load_robot
from .ids import _canon
from .messages import _table, _tname
from .schema import JOINT_KEYS, LIMIT_KEYS, RULE_ORDER
from .values import _num


def _robot_spec(top, origin, design, probs, base_dir=None) -> dict | None:
    """``robot`` and ``[joints]``: the robot's name (or file) and per-joint waypoints as JSON.

    A robot file given by a relative path is found next to the study file and kept absolute
    (workers load it again)."""
    if "robot" not in top:
        if "joints" in top:
            probs.append(("joints", '[joints] needs robot = "<name>" (the joints\' limits)'))
        return None
    ref = top["robot"]
    if not isinstance(ref, str):
        probs.append(("robot", f"expected a robot name or file, got {_tname(ref)}"))
        return None
    if "design" not in top:
        probs.append(("design", "missing: a robot study designs every joint's trajectory "
                                "(add a [design] table)"))
    poses = _pose_count(top)
    for k in (*JOINT_KEYS, "label"):
        if k in origin or f"{k}_0" in origin:
            probs.append((origin.get(k) or origin[f"{k}_0"],
                          f"{k} is set per joint in [joints] in a robot study"))
    for k in RULE_ORDER:
        if k in origin or f"{k}_0" in origin:
            probs.append((origin.get(k) or origin[f"{k}_0"],
                          f"{k} is designed per joint in a robot study: remove it"))
    for k in LIMIT_KEYS:
        if design and k in design:
            probs.append((f"design.{k}", "a robot study takes each joint's limits from the "
                                         "robot file"))
    if base_dir is not None and (ref.endswith(".toml") or "/" in ref) and \
            not Path(ref).is_absolute():
        ref = str((base_dir / ref).resolve())
    try:
        robot = load_robot(ref)
    except RobotError as err:
        probs.append(("robot", str(err)))
        return None
    t = _table(top.get("joints", {}), "joints", JOINT_KEYS, probs)
    if t is None:
        return None
    joints = {}
    for k in JOINT_KEYS:
        path = f"joints.{k}"
        x = t.get(k)
        if k == "via" and (poses or _nested(x)):
            vals = _via_poses(x, poses, robot, path, probs)
        else:
            vals = _pose(x, robot, path, probs)
        if vals is not None:
            joints[k] = vals
    if len(joints) < len(JOINT_KEYS):
        return None
    return {"robot": ref, "joints": _canon({**joints, "names": list(robot.joint_names)})}


def _pose_count(top) -> int:
    """``k`` of a robot study's ``[via_points] t_v`` (0 without one); ``[via_points]`` there holds
    only the via times (the poses are in ``[joints]``, the shapes designed)."""
    vias = top.get("via_points")
    if not isinstance(vias, dict):
        return 0
    t_v = vias.get("t_v")
    return len(t_v) if isinstance(t_v, list) else 0


def _nested(x) -> bool:
    return isinstance(x, list) and any(isinstance(v, list) for v in x)


def _pose(x, robot, path, probs) -> list | None:
    """One position per joint, finite and inside the robot's range (None with the problem)."""
    if x is None:
        probs.append((path, f"missing: a list of {robot.dof} positions ({robot.units})"))
        return None
    if not isinstance(x, list) or len(x) != robot.dof:
        probs.append((path, f"expected a list of {robot.dof} positions (one per joint of "
                            f"{robot.name}), got {_tname(x)}"
                            + (f" of {len(x)}" if isinstance(x, list) else "")))
        return None
    vals = [_num(v) for v in x]
    bad = [i for i, v in enumerate(vals) if v is None or not math.isfinite(v)]
    if bad:
        probs.append((f"{path}[{bad[0]}]", f"expected a finite number, got {_tname(x[bad[0]])}"))
        return None
    probs.extend((path, m.removeprefix(f"{path}: "))  # the key is named once
                 for m in robot.check_positions(np.array(vals), path))
    return vals


def _via_poses(x, k, robot, path, probs) -> list | None:
    """``[joints] via`` of ``k`` via poses: a list of ``k`` poses (:func:`_pose` each)."""
    if not k:
        probs.append((path, "several via poses need their times: give [via_points] t_v = [...] "
                            "(one time per pose)"))
        return None
    if not isinstance(x, list) or len(x) != k or not all(isinstance(v, list) for v in x):
        got = (f"a list of {len(x)}" + (" numbers" if not _nested(x) else "")
               if isinstance(x, list) else _tname(x))
        probs.append((path, f"expected {k} poses (one per via time of via_points.t_v), each a "
                            f"list of {robot.dof} positions, got {got}"))
        return None
    vals = [_pose(v, robot, f"{path}[{i}]", probs) for i, v in enumerate(x)]
    return None if any(v is None for v in vals) else vals
