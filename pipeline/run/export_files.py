"""The export's files: exported motions (:class:`pipeline.run.export.Motion`) as CSV, NPZ,
JSON or ROS ``trajectory_msgs/JointTrajectory`` messages, written atomically (a reader sees the
whole file or none).

Every format carries the same metadata: the study, the package version, the method, the rate,
the units (positions in ``deg`` or ``rad``, times in s), the joint names and the cases.

- ``csv``: ``# key: value`` lines (the metadata), then one row per sample: ``case_id, t`` and
  per joint ``q_<joint>`` .. ``j_<joint>`` (1-DOF: ``q, v, a, j``), 17 significant digits.
- ``npz``: ``metadata`` (JSON text), ``case_ids``, ``joint_names`` and per case ``<id>/t`` (m,)
  and ``<id>/q`` .. ``<id>/j`` (m, dof).
- ``json``: ``{"metadata": {..}, "cases": [{"case_id", "method", "status", "duration",
  "samples": {column: [..]}}]}``, the CSV's columns.
- ``joint_trajectory``: ``{"metadata": {..}, "trajectories": [{"case_id", "joint_trajectory":
  <JointTrajectory>}]}``, each message in ROS 2's field names
  (:func:`pipeline.core.sampling.joint_trajectory`; positions in radians), ready for
  ``rclpy``'s ``set_message_fields`` or ``ros2 topic pub``.
"""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import pandas as pd

from .. import __version__
from ..core.sampling import ORDERS, joint_trajectory, sample_frame
from ..errors import ExportError
from ..rundir import atomic_write
from .export import Motion

__all__ = ["FORMATS", "EXTENSIONS", "metadata", "motion_frame", "write_export"]

FORMATS = ("csv", "npz", "json", "joint_trajectory")
EXTENSIONS = {"csv": ".csv", "npz": ".npz", "json": ".json",
              "joint_trajectory": ".joint_trajectory.json"}


def metadata(motions: list[Motion], study: str, rate: float, fmt: str) -> dict:
    """What every format says about its samples."""
    first = motions[0]
    u = "rad" if fmt == "joint_trajectory" else first.units  # ROS's: radians
    return {"study": study, "package": "iostv-hf-pipeline", "version": __version__,
            "method": first.method, "rate_hz": rate, "format": fmt,
            "units": {"t": "s", "q": u, "v": f"{u}/s", "a": f"{u}/s^2", "j": f"{u}/s^3"},
            "joint_names": list(first.joint_names),
            "via_times": "right limits (what holds from a sample on)",
            "cases": [m.case_id for m in motions]}


def motion_frame(m: Motion) -> pd.DataFrame:
    """One motion's samples as the CSV's columns (``t``, then ``q`` .. ``j`` per joint)."""
    if len(m.joint_names) == 1 and m.joint_names == ["joint"]:
        return sample_frame(m.t, m.P[:, 0, :])
    return sample_frame(m.t, m.P, m.joint_names)


def _csv(motions, meta) -> bytes:
    head = "".join(f"# {k}: {json.dumps(v)}\n" for k, v in meta.items())
    frames = [motion_frame(m).assign(case_id=m.case_id) for m in motions]
    df = pd.concat(frames, ignore_index=True)
    df = df[["case_id", *(c for c in df.columns if c != "case_id")]]
    return (head + df.to_csv(index=False, float_format="%.17g", lineterminator="\n")).encode()


def _npz(motions, meta) -> bytes:
    arrays = {"metadata": np.array(json.dumps(meta)),
              "case_ids": np.array([m.case_id for m in motions]),
              "joint_names": np.array(motions[0].joint_names)}
    for m in motions:
        arrays[f"{m.case_id}/t"] = m.t
        arrays.update({f"{m.case_id}/{o}": m.P[i].T for i, o in enumerate(ORDERS)})
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


def _json(motions, meta) -> bytes:
    cases = [{"case_id": m.case_id, "method": m.method, "status": m.status,
              "duration": m.duration, "samples": motion_frame(m).to_dict("list")} for m in motions]
    return json.dumps({"metadata": meta, "cases": cases}, allow_nan=False).encode()


def _joint_trajectory(motions, meta) -> bytes:
    out = [{"case_id": m.case_id,
            "joint_trajectory": joint_trajectory(m.t, m.P, m.joint_names, units=m.units)}
           for m in motions]
    return json.dumps({"metadata": meta, "trajectories": out}, allow_nan=False).encode()


_WRITERS = {"csv": _csv, "npz": _npz, "json": _json, "joint_trajectory": _joint_trajectory}


def write_export(path, motions: list[Motion], fmt: str, study: str, rate: float) -> Path:
    """Write ``motions`` to ``path`` in ``fmt`` (:data:`FORMATS`), atomically; ExportError (one
    line, the file and the reason; exit code 1) when it cannot be written."""
    data = _WRITERS[fmt](motions, metadata(motions, study, rate, fmt))
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        return atomic_write(path, data)
    except OSError as err:  # atomic_write names the file; a directory that cannot be made not
        why = err.strerror or str(err)
        raise ExportError(why if why.startswith("cannot write") else f"cannot write {path}: {why}"
                       ) from None
