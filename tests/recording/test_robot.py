"""Robot motions in the recordings and the report: each joint's torque (with its limits) and
tracking error per trajectory, and each trajectory's arm in 3D (lines and the collision meshes),
read back with Rerun's reader from a real CLI run of a small Panda study, against Pinocchio
recomputed here; a robot without meshes recorded as lines alone; the report's torque figures in
headless Chromium."""

from __future__ import annotations

import re
import shutil
from collections import Counter
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest
import rerun.blueprint as rrb
from rerun.chunk import RrdReader

from pipeline import recording as R
from pipeline.core.domain import INPUTS
from pipeline.design.motion import DYNAMICS_METHODS, homotopy_profiles, homotopy_reference, motion_reference
from pipeline.design.rows import _arm
from pipeline.errors import UsageError
from pipeline.recording.entities import method_color, split_entity
from pipeline.recording.signals import joint_series_text, joint_signals, thin
from pipeline.recording.streams import write_rrd
from pipeline.recording.write import send_batches
from pipeline.report import build_report
from pipeline.robot.dynamics import arm_model, inverse_dynamics
from pipeline.robot.kinematics import link_points
from pipeline.robot.meshes import arm_meshes
from pipeline.robot.robots import load_robot
from pipeline.robot.simulation import time_grid, track
from tests.recording.test_recording import _views
from tests.report.test_any_study import rendered
from tests.robot.test_dynamics import STUDY
from tests.robot.test_meshes import PANDA_MESHES, full_model_poses, rotation
from tests.robot.test_robots import ARM_URDF, GOOD_DYNAMICS, _write
from tests.support import runs
from tests.support.runs import run_cli

PANDA = load_robot("panda")
#: float32 rounding of a recorded value: at most half an ulp, 2**-24 relative.
F32 = 2.0**-24


# ---------------------------------------------------------------------------- thinning


def test_thin_keeps_the_ends_and_both_sides_of_a_picked_jump():
    t = np.array([0.0, 1.0, 1.0, 2.0, 3.0, 3.0, 4.0, 5.0])
    k = thin(t, 4)
    assert k[0] == 0 and k[-1] == t.size - 1 and np.all(np.diff(k) > 0)
    for i in np.flatnonzero(np.diff(t) == 0):  # a jump's sides: both or neither
        assert (i in k) == (i + 1 in k)
    assert thin(t, 100).tolist() == list(range(t.size))


def test_joint_signals_add_the_limits_over_the_longest_trajectory():
    t1, t2 = np.linspace(0, 1, 50), np.linspace(0, 2.5, 3000)
    sig = joint_signals({"torque": {"a": (t1, np.sin(t1)), "b": (t2, t2)},
                         "tracking_error": {"a": (t2, 0 * t2)}}, 87.0, 101)
    assert set(sig["torque"]) == {"a", "b", *R.LIMIT_METHODS} and set(sig["tracking_error"]) == {"a"}
    assert sig["torque"]["a"][0].size == 50 and sig["torque"]["b"][0].size == 101
    assert sig["torque"]["tau_max"][0].tolist() == [0.0, 2.5]
    assert sig["torque"]["-tau_max"][1].tolist() == [-87.0, -87.0]
    assert "tau_max" not in joint_signals({"torque": {"a": (t1, t1)}}, np.nan, 10)["torque"]


def test_a_joint_is_named_by_its_joint_unless_its_motion_has_a_series_of_its_own():
    assert joint_series_text("d4b355be", "panda_joint1", "d4b355bee9f06632") == "panda_joint1"
    assert joint_series_text("t_v=1.5", "panda_joint1", "d4b355bee9f06632") == "t_v=1.5 panda_joint1"


# ---------------------------------------------------------------------------- a Panda run


@pytest.fixture(scope="module")
def panda_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("robot-rec")
    runs.panda_run(tmp, STUDY)
    df = pd.read_parquet(tmp / "run" / "results.parquet")
    files = sorted((tmp / "run" / "recordings").glob("*.rrd"))
    return {"tmp": tmp, "run": tmp / "run", "df": df, "files": files,
            "samples": R.read_recording(files)}


def _series(samples, quantity, method, case_id):
    s = samples[(samples["quantity"] == quantity) & (samples["method"] == method)
                & (samples["case_id"] == case_id)]
    return s["index"].to_numpy(), s["value"].to_numpy()


