"""TOML study files: parsing, validation (one-line errors) and grid expansion.

A study names model inputs (numbers, lists, inclusive ``{start, stop, num, log}`` ranges, rule
names), optional ``[zip.<group>]`` groups of equal-length lists that advance together, solver and
sampling options, baselines and optional joint limits.  It expands into the product of its axes,
in file order: ``[inputs]`` keys, then zip groups, then ``[solver]`` and ``[limits]`` lists (the
first axis varies slowest).

Validation runs before anything else and collects every problem at once; each is one line
``<file name>: <key.path>: <what is wrong>``.  Structure first (keys, types, axes); when that is
sound, every case is resolved (shape rules, :mod:`pipeline.shapes`) and checked against the
model's domain (:func:`pipeline.domain.domain_violations`), summarized to one line per key.
Nothing here writes files.
"""

from __future__ import annotations

import difflib
import hashlib
import itertools
import json
import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from . import shapes
from .domain import DomainError, domain_violations, pole_bound
from .errors import StudyError

__all__ = ["StudyError", "Study", "KINDS", "load_study", "parse_study", "case_id", "COLUMNS",
           "MAX_CASES"]

MODEL_KEYS = ("q0", "via", "final", "t_v", "t_s", "n", "a", "n_v", "a_v")
VIA_KEYS = ("via", "t_v", "n_v", "a_v")
REQUIRED = ("q0", "final", "t_s", "n", "a")
INPUT_KEYS = (*MODEL_KEYS, "label")
TOP_KEYS = ("name", "description", "kind", "inputs", "zip", "solver", "sampling", "baselines", "limits",
            "design", "robot", "joints")
SOLVER_KEYS = ("method", "tol", "max_iter", "s_v0")
#: What a study is, stated in the file (``kind = "..."``) or read from its tables; the report's
#: sections and the chunk solver's steps follow from it (not from column names).
KINDS = {
    "cases": "given cases (constants and zip groups of equal-length lists), solved and compared",
    "sweep": "a grid over one or more [inputs] axes (ranges or lists), solved and compared",
    "paper": "the article's figures (cases labelled fig1, fig2, ...) and its claims",
    "limits": "limits-first: the shortest t_s under [limits] per case",
    "design": "the shapes designed for the goals in [design]",
    "robot": "a multi-joint motion of a robot file, every joint designed",
}
METHODS = ("closed-form", "fixed-point")
BASELINES = ("williams", "toppra_path", "toppra_waypoints", "optimal_path", "ruckig")
LIMIT_KEYS = ("v_max", "a_max", "j_max")
RANGE_KEYS = ("start", "stop", "num", "log")
RULE_KEYS = ("a", "a_v", "n", "n_v")
SOLVER_DEFAULTS = {"method": "closed-form", "tol": 1e-12, "max_iter": 100_000, "s_v0": "via"}
SAMPLES_DEFAULT = 201
#: ``[design]`` keys (:class:`pipeline.design.Goals` and search options) and their defaults;
#: the first seven may be lists (axes).  Cases carry them as ``design_<key>`` columns.
DESIGN_DEFAULTS = {
    "continuity": "C0", "rest": "none", "no_overshoot": False, "minimize": "j_peak",
    "v_max": math.nan, "a_max": math.nan, "j_max": math.nan, "pareto": "", "front_size": 100,
    "population": 15, "generations": 100, "seed": 0,
}
DESIGN_AXES = ("continuity", "rest", "no_overshoot", "minimize", "v_max", "a_max", "j_max")
DESIGN_COLUMNS = tuple(f"design_{k}" for k in DESIGN_DEFAULTS)
JOINT_KEYS = ("q0", "via", "final")
#: Columns of :meth:`Study.cases`, in order.
COLUMNS = (
    "case_id", "label", *MODEL_KEYS, *(f"{k}_rule" for k in RULE_KEYS),
    "method", "tol", "max_iter", "s_v0", "samples", *LIMIT_KEYS,
)
#: Largest grid a study may expand to.
MAX_CASES = 10_000_000

_NAME = re.compile(r"[a-z0-9][a-z0-9._-]*")
_SAFE = re.compile(r"[A-Za-z0-9_-]+")
_BAD = object()  # an invalid value, already reported
# rule -> (resolved keys, duration key, shape function, inputs named in messages)
_RULES = {
    rule: (shapes.RULE_SHAPES[rule][0], t_key, shapes.RULE_SHAPES[rule][1], named)
    for rule, (t_key, named) in {"c1": ("t_v", ("t_v", "n_v")), "c2": ("t_v", ("t_v",)),
                                 "rest": ("t_s", ("t_s", "n")), "rest2": ("t_s", ("t_s",))}.items()
}



# ---------------------------------------------------------------- small helpers


def _q(s) -> str:
    s = str(s)
    return json.dumps(s if len(s) <= 40 else s[:40] + "...")


def _tname(x) -> str:
    if isinstance(x, bool):
        return f"a boolean ({str(x).lower()})"
    if isinstance(x, int | float):
        return f"a number ({x!r})"
    if isinstance(x, str):
        return f"a string ({_q(x)})"
    return {list: "an array", dict: "a table"}.get(type(x), f"a {type(x).__name__}")


def _show(v) -> str:
    return '"none"' if v is None else _q(v) if isinstance(v, str) else f"{v:g}"


def _either(options) -> str:
    options = list(options)
    return options[0] if len(options) == 1 else ", ".join(options[:-1]) + " or " + options[-1]


def _num(x) -> float | None:
    """``float(x)`` for an int or a float (not a bool), else None."""
    if isinstance(x, bool) or not isinstance(x, int | float):
        return None
    try:
        return float(x)
    except OverflowError:
        return math.inf if x > 0 else -math.inf


