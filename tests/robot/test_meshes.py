"""The arm's collision meshes (pipeline.robot.meshes): the Panda's STL files and their world poses
against Pinocchio's forward kinematics of the full (unreduced) model, a user's URDF with a
relative, scaled mesh, and every URDF without usable meshes giving None, silently (real
Pinocchio, real files)."""

import shutil
import struct

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pipeline.robot.dynamics import resolve_urdf
from pipeline.robot.meshes import arm_meshes, mesh_poses
from pipeline.robot.robots import load_robot
from tests.robot.test_robots import ARM_URDF

PANDA = load_robot("panda")
PANDA_MESHES = resolve_urdf(PANDA.urdf).parents[1] / "meshes" / "collision"


def rotation(quaternion: np.ndarray) -> np.ndarray:
    """The rotation matrices (..., 3, 3) of unit quaternions (..., 4) ``(x, y, z, w)``."""
    x, y, z, w = np.moveaxis(quaternion, -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1)], -2)


def full_model_poses(urdf, names, Q):
    """Each named collision geometry's world pose at the columns of ``Q`` (the arm's joints; the
    others, the Panda's fingers, at neutral) by the full model: ``oMi[parent] * placement``."""
    path = str(resolve_urdf(urdf))
    model = pin.buildModelFromUrdf(path)
    geometry = pin.buildGeomFromUrdf(model, path, pin.GeometryType.COLLISION,
                                     package_dirs=[str(p) for p in resolve_urdf(urdf).parents])
    data = model.createData()
    objects = {g.name: g for g in geometry.geometryObjects}
    T = np.zeros((Q.shape[1], len(names), 3))
    R = np.zeros((Q.shape[1], len(names), 3, 3))
    for k in range(Q.shape[1]):
        q = pin.neutral(model)
        q[:Q.shape[0]] = Q[:, k]
        pin.forwardKinematics(model, data, q)
        for g, name in enumerate(names):
            M = data.oMi[objects[name].parentJoint] * objects[name].placement
            T[k, g], R[k, g] = M.translation, M.rotation
    return T, R


def test_the_pandas_collision_meshes_are_its_nine_binary_stl_files():
    meshes = arm_meshes(PANDA.urdf, PANDA.joint_names)
    links = [f"panda_link{i}" for i in range(8)] + ["panda_hand"]
    assert meshes.names == tuple(f"{link}_0" for link in links)  # the finger boxes left out
    assert meshes.media_types == ("model/stl",) * 9 and meshes.scales.tolist() == [[1.0] * 3] * 9
    for link, contents in zip(links, meshes.contents, strict=True):
        assert contents == (PANDA_MESHES / f"{link.removeprefix('panda_')}.stl").read_bytes()
        (n,) = struct.unpack_from("<I", contents, 80)  # binary STL: header, count, 50 B a facet
        assert n > 0 and len(contents) == 84 + 50 * n
    assert sum(map(len, meshes.contents)) < 130_000  # the collision meshes, not 11 MB of visual


@settings(max_examples=10, deadline=None)
@given(st.lists(st.floats(0.0, 1.0), min_size=7 * 3, max_size=7 * 3))
def test_each_meshs_pose_is_its_parent_joints_placement_times_its_own(u):
    """Against the full model, fingers included (the reduction carries the hand's and the
    geometry's placements onto joint 7): at random positions within the joint limits."""
    lo, hi = PANDA.q_min[:, None], PANDA.q_max[:, None]
    Q = lo + (hi - lo) * np.reshape(u, (7, 3))
    meshes = arm_meshes(PANDA.urdf, PANDA.joint_names)
    translation, quaternion = mesh_poses(meshes, Q)
    T, R = full_model_poses(PANDA.urdf, meshes.names, Q)
    assert translation.shape == (3, 9, 3) and quaternion.shape == (3, 9, 4)
    np.testing.assert_allclose(np.linalg.norm(quaternion, axis=-1), 1.0, atol=1e-14)
    np.testing.assert_allclose(translation, T, atol=1e-13)
    np.testing.assert_allclose(rotation(quaternion), R, atol=1e-13)


def _urdf(collision: str) -> str:
    """The two-link arm (joints j1, j2) with ``collision`` on its first link."""
    return ARM_URDF.replace('<link name="l1">', f'<link name="l1">{collision}')


def test_a_users_urdf_with_a_relative_scaled_mesh_gets_it(tmp_path):
    (tmp_path / "meshes").mkdir()
    shutil.copy(PANDA_MESHES / "link1.stl", tmp_path / "meshes" / "part.stl")
    (tmp_path / "arm.urdf").write_text(_urdf(
        '<collision><origin xyz="0 0.1 0.2" rpy="0.3 0 0"/><geometry>'
        '<mesh filename="meshes/part.stl" scale="0.5 0.5 0.5"/></geometry></collision>'))
    meshes = arm_meshes(str(tmp_path / "arm.urdf"), ("j1", "j2"))
    assert meshes.names == ("l1_0",) and meshes.scales.tolist() == [[0.5] * 3]
    assert meshes.contents == ((tmp_path / "meshes" / "part.stl").read_bytes(),)
    Q = np.array([[0.0, 0.7], [0.0, -0.4]])
    translation, quaternion = mesh_poses(meshes, Q)
    T, R = full_model_poses(str(tmp_path / "arm.urdf"), meshes.names, Q)
    np.testing.assert_allclose(translation[0, 0], [0.0, 0.1, 0.5], atol=1e-15)  # 0.3 up to l1
    np.testing.assert_allclose(translation, T, atol=1e-15)
    np.testing.assert_allclose(rotation(quaternion), R, atol=1e-15)


@pytest.mark.parametrize("collision", [
    "",  # no <collision> at all
    '<collision><geometry><box size="0.1 0.1 0.1"/></geometry></collision>',  # primitives only
    '<collision><geometry><mesh filename="package://nowhere/part.stl"/></geometry></collision>',
    '<collision><geometry><mesh filename="missing.stl"/></geometry></collision>',
    '<collision><geometry><mesh filename="part.dae"/></geometry></collision>',  # not drawable
])
def test_a_urdf_without_usable_collision_meshes_has_none_silently(tmp_path, capfd, collision):
    shutil.copy(PANDA_MESHES.parent / "visual" / "finger.dae", tmp_path / "part.dae")
    (tmp_path / "arm.urdf").write_text(_urdf(collision))
    capfd.readouterr()
    assert arm_meshes(str(tmp_path / "arm.urdf"), ("j1", "j2")) is None
    out, err = capfd.readouterr()
    assert out == "" and err == ""