@pytest.mark.slow
def test_every_method_and_joint_has_its_torque_and_tracking_error(panda_run):
    df, samples = panda_run["df"], panda_run["samples"]
    ids = set(df["case_id"])
    assert len(ids) == 7 and df["robot_dynamics_status"].eq("ok").all()
    for quantity, methods in (("torque", (*DYNAMICS_METHODS, *R.LIMIT_METHODS)),
                              ("tracking_error", DYNAMICS_METHODS)):
        q = samples[samples["quantity"] == quantity]
        assert set(q["method"]) == set(methods), quantity
        for method in methods:
            assert set(q.loc[q["method"] == method, "case_id"]) == ids, (quantity, method)
        assert np.isfinite(q["value"]).all()
    # legend names <method> <joint>, one hue per method (the registry's, shaded per joint)
    batches, _ = R.read_batches(panda_run["files"])
    names = {b.method: [] for b in batches if b.quantity == "torque"}
    for b in batches:
        if b.quantity == "torque":
            names[b.method] += b.names
    joints = {cid: name for cid, name in zip(df["case_id"], df["joint_name"], strict=True)}
    multi = {"toppra": "toppra (multi-joint)", "toppra_torque": "toppra_torque (multi-joint)",
             "ruckig": "ruckig (multi-joint)"}
    for b in batches:
        if b.quantity in R.SIGNALS:  # a view per joint: /<quantity>/<joint>/<method>/<batch>
            assert b.names == [f"{multi.get(b.method, b.method)} {joints[c]}" for c in b.case_ids]
            assert b.case_ids == [c for c in b.case_ids if joints[c] == b.joint]
            assert b.entity.startswith(f"/{b.quantity}/{b.joint}/")
    assert names["homotopy"][0] == "homotopy panda_joint1"
    # the limits: each joint's +-tau_max, a constant line over the longest trajectory
    for cid, tau_max in zip(df["case_id"], df["joint_tau_max"], strict=True):
        t, v = _series(samples, "torque", "tau_max", cid)
        assert v.tolist() == [tau_max, tau_max] and t[0] == 0
        assert _series(samples, "torque", "-tau_max", cid)[1].tolist() == [-tau_max, -tau_max]
    # about [sampling] samples a series (plus the other side of a picked jump)
    per = samples[samples["quantity"].isin(R.SIGNALS) & ~samples["method"].isin(R.LIMIT_METHODS)]
    counts = per.groupby(["quantity", "method", "case_id"]).size()
    n = int(df["samples"].iloc[0])
    assert counts.min() >= n and counts.max() <= 2 * n, counts


@pytest.mark.slow
def test_the_robots_toppra_is_in_every_joints_profiles_from_q0_to_final(panda_run):
    df, samples = panda_run["df"], panda_run["samples"]
    pos = samples[(samples["quantity"] == "position") & (samples["method"] == "toppra")]
    assert set(pos["case_id"]) == set(df["case_id"])
    n = int(df["samples"].iloc[0])
    for cid, q0, final, T in zip(df["case_id"], df["q0"], df["final"], df["robot_toppra_duration"],
                                 strict=True):
        t, q = _series(samples, "position", "toppra", cid)
        assert n <= t.size <= 2 * n and t[0] == 0
        assert abs(t[-1] * 1e-9 - T) <= 1e-9  # over the retiming's duration
        assert q[0] == pytest.approx(q0, abs=1e-6) and q[-1] == pytest.approx(final, abs=1e-6)
    batches, _ = R.read_batches(panda_run["files"])
    names = {n for b in batches if b.quantity == "position" for n in b.names}
    assert "toppra (multi-joint) panda_joint1" in names
    assert not {n for n in names if n.startswith(("toppra_path ", "ruckig "))}  # 1-DOF: said
    per_joint = {n.split(" panda_joint")[0] for n in names} - {"homotopy", "williams", "waypoints"}
    assert all(m.endswith(("(1-DOF)", "(multi-joint)")) for m in per_joint), per_joint


def _static_chunks(files, content) -> dict:
    """The static record batch of every entity under ``content``, by entity, read with
    Rerun's reader (as :func:`_arm_chunks`)."""
    out: dict = {}
    for f in files:
        for chunk in RrdReader(f).store().stream().filter(content=content, is_static=True):
            rb = chunk.to_record_batch()
            out[rb.schema.metadata[b"rerun:entity_path"].decode()] = rb
    return out


def _last(rb, column) -> list:
    """A static chunk's component values (its last row)."""
    return rb.column(column).to_pylist()[-1]


