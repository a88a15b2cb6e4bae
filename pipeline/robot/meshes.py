"""The arm's collision meshes and their world poses along a trajectory, by Pinocchio's geometry
model of the robot file's URDF (``buildGeomFromUrdf``, reduced with the arm's joints), for
drawing the arm with its meshes (a recording's 3D view, :mod:`pipeline.recording.arm`).

The collision meshes, not the visual ones: example-robot-data's Panda ships both, 116 KB of STL
for its nine collision meshes against 10.5 MB of COLLADA (which Rerun's ``Asset3D`` does not
read) for the visual ones, and a recording holds them once per trajectory. ``package://<package>/...`` paths
are found in the URDF's own ancestor directories (a ROS-style tree, as an installed
distribution's ``share/<package>/...``), then ``ROS_PACKAGE_PATH``. A URDF without collision
meshes, or one whose mesh cannot be found or is in a format Rerun cannot draw, has no meshes
(``None``): the arm is then drawn as lines alone. Primitive collision shapes (the Panda's finger
boxes) are left out.

Why not Rerun's own URDF loader (``rr.log_file_from_path``, ``rerun.urdf``): it logs the visual
and the collision meshes both (7.1 MB a copy of the Panda, five copies a motion), untinted,
under an entity prefix escaped into one path segment, and needs ``ROS_PACKAGE_PATH`` to find
them; here the poses are Pinocchio's, the model every torque and tracking error of the study
comes from.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .dynamics import _captured_stderr, arm_model, resolve_urdf

__all__ = ["ArmMeshes", "MESH_TYPES", "arm_meshes", "mesh_poses"]

#: Mesh files a recording can draw (Rerun's ``Asset3D``), by suffix: their media types.
MESH_TYPES = {".stl": "model/stl", ".obj": "model/obj", ".glb": "model/gltf-binary"}


@dataclass(frozen=True, eq=False)
class ArmMeshes:
    """The arm's collision meshes: ``names`` (the geometry objects'), each mesh file's
    ``contents`` (bytes) and ``media_types``, its ``scales`` (G, 3), and the Pinocchio arm and
    reduced geometry model that place them."""

    names: tuple
    contents: tuple
    media_types: tuple
    scales: np.ndarray
    arm: object
    geometry: object
    geometry_data: object


def _package_dirs(urdf: Path) -> list[str]:
    """Where ``package://`` paths are looked for: the URDF's ancestor directories."""
    return [str(p) for p in urdf.resolve().parents]


@functools.lru_cache(maxsize=8)
def arm_meshes(urdf: str, joint_names: tuple) -> ArmMeshes | None:
    """The collision meshes of the robot file's URDF on :func:`pipeline.robot.dynamics.arm_model`'s
    arm (cached per process); ``None`` when the URDF has no collision mesh, or one cannot be
    found or is not one of :data:`MESH_TYPES` (never an error: the arm is then drawn as lines).

    ``urdf`` is a robot file's spec, checked already (:func:`pipeline.robot.robots.load_robot`
    builds the arm when it reads the file)."""
    import pinocchio as pin  # lazy: a heavy library, not for `--help`

    arm = arm_model(urdf, joint_names)
    path = resolve_urdf(urdf)
    with _captured_stderr():  # a missing mesh is our None, not lines from the C++ parser
        try:
            full = pin.buildModelFromUrdf(str(path))
            geometry = pin.buildGeomFromUrdf(full, str(path), pin.GeometryType.COLLISION,
                                             package_dirs=_package_dirs(path))
        except (RuntimeError, ValueError):  # "Mesh package://... could not be found."
            return None
    lock = [full.getJointId(n) for n in full.names[1:] if n not in joint_names]
    if lock:  # the arm's own reduction, the geometry carried onto the kept joints
        _, (geometry,) = pin.buildReducedModel(full, [geometry], lock, pin.neutral(full))
    meshes = [g for g in geometry.geometryObjects if Path(g.meshPath).suffix]  # not primitives
    if not meshes or any(Path(g.meshPath).suffix.lower() not in MESH_TYPES
                         or not Path(g.meshPath).is_file() for g in meshes):
        return None
    keep = pin.GeometryModel()
    for g in meshes:
        keep.addGeometryObject(g)
    return ArmMeshes(names=tuple(g.name for g in meshes),
                     contents=tuple(Path(g.meshPath).read_bytes() for g in meshes),
                     media_types=tuple(MESH_TYPES[Path(g.meshPath).suffix.lower()] for g in meshes),
                     scales=np.array([g.meshScale for g in meshes], float).reshape(-1, 3),
                     arm=arm, geometry=keep, geometry_data=keep.createData())


def mesh_poses(meshes: ArmMeshes, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each mesh's pose in the world frame at each column of the joint positions ``Q``
    (dof, m): translations ``(m, G, 3)`` in metres and rotations as unit quaternions
    ``(m, G, 4)`` ``(x, y, z, w)`` (Pinocchio's ``oMg``: the parent joint's ``oMi`` times the
    geometry's placement)."""
    import pinocchio as pin  # lazy: a heavy library, not for `--help`

    model, data = meshes.arm.model, meshes.arm.data
    geometry, gdata = meshes.geometry, meshes.geometry_data
    Q = np.asarray(Q, float)
    xyzquat = np.zeros((Q.shape[1], len(meshes.names), 7))
    for k in range(Q.shape[1]):
        pin.updateGeometryPlacements(model, data, geometry, gdata, Q[:, k])
        for g in range(len(meshes.names)):
            xyzquat[k, g] = pin.SE3ToXYZQUAT(gdata.oMg[g])
    return xyzquat[..., :3], xyzquat[..., 3:]
