"""What a recording holds: the cases, the entity layout, series names, colours and info text.

A chunk file logs its cases in column batches, one entity per quantity, method and batch (an
``(M, k)`` array is k series of one entity: Rerun stores it at a fraction of k entities' size,
rerun-sdk 0.41).  The viewer's entity path filters only support a trailing ``/**``, so the
quantity comes first::

    /position/<method>/<batch>        Scalars on timeline "time" (duration, seconds), one series
    /velocity/<method>/<batch>        per case of the batch; static SeriesLines (a name and a
    /acceleration/<method>/<batch>    colour per series) and AnyValues ``case_id`` (the series'
    /jerk/<method>/<batch>            cases, in order)
    /position/waypoints/<batch>       the cases' waypoints (q0 at 0, theta_j at every t_j, S_f at
                                      t_s) as points (static SeriesPoints), float64; in the
                                      position view with the profiles (:data:`WAYPOINTS`)
    /<derivative>/<joint>/<method>/<batch>  robot studies: a joint's profiles and waypoints
                                      under its joint, as its signals (a batch the joint's
                                      cases; the key of the profiles tab is joint 1's)
    /torque/<joint>/<method>/<batch>  robot studies (:data:`SIGNALS`): joint torques (N m) and
    /tracking_error/<joint>/<method>/<batch>  the simulated arm's tracking errors (rad) on
                                      timeline "time", one entity per joint (its own view), a
                                      series per motion; methods the motion's trajectories
                                      (:data:`pipeline.design.motion.DYNAMICS_METHODS`) and, under
                                      /torque, the limits ``tau_max``, ``-tau_max``
                                      (:data:`LIMIT_METHODS`: two samples, a constant line); a
                                      case with signals but no joint: ``/torque/<method>/<batch>``
    /convergence/<quantity>/<batch>   Scalars on timeline "iteration" (sequence), quantities
                                      S_v, zeta, zeta_v, residual, log10_abs_residual; static
                                      SeriesLines, AnyValues ``case_id``, ``first``, ``count``
                                      (each series' rows; NaN outside them)
    /convergence/<quantity>/<batch>/<j>  k via points (:func:`trace_columns`): via point j's
                                      S_v[j], zeta_v[j], residual[j], log10_abs_residual[j],
                                      series named ``... (S_v[j])``; zeta stays one entity
    /arm/<motion>/<method>/...        robot studies: the arm in 3D (:mod:`.arm`)
    /info/<batch>                     TextLog, one line per case at time 0 / iteration 0 (the
                                      case list of both tabs); static TextDocument (the cases'
                                      markdown tables) and AnyValues ``case_id``

A profile batch is the cases of one file and method that share their sample times (every case
of a sweep over shapes: ``n``, ``a``, ``n_v``, ``a_v``); a trace batch the traces of one file
whose lengths are within a factor 2; the info batch every case of the file.  ``<batch>`` is the
batch's first case id (unique in a run, case ids are), ``<method>`` the method's name, both
escaped with ``rr.escape_entity_path_part``.

A series is named by its method (a robot joint's: :func:`legend_method`, which tells the
per-joint 1-DOF baselines from the multi-joint motions) and its case's ``series`` text (the
inputs that vary in the study, ``homotopy n=3``; else the label, else the case id's first 8
characters); its colour is a shade of the method's registry colour (:data:`METHOD_COLORS`)
chosen by the case's position in its file (:func:`case_shades`: neighbours get well-separated
shades, every method of a case the same one, the same in every worker and run), so that an
overlay of a sweep reads as a family of curves of one hue.
"""

from __future__ import annotations

import re
import zlib
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
import rerun as rr

from ..baselines import registry

__all__ = ["APP_ID", "DERIVATIVES", "SIGNALS", "SIGNAL_UNITS", "LIMIT_METHODS", "METHODS",
           "METHOD_COLORS", "ROBOT_COLORS", "TRACE_QUANTITIES", "TRACE_COLUMNS",
           "TRACE_METHOD", "WAYPOINTS", "SHADE_RANGE", "trace_columns", "trace_quantities",
           "trace_via_count",
           "split_quantity", "CaseRecording", "CaseBlock", "case_list", "path_part", "unescape_part",
           "split_entity", "profile_entity", "signal_entity", "MULTI_JOINT", "legend_method",
           "trace_entity", "info_entity", "method_color", "shade",
           "case_shades", "series_color", "series_colors", "series_text", "series_texts",
           "series_name", "info_cells", "info_line", "info_texts"]

