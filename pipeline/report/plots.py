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

__all__ = ["DPI", "STYLE", "png", "rgb", "series_rgb", "joint_grid", "legend_cell"]

DPI = 110
#: matplotlib rc parameters of every figure (applied around the sections' construction).
STYLE = {
    "font.size": 11, "axes.titlesize": 12, "axes.labelsize": 11, "legend.fontsize": 9.5,
    "xtick.labelsize": 10, "ytick.labelsize": 10, "axes.grid": True, "grid.alpha": 0.3,
    "axes.spines.top": False, "axes.spines.right": False, "figure.dpi": DPI,
    "savefig.dpi": DPI,
}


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