def _join(parent: str, key) -> str:
    key = str(key)
    safe = key if _SAFE.fullmatch(key) else re.sub(r"[^A-Za-z0-9_-]", "_", key) or "_"
    return f"{parent}.{safe}" if parent else safe


def _unknown(key, allowed) -> str:
    key = str(key)
    close = difflib.get_close_matches(key, allowed, n=1)
    hint = f"did you mean {_q(close[0])}?" if close else "allowed: " + ", ".join(allowed)
    shown = "" if _SAFE.fullmatch(key) else f" {_q(key)}"
    return f"unknown key{shown} ({hint})"


def _table(x, path, allowed, probs) -> dict | None:
    """The known keys of table ``x``; unknown keys and a non-table are reported."""
    if not isinstance(x, dict):
        probs.append((path, f"expected a table, got {_tname(x)}"))
        return None
    for k in x:
        if k not in allowed:
            probs.append((_join(path, k), _unknown(k, allowed)))
    return {k: v for k, v in x.items() if k in allowed}


# ---------------------------------------------------------------- scalar parsers


def _scalar(x, path, probs, strings=(), number=True):
    """A float (if ``number``) or one of ``strings`` (``"none"`` gives None); else ``_BAD``."""
    v = _num(x) if number else None
    if v is not None:
        return v
    if isinstance(x, str) and x in strings:
        return None if x == "none" else x
    expected = _either((["a number"] if number else []) + [_q(s) for s in strings])
    if isinstance(x, str) and strings:
        close = ([v for v in strings if v.lower() == x.lower()]
                 or difflib.get_close_matches(x, strings, n=1))
        hint = f" (did you mean {_q(close[0])}?)" if close else ""
        probs.append((path, f"unknown value {_q(x)}{hint}: expected {expected}"))
    else:
        probs.append((path, f"expected {expected}, got {_tname(x)}"))
    return _BAD


def _positive(x, path, probs):
    v = _scalar(x, path, probs)
    if v is not _BAD and not (math.isfinite(v) and v > 0):
        probs.append((path, f"must be a finite number > 0 (got {v:g})"))
        return _BAD
    return v


def _integer(x, path, probs, minimum):
    if isinstance(x, bool) or not isinstance(x, int):
        probs.append((path, f"expected an integer >= {minimum}, got {_tname(x)}"))
        return _BAD
    if x < minimum:
        probs.append((path, f"must be at least {minimum} (got {x})"))
        return _BAD
    return x


def _s_v0(x, path, probs):
    v = _scalar(x, path, probs, ("via",))
    if v == "via":
        return math.nan
    if v is not _BAD and not math.isfinite(v):
        probs.append((path, f"must be a finite number or \"via\" (got {v:g})"))
        return _BAD
    return v


def _label(x, path, probs):
    if isinstance(x, str):
        return x
    probs.append((path, f"expected a string, got {_tname(x)}"))
    return _BAD


def _input_parser(key, probs):
    if key == "label":
        return lambda x, p: _label(x, p, probs)
    strings = (("none",) if key in VIA_KEYS else ()) + shapes.RULES.get(key, ())
    return lambda x, p: _scalar(x, p, probs, strings)


_SOLVER_PARSERS = {
    "method": lambda x, p, probs: _scalar(x, p, probs, METHODS, number=False),
    "tol": _positive,
    "max_iter": lambda x, p, probs: _integer(x, p, probs, 1),
    "s_v0": _s_v0,
}


# ---------------------------------------------------------------- values and axes


def _range(t, path, probs):
    """Check a ``{start, stop, num, log}`` table: ``("range", (start, stop, num, log))``."""
    n0 = len(probs)
    for k in t:
        if k not in RANGE_KEYS:
            probs.append((_join(path, k), _unknown(k, RANGE_KEYS)))
    for k in ("start", "stop", "num"):
        if k not in t:
            probs.append((f"{path}.{k}", "missing: a range table needs start, stop and num"))
    bounds = {}
    for k in ("start", "stop"):
        if k in t:
            v = _num(t[k])
            if v is None or not math.isfinite(v):
                probs.append((f"{path}.{k}", f"expected a finite number, got {_tname(t[k])}"))
            else:
                bounds[k] = v
    num = t.get("num", 1)
    if isinstance(num, bool) or not isinstance(num, int):
        probs.append((f"{path}.num", f"expected an integer >= 1, got {_tname(num)}"))
    elif num < 1:
        probs.append((f"{path}.num", f"num = {num}: an axis needs at least one value"))
    log = t.get("log", False)
    if not isinstance(log, bool):
        probs.append((f"{path}.log", f"expected true or false, got {_tname(log)}"))
    elif log and any(v <= 0 for v in bounds.values()):
        shown = ", ".join(f"{k} = {v:g}" for k, v in bounds.items())
        probs.append((f"{path}.log", f"log = true needs start and stop > 0 (got {shown})"))
    if len(probs) > n0:
        return None
    return "range", (bounds["start"], bounds["stop"], num, log)


def _values(x, path, parse, probs, ranges=True, scalar=True):
    """``("const", v)``, ``("axis", [v, ...])``, ``("range", spec)``, or None if invalid."""
    if isinstance(x, dict) and ranges:
        return _range(x, path, probs)
    if isinstance(x, list):
        if not x:
            probs.append((path, "empty list: an axis needs at least one value"))
            return None
        vals = [parse(v, f"{path}[{i}]") for i, v in enumerate(x)]
        return None if any(v is _BAD for v in vals) else ("axis", vals)
    if not scalar:
        probs.append((path, f"expected a list (a zip group holds lists), got {_tname(x)}"))
        return None
    v = parse(x, path)
    return None if v is _BAD else ("const", v)