@pytest.mark.slow
def test_each_joints_profiles_and_waypoints_are_entities_under_their_joint(panda_run):
    """``/<derivative>/<joint>/<method>/<batch>``, as the signals: each entity holds that joint's
    cases only, every joint has every derivative of the homotopy and toppra's multi-joint
    retiming and its waypoints (points) under ``/position/<joint>``."""
    df, files = panda_run["df"], panda_run["files"]
    joints = dict(zip(df["case_id"], df["joint_name"], strict=True))
    chunks = _static_chunks(files, [f"/{d}/**" for d in R.DERIVATIVES])
    found = set()
    for entity, rb in chunks.items():
        parts = split_entity(entity)
        assert len(parts) == 4 and parts[0] in R.DERIVATIVES, entity
        derivative, joint, method, _ = parts
        assert {joints[c] for c in _last(rb, "case_id")} == {joint}, entity
        style = "SeriesPoints" if method == R.WAYPOINTS else "SeriesLines"
        assert len(_last(rb, f"{style}:names")) == len(_last(rb, "case_id")), entity
        found.add((derivative, joint, method))
    assert found == {(d, j, m) for j in PANDA.joint_names for d in R.DERIVATIVES
                     for m in ("homotopy", "toppra")} | {
                         ("position", j, R.WAYPOINTS) for j in PANDA.joint_names}
    batches, _ = R.read_batches(files)
    assert {b.joint for b in batches if b.quantity in R.DERIVATIVES} == set(PANDA.joint_names)
    # a case's entities (the viewer's filter): its own joint's series only, and the info
    cid, joint = str(df["case_id"].iloc[2]), str(df["joint_name"].iloc[2])
    selected = [split_entity(f.removeprefix("+ ")) for f in R.case_entity_filters(files, [cid])]
    assert {p[1] for p in selected if p[0] != "info"} == {joint}
    assert {p[0] for p in selected} == {*R.DERIVATIVES, *R.SIGNALS, "info"}


@pytest.mark.slow
def test_a_robot_recording_reads_the_same_samples_in_either_layout(panda_run, tmp_path):
    """The same batches written in the layout of the files before profiles were per joint
    (``/<derivative>/<method>/<batch>``, the signals per joint) read back as the same samples:
    the readers take both layouts."""
    batches, infos = R.read_batches(panda_run["files"])
    old = [b if b.quantity in R.SIGNALS else replace(b, joint="") for b in batches]
    path = write_rrd(tmp_path / "old.rrd", "rid", True, lambda rec: send_batches(rec, old, infos),
                     robot=tuple(PANDA.joint_names))
    R.verify(path)
    again, _ = R.read_batches(path)
    assert {len(split_entity(b.entity)) for b in again if b.quantity in R.DERIVATIVES} == {3}
    assert {b.joint for b in again if b.quantity in R.DERIVATIVES} == {""}
    got, want = R.read_recording(path), panda_run["samples"]
    assert len(got) == len(want) > 0
    pd.testing.assert_frame_equal(got.drop(columns="entity"), want.drop(columns="entity"))


def _profiles_key(joints) -> rrb.TimeSeriesView:
    """The profiles tab's key of a robot file's blueprint."""
    (tab,) = [t for t in R.default_blueprint(robot=joints).root_container.contents
              if t.name == "profiles"]
    (key,) = [v for v in _views(tab) if v.name.startswith("key: ")]
    return key


#: Rerun 0.41's legend box shows at most this many entries (measured, NOTES.md).
_LEGEND_ENTRIES = 13


@pytest.mark.slow
def test_the_profiles_key_holds_joint_ones_series_one_per_method(panda_run):
    """The key is a view of joint 1's profiles: the homotopy, toppra's multi-joint retiming
    and the waypoints, each once, within the legend's 13 entries (before, 7 joints x 3)."""
    joints = tuple(PANDA.joint_names)
    key = _profiles_key(joints)
    origin = str(key.origin)
    assert origin == f"/position/{joints[0]}" and key.name == f"key: {joints[0]} position (rad)"
    chunks = _static_chunks(panda_run["files"], f"{origin}/**")
    methods = Counter(split_entity(e)[-2] for e in chunks)
    names = [n for e, rb in chunks.items()
             for n in _last(rb, "SeriesPoints:names" if split_entity(e)[-2] == R.WAYPOINTS
                            else "SeriesLines:names")]
    assert sorted(names) == sorted(["homotopy panda_joint1", "toppra (multi-joint) panda_joint1",
                                    "waypoints panda_joint1"])
    assert set(methods.values()) == {1} and len(names) <= _LEGEND_ENTRIES
    # every method of joint 1's profiles is in its key
    batches, _ = R.read_batches(panda_run["files"])
    assert {b.method for b in batches if b.quantity == "position" and b.joint == joints[0]} == set(methods)


