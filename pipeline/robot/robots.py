"""Robot definitions: per-joint position, velocity, acceleration and jerk limits from TOML files.

A robot file holds ``name``, ``description``, ``source`` (where the numbers come from), ``units``
(of positions, e.g. ``"rad"``; velocities are units/s, ...) and a ``[joints]`` table of
equal-length arrays ``names``, ``q_min``, ``q_max``, ``v_max``, ``a_max``, ``j_max``.
Optionally, for the joint torques (:mod:`pipeline.robot.dynamics`): ``urdf`` (the arm's dynamic model,
``"<distribution>:<path in it>"`` or a file path, a relative one from the robot file's directory;
it must exist, be a URDF Pinocchio reads and hold every joint of ``names``, checked at load)
with ``[joints]`` arrays ``tau_max`` (N m) and ``tau_rate_max`` (N m/s), all three or none; with
them, optionally, a ``[control]`` table of arrays ``kp`` (1/s^2) and ``kd`` (1/s), one per joint,
the gains of the tracking simulation's computed-torque controller (:mod:`pipeline.robot.simulation`).

The shipped robots are package data (``pipeline/robot/robot_files/<name>.toml``, read through
:mod:`importlib.resources`), so a name works from an installed wheel as from a checkout; a user's
own robot file is given by its path. Errors are :class:`RobotError` with one-line messages naming
the file and the key.
"""

from __future__ import annotations

import math
import os
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from ..errors import RobotError
from .dynamics import arm_model, urdf_beside

__all__ = ["ROBOTS_DIR", "Robot", "RobotError", "available_robots", "load_robot"]

ROBOTS_DIR = resources.files(__package__) / "robot_files"
"""Where :func:`load_robot` looks up robots by name: the package's data (a directory of an
installed or checked-out package; an :class:`importlib.resources.abc.Traversable` in general)."""

_TEXT_KEYS = ("name", "description", "source", "units")
_LIMIT_KEYS = ("q_min", "q_max", "v_max", "a_max", "j_max")
_TORQUE_KEYS = ("tau_max", "tau_rate_max")
_POSITIVE = ("v_max", "a_max", "j_max", *_TORQUE_KEYS)
_GAIN_KEYS = ("kp", "kd")


@dataclass(frozen=True, eq=False)
class Robot:
    """A robot's joints and their limits (arrays of shape (dof,), positions in ``units``).

    Attributes
    ----------
    name, description, source, units : str
    joint_names : tuple of str
    q_min, q_max : numpy.ndarray
        Position range, ``q_min < q_max``.
    v_max, a_max, j_max : numpy.ndarray
        Positive velocity, acceleration and jerk limits (units/s, units/s^2, units/s^3).
    urdf : str or None
        The arm's dynamic model (:func:`pipeline.robot.dynamics.resolve_urdf`; a relative file path
        made the robot file's directory's); None: no dynamics.
    tau_max, tau_rate_max : numpy.ndarray or None
        Positive torque (N m) and torque-rate (N m/s) limits, with ``urdf``.
    kp, kd : numpy.ndarray or None
        Positive gains of the computed-torque controller (1/s^2, 1/s; ``[control]``), with
        ``urdf``; None: no tracking simulation.
    """

    name: str
    description: str
    source: str
    units: str
    joint_names: tuple
    q_min: np.ndarray
    q_max: np.ndarray
    v_max: np.ndarray
    a_max: np.ndarray
    j_max: np.ndarray
    urdf: str | None = None
    tau_max: np.ndarray | None = None
    tau_rate_max: np.ndarray | None = None
    kp: np.ndarray | None = None
    kd: np.ndarray | None = None

    @property
    def has_control(self) -> bool:
        """The file gives the tracking controller's gains (and so a dynamic model)."""
        return self.kp is not None

    @property
    def has_dynamics(self) -> bool:
        """The file gives a dynamic model and torque limits."""
        return self.urdf is not None

    @property
    def dof(self) -> int:
        """Number of joints."""
        return len(self.joint_names)

    def check_positions(self, q, what: str = "q") -> list[str]:
        """One-line problems for joint positions outside ``[q_min, q_max]``.

        Parameters
        ----------
        q : array_like, shape (dof,) or (dof, m)
            Joint positions (a column per sample).
        what : str
            What ``q`` is, for the messages (e.g. ``"via point"``).

        Returns
        -------
        list of str
            Empty if every position is inside its range; one message per joint that leaves it
            (its most extreme value).
        """
        q = np.asarray(q, dtype=float)
        if q.shape[:1] != (self.dof,):
            return [f"{what}: expected {self.dof} joint positions (got shape {q.shape})"]
        q = q.reshape(self.dof, -1)
        problems = []
        for j, name in enumerate(self.joint_names):
            lo, hi = self.q_min[j], self.q_max[j]
            row = q[j]
            bad = row[~((row >= lo) & (row <= hi))]
            if bad.size:
                worst = bad[np.argmax(np.where(np.isnan(bad), np.inf, np.maximum(lo - bad, bad - hi)))]
                problems.append(f"{what}: joint {name} = {worst:g} {self.units} is outside "
                                f"[{lo:g}, {hi:g}] ({self.name})")
        return problems


def available_robots() -> list[str]:
    """Names of the robots in :data:`ROBOTS_DIR`, sorted (none if a broken install lost it)."""
    if not ROBOTS_DIR.is_dir():
        return []
    return sorted(p.name.removesuffix(".toml") for p in ROBOTS_DIR.iterdir()
                  if p.name.endswith(".toml") and p.is_file())