def _length(parsed) -> int:
    kind, v = parsed
    return 1 if kind == "const" else v[2] if kind == "range" else len(v)


def _lengths(axes) -> list[tuple[str, int]]:
    return [(a, _length(next(iter(cols.values())))) for a, cols in axes]


def _materialize(parsed) -> list:
    kind, v = parsed
    if kind != "range":
        return v
    start, stop, num, log = v
    with np.errstate(all="ignore"):
        return (np.geomspace if log else np.linspace)(start, stop, num).tolist()


def _split(entries: dict, axis_name) -> tuple[dict, list]:
    """Constants and ``(axis name, {column: parsed})`` axes, in order, from parsed entries."""
    const, axes = {}, []
    for key, parsed in entries.items():
        if parsed[0] == "const":
            const[key] = parsed[1]
        else:
            axes.append((axis_name(key), {key: parsed}))
    return const, axes


def _check_required(origin: dict, entries: dict, probs, design=False, robot=False) -> None:
    """Report missing inputs: the end term always, the via term when via is given (in a design
    study the shapes are designed, a robot study's waypoints are in ``[joints]``)."""
    if design:
        shapes_given = [k for k in RULE_KEYS if k in origin]
        if shapes_given and len(shapes_given) < len(RULE_KEYS) and not robot:
            missing = [k for k in ("n", "a", "n_v", "a_v") if k not in origin]
            probs.append((f"inputs.{missing[0]}", "missing: a design study's shapes are the "
                                                  "reference design: give all of n, a, n_v, "
                                                  "a_v or none"))
        if robot:
            for k in ("t_v", "t_s"):
                if k not in origin:
                    probs.append((f"inputs.{k}", "missing: required (shared by all joints)"))
            return
        if "via" not in origin:
            probs.append(("inputs.via", "missing: a design study needs a via point"))
    for k in REQUIRED:
        if design and k in RULE_KEYS:
            continue
        if k not in origin:
            probs.append((f"inputs.{k}", "missing: required (a number, a list or a range table)"))
    if "via" not in origin:
        if "t_v" in origin:
            probs.append(("inputs.via", "missing: t_v is given without via "
                                        "(give via, or omit t_v for point-to-point)"))
        return
    kind, v = entries.get("via", ("const", None))
    if kind == "range" or any(x is not None for x in (v if kind == "axis" else [v])):
        for k in ("t_v",) if design else ("t_v", "n_v", "a_v"):
            if k not in origin:
                why = "via is given without t_v" if k == "t_v" else "required when via is given"
                probs.append((f"inputs.{k}", f'missing: {why} (or set via = "none")'))


# ---------------------------------------------------------------- one case


def _resolve(raw: dict, placeholders=None) -> tuple[dict, dict, list]:
    """Resolve the rules of one input combination and check it against the domain.

    Returns the resolved values (None where unset or unresolved), the rule names and the
    problems as ``(key, message)``, at most one per key.  ``placeholders`` stand in for unset
    keys during the checks and are returned as None.
    """
    stand_in = {k: v for k, v in (placeholders or {}).items() if k not in raw}
    vals = {k: raw.get(k, stand_in.get(k)) for k in MODEL_KEYS}
    rules = dict.fromkeys(RULE_KEYS, "")
    issues, failed, rule_errors = [], set(), []
    terms = [("n", "a")]
    if vals["via"] is None:  # point-to-point: the via keys do not apply
        vals.update(dict.fromkeys(VIA_KEYS))
    else:
        terms.append(("n_v", "a_v"))
        for k in ("t_v", "n_v", "a_v"):
            if vals[k] is None:
                issues.append((k, f'{k} is "none" but via = {vals["via"]:g} is given'))
                failed.add(k)
    for m_key, b_key in terms:
        rule = next((v for v in (vals[m_key], vals[b_key]) if isinstance(v, str)), None)
        if rule is None:
            continue
        keys, t_key, func, named = _RULES[rule]
        wrong = [k for k in keys if vals[k] != rule]  # "c2"/"rest2" name both keys
        if wrong:
            owner = b_key if wrong[0] == m_key else m_key
            issues.append((owner, f'rule "{rule}" needs {wrong[0]} = "{rule}" too '
                                  f"(got {wrong[0]} = {_show(vals[wrong[0]])})"))
        elif all(vals[k] is not None for k in named):
            try:
                for k, v in zip(keys, func(vals), strict=True):
                    vals[k], rules[k] = v, rule
            except DomainError as err:
                rule_errors.append((rule, keys, b_key, t_key, named, err))
            except OverflowError:  # shapes.zero_curvature_shape: math.exp for T near 1
                err = DomainError(keys[0], math.inf, f"{keys[0]} = exp(2/({t_key} - 1)) "
                                  f"overflows for {t_key} = {vals[t_key]:g}")
                rule_errors.append((rule, keys, b_key, t_key, named, err))
        for k in (m_key, b_key):  # unresolved rules
            if isinstance(vals[k], str):
                vals[k] = None
                failed.add(k)
    errs = domain_violations(
        vals["q0"], vals["final"], vals["t_s"], vals["n"], vals["a"],
        via=vals["via"], t_v=vals["t_v"], n_v=vals["n_v"], a_v=vals["a_v"],
    )
    errs = [e for e in errs if e.parameter not in failed]
    reported = {e.parameter for e in errs}
    for rule, keys, b_key, t_key, named, err in rule_errors:
        if err.parameter not in keys and err.parameter in reported:
            continue  # an input of the rule is itself outside the domain
        if err.parameter == b_key:
            given = ", ".join(f"{k} = {vals[k]:g}" for k in named)
            msg = (f'rule "{rule}" gives {b_key} = {err.value:.6g} at or above the pole bound '
                   f"{float(pole_bound(vals[t_key])):.6g} for {given}")
        else:
            msg = f'rule "{rule}" cannot be met: {err}'
        issues.append((keys[-1], msg))
    issues += [(e.parameter, str(e)) for e in errs]
    seen = set()
    vals.update(dict.fromkeys(stand_in))
    return vals, rules, [(k, m) for k, m in issues if not (k in seen or seen.add(k))]