def _arm_chunks(files) -> dict:
    """Every /arm entity's record batches, by entity, read with Rerun's reader."""
    out: dict = {}
    for f in files:
        for chunk in RrdReader(f).store().stream().filter(content="/arm/**"):
            rb = chunk.to_record_batch()
            out.setdefault(rb.schema.metadata[b"rerun:entity_path"].decode(), []).append(rb)
    return out


@pytest.mark.slow
def test_every_methods_arm_moves_in_3d_from_q0_to_final_through_the_via_pose(panda_run):
    df, files = panda_run["df"], panda_run["files"]
    for f in files:
        R.verify(f)
    chunks = _arm_chunks(files)
    motion = str(df["case_id"].iloc[0])  # the motion's first joint case
    methods = {e.split("/")[3] for e in chunks if e.endswith("/links")}
    assert methods == set(DYNAMICS_METHODS)
    arm = arm_model(PANDA.urdf, PANDA.joint_names)
    q0, via, final = (df[k].to_numpy(float)[:, None] for k in ("q0", "via", "final"))
    start, at_via, end = (link_points(arm, q)[0] for q in (q0, via, final))
    n = int(df["samples"].iloc[0])
    for method in methods:
        (rb,) = [b for b in chunks[f"/arm/{motion}/{method}/links"] if "time" in b.schema.names]
        strips = rb.column("LineStrips3D:strips").to_pylist()
        assert rb.num_rows == n and all(len(s) == 1 for s in strips)  # one arm a sample
        first, last = np.array(strips[0][0]), np.array(strips[-1][0])
        assert first.shape == (PANDA.dof + 2, 3)
        # float32 points of metre-sized links; toppra and ruckig end within their tolerances
        np.testing.assert_allclose(first, start, atol=1e-6)
        np.testing.assert_allclose(last, end, atol=1e-3 if method in ("toppra", "toppra_torque",
                                                                      "ruckig") else 1e-6)
        (path,) = chunks[f"/arm/{motion}/{method}/end_effector"]
        ee = np.array(path.column("LineStrips3D:strips").to_pylist()[0][0])
        np.testing.assert_allclose(ee, [s[0][-1] for s in strips], atol=0)  # its arm's tip
    (marker,) = chunks[f"/arm/{motion}/via"]
    np.testing.assert_allclose(marker.column("Points3D:positions").to_pylist()[0], [at_via[-1]],
                               atol=1e-6)
    # the homotopy passes the via pose at t_v: its tip there is the marker (to the sampling)
    (rb,) = [b for b in chunks[f"/arm/{motion}/homotopy/links"] if "time" in b.schema.names]
    tips = np.array([s[0][-1] for s in rb.column("LineStrips3D:strips").to_pylist()])
    assert np.linalg.norm(tips - at_via[-1], axis=1).min() < 0.01


def _timed(chunks, entity):
    """The one record batch of ``entity`` on timeline ``time`` with a row a sample."""
    (rb,) = [b for b in chunks[entity] if "time" in b.schema.names and b.num_rows > 1]
    return rb


def _rgb(color) -> int:
    """``(r, g, b)`` as one 0xRRGGBB."""
    r, g, b = color
    return (r << 16) | (g << 8) | b


