"""What every figure of the report shares: the style, the method colours and PNG output.

Figures use matplotlib's Agg canvas directly (headless, no global backend change); each method
has the colour of :mod:`pipeline.baselines.registry`, the same as in the Rerun recordings.
"""

from __future__ import annotations

import io

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure as MplFigure

from ..baselines.registry import color

__all__ = ["DPI", "STYLE", "png", "rgb"]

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