# ---------------------------------------------------------------- case ids


def _canon(obj) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False)


def _f(v):
    v = float(v)
    return None if math.isnan(v) else v + 0.0  # -0.0 -> 0.0


def _inputs_json(row) -> str:
    return _canon({k: _f(row[k]) for k in MODEL_KEYS})


def _others_json(row) -> str:
    design = ""
    if row.get("design_continuity", "") not in ("", None):  # design studies only
        design = ',"design":' + _canon({k: (_f(row[c]) if isinstance(row[c], float | np.floating)
                                           else row[c].item() if hasattr(row[c], "item")
                                           else row[c]) for k, c in
                                       zip(DESIGN_DEFAULTS, DESIGN_COLUMNS, strict=True)})
        if row.get("robot", ""):
            design += ',"robot":' + _canon({"robot": row["robot"], "joints": row["joints"]})
    return (design + ',"limits":' + _canon({k: _f(row[k]) for k in LIMIT_KEYS})
            + ',"samples":' + _canon(int(row["samples"]))
            + ',"solver":' + _canon({"max_iter": int(row["max_iter"]), "method": str(row["method"]),
                                    "s_v0": _f(row["s_v0"]), "tol": _f(row["tol"])}) + "}")


def _hash(inputs_json: str, others_json: str) -> str:
    return hashlib.sha256(('{"inputs":' + inputs_json + others_json).encode()).hexdigest()[:16]


def case_id(row) -> str:
    """Stable id of one case: the first 16 hex digits of the SHA-256 of its canonical JSON.

    The JSON (sorted keys, no spaces, NaN as null, -0.0 as 0.0, floats by shortest repr) is
    ``{"inputs": {q0, via, final, t_v, t_s, n, a, n_v, a_v}, "limits": {a_max, j_max, v_max},
    "samples": int, "solver": {max_iter, method, s_v0, tol}}`` with the resolved values; labels,
    rule names and the study do not enter it.

    Parameters
    ----------
    row : mapping
        A row of :meth:`Study.cases` (or any mapping with those columns).
    """
    return _hash(_inputs_json(row), _others_json(row))


# ---------------------------------------------------------------- the study


@dataclass(frozen=True)
class Study:
    """A validated study.  Build with :func:`load_study` or :func:`parse_study`.

    Attributes
    ----------
    name, description : str
    kind : str
        One of :data:`KINDS`: stated by the file's ``kind`` key or read from its tables.
    source_text : str
        The file's text ("" when parsed from a dict).
    source_path : Path or None
    axes : list of (str, int)
        Axis names (``inputs.n``, ``zip.figure``, ``solver.method``, ``limits.v_max``) and
        lengths, in expansion order (first varies slowest).
    solver : dict
        ``method``, ``tol``, ``max_iter``, ``s_v0`` as given (lists for axes), defaults filled.
    samples : int
    baselines : dict of str to bool
    limits_first : bool
    limits : dict
        ``v_max``, ``a_max``, ``j_max`` as given (empty unless limits-first).
    design : dict or None
        The ``[design]`` table as given (None: not a design study).
    robot : dict or None
        ``{"robot": name or file, "joints": JSON of the per-joint waypoints}`` (robot studies).
    """

    name: str
    description: str
    source_text: str
    source_path: Path | None
    axes: list
    kind: str
    solver: dict
    samples: int
    baselines: dict
    limits_first: bool
    limits: dict = field(default_factory=dict)
    design: dict | None = None
    robot: dict | None = None
    _inputs: dict = field(default_factory=dict, repr=False, compare=False)
    _others: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def size(self) -> int:
        """Number of cases (the product of the axis lengths)."""
        return math.prod(n for _, n in self.axes)

    @property
    def columns(self) -> tuple:
        """Columns of :meth:`cases`: :data:`COLUMNS`, then :data:`DESIGN_COLUMNS` in a design
        study, then ``robot, joints`` in a robot study."""
        return (COLUMNS + (DESIGN_COLUMNS if self.design is not None else ())
                + (("robot", "joints") if self.robot is not None else ()))

    def _frame(self, index: np.ndarray) -> pd.DataFrame:
        m = len(self._others["ids"])
        i_in, i_ot = index // m, index % m
        ids = [_hash(self._inputs["ids"][i], self._others["ids"][j])
               for i, j in zip(i_in.tolist(), i_ot.tolist(), strict=True)]
        cols = {"case_id": ids}
        for c in self.columns[1:]:
            src, idx = (self._inputs, i_in) if c in self._inputs else (self._others, i_ot)
            cols[c] = src[c][idx]
        return pd.DataFrame(cols, columns=list(self.columns))

    def cases(self) -> pd.DataFrame:
        """One row per case, in expansion order; the columns are :attr:`columns`."""
        return self._frame(np.arange(self.size))

    def describe(self, k: int = 5) -> str:
        """Summary for ``--dry-run``: size, axes with lengths and the first ``k`` cases."""
        axes = " x ".join(f"{a} ({n})" for a, n in self.axes) or "no axes"
        head = self._frame(np.arange(min(k, self.size)))
        keep = ["case_id"] + [c for c in self.columns[1:] if c not in ("tol", "max_iter", "samples",
                                                                      "joints")
                              and (head[c].astype(str).ne("").any() if head[c].dtype != float
                                   else head[c].notna().any())]
        table = head[keep].rename(index=lambda i: i + 1).rename_axis("case").to_string()
        lines = [f"study {self.name}" + (f": {self.description}" if self.description else ""),
                 f"{self.size} case{'s' * (self.size != 1)} = {axes}",
                 f"solver: tol {self.solver['tol']}, max_iter {self.solver['max_iter']}; "
                 f"samples {self.samples}; baselines: "
                 + (", ".join(b for b, on in self.baselines.items() if on) or "none"),
                 *(["design: " + ", ".join(f"{k} {v}" for k, v in self.design.items())
                    + (f"; robot {self.robot['robot']}" if self.robot else "")]
                   if self.design is not None else []),
                 f"first {len(head)} case{'s' * (len(head) != 1)}:", table]
        return "\n".join(lines)