APP_ID = "iostv-hf"
"""Application id of every recording written by the pipeline."""

DERIVATIVES = ("position", "velocity", "acceleration", "jerk")
"""Names of the rows of a profile ``Y`` (shape ``(4, M)``), and top-level entity of each."""

SIGNALS = ("torque", "tracking_error")
"""Series of a robot motion's joints besides their profiles (:attr:`CaseRecording.signals`), each
the top-level entity of its own tab."""

SIGNAL_UNITS = {"torque": "N m", "tracking_error": "rad"}
"""Units of :data:`SIGNALS`."""

LIMIT_METHODS = ("tau_max", "-tau_max")
"""The torque limits, recorded as two more "methods" of ``torque``: each joint's ±tau_max."""

METHODS = tuple(name for name, m in registry.METHODS.items() if m.profile)
"""The methods with profiles, in legend order (the registry's, without duration-only ones)."""

METHOD_COLORS: dict[str, tuple[int, int, int]] = {name: registry.color(name) for name in METHODS}
"""One hue per method: every series of the method is a shade of it (:func:`series_color`)."""

WAYPOINTS = "waypoints"
"""The "method" of a case's waypoints, drawn as points under ``/position``: black, each case's
points in its shade (dark to mid grey), as the report's black dots."""

ROBOT_COLORS: dict[str, tuple[int, int, int]] = {
    "toppra": (0, 240, 135), "toppra_torque": (255, 0, 255),
    **{name: (64, 64, 64) for name in LIMIT_METHODS}}
"""A robot motion's trajectories that are not in the registry, and the torque limits: toppra's
multi-joint retiming a brighter green than the joint's own 1-DOF ``toppra_path`` (both are in a
joint's profiles), its torque-limited variant magenta, the limits dark grey; every shade of each
stays more than 20 per channel from every shade of another method's."""

TRACE_QUANTITIES = ("S_v", "zeta", "zeta_v", "residual", "log10_abs_residual")
"""Entities under ``/convergence``: the trace columns and ``log10(|residual|)``."""

TRACE_COLUMNS = ("i", "S_v", "zeta", "zeta_v", "residual")
"""Columns of a fixed-point convergence trace of one via point given as scalars."""

#: Trace quantities with one series per via point when the via inputs are given per via point.
_PER_VIA = ("S_v", "zeta_v", "residual", "log10_abs_residual")
_INDEXED = re.compile(r"^(\w+)\[(\d+)\]$")


def _indexed(names: tuple[str, ...], k: int) -> list[str]:
    return [f"{q}[{j}]" if q in _PER_VIA else q for q in names for j in range(k if q in _PER_VIA else 1)]


def trace_columns(k: int | None) -> tuple[str, ...]:
    """Columns of a convergence trace: :data:`TRACE_COLUMNS` (``k`` None: one via point given
    as scalars), else ``i, S_v[0] .. S_v[k-1], zeta, zeta_v[0] .., residual[0] ..`` (the
    iteration of ``k`` via points, traced per ``S_j``; docs/model.md, section 13)."""
    return TRACE_COLUMNS if k is None else ("i", *_indexed(TRACE_COLUMNS[1:], k))


def trace_quantities(k: int | None) -> tuple[str, ...]:
    """The recorded quantities of a trace with :func:`trace_columns` ``(k)``: its columns and
    ``log10_abs_residual`` (per via point: ``log10_abs_residual[j]``)."""
    return TRACE_QUANTITIES if k is None else tuple(_indexed(TRACE_QUANTITIES, k))


def trace_via_count(columns) -> int | None:
    """``k`` of a trace whose columns are given per via point (``S_v[0]`` ...), None for the
    scalar layout :data:`TRACE_COLUMNS` (or a table with neither)."""
    k = sum(1 for c in columns if re.fullmatch(r"S_v\[\d+\]", str(c)))
    return None if "S_v" in columns or k == 0 else k


def split_quantity(quantity: str) -> tuple[str, int | None]:
    """``("S_v", 1)`` for ``"S_v[1]"``, ``(quantity, None)`` for an unindexed quantity."""
    m = _INDEXED.match(quantity)
    return (m.group(1), int(m.group(2))) if m else (quantity, None)

