"""A robot motion's arm in 3D: each trajectory's arm as a chain of lines on timeline ``time``,
with the robot's collision meshes moving along where its URDF has them, its end-effector path as
a 3D line and the via poses as markers.

The lines are the chain of :func:`pipeline.robot.kinematics.link_points` (the base, each joint's
origin, the end effector; metres), one arm per trajectory of the motion, each in its method's
colour, all in one 3D view: a trajectory is shown or hidden by its entity (the view's entity
tree), and they move together on the time panel.  The meshes
(:func:`pipeline.robot.meshes.arm_meshes`, the collision meshes, e.g. the Panda's STL) are
logged once per trajectory, tinted in its method's colour and translucent so that the arms
overlapping stay readable and the lines (the colour key) show through; each mesh is placed per
sample by its world pose (Pinocchio's forward kinematics) as a ``Transform3D`` column
(translation and quaternion, float32) on ``time``.  A mesh is logged at its trajectory's first
sample on ``time``, not static: a static mesh is drawn unplaced, every link heaped at the
origin, on any other timeline and while the viewer loads (the web viewer showed that heap for
tens of seconds, and the arm tab's screenshot test passed on it); on ``time`` it comes with the
temporal data, as the lines do.  A robot file whose URDF has no meshes (or
one that cannot be found) gets the lines alone.  Entities (``<motion>`` the motion's first joint
case)::

    /arm/<motion>/<method>/links           LineStrips3D on timeline "time": one strip a sample
    /arm/<motion>/<method>/meshes/<mesh>   Asset3D at the first sample, Transform3D on "time"
    /arm/<motion>/<method>/end_effector    static LineStrips3D: the end effector's path
    /arm/<motion>/via                      static Points3D: the end effector at the via poses
"""

from __future__ import annotations

import numpy as np
import rerun as rr

from .entities import legend_method, method_color, path_part

__all__ = ["ARM", "arm_entity", "checked_arm", "send_arm"]

ARM = "arm"
"""The top-level entity of the arms (the 3D view's origin)."""

#: Line radius of the arm's links and of the end-effector path, and the via markers' (metres).
_LINK_RADIUS, _PATH_RADIUS, _VIA_RADIUS = 0.012, 0.006, 0.02
#: The via markers' colour: black, as the waypoints in the profiles.
_VIA_COLOR = (0, 0, 0)
#: The meshes' opacity: translucent, so that overlapping arms and the lines inside stay visible.
_MESH_ALPHA = 0.35


def arm_entity(motion: str, *parts: str) -> str:
    """``/arm/<motion>/<part>/...`` (each part escaped)."""
    return "/".join([f"/{ARM}", path_part(motion, "case_id"), *(path_part(p, "method") for p in parts)])


def checked_arm(case_id: str, arm: dict) -> dict:
    """``arm`` as float64 arrays, checked: ``{"links": {method: (t (m,), P (m, n, 3))},
    "via": (k, 3)}`` and, optionally, ``"meshes"``: ``[(name, contents (bytes), media type,
    scale (3,))]`` (G of them) with ``"poses"``: ``{method: (translation (m, G, 3), quaternion
    (m, G, 4) x, y, z, w)}`` at the times of that method's links; every value finite;
    ``ValueError`` naming the case and what is wrong."""
    if not isinstance(arm, dict) or not isinstance(arm.get("links"), dict):
        raise ValueError(f"case {case_id!r}: arm must be a dict with 'links' {{method: (t, P)}}")
    links = {}
    for method, (t, P) in arm["links"].items():
        path_part(method, "method")
        t, P = np.asarray(t, np.float64), np.asarray(P, np.float64)
        if t.ndim != 1 or P.shape[:1] != t.shape or P.ndim != 3 or P.shape[2] != 3:
            raise ValueError(f"case {case_id!r}, arm {method!r}: t must have shape (m,) and the "
                             f"points (m, n, 3), got {t.shape} and {P.shape}")
        if not (np.isfinite(t).all() and np.isfinite(P).all()):
            raise ValueError(f"case {case_id!r}, arm {method!r}: times and points must be finite")
        links[method] = (t, P)
    via = np.asarray(arm.get("via", np.zeros((0, 3))), np.float64).reshape(-1, 3)
    if not np.isfinite(via).all():
        raise ValueError(f"case {case_id!r}, arm via: the via points must be finite")
    out = {"links": links, "via": via}
    if arm.get("meshes"):
        out["meshes"], out["poses"] = _checked_meshes(case_id, arm, links)
    return out