def load_study(path) -> Study:
    """Read, validate and expand a study file.

    Raises
    ------
    StudyError
        Unreadable file, TOML syntax error (one line with line and column) or any problem
        found by :func:`parse_study`.
    """
    path = Path(path)
    src = path.name
    try:
        text = path.read_bytes().decode("utf-8")
    except OSError as err:
        raise StudyError([f"{src}: file: cannot read: {err.strerror or err}"]) from None
    except UnicodeDecodeError as err:
        raise StudyError([f"{src}: file: not UTF-8 text (byte {err.start})"]) from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        msg = (str(err).splitlines() or ["invalid TOML"])[0]
        raise StudyError([f"{src}: syntax: {msg}"]) from None
    return parse_study(data, src, text=text, path=path)


def parse_study(data: dict, source="study.toml", *, text: str = "", path=None) -> Study:
    """Validate a parsed study (a dict as from :mod:`tomllib`) and expand its grid.

    Parameters
    ----------
    data : dict
    source : str or path
        Named (by its base name) at the start of every problem line.
    text, path :
        Kept as ``source_text`` and ``source_path``.

    Raises
    ------
    StudyError
        With every problem found: structure first; when the structure is sound, the rules
        and the domain of every case (one line per key) and repeated cases.
    """
    src = Path(str(source)).name
    probs: list[tuple[str, str]] = []

    def fail():
        return StudyError([f"{src}: {p}: {m}" for p, m in probs])

    spec = _structure(data, probs, Path(path).parent if path is not None else None)
    if probs:
        raise fail()
    in_const, in_axes = _split(spec["inputs"], lambda k: f"inputs.{k}")
    in_axes += spec["groups"]
    ot_const, ot_axes = _split(spec["others"],
                               lambda k: f"{spec['section'][k]}.{k.removeprefix('design_')}")
    axes = _lengths(in_axes + ot_axes)
    size = math.prod(n for _, n in axes)
    if size > MAX_CASES:
        biggest = max(axes, key=lambda a: a[1])[0]
        probs.append((biggest, f"the grid has {size} cases, more than the limit of {MAX_CASES}"))
        raise fail()
    n_ot = math.prod(n for _, n in axes[len(in_axes):])
    in_data = _input_table(in_const, in_axes, spec["origin"], n_ot, size, probs,
                           _placeholders(spec))
    ot_data = _other_table(ot_const, ot_axes, spec["samples"], size // n_ot, size, probs,
                           design=spec["design"] is not None, robot=spec["robot"])
    if probs:
        raise fail()
    return Study(
        name=spec["name"], description=spec["description"], source_text=text,
        source_path=Path(path) if path is not None else None, axes=axes,
        kind=spec["kind"] or _kind(spec, axes),
        solver=spec["solver"], samples=spec["samples"], baselines=spec["baselines"],
        limits_first=spec["limits_first"], limits=spec["limits"],
        design=spec["design"], robot=spec["robot"], _inputs=in_data, _others=ot_data,
    )


def _kind(spec, axes) -> str:
    """The kind a study's tables make it (``kind`` not stated)."""
    if spec["robot"] is not None:
        return "robot"
    if spec["design"] is not None:
        return "design"
    if spec["limits_first"]:
        return "limits"
    return "sweep" if any(a.startswith("inputs.") for a, _ in axes) else "cases"


def _check_kind(spec, probs) -> None:
    """A stated kind must agree with the tables (``paper`` is a list of cases or a sweep)."""
    stated = spec.get("kind")
    if stated in (None, _BAD) or "robot" not in spec:
        return
    read = _kind(spec, [(f"inputs.{k}", 2) for k, p in spec["inputs"].items() if p[0] != "const"])
    allowed = {"paper": ("cases", "sweep"), "cases": ("cases", "sweep"), "sweep": ("cases", "sweep")}
    if read not in allowed.get(stated, (stated,)):
        need = {"robot": "robot = \"<name>\" and a [design] table", "design": "a [design] table",
                "limits": "a [limits] table"}
        why = (f"needs {need[stated]}" if stated in need else
               f"the study has a {'[design]' if read in ('design', 'robot') else '[limits]'} table")
        probs.append(("kind", f'kind = "{stated}" does not match the study: {why} '
                              f'(its tables make it "{read}")'))


def _placeholders(spec) -> dict:
    """Values standing in, for the domain checks, for inputs a design study leaves open: the
    shapes (designed) and, in a robot study, the waypoints (per joint in ``[joints]``)."""
    out = {}
    if spec["design"] is not None:
        out.update(n=2.0, a=0.0, n_v=2.0, a_v=0.0)
    if spec["robot"] is not None:
        out.update(q0=0.0, via=0.0, final=0.0)
    return out