TRACE_METHOD = "homotopy"
"""The method whose iteration a trace is (its series are named and coloured as its profiles)."""

SHADE_RANGE = (-0.45, 0.4)
"""Shades of a method's colour: from 45 % darker (towards black) to 40 % lighter (towards white),
narrow enough that the shades of two methods stay apart."""

# Colors for methods not in the registry (tab10 without the registry's).
_EXTRA_PALETTE = (
    (127, 127, 127),
    (188, 189, 34),
    (23, 190, 207),
)


@dataclass
class CaseRecording:
    """Everything recorded of one solved case.

    Attributes
    ----------
    case_id : str
        Unique id of the case within the run (one entity path part; no control characters).
    info : dict[str, object]
        Inputs and key results, shown as a markdown table and a one-line entry of the case list.
        ``info["series"]`` (else ``info["label"]``) names the case's series (:func:`series_text`).
    profiles : dict[str, tuple[numpy.ndarray, numpy.ndarray]]
        Method name (``"homotopy"``, ``"williams"``, ``"toppra_path"``, ``"ruckig"``, or another
        name) to ``(t, Y)``: ``t`` of shape ``(M,)`` in seconds, ``Y`` of shape ``(4, M)``
        (position, velocity, acceleration, jerk; fewer rows are accepted and log the first
        derivatives only).
    trace : pandas.DataFrame or None
        Fixed-point convergence trace with columns ``i, S_v, zeta, zeta_v, residual``, or
        for via inputs given per via point ``i, S_v[j].., zeta, zeta_v[j].., residual[j]..``
        (:func:`trace_columns`; ``i`` consecutive integer iteration numbers), or None.
    signals : dict[str, dict[str, tuple[numpy.ndarray, numpy.ndarray]]]
        A robot joint's series (:data:`SIGNALS`): quantity to method to ``(t, y)``, both of shape
        ``(M,)`` (:mod:`.signals` makes them from a motion's trajectories).
    waypoints : tuple[numpy.ndarray, numpy.ndarray] or None
        ``(t, q)`` of shape ``(m,)``: the positions the trajectory passes and their times
        (``0, t_1 .. t_k, t_s``; ``m = k + 2``, 2 point to point), or None.
    joint : str or None
        A robot study's joint (its name): its signals go to that joint's views, its methods are
        named by :func:`legend_method`.
    arm : dict or None
        A robot motion's arm in 3D (on its first joint's case): ``{"links": {method: (t, P)},
        "via": V}``, ``t`` (m,) seconds, ``P`` (m, n, 3) the chain of points of
        :func:`pipeline.robot.kinematics.link_points`, ``V`` (k, 3) the end effector at the via
        poses; where the robot has meshes, also ``"meshes"`` (name, bytes, media type, scale)
        and ``"poses"`` ``{method: (translation, quaternion)}`` at the links' times
        (:func:`pipeline.recording.arm.checked_arm`).
    """

    case_id: str
    info: dict[str, object] = field(default_factory=dict)
    profiles: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    trace: pd.DataFrame | None = None
    signals: dict[str, dict[str, tuple[np.ndarray, np.ndarray]]] = field(default_factory=dict)
    waypoints: tuple[np.ndarray, np.ndarray] | None = None
    joint: str | None = None
    arm: dict | None = None