def load_robot(name_or_path) -> Robot:
    """Load a shipped robot by name (:data:`ROBOTS_DIR`) or from a path to a ``.toml`` file.

    Parameters
    ----------
    name_or_path : str or os.PathLike
        A bare name (no ``/`` and no ``.toml``) or a file path.

    Returns
    -------
    Robot

    Raises
    ------
    RobotError
        Unknown name (the message lists the available ones), unreadable TOML, a missing or
        wrong-typed key, arrays of unequal length, non-finite numbers, non-positive limits,
        ``q_min >= q_max``; a ``urdf`` that is missing, not a URDF Pinocchio can read, or without
        every joint of ``[joints] names`` (checked here, so a study with such a robot fails at
        load, before any solving).
    """
    text = str(name_or_path)
    if isinstance(name_or_path, os.PathLike) or text.endswith(".toml") or "/" in text or "\\" in text:
        path = Path(name_or_path)
        if not path.is_file():
            raise RobotError(f"{path}: no such robot file")
    else:
        path = ROBOTS_DIR / f"{text}.toml"
        if not path.is_file():
            raise RobotError(f"unknown robot {text!r}: available: "
                             f"{', '.join(available_robots()) or '(none)'} (in {ROBOTS_DIR})")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as e:
        raise RobotError(f"{path}: not a readable TOML file: {' '.join(str(e).split())}") from None
    robot = _parse(data, path)
    if robot.has_dynamics:
        try:
            arm_model(robot.urdf, robot.joint_names)  # cached: the solves reuse it
        except RobotError as e:
            raise RobotError(f"{path}: {e}") from None
    return robot


def _parse(data: dict, path) -> Robot:
    def fail(key, msg):
        raise RobotError(f"{path}: {key}: {msg}")

    allowed = set(_TEXT_KEYS) | {"joints", "urdf", "control"}
    for key in data:
        if key not in allowed:
            fail(key, f"unknown key (allowed: {', '.join(sorted(allowed))})")
    text = {}
    for key in _TEXT_KEYS:
        if not isinstance(data.get(key), str) or not data[key].strip():
            fail(key, "must be a non-empty string")
        text[key] = data[key]
    urdf = data.get("urdf")
    if urdf is not None and (not isinstance(urdf, str) or not urdf.strip()):
        fail("urdf", f"{urdf!r}: must be a non-empty string ('<distribution>:<path in it>' or a "
             f"file path)")
    joints = data.get("joints")
    if not isinstance(joints, dict):
        fail("joints", f"must be a table with arrays {', '.join(('names',) + _LIMIT_KEYS)}")
    allowed = {"names", *_LIMIT_KEYS, *_TORQUE_KEYS}
    for key in joints:
        if key not in allowed:
            fail(f"joints.{key}", f"unknown key (allowed: "
                 f"{', '.join(['names', *_LIMIT_KEYS, *_TORQUE_KEYS])})")
    given = [k for k in _TORQUE_KEYS if k in joints]
    if (urdf is None) != (not given) or given and len(given) != len(_TORQUE_KEYS):
        key = "urdf" if urdf is None else f"joints.{next(k for k in _TORQUE_KEYS if k not in given)}"
        fail(key, "missing: urdf, joints.tau_max and joints.tau_rate_max go together (all or none)")
    names = joints.get("names")
    if not isinstance(names, list) or not names or not all(isinstance(n, str) and n for n in names):
        fail("joints.names", "must be a non-empty array of non-empty strings")
    if len(set(names)) != len(names):
        fail("joints.names", "joint names must be distinct")
    dof = len(names)

    def numbers(table, key, positive):
        values = (joints if table == "joints" else control).get(key)
        if not isinstance(values, list):
            fail(f"{table}.{key}", f"must be an array of {dof} numbers (one per joint)")
        if len(values) != dof:
            fail(f"{table}.{key}", f"has {len(values)} values, joints.names has {dof}: "
                 f"need one per joint")
        for j, x in enumerate(values):
            if isinstance(x, bool) or not isinstance(x, int | float) or not math.isfinite(x):
                fail(f"{table}.{key}[{j}]", f"{x!r} is not a finite number")
            if positive and not x > 0:
                fail(f"{table}.{key}[{j}]", f"{x!r} for joint {names[j]}: must be > 0")
        return np.asarray(values, dtype=float)

    arrays = {key: numbers("joints", key, key in _POSITIVE) for key in (*_LIMIT_KEYS, *given)}
    control = data.get("control")
    if control is not None:
        if not isinstance(control, dict):
            fail("control", f"must be a table with arrays {', '.join(_GAIN_KEYS)}")
        for key in control:
            if key not in _GAIN_KEYS:
                fail(f"control.{key}", f"unknown key (allowed: {', '.join(_GAIN_KEYS)})")
        if urdf is None:
            fail("control", "needs urdf, joints.tau_max and joints.tau_rate_max (the tracking "
                 "simulation runs on the dynamic model)")
        for key in _GAIN_KEYS:
            if key not in control:
                fail(f"control.{key}", "missing: control.kp and control.kd go together")
            arrays[key] = numbers("control", key, True)
    for j in range(dof):
        if not arrays["q_min"][j] < arrays["q_max"][j]:
            fail(f"joints.q_min[{j}]", f"{arrays['q_min'][j]:g} for joint {names[j]}: must be < "
                 f"joints.q_max[{j}] = {arrays['q_max'][j]:g}")
    for a in arrays.values():
        a.setflags(write=False)
    if urdf is not None:
        urdf = urdf_beside(urdf, Path(str(path)).parent)
    return Robot(text["name"], text["description"], text["source"], text["units"], tuple(names),
                 urdf=urdf, **arrays)