def _structure(data, probs, base_dir=None) -> dict:
    """Check keys, types and axes of a study dict; the parsed pieces."""
    if not isinstance(data, dict):
        probs.append(("document", f"expected a table, got {_tname(data)}"))
        return {}
    top = _table(data, "", TOP_KEYS, probs)
    name, description = top.get("name"), top.get("description", "")
    if name is None:
        probs.append(("name", "missing: required (outputs go to data/<name>/ and reports/<name>/)"))
    elif not (isinstance(name, str) and _NAME.fullmatch(name)):
        shown = _q(name) if isinstance(name, str) else _tname(name)
        probs.append(("name", f"{shown} is not a valid name: use [a-z0-9][a-z0-9._-]*"))
    if not isinstance(description, str):
        probs.append(("description", f"expected a string, got {_tname(description)}"))
    kind = top.get("kind")
    if kind is not None and kind not in KINDS:
        kind = _scalar(kind, "kind", probs, tuple(KINDS), number=False)
    if "inputs" not in top:
        probs.append(("inputs", "missing: required table of model inputs"))
    inputs = _table(top.get("inputs", {}), "inputs", INPUT_KEYS, probs) or {}
    entries, origin = {}, {}  # key -> parsed values, key -> key path
    for k, x in inputs.items():
        origin[k] = f"inputs.{k}"
        parsed = _values(x, origin[k], _input_parser(k, probs), probs, ranges=k != "label")
        if parsed:
            entries[k] = parsed
    spec = {"name": name, "description": description, "kind": kind, "origin": origin,
            "inputs": dict(entries), "groups": _zip_groups(top, entries, origin, probs)}
    spec.update(_options(top, probs))
    spec["robot"] = _robot_spec(top, origin, spec["design"], probs, base_dir)
    _check_kind(spec, probs)
    if isinstance(top.get("inputs"), dict):
        _check_required(origin, entries, probs, design="design" in top, robot="robot" in top)
    return spec


def _robot_spec(top, origin, design, probs, base_dir=None) -> dict | None:
    """``robot`` and ``[joints]``: the robot's name (or file) and per-joint waypoints as JSON.

    A robot file given by a relative path is found next to the study file and kept absolute
    (workers load it again)."""
    from .robots import RobotError, load_robot

    if "robot" not in top:
        if "joints" in top:
            probs.append(("joints", '[joints] needs robot = "<name>" (the joints\' limits)'))
        return None
    ref = top["robot"]
    if not isinstance(ref, str):
        probs.append(("robot", f"expected a robot name or file, got {_tname(ref)}"))
        return None
    if "design" not in top:
        probs.append(("design", "missing: a robot study designs every joint's trajectory "
                                "(add a [design] table)"))
    for k in (*JOINT_KEYS, "label"):
        if k in origin:
            probs.append((origin[k], f"{k} is set per joint in [joints] in a robot study"))
    for k in RULE_KEYS:
        if k in origin:
            probs.append((origin[k], f"{k} is designed per joint in a robot study: remove it"))
    for k in LIMIT_KEYS:
        if design and k in design:
            probs.append((f"design.{k}", "a robot study takes each joint's limits from the "
                                         "robot file"))
    if base_dir is not None and (ref.endswith(".toml") or "/" in ref) and \
            not Path(ref).is_absolute():
        ref = str((base_dir / ref).resolve())
    try:
        robot = load_robot(ref)
    except RobotError as err:
        probs.append(("robot", str(err)))
        return None
    t = _table(top.get("joints", {}), "joints", JOINT_KEYS, probs)
    if t is None:
        return None
    joints = {}
    for k in JOINT_KEYS:
        path = f"joints.{k}"
        x = t.get(k)
        if x is None:
            probs.append((path, f"missing: a list of {robot.dof} positions ({robot.units})"))
        elif not isinstance(x, list) or len(x) != robot.dof:
            probs.append((path, f"expected a list of {robot.dof} positions (one per joint of "
                                f"{robot.name}), got {_tname(x)}"
                                + (f" of {len(x)}" if isinstance(x, list) else "")))
        else:
            vals = [_num(v) for v in x]
            bad = [i for i, v in enumerate(vals) if v is None or not math.isfinite(v)]
            if bad:
                probs.append((f"{path}[{bad[0]}]", f"expected a finite number, got "
                                                   f"{_tname(x[bad[0]])}"))
                continue
            probs.extend((path, m.removeprefix(f"{path}: "))  # the key is named once
                         for m in robot.check_positions(np.array(vals), path))
            joints[k] = vals
    if len(joints) < len(JOINT_KEYS):
        return None
    return {"robot": ref, "joints": _canon({**joints, "names": list(robot.joint_names)})}


def _zip_groups(top, entries, origin, probs) -> list:
    """``(zip.<group>, {key: parsed})`` per valid zip group; fills ``entries`` and ``origin``."""
    zips, groups = top.get("zip", {}), []
    if not isinstance(zips, dict):
        probs.append(("zip", f"expected a table of zip groups, got {_tname(zips)}"))
        return groups
    for g, t in zips.items():
        gpath = _join("zip", g)
        if not _SAFE.fullmatch(str(g)):
            probs.append((gpath, f"group name {_q(g)} may only use letters, digits, _ and -"))
        t = _table(t, gpath, INPUT_KEYS, probs)
        if t is None:
            continue
        if not t:
            probs.append((gpath, "empty zip group: give it equal-length lists"))
        cols = {}
        for k, x in t.items():
            kpath = f"{gpath}.{k}"
            if k in origin:
                probs.append((kpath, f"{k} is also set in {origin[k]} "
                                     "(a key may sit in [inputs] or in one zip group, not both)"))
                continue
            origin[k] = kpath
            parsed = _values(x, kpath, _input_parser(k, probs), probs, ranges=False, scalar=False)
            if parsed:
                entries[k] = cols[k] = parsed
        if len({_length(p) for p in cols.values()}) > 1:
            shown = ", ".join(f"{k} has {_length(p)}" for k, p in cols.items())
            probs.append((gpath, f"lists of unequal length: {shown}"))
        elif cols:
            groups.append((gpath, cols))
    return groups