@dataclass
class CaseBlock:
    """Many cases' recordings as arrays, as a solved batch gives them: the same recording as
    :meth:`cases` (a :class:`CaseRecording` each), written without making those
    (:func:`pipeline.recording.write_chunk_recording`: the checks and the batches on whole
    arrays).

    Attributes
    ----------
    case_ids : list of str
        The cases, in order (unique, as a file's must be).
    info : dict of str to list
        Every case's info, a column per key (every case has every key), in order.
    profiles : dict of str to (numpy.ndarray, numpy.ndarray)
        Method to ``(t, Y)``: ``t`` of shape ``(N, M)``, float64 seconds, ``Y`` of shape ``(rows,
        N, M)``, rows 1 to 4 as in :class:`CaseRecording`.  A case whose samples of a method are
        not all finite (an infeasible case) has no profile of that method.
    waypoints : (numpy.ndarray, numpy.ndarray) or None
        ``(t, q)`` of shape ``(N, W)``; a NaN position is not a waypoint of that case (a
        point-to-point case's via point).
    """

    case_ids: list[str]
    info: dict[str, list] = field(default_factory=dict)
    profiles: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    waypoints: tuple[np.ndarray, np.ndarray] | None = None
    _recorded: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __len__(self) -> int:
        return len(self.case_ids)

    def recorded(self, method: str) -> np.ndarray:
        """``(N,)`` bool: the cases that have a profile of ``method`` (all samples finite),
        found once (the checks, the batches and the texts all ask)."""
        if method not in self._recorded:
            self._recorded[method] = np.isfinite(self.profiles[method][1]).all(axis=(0, 2))
        return self._recorded[method]

    def cases(self) -> list[CaseRecording]:
        """The same cases one by one."""
        infos = ([dict(zip(self.info, row, strict=True)) for row in zip(*self.info.values(), strict=True)]
                 if self.info else [{} for _ in self.case_ids])
        have = {name: self.recorded(name) for name in self.profiles}
        if self.waypoints is not None:
            t_w, q_w = self.waypoints
            known = np.isfinite(q_w)
            whole = known.all(axis=1)
        out = []
        for i, (case_id, info) in enumerate(zip(self.case_ids, infos, strict=True)):
            waypoints = None
            if self.waypoints is not None:
                waypoints = ((t_w[i], q_w[i]) if whole[i] else
                             (t_w[i][known[i]], q_w[i][known[i]]))
            out.append(CaseRecording(
                case_id=case_id, info=info, waypoints=waypoints,
                profiles={name: (t[i], Y[:, i]) for name, (t, Y) in self.profiles.items()
                          if have[name][i]}))
        return out

    def subset(self, keep: np.ndarray) -> CaseBlock:
        """The cases where the boolean mask ``keep`` is True."""
        idx = np.flatnonzero(keep)
        if idx.size == len(self.case_ids):
            return self
        return CaseBlock(
            case_ids=[self.case_ids[i] for i in idx],
            info={k: [v[i] for i in idx] for k, v in self.info.items()},
            profiles={name: (t[idx], Y[:, idx]) for name, (t, Y) in self.profiles.items()},
            waypoints=None if self.waypoints is None else tuple(x[idx] for x in self.waypoints))


def case_list(cases) -> list[CaseRecording]:
    """A :class:`CaseBlock`'s :meth:`~CaseBlock.cases`, or the list of cases itself."""
    return cases.cases() if isinstance(cases, CaseBlock) else list(cases)


# --------------------------------------------------------------------------------------------
# Entity paths


_CONTROL = re.compile("[\x00-\x1f\x7f]")


def path_part(name: str, what: str) -> str:
    """``name`` as one escaped entity path part; ``ValueError`` (naming ``what``) if unusable."""
    if not isinstance(name, str) or not name:
        raise ValueError(f"{what} must be a non-empty string, got {name!r}")
    if _CONTROL.search(name):
        raise ValueError(f"{what} must not contain control characters, got {name!r}")
    return rr.escape_entity_path_part(name)


_UNESCAPE = re.compile(r"\\(.)")


def unescape_part(escaped: str) -> str:
    """The name an escaped path part stands for (inverse of :func:`path_part`)."""
    return _UNESCAPE.sub(r"\1", escaped)


def split_entity(entity: str) -> list[str]:
    """The names an entity path stands for, part by part (inverse of the escaped path)."""
    parts, current, escaped = [], [], False
    for c in entity.lstrip("/"):
        if escaped:
            current.append(c)
            escaped = False
        elif c == "\\":
            escaped = True
        elif c == "/":
            parts.append("".join(current))
            current = []
        else:
            current.append(c)
    parts.append("".join(current))
    return parts


def profile_entity(derivative: str, method: str, batch: str, joint: str = "") -> str:
    """``/<derivative>/<method>/<batch>``: one derivative of a method's profile batch (or the
    waypoints'); a robot joint's (``joint`` given) ``/<derivative>/<joint>/<method>/<batch>``,
    as its signals (:func:`signal_entity`)."""
    if joint:
        return signal_entity(derivative, joint, method, batch)
    return f"/{derivative}/{path_part(method, 'method')}/{path_part(batch, 'batch')}"