@pytest.mark.slow
def test_every_methods_arm_has_the_pandas_meshes_placed_by_pinocchios_kinematics(panda_run):
    """Each trajectory's nine collision meshes, once, in its method's colour and translucent,
    each placed on ``time`` at every sample of its arm: at the first and the last sample the
    pose of Pinocchio's full model at that trajectory's own positions (float32 rounding), and at
    every sample a link's mesh sits on its joint's origin in the arm's lines."""
    df, files = panda_run["df"], panda_run["files"]
    R.verify(files)
    chunks = _arm_chunks(files)
    motion, n = str(df["case_id"].iloc[0]), int(df["samples"].iloc[0])
    meshes = arm_meshes(PANDA.urdf, PANDA.joint_names)
    params = df[list(INPUTS)].to_dict("records")
    t_v, t_s = float(df["t_v"].iloc[0]), float(df["t_s"].iloc[0])
    waypoints = {k: df[k].to_numpy(float) for k in ("q0", "via", "final")}
    for method in DYNAMICS_METHODS:
        entities = [f"/arm/{motion}/{method}/meshes/{name}" for name in meshes.names]
        assert set(entities) <= set(chunks), method
        duration, f = motion_reference(method, params, t_v, t_s, waypoints=waypoints, robot=PANDA)
        T, Rot = full_model_poses(PANDA.urdf, meshes.names, f(np.array([0.0, duration]), order=0)[0])
        strips = _timed(chunks, f"/arm/{motion}/{method}/links").column("LineStrips3D:strips").to_pylist()
        joints = np.array([s[0] for s in strips])  # (n, dof + 2, 3): base, joints, end effector
        for g, (entity, contents) in enumerate(zip(entities, meshes.contents, strict=True)):
            (asset,) = [b for b in chunks[entity] if "Asset3D:blob" in b.schema.names]
            assert asset.column("time").to_pylist() == [pd.Timedelta(0)]  # once, at the start
            assert asset.column("Asset3D:blob").to_pylist() == [[list(contents)]]
            assert asset.column("Asset3D:media_type").to_pylist() == [["model/stl"]]
            ((rgba,),) = asset.column("Asset3D:albedo_factor").to_pylist()  # 0xRRGGBBAA
            assert rgba >> 8 == _rgb(method_color(method)) and 0 < rgba & 0xFF < 255  # translucent
            rb = _timed(chunks, entity)
            assert rb.num_rows == n and "Transform3D:scale" not in rb.schema.names  # all 1
            translation = np.array([r[0] for r in rb.column("Transform3D:translation").to_pylist()])
            quaternion = np.array([r[0] for r in rb.column("Transform3D:quaternion").to_pylist()])
            np.testing.assert_allclose(translation[[0, -1]], T[:, g], rtol=0, atol=1e-7)
            np.testing.assert_allclose(rotation(quaternion[[0, -1]]), Rot[:, g], rtol=0, atol=3e-7)
            if g < PANDA.dof + 1:  # link i's mesh (placed at joint i; the base's at the origin)
                np.testing.assert_allclose(translation, joints[:, g], rtol=0, atol=1e-7)


def test_a_robot_without_meshes_records_its_arm_as_lines_alone(tmp_path):
    """The two-link arm's URDF has no collision meshes: its motion's arm is lines, no mesh
    entity, no error; with a mesh beside its URDF the same motion gets it (scaled)."""
    robot = load_robot(_write(tmp_path, GOOD_DYNAMICS))
    assert arm_meshes(robot.urdf, robot.joint_names) is None

    def reference(name):
        if name != "homotopy":
            raise UsageError(f"method = {name!r}: not computed")
        return 2.0, lambda t, order: np.stack([np.sin(t), -t])[None]  # (1, dof, m)

    m = SimpleNamespace(reference=reference, waypoints={"via": [0.5, -1.0]})
    arm = _arm(m, robot, 11)
    assert set(arm) == {"links", "via"} and set(arm["links"]) == {"homotopy"}
    path = R.write_chunk_recording(tmp_path / "arm.rrd", "rid", [R.CaseRecording("m-j0", arm=arm)])
    R.verify(path)
    chunks = _arm_chunks([path])
    assert {e for e in chunks if "/meshes/" in e} == set()
    assert _timed(chunks, "/arm/m-j0/homotopy/links").num_rows == 11
    # the control: a mesh beside the URDF (millimetres), drawn with its scale
    (tmp_path / "with-mesh").mkdir()
    robot = load_robot(_write(tmp_path / "with-mesh", GOOD_DYNAMICS, urdf=ARM_URDF.replace(
        '<link name="l1">', '<link name="l1"><collision><geometry><mesh filename="part.stl" '
        'scale="0.001 0.001 0.001"/></geometry></collision>')))
    shutil.copy(PANDA_MESHES / "link1.stl", tmp_path / "with-mesh" / "part.stl")
    path = R.write_chunk_recording(tmp_path / "mesh.rrd", "rid",
                                   [R.CaseRecording("m-j0", arm=_arm(m, robot, 11))])
    R.verify(path)
    rb = _timed(_arm_chunks([path]), "/arm/m-j0/homotopy/meshes/l1_0")
    scale = np.array([r[0] for r in rb.column("Transform3D:scale").to_pylist()])
    assert rb.num_rows == 11 and scale.shape == (11, 3)
    np.testing.assert_allclose(scale, 0.001, rtol=F32, atol=0)