def _options(top, probs) -> dict:
    """``[solver]``, ``[sampling]``, ``[baselines]`` and ``[limits]``."""
    solver, others, section = dict(SOLVER_DEFAULTS), {}, {}
    for k, x in (_table(top.get("solver", {}), "solver", SOLVER_KEYS, probs) or {}).items():
        parse = _SOLVER_PARSERS[k]
        parsed = _values(x, f"solver.{k}", lambda v, p, f=parse: f(v, p, probs), probs,
                         ranges=False)
        if parsed:
            solver[k], others[k], section[k] = x, parsed, "solver"
    sampling = _table(top.get("sampling", {}), "sampling", ("samples",), probs) or {}
    samples = _integer(sampling.get("samples", SAMPLES_DEFAULT), "sampling.samples", probs, 3)
    baselines = dict.fromkeys(BASELINES, False)
    for k, x in (_table(top.get("baselines", {}), "baselines", BASELINES, probs) or {}).items():
        if isinstance(x, bool):
            baselines[k] = x
        else:
            probs.append((f"baselines.{k}", f"expected true or false, got {_tname(x)}"))
    limits = {}
    ltable = _table(top.get("limits", {}), "limits", LIMIT_KEYS, probs)
    for k in LIMIT_KEYS[:2] if "limits" in top and ltable is not None else ():
        if k not in ltable:
            probs.append((f"limits.{k}", "missing: required in limits-first mode"))
    for k, x in (ltable or {}).items():
        parsed = _values(x, f"limits.{k}", lambda v, p: _positive(v, p, probs), probs)
        if parsed:
            limits[k], others[k], section[k] = x, parsed, "limits"
    design = _design_table(top, others, section, probs)
    if "design" in top and "limits" in top:
        probs.append(("limits", "a design study takes its limits in [design] (v_max, a_max, "
                                "j_max); [limits] is the limits-first mode for given shapes"))
    return {"solver": solver, "others": others, "section": section, "samples": samples,
            "baselines": baselines, "limits_first": "limits" in top, "limits": limits,
            "design": design}


def _design_table(top, others, section, probs) -> dict | None:
    """``[design]``: goals and search options; list values of :data:`DESIGN_AXES` are axes."""
    from . import design as design_mod

    if "design" not in top:
        return None
    t = _table(top["design"], "design", tuple(DESIGN_DEFAULTS), probs)
    if t is None:
        return None
    strings = {"continuity": design_mod.CONTINUITY, "rest": design_mod.REST,
               "minimize": tuple(design_mod.OBJECTIVES)}
    given = {}
    for k, x in t.items():
        path = f"design.{k}"
        if k in strings or k == "no_overshoot" or k in LIMIT_KEYS:
            parse = _design_parser(k, strings.get(k), probs)
        elif k == "pareto":
            given[k] = _pareto(x, path, design_mod.OBJECTIVES, probs)
            continue
        else:
            minimum = {"front_size": 4, "population": 5, "generations": 1, "seed": 0}[k]
            given[k] = _integer(x, path, probs, minimum)
            continue
        parsed = _values(x, path, parse, probs, ranges=k in LIMIT_KEYS)
        if parsed and k in DESIGN_AXES:
            given[k] = x
            others[f"design_{k}"], section[f"design_{k}"] = parsed, "design"
    if any(v is _BAD for v in given.values()):
        return None
    if "pareto" in given and "minimize" in given:
        probs.append(("design.minimize", "give minimize (one objective) or pareto (a front), "
                                         "not both"))
    if "pareto" in given and "robot" in top:
        probs.append(("design.pareto", "a robot study designs one trajectory per joint: use "
                                       "minimize"))
    for k in given:
        if k not in DESIGN_AXES:
            others[f"design_{k}"], section[f"design_{k}"] = ("const", given[k]), "design"
    return given


def _design_parser(key, options, probs):
    """Parser of one value of an axis-capable ``[design]`` key."""
    def parse(v, p):
        if options is not None:  # "none" is a value here (rest = "none"), not a missing one
            return "none" if v == "none" else _scalar(v, p, probs, options, number=False)
        if key in LIMIT_KEYS:
            return _positive(v, p, probs)
        if isinstance(v, bool):
            return v
        probs.append((p, f"expected true or false, got {_tname(v)}"))
        return _BAD
    return parse


def _pareto(x, path, objectives, probs):
    if not isinstance(x, list) or not all(isinstance(v, str) for v in x):
        probs.append((path, f"expected a list of two or three objective names, got {_tname(x)}"))
        return _BAD
    bad = [v for v in x if v not in objectives]
    if bad:
        close = difflib.get_close_matches(bad[0], objectives, n=1)
        hint = f" (did you mean {_q(close[0])}?)" if close else ""
        probs.append((path, f"unknown objective {_q(bad[0])}{hint}: allowed "
                            + ", ".join(objectives)))
        return _BAD
    if not 2 <= len(x) <= 3 or len(set(x)) != len(x):
        probs.append((path, f"give two or three different objectives (got {len(x)})"))
        return _BAD
    return ",".join(x)


