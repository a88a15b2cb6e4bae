"""The report's figures: every method visible where the lines coincide, units on the axes."""

from __future__ import annotations

import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg

from pipeline.design.motion import DYNAMICS_METHODS
from pipeline.report.plots import axis_label, layered, series_rgb
from pipeline.report.sections.robot import _signal_figure


def _pixels_of(fig, ax, rgb, tol=0.06) -> int:
    """Pixels inside ``ax`` (its frame, not the legend) within ``tol`` of the colour ``rgb``."""
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    img = np.asarray(canvas.buffer_rgba())[..., :3] / 255.0
    box = ax.get_window_extent()
    h = img.shape[0]
    crop = img[int(h - box.y1) + 2:int(h - box.y0) - 2, int(box.x0) + 2:int(box.x1) - 2]
    return int((np.abs(crop - np.asarray(rgb)).max(axis=-1) <= tol).sum())


def test_coinciding_torque_lines_each_stay_visible_in_their_own_colour():
    # every trajectory with the same torque: drawn on top of each other, each must still show
    t = np.linspace(0.0, 2.0, 400)
    Y = np.stack([10 * np.sin(2 * t), 5 * np.cos(3 * t)])
    g = pd.DataFrame({"joint_name": ["j1", "j2"], "joint_tau_max": [20.0, 20.0]})
    fig = _signal_figure(g, {m: (t, Y) for m in DYNAMICS_METHODS}, "torque", "torques")
    ax = fig.axes[0]
    seen = {m: _pixels_of(fig, ax, series_rgb(m)) for m in DYNAMICS_METHODS}
    assert all(n >= 40 for n in seen.values()), seen
    assert ax.get_ylabel() == "torque (N m)" and fig.axes[1].get_xlabel() == "t (s)"


def test_layered_styles_narrow_upwards_and_differ():
    styles = layered(["homotopy", "williams", "toppra"])
    widths = [s["lw"] for s in styles.values()]
    orders = [s["zorder"] for s in styles.values()]
    assert widths == sorted(widths, reverse=True) and orders == sorted(orders)
    assert len({str(s["ls"]) for s in styles.values()}) == 3


def test_axis_labels_carry_units_in_the_rows_angle_unit():
    assert axis_label("j_peak") == "j_peak (deg/s³)"
    assert axis_label("j_peak", "rad", "log") == "j_peak (rad/s³, log)"
    assert axis_label("t_s") == "t_s (s)"
    assert axis_label("n", suffix="log") == "n (log)" and axis_label("a") == "a"