def _checked_meshes(case_id: str, arm: dict, links: dict) -> tuple[list, dict]:
    """``arm``'s meshes and their poses, checked (:func:`checked_arm`)."""
    meshes = []
    for name, contents, media_type, scale in arm["meshes"]:
        path_part(name, "mesh")
        scale = np.asarray(scale, np.float64)
        if not isinstance(contents, bytes) or not contents or not isinstance(media_type, str):
            raise ValueError(f"case {case_id!r}, arm mesh {name!r}: contents must be bytes and "
                             f"the media type a string")
        if scale.shape != (3,) or not np.isfinite(scale).all():
            raise ValueError(f"case {case_id!r}, arm mesh {name!r}: scale must be 3 finite "
                             f"numbers, got {scale}")
        meshes.append((name, contents, media_type, scale))
    poses = {}
    for method, (translation, quaternion) in arm.get("poses", {}).items():
        if method not in links:
            raise ValueError(f"case {case_id!r}, arm {method!r}: mesh poses without links")
        m = links[method][0].size
        translation, quaternion = np.asarray(translation, np.float64), np.asarray(quaternion, np.float64)
        if translation.shape != (m, len(meshes), 3) or quaternion.shape != (m, len(meshes), 4):
            raise ValueError(f"case {case_id!r}, arm {method!r}: mesh poses must have shapes "
                             f"{(m, len(meshes), 3)} and {(m, len(meshes), 4)}, got "
                             f"{translation.shape} and {quaternion.shape}")
        if not (np.isfinite(translation).all() and np.isfinite(quaternion).all()):
            raise ValueError(f"case {case_id!r}, arm {method!r}: mesh poses must be finite")
        poses[method] = (translation, quaternion)
    return meshes, poses


def _send_meshes(rec: rr.RecordingStream, case_id: str, method: str, t: np.ndarray,
                 meshes: list, poses: tuple) -> None:
    """One trajectory's meshes: once each, tinted in its method's colour, placed on ``time``."""
    rgba = (*(c / 255 for c in method_color(method)), _MESH_ALPHA)
    translation, quaternion = poses
    for g, (name, contents, media_type, scale) in enumerate(meshes):
        entity = arm_entity(case_id, method, "meshes", name)
        rr.send_columns(entity, indexes=[rr.TimeColumn("time", duration=t[:1])],
                        columns=rr.Asset3D.columns(blob=[contents], media_type=[media_type],
                                                   albedo_factor=[rgba]), recording=rec, strict=True)
        scales = None if np.all(scale == 1) else np.broadcast_to(scale, (t.size, 3)).astype(np.float32)
        rr.send_columns(entity, indexes=[rr.TimeColumn("time", duration=t)],
                        columns=rr.Transform3D.columns(translation=translation[:, g].astype(np.float32),
                                                       quaternion=quaternion[:, g].astype(np.float32),
                                                       scale=scales),
                        recording=rec, strict=True)


def send_arm(rec: rr.RecordingStream, case_id: str, arm: dict) -> None:
    """Log a motion's arms (:func:`checked_arm`'s ``arm``) to ``rec``."""
    for method, (t, P) in arm["links"].items():
        # named as in the torques tab: every arm is a motion's ("toppra (multi-joint)")
        color, name = method_color(method), legend_method(method, case_id, signal=True)
        if method in arm.get("poses", {}):
            _send_meshes(rec, case_id, method, t, arm["meshes"], arm["poses"][method])
        entity = arm_entity(case_id, method, "links")
        rec.log(entity, rr.LineStrips3D.from_fields(colors=[color], radii=[_LINK_RADIUS],
                                                    labels=[name], show_labels=False),
                static=True, strict=True)
        rr.send_columns(entity, indexes=[rr.TimeColumn("time", duration=t)],
                        columns=rr.LineStrips3D.columns(strips=list(P.astype(np.float32)))
                        .partition(np.ones(t.size, np.int64)), recording=rec, strict=True)
        rec.log(arm_entity(case_id, method, "end_effector"),
                rr.LineStrips3D([P[:, -1].astype(np.float32)], colors=[color],
                                radii=[_PATH_RADIUS], labels=[f"{name} end effector"],
                                show_labels=False), static=True, strict=True)
    if arm["via"].size:
        rec.log(arm_entity(case_id, "via"), rr.Points3D(arm["via"].astype(np.float32),
                                                        colors=[_VIA_COLOR], radii=[_VIA_RADIUS]),
                static=True, strict=True)
