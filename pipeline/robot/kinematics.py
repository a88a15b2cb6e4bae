"""Forward kinematics of the arm as a chain of points: the base, every joint's origin and the
end effector (the URDF's last body frame, the Panda's ``panda_hand_tcp``), by Pinocchio, for
drawing the arm as lines and its end-effector path (a recording's 3D view)."""

from __future__ import annotations

import numpy as np

from .dynamics import Arm

__all__ = ["end_effector_frame", "link_points"]


def end_effector_frame(arm: Arm) -> str:
    """The name of the arm's end-effector frame: the model's last body frame."""
    import pinocchio as pin  # lazy: a heavy library, not for `--help`

    bodies = [f.name for f in arm.model.frames if f.type == pin.FrameType.BODY]
    return bodies[-1]


def link_points(arm: Arm, Q: np.ndarray) -> np.ndarray:
    """``(m, dof + 2, 3)``: at each column of the joint positions ``Q`` (dof, m), the arm's
    base (the world origin), its joints' origins in order and its end effector, in metres in
    the world frame (joint ``i``'s placement ``oMi``, the end-effector frame's ``oMf``)."""
    import pinocchio as pin  # lazy: a heavy library, not for `--help`

    model, data = arm.model, arm.data
    ee = model.getFrameId(end_effector_frame(arm))
    Q = np.asarray(Q, float)
    out = np.zeros((Q.shape[1], model.njoints + 1, 3))
    for k in range(Q.shape[1]):
        pin.forwardKinematics(model, data, Q[:, k])
        pin.updateFramePlacement(model, data, ee)
        for i in range(1, model.njoints):
            out[k, i] = data.oMi[i].translation
        out[k, -1] = data.oMf[ee].translation
    return out
