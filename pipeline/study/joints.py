"""``robot`` and ``[joints]``: a robot study's robot file and per-joint waypoints.

The shared inputs (``t_v``, ``t_s``) stay in ``[inputs]``; each joint's limits come from the
robot file (:mod:`pipeline.robots`) and its shapes are designed.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..robots import RobotError, load_robot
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
    for k in (*JOINT_KEYS, "label"):
        if k in origin:
            probs.append((origin[k], f"{k} is set per joint in [joints] in a robot study"))
    for k in RULE_ORDER:
        if k in origin:
            probs.append((origin[k], f"{k} is designed per joint in a robot study: remove it"))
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
        if x is None:
            probs.append((path, f"missing: a list of {robot.dof} positions ({robot.units})"))
        elif not isinstance(x, list) or len(x) != robot.dof:
            probs.append((path, f"expected a list of {robot.dof} positions (one per joint of "
                                f"{robot.name}), got {_tname(x)}"
                                + (f" of {len(x)}" if isinstance(x, list) else "")))
        else:
            vals = [_num(v) for v in x]
            bad = [i for i, v in enumerate(vals) if v is None or not math.isfinite(v)]
            if bad:
                probs.append((f"{path}[{bad[0]}]", f"expected a finite number, got "
                                                   f"{_tname(x[bad[0]])}"))
                continue
            probs.extend((path, m.removeprefix(f"{path}: "))  # the key is named once
                         for m in robot.check_positions(np.array(vals), path))
            joints[k] = vals
    if len(joints) < len(JOINT_KEYS):
        return None
    return {"robot": ref, "joints": _canon({**joints, "names": list(robot.joint_names)})}