def signal_entity(quantity: str, joint: str, method: str, batch: str) -> str:
    """``/<quantity>/<joint>/<method>/<batch>``: one robot joint's signal of a method's batch."""
    return (f"/{quantity}/{path_part(joint, 'joint')}/{path_part(method, 'method')}"
            f"/{path_part(batch, 'batch')}")


def trace_entity(quantity: str, batch: str) -> str:
    """``/convergence/<quantity>/<batch>``: one trace quantity of a trace batch; a quantity of
    via point ``j`` (``S_v[j]``) is ``/convergence/S_v/<batch>/<j>``, in the view of ``S_v``."""
    base, j = split_quantity(quantity)
    entity = f"/convergence/{base}/{path_part(batch, 'batch')}"
    return entity if j is None else f"{entity}/{j}"


def info_entity(batch: str) -> str:
    """``/info/<batch>``: the info texts of a file's cases."""
    return f"/info/{path_part(batch, 'batch')}"


# --------------------------------------------------------------------------------------------
# Series names and colors


def series_text(case_id: str, info: dict) -> str:
    """What distinguishes the case in its study: ``info["series"]`` (the varied inputs, e.g.
    ``n=3 a_v=0.5``), else its label, else the case id's first 8 characters (one line)."""
    return _series_text(case_id, info.get("series"), info.get("label"))


def _series_text(case_id: str, series: object, label: object) -> str:
    for value in (series, label):
        if isinstance(value, str) and value.strip():
            return " ".join(value.split())
    return case_id[:8]


def series_texts(block: CaseBlock) -> list[str]:
    """:func:`series_text` of every case of a block, from its info columns."""
    none = [None] * len(block)
    return [_series_text(c, s, lb) for c, s, lb in zip(
        block.case_ids, block.info.get("series", none), block.info.get("label", none), strict=True)]


MULTI_JOINT = ("toppra", "toppra_torque", "ruckig")
"""A robot motion's trajectories made for all its joints at once (toppra's retiming of the joint
path, with the torque limits, ruckig through the via poses): in a robot joint's profiles
``toppra`` is the motion's, next to the joint's own 1-DOF baselines (``toppra_path``,
``ruckig``: the registry's, run on that joint alone)."""

#: Methods the same for a joint alone and for the motion: the homotopy, Williams' polynomial
#: through the joint's waypoints at the motion's times, and the torque limits.
_JOINT_AND_MOTION = ("homotopy", "williams", *LIMIT_METHODS, WAYPOINTS)


def legend_method(method: str, joint: str | None = None, *, signal: bool = False) -> str:
    """The method's name in a legend: as it is, except for a robot joint's (``joint`` given),
    where a multi-joint motion's reads ``ruckig (multi-joint)`` and a baseline run on the joint
    alone ``ruckig (1-DOF)`` (``signal``: torques and tracking errors, every one a motion's)."""
    if not joint or method in _JOINT_AND_MOTION:
        return method
    if signal:
        return f"{method} (multi-joint)" if method in MULTI_JOINT else method
    return f"{method} (multi-joint)" if method == "toppra" else f"{method} (1-DOF)"


def series_name(method: str, case_id: str, info: dict) -> str:
    """The legend entry of a case's series: ``<method> <series text>``."""
    return f"{method} {series_text(case_id, info)}"


def method_color(method: str) -> tuple[int, int, int]:
    """The method's registry color (the waypoints: black); a stable palette color for a
    method not recorded there."""
    if method == WAYPOINTS:
        return (0, 0, 0)
    known = METHOD_COLORS.get(method) or ROBOT_COLORS.get(method)
    if known is not None:
        return known
    return _EXTRA_PALETTE[zlib.crc32(method.encode()) % len(_EXTRA_PALETTE)]


def shade(color: tuple[int, int, int], s: float) -> tuple[int, int, int]:
    """``color`` darkened towards black (``s < 0``) or lightened towards white (``s > 0``) by
    the fraction ``|s|``."""
    out = [c * (1.0 + s) if s < 0 else c + (255.0 - c) * s for c in map(float, color)]
    return tuple(min(255, max(0, round(v))) for v in out)  # round: half to even, as np.rint


_GOLDEN = (np.sqrt(5.0) - 1.0) / 2.0