def _rows(axes) -> list:
    """Per axis, the list of its rows as dicts (ranges materialized)."""
    out = []
    for _, cols in axes:
        mat = {k: _materialize(p) for k, p in cols.items()}
        out.append([dict(zip(mat, r, strict=True)) for r in zip(*mat.values(), strict=True)])
    return out


def _repeated(pairs, axes, case_number, n_other, size, probs) -> None:
    """Report repeated cases (same case_id), naming the first axis where two of them differ."""
    i, j = pairs[0]
    shape = [n for _, n in axes]
    a, b = np.unravel_index(i, shape), np.unravel_index(j, shape)
    axis = next(name for (name, _), x, y in zip(axes, a, b, strict=True) if x != y)
    n = len(pairs) * n_other
    probs.append((axis, f"case {case_number(j)} repeats case {case_number(i)}: the same inputs "
                        f"give the same case_id ({n} repeated case{'s' * (n != 1)} of {size})"))


def _input_table(const, axes, origin, n_ot, size, probs, placeholders=None) -> dict:
    """Resolve and check every combination of the input axes: columns and JSON for the ids.

    Input combination ``i`` is cases ``i * n_ot + 1 ... (i + 1) * n_ot`` (1-based).
    """
    n_in = size // n_ot
    values = np.full((n_in, len(MODEL_KEYS)), np.nan)
    out = {f"{k}_rule": np.empty(n_in, dtype=object) for k in RULE_KEYS}
    out["label"] = np.empty(n_in, dtype=object)
    found: dict[str, list] = {}  # key path -> [first combination, count, message]
    first: dict[tuple, int] = {}
    repeats = []
    for i, combo in enumerate(itertools.product(*_rows(axes))):
        raw = dict(const)
        for d in combo:
            raw.update(d)
        vals, rules, issues = _resolve(raw, placeholders)
        out["label"][i] = raw.get("label", "")
        for k in RULE_KEYS:
            out[f"{k}_rule"][i] = rules[k]
        values[i] = [math.nan if v is None else v for v in vals.values()]
        for k, msg in issues:
            found.setdefault(origin.get(k, f"inputs.{k}"), [i, 0, msg])[1] += 1
        key = tuple(None if v is None else _f(v) for v in vals.values())
        if key in first:
            repeats.append((first[key], i))
        else:
            first[key] = i
    for p, (i, count, msg) in found.items():
        where = (f"case {i * n_ot + 1} of {size}" if count * n_ot == 1 else
                 f"{count * n_ot} of {size} cases; first: case {i * n_ot + 1}")
        probs.append((p, f"{msg} ({where})"))
    if repeats:
        _repeated(repeats, _lengths(axes), lambda i: i * n_ot + 1, n_ot, size, probs)
    if probs:
        return {}
    out.update({k: values[:, c].copy() for c, k in enumerate(MODEL_KEYS)})
    out["ids"] = [_canon({k: _f(v) for k, v in zip(MODEL_KEYS, r, strict=True)})
                  for r in values.tolist()]
    return out


def _other_table(const, axes, samples, n_in, size, probs, design=False, robot=None) -> dict:
    """Columns and JSON (for the ids) of every combination of the solver, limits and design
    axes; every combination's goals are checked (:func:`pipeline.design.goal_problems`)."""
    base = {**SOLVER_DEFAULTS, "s_v0": math.nan, "samples": samples,
            **dict.fromkeys(LIMIT_KEYS, math.nan)}
    if design:
        base.update({f"design_{k}": v for k, v in DESIGN_DEFAULTS.items()})
    base.update(const)
    if robot is not None:
        base.update(robot)
    cols = {c: [] for c in base}
    ids, first, repeats, goal_msgs = [], {}, [], {}
    for j, combo in enumerate(itertools.product(*_rows(axes))):
        row = dict(base)
        for d in combo:
            row.update(d)
        for c in cols:
            cols[c].append(row[c])
        if design:
            for key, msg in _goal_problems(row, robot):
                goal_msgs.setdefault((f"design.{key}", msg), j)
        ids.append(_others_json(row))
        if ids[-1] in first:
            repeats.append((first[ids[-1]], j))
        else:
            first[ids[-1]] = j
    for (key, msg), j in goal_msgs.items():
        probs.append((key, f"{msg} (case {j + 1} of {size})" if len(cols["method"]) > 1
                      else msg))
    if repeats:
        _repeated(repeats, _lengths(axes), lambda j: j + 1, n_in, size, probs)
    out = {}
    for c, v in cols.items():
        kind = type(base[c]) if c in DESIGN_COLUMNS else None
        if c in ("max_iter", "samples") or kind is int:
            out[c] = np.array(v, dtype=np.int64)
        elif c in ("method", "robot", "joints") or kind is str:
            out[c] = np.array(v, dtype=object)
        elif kind is bool:
            out[c] = np.array(v, dtype=bool)
        else:
            out[c] = np.array(v, dtype=float)
    out["ids"] = ids
    return out


def _goal_problems(row, robot) -> list[tuple[str, str]]:
    """Problems of one combination's design goals (limits from the robot count as given)."""
    from .design import goal_problems

    lim = {k: (1.0 if robot is not None else row[f"design_{k}"]) for k in LIMIT_KEYS}
    return goal_problems(
        continuity=row["design_continuity"], rest=row["design_rest"],
        no_overshoot=bool(row["design_no_overshoot"]), minimize=row["design_minimize"],
        pareto=tuple(p for p in row["design_pareto"].split(",") if p),
        **{k: math.inf if math.isnan(v) else v for k, v in lim.items()})
