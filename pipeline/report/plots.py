"""What every figure of the report shares: the style, the method colours and PNG output.

Figures use matplotlib's Agg canvas directly (headless, no global backend change); each method
has the colour of :mod:`pipeline.baselines.registry`, the same as in the Rerun recordings.
"""

from __future__ import annotations

import io

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure as MplFigure

from ..baselines.registry import color
from ..recording.entities import method_color

__all__ = ["DPI", "STYLE", "png", "rgb", "series_rgb", "joint_grid", "legend_cell", "UNITS",
           "axis_label", "layered"]

DPI = 110
#: matplotlib rc parameters of every figure (applied around the sections' construction).
STYLE = {
    "font.size": 11, "axes.titlesize": 12, "axes.labelsize": 11, "legend.fontsize": 9.5,
    "xtick.labelsize": 10, "ytick.labelsize": 10, "axes.grid": True, "grid.alpha": 0.3,
    "axes.spines.top": False, "axes.spines.right": False, "figure.dpi": DPI,
    "savefig.dpi": DPI,
}


#: The unit of a column on an axis, in degrees (a robot's joints: "deg" reads "rad"); the
#: shape inputs n, a, n_v, a_v and the ratios are dimensionless.
UNITS = {"q0": "deg", "via": "deg", "final": "deg", "t_v": "s", "t_s": "s", "time_unit": "s",
         "overshoot": "deg", "v_peak": "deg/s", "a_peak": "deg/s²", "j_peak": "deg/s³",
         "jerk_cost": "deg²/s⁵", "v_end": "deg/s", "a_end": "deg/s²", "solve_time": "s"}


def axis_label(column: str, angle: str = "deg", suffix: str = "") -> str:
    """A column's axis label with its unit, ``"j_peak (deg/s³)"`` (``suffix`` inside the
    brackets: ``"n (log)"``, ``"t_s (s, log)"``)."""
    unit = UNITS.get(str(column), "").replace("deg", angle)
    inside = ", ".join(p for p in (unit, suffix) if p)
    return f"{column} ({inside})" if inside else str(column)


def layered(methods) -> dict:
    """Line styles that keep every method visible where their lines coincide: the first drawn
    widest at the bottom, each next one narrower, dashed and above it (a design under
    Williams' polynomial still shows)."""
    methods = list(methods)
    n = max(len(methods) - 1, 1)
    dashes = ("-", (0, (5, 3)), (0, (2, 3)), (0, (7, 3, 1.5, 3)), (0, (1, 2.5)))
    return {m: {"lw": 4.0 - 2.8 * k / n, "ls": dashes[k % len(dashes)], "zorder": 2 + k}
            for k, m in enumerate(methods)}


def png(fig: MplFigure) -> bytes:
    """The figure as PNG bytes (no timestamp or software tag: reproducible files)."""
    FigureCanvasAgg(fig)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI, bbox_inches="tight", metadata={"Software": None})
    return buf.getvalue()


def rgb(method: str) -> tuple[float, float, float]:
    """A method's registry colour as matplotlib RGB in [0, 1]."""
    return tuple(v / 255.0 for v in color(method))


def series_rgb(method: str) -> tuple[float, float, float]:
    """The colour of a method's series in the recordings, as matplotlib RGB: the registry's, or
    for a robot motion's own trajectories and limits :data:`pipeline.recording.entities.ROBOT_COLORS`."""
    return tuple(v / 255.0 for v in method_color(method))


def joint_grid(dof: int, title: str) -> tuple[MplFigure, list]:
    """A figure of one subplot per joint (two columns, shared time axis) and its axes; a
    spare last cell is left for the legend (:func:`legend_cell`)."""
    rows = (dof + 2) // 2
    fig = MplFigure(figsize=(11, 1.9 * rows + 0.6))
    axs = fig.subplots(rows, 2, sharex=True, squeeze=False).ravel()
    fig.suptitle(title)
    return fig, list(axs)


def legend_cell(fig: MplFigure, axs: list, dof: int) -> None:
    """The legend of the first axes in the first unused cell (or below the figure), the unused
    cells hidden, x labels on the bottom row."""
    handles, labels = axs[0].get_legend_handles_labels()
    for ax in axs[dof:]:
        ax.axis("off")
    for ax in axs[max(0, dof - 2):dof]:
        ax.set_xlabel("t (s)")
        ax.xaxis.set_tick_params(labelbottom=True)
    if dof < len(axs):
        axs[dof].legend(handles, labels, loc="center", fontsize=9)
    else:
        fig.legend(handles, labels, loc="lower center", ncol=min(len(labels), 4), fontsize=9)
    fig.tight_layout()