def case_shades(n: int, key: str) -> np.ndarray:
    """The shades ``s`` (in :data:`SHADE_RANGE`) of a file's ``n`` cases, by position: a golden
    ratio sequence started at a hash of ``key`` (the file's first case id), so that neighbours
    in a sweep (consecutive cases of a file) always get well-separated shades and every
    method of a case the same one, in every worker and run."""
    lo, hi = SHADE_RANGE
    u = (zlib.crc32(key.encode()) / 2**32 + _GOLDEN * np.arange(n)) % 1.0
    return lo + (hi - lo) * u


def series_color(method: str, s: float) -> tuple[int, int, int]:
    """A series' colour: shade ``s`` of the method's colour (:func:`case_shades`)."""
    return shade(method_color(method), float(s))


def series_colors(method: str, shades: np.ndarray) -> np.ndarray:
    """:func:`series_color` of many shades at once, ``(k, 3)`` uint8: :func:`shade`'s
    arithmetic on arrays (the same float64 operations, ``np.rint`` rounding half to even as
    ``round``), without a Python call per series."""
    c = np.array(method_color(method), dtype=np.float64)
    s = np.asarray(shades, dtype=np.float64)[:, np.newaxis]
    out = np.where(s < 0, c * (1.0 + s), c + (255.0 - c) * s)
    return np.clip(np.rint(out), 0, 255).astype(np.uint8)


# --------------------------------------------------------------------------------------------
# Info text


#: Value types whose text is their ``repr`` in both forms (:func:`_texts`).
_REPR_TYPES = frozenset((float, int, bool))
#: The cells a case's recording adds after its info (:func:`_extra_cells`).
_EXTRA_KEYS = ("methods recorded", "signals recorded", "trace iterations")


def _texts(value: object) -> tuple[str, str]:
    """A value as text on one line (the case list) and as a markdown table cell: floats at
    full precision (``repr``), in one pass for both."""
    if type(value) is not float and isinstance(value, np.generic):
        value = value.item()
    if type(value) in _REPR_TYPES:
        text = repr(value)
        return text, text  # nothing to escape
    if isinstance(value, np.ndarray):
        value = np.array2string(value, separator=", ", max_line_width=10**6)
    line = _one_line(str(value))
    return line, _escaped(line)


def _escaped(line: str) -> str:
    """A one-line text as a markdown table cell (backslashes and pipes escaped)."""
    return line.replace("\\", "\\\\").replace("|", "\\|")


def _column_texts(values: list) -> tuple[list[str], list[str]]:
    """:func:`_texts` of one info key's values over many cases, as a line list and a cell list:
    one formatter for the whole column when its values are all numbers (``repr``) or all
    strings, :func:`_texts` per value otherwise."""
    types = set(map(type, values))
    if types <= _REPR_TYPES:
        texts = _distinct_texts(repr, values) if len(types) == 1 else list(map(repr, values))
        return texts, texts
    if types <= {str}:
        lines = _distinct_texts(_one_line, values)
        return lines, _distinct_texts(_escaped, lines)
    pairs = [_texts(v) for v in values]
    return [line for line, _ in pairs], [cell for _, cell in pairs]


def _distinct_texts(text, values: list) -> list[str]:
    """``[text(v) for v in values]``, ``text`` called once per distinct value when most repeat
    (a sweep's constant inputs).  ``values`` are of one type, equal ones with equal texts; a
    zero (``-0.0 == 0.0``) turns it off."""
    distinct = dict.fromkeys(values)
    if 2 * len(distinct) > len(values) or 0 in distinct:
        return list(map(text, values))
    texts = {v: text(v) for v in distinct}
    return [texts[v] for v in values]


def _one_line(text: str) -> str:
    return " ".join(text.split())


def _extra_cells(case: CaseRecording) -> tuple[str | None, str | None, str | None]:
    """The cells of :data:`_EXTRA_KEYS` of a case (None: the case has no such cell)."""
    return (", ".join(case.profiles) or "none",
            ", ".join(case.signals) if case.signals else None,
            None if case.trace is None else str(len(case.trace)))


def _cell_keys(case: CaseRecording) -> tuple:
    """A case's cell keys in order (a repeat counts once): its info's, then those of
    :data:`_EXTRA_KEYS` it has."""
    methods, signals, trace = _EXTRA_KEYS
    return (*case.info, methods, *((signals,) if case.signals else ()),
            *((trace,) if case.trace is not None else ()))


