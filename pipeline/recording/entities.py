"""What a recording holds: the cases, their entity paths, colours and info text.

The viewer's entity path filters only support a trailing ``/**`` (no ``*`` inside a path,
rerun 0.41), so every view's content must be a subtree.  The quantity therefore comes first and
the case second::

    /position/<case_id>/<method>          Scalars on timeline "time" (duration, seconds)
    /velocity/<case_id>/<method>
    /acceleration/<case_id>/<method>
    /jerk/<case_id>/<method>
    /convergence/S_v/<case_id>            Scalars on timeline "iteration" (sequence)
    /convergence/zeta/<case_id>
    /convergence/zeta_v/<case_id>
    /convergence/residual/<case_id>
    /convergence/log10_abs_residual/<case_id>
    /info/<case_id>                       static TextDocument (markdown table of the info),
                                          and a one-line TextLog at time 0 / iteration 0
                                          (a text-document view shows one document only, a
                                          text-log view lists every case)

``<case_id>`` and ``<method>`` are single path parts, escaped with
``rr.escape_entity_path_part``.  Every series entity has a static ``SeriesLines`` (color, name):
one color per method (:data:`METHOD_COLORS`, from :mod:`pipeline.baselines.registry`);
convergence series are colored per case.
"""

from __future__ import annotations

import re
import zlib
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
import rerun as rr

from ..baselines import registry

__all__ = ["APP_ID", "DERIVATIVES", "METHODS", "METHOD_COLORS", "TRACE_QUANTITIES", "TRACE_COLUMNS",
           "CaseRecording", "path_part", "unescape_part", "profile_entity", "trace_entity", "info_entity",
           "case_entity_filters", "method_color", "stable_color", "info_line", "info_markdown"]

APP_ID = "iostv-hf"
"""Application id of every recording written by the pipeline."""

DERIVATIVES = ("position", "velocity", "acceleration", "jerk")
"""Names of the rows of a profile ``Y`` (shape ``(4, M)``), and top-level entity of each."""

METHODS = tuple(name for name, m in registry.METHODS.items() if m.profile)
"""The methods with profiles, in legend order (the registry's, without duration-only ones)."""

METHOD_COLORS: dict[str, tuple[int, int, int]] = {name: registry.color(name) for name in METHODS}
"""One color per method, used for every series of that method in every file."""

TRACE_QUANTITIES = ("S_v", "zeta", "zeta_v", "residual", "log10_abs_residual")
"""Entities under ``/convergence``: the trace columns and ``log10(|residual|)``."""

TRACE_COLUMNS = ("i", "S_v", "zeta", "zeta_v", "residual")
"""Columns of a fixed-point convergence trace."""

# Colors for unknown methods and for per-case convergence series (tab10 without the five above).
_EXTRA_PALETTE = (
    (140, 86, 75),
    (227, 119, 194),
    (127, 127, 127),
    (188, 189, 34),
    (23, 190, 207),
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (214, 39, 40),
    (148, 103, 189),
)


@dataclass
class CaseRecording:
    """Everything recorded of one solved case.

    Attributes
    ----------
    case_id : str
        Unique id of the case within the run (one entity path part; no control characters).
    info : dict[str, object]
        Inputs and key results, shown as a static markdown table at ``/info/<case_id>``.
    profiles : dict[str, tuple[numpy.ndarray, numpy.ndarray]]
        Method name (``"homotopy"``, ``"williams"``, ``"toppra_path"``, ``"toppra_waypoints"``,
        ``"ruckig"``, or another name) to ``(t, Y)``: ``t`` of shape ``(M,)`` in seconds,
        ``Y`` of shape ``(4, M)`` (position, velocity, acceleration, jerk; fewer rows are
        accepted and log the first derivatives only).
    trace : pandas.DataFrame or None
        Fixed-point convergence trace with columns ``i, S_v, zeta, zeta_v, residual``
        (``i`` integer iteration numbers), or None.
    """

    case_id: str
    info: dict[str, object] = field(default_factory=dict)
    profiles: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    trace: pd.DataFrame | None = None