@pytest.mark.slow
def test_recorded_homotopy_torques_and_errors_are_pinocchios_within_float32(panda_run):
    df, samples = panda_run["df"], panda_run["samples"]
    arm = arm_model(PANDA.urdf, PANDA.joint_names)
    params = df[list(INPUTS)].to_dict("records")
    t_v, t_s, n = float(df["t_v"].iloc[0]), float(df["t_s"].iloc[0]), int(df["samples"].iloc[0])
    t, P = homotopy_profiles(params, t_v, t_s)
    tau = inverse_dynamics(arm, P[0], P[1], P[2])
    k = thin(t, n)
    grid = time_grid(t_s)
    run = track(arm, grid, homotopy_reference(params, t_v, t_s)(grid, order=2), PANDA.kp, PANDA.kd,
                PANDA.tau_max)
    ke = thin(grid, n)
    for j, cid in enumerate(df["case_id"]):
        ns, value = _series(samples, "torque", "homotopy", cid)
        assert ns.tolist() == (t[k] * 1e9).astype("timedelta64[ns]").astype(np.int64).tolist()
        np.testing.assert_allclose(value, tau[j, k], rtol=F32, atol=0)
        ns, value = _series(samples, "tracking_error", "homotopy", cid)
        assert ns.size == ke.size
        np.testing.assert_allclose(value, run.error[j, ke], rtol=F32, atol=1e-300)
    # the design's torque peak in the results is the recorded series' (dense 1001 vs thinned)
    peak = samples[(samples["quantity"] == "torque") & (samples["method"] == "homotopy")]
    worst = peak.groupby("case_id")["value"].apply(lambda v: v.abs().max())
    np.testing.assert_allclose(worst[df["case_id"]].to_numpy(), df["joint_tau_peak"], rtol=0.02)


@pytest.mark.slow
def test_a_robot_case_extracted_for_the_viewer_keeps_its_signals(panda_run):
    df = panda_run["df"]
    cid = str(df["case_id"].iloc[2])
    r = run_cli("view", "dyn-panda", "--data", panda_run["run"], "--case", cid, "--print")
    assert r.returncode == 0, r.stderr
    subset = sorted((panda_run["run"] / "views").glob("*.rrd"))
    assert len(subset) == 1
    got = R.read_recording(subset)
    assert set(got["case_id"]) == {cid}
    assert set(got.loc[got["quantity"] == "torque", "method"]) == {*DYNAMICS_METHODS, *R.LIMIT_METHODS}
    joint = str(df["joint_name"].iloc[2])  # its profiles too, under its joint
    assert {e.split("/")[2] for e in got["entity"]} == {joint}
    assert set(got.loc[got["quantity"] == "position", "method"]) == {"homotopy", "toppra", R.WAYPOINTS}
    whole = panda_run["samples"]
    for quantity in (*R.SIGNALS, *R.DERIVATIVES):
        a = got[got["quantity"] == quantity].sort_values(["method", "index"], kind="stable")
        b = whole[(whole["case_id"] == cid) & (whole["quantity"] == quantity)].sort_values(
            ["method", "index"], kind="stable")
        assert a["value"].tolist() == b["value"].tolist()


@pytest.mark.slow
def test_the_report_has_a_torque_and_a_tracking_figure_per_motion_in_chromium(panda_run):
    out = build_report(panda_run["run"], panda_run["tmp"] / "rep")
    pid = str(panda_run["df"]["problem_id"].iloc[0])
    md = out["markdown"].read_text()
    assert md.count(f"figures/torques-{pid}.png") == 1 and md.count(f"figures/tracking-{pid}.png") == 1
    assert len(re.findall(r"Motion \S+: joint torques tau_i\(t\)", md)) == 1
    assert (out["figures"] / f"torques-{pid}.png").stat().st_size > 20_000
    page = rendered(out["html"])
    assert not page["console"], page["console"]
    figures = {f["id"]: f for f in page["figures"]}
    for name in (f"torques-{pid}", f"tracking-{pid}"):
        fig = next(f for k, f in figures.items() if name in k)
        assert fig["w"] > 800 and fig["h"] > 600 and fig["alt"]