def _scatter(target: list, members: list[int], values: list) -> list:
    """``values`` put at ``members`` of ``target``; ``values`` itself when they are all of it."""
    if len(members) == len(target):
        return values
    for j, v in zip(members, values, strict=True):
        target[j] = v
    return target


def info_texts(cases) -> tuple[list[str], dict[str, list[str]]]:
    """The texts of :func:`info_cells` for many cases at once (a list of cases or a
    :class:`CaseBlock`): each case's line in the case list and the markdown cells as columns by
    key (every key of the cases, in order of appearance; ``""`` where a case has none), built a
    column at a time: one formatter per info key and group of cases with the same keys
    (:func:`_column_texts`), not one per value."""
    if isinstance(cases, CaseBlock):
        lines, columns = _group_texts(cases.info, series_texts(cases), cases.case_ids)
        methods = list(cases.profiles)
        have = np.zeros((len(cases), len(methods)), bool)  # (case, method)
        for j, m in enumerate(methods):
            have[:, j] = cases.recorded(m)
        columns[_EXTRA_KEYS[0]] = [", ".join(m for m, h in zip(methods, row, strict=True) if h)
                                   or "none" for row in have.tolist()]
        return lines, columns
    n = len(cases)
    texts = [series_text(c.case_id, c.info) for c in cases]
    keys = dict.fromkeys(k for layout in dict.fromkeys(map(_cell_keys, cases)) for k in layout)
    columns = {k: [""] * n for k in keys}
    lines = [""] * n
    groups: dict[tuple, list[int]] = {}
    for j, c in enumerate(cases):
        groups.setdefault(tuple(c.info), []).append(j)
    for info_keys, members in groups.items():
        values = {key: [cases[j].info[key] for j in members] for key in info_keys}
        got, cells = _group_texts(values, [texts[j] for j in members],
                                  [cases[j].case_id for j in members])
        for key in info_keys:
            columns[key] = _scatter(columns[key], members, cells[key])
        lines = _scatter(lines, members, got)
    extras = [_extra_cells(c) for c in cases]
    for k, key in enumerate(_EXTRA_KEYS):
        if key in columns:  # over the info's cell of the same key, where the case has one
            columns[key] = [old if e[k] is None else e[k]
                            for old, e in zip(columns[key], extras, strict=True)]
    return lines, columns


def _group_texts(values: dict[str, list], texts: list[str], case_ids: list[str]
                 ) -> tuple[list[str], dict[str, list[str]]]:
    """The lines and info cells (by key) of cases with the same info keys: ``values`` their
    info columns, ``texts`` their series texts."""
    parts, some_left_out, cells = [], False, {}
    for key, column in values.items():
        line, cells[key] = _column_texts(column)
        if key == "label":  # left out where the series text repeats it
            part = [None if v in ("", text) else f"{key}={v}"
                    for text, v in zip(texts, line, strict=True)]
            if any(part):
                parts.append(part)
                some_left_out = some_left_out or not all(part)
        elif key != "series":
            prefix = f"{key}="
            parts.append([prefix + v for v in line])
    join = (lambda p: ", ".join(filter(None, p))) if some_left_out else ", ".join
    bodies = list(map(join, zip(*parts, strict=True))) if parts else [""] * len(texts)
    heads = [f"{text} | case {c}" for text, c in zip(texts, case_ids, strict=True)]
    return [f"{h} | {b}" if b else h for h, b in zip(heads, bodies, strict=True)], cells


def info_cells(case: CaseRecording) -> tuple[str, dict[str, str]]:
    """The case's line in the viewer's case list and its markdown cells by key.

    The line starts with the series text (the inputs that vary in the study), then the case
    id, then every other ``key=value`` of the info at full precision (``series`` and a label
    the series text repeats are left out of the line, kept in the cells); the cells are the
    info's, then ``methods recorded`` (and ``signals recorded``, ``trace iterations`` when the
    case has them).  :func:`info_texts` makes the same texts for many cases at once.
    """
    lines, columns = info_texts([case])
    return lines[0], {key: cells[0] for key, cells in columns.items()}


def info_line(case: CaseRecording) -> str:
    """The case's line in the viewer's case list (:func:`info_cells`)."""
    return info_cells(case)[0]