# --------------------------------------------------------------------------------------------
# Entity paths


def path_part(name: str, what: str) -> str:
    """``name`` as one escaped entity path part; ``ValueError`` (naming ``what``) if unusable."""
    if not isinstance(name, str) or not name:
        raise ValueError(f"{what} must be a non-empty string, got {name!r}")
    if any(ord(c) < 32 or ord(c) == 127 for c in name):
        raise ValueError(f"{what} must not contain control characters, got {name!r}")
    return rr.escape_entity_path_part(name)


_UNESCAPE = re.compile(r"\\(.)")


def unescape_part(escaped: str) -> str:
    """The name an escaped path part stands for (inverse of :func:`part`)."""
    return _UNESCAPE.sub(r"\1", escaped)


def profile_entity(derivative: str, case_id: str, method: str) -> str:
    return f"/{derivative}/{path_part(case_id, 'case_id')}/{path_part(method, 'method')}"


def trace_entity(quantity: str, case_id: str) -> str:
    return f"/convergence/{quantity}/{path_part(case_id, 'case_id')}"


def info_entity(case_id: str) -> str:
    return f"/info/{path_part(case_id, 'case_id')}"


def case_entity_filters(case_ids: Iterable[str]) -> list[str]:
    """Entity path filter expressions selecting everything recorded of the given cases.

    Parameters
    ----------
    case_ids : iterable of str
        Case ids.

    Returns
    -------
    list of str
        ``+ <subtree>/**`` expressions (profiles, convergence, info), usable as view contents or
        with ``LazyChunkStream.filter(content=...)``.
    """
    out = []
    for case_id in case_ids:
        p = path_part(case_id, "case_id")
        out += [f"+ /{d}/{p}/**" for d in DERIVATIVES]
        out += [f"+ /convergence/{q}/{p}/**" for q in TRACE_QUANTITIES]
        out.append(f"+ /info/{p}/**")
    return out


# --------------------------------------------------------------------------------------------
# Colors


def stable_color(key: str) -> tuple[int, int, int]:
    """A palette color chosen by a hash of ``key``: the same in every file and process."""
    return _EXTRA_PALETTE[zlib.crc32(key.encode()) % len(_EXTRA_PALETTE)]


def method_color(method: str) -> tuple[int, int, int]:
    """The method's registry color; a stable palette color for a method not recorded there."""
    return METHOD_COLORS.get(method) or stable_color(method)


# --------------------------------------------------------------------------------------------
# Info text


def _cell(value: object) -> str:
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float):
        text = repr(value)
    elif isinstance(value, np.ndarray):
        text = np.array2string(value, separator=", ", max_line_width=10**6)
    else:
        text = str(value)
    return text.replace("\\", "\\\\").replace("|", "\\|").replace("\n", " ")


def _short(value: object) -> str:
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float):
        return f"{value:.6g}"
    return " ".join(str(value).split())


def info_line(case: CaseRecording) -> str:
    """One line per case for the viewer's case list: ``id: key=value, ...`` (6 digits)."""
    fields = ", ".join(f"{k}={_short(v)}" for k, v in case.info.items())
    return f"{case.case_id}: {fields}" if fields else case.case_id


def info_markdown(case: CaseRecording) -> str:
    """The case's full info as a markdown table (floats at full precision)."""
    lines = [f"### case `{case.case_id}`", "", "| key | value |", "|---|---|"]
    lines += [f"| {_cell(k)} | {_cell(v)} |" for k, v in case.info.items()]
    methods = ", ".join(case.profiles) or "none"
    lines += [f"| methods recorded | {methods} |"]
    if case.trace is not None:
        lines += [f"| trace iterations | {len(case.trace)} |"]
    return "\n".join(lines) + "\n"
