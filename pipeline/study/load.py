"""Reading a study: the TOML file, the structure check, then every case's check and expansion.

Validation runs before anything else and collects every problem at once; each is one line
``<file name>: <key.path>: <what is wrong>``.  Structure first (keys, types, axes); when that is
sound, every case is resolved and checked against the model's domain.  Nothing here writes files.
"""

from __future__ import annotations

import math
import os
import stat
import tomllib
from pathlib import Path

from ..core.domain import VIA_INPUTS
from ..errors import StudyError
from .axes import _lengths, _split
from .inputs import _check_required, _input_parser, _input_table, _placeholders, _zip_groups
from .joints import _robot_spec
from .kinds import KINDS, _check_kind, _kind
from .messages import _table, _tname
from .names import name_problem
from .options import _options, _other_table
from .report import _check_report_cases, _report_table
from .schema import GRID_DEFAULTS, GRID_KEYS, INPUT_KEYS, INVALID_CHOICES, MAX_CASES, TOP_KEYS
from .series import series_plan
from .study import Study
from .values import _scalar, _values
from .vias import _check_zipped, _via_points, _via_table, component

__all__ = ["load_study", "parse_study"]

#: Largest study file read (bytes): a study is a few kilobytes; a device or a huge file given by
#: mistake (``run /dev/zero``) is refused before it is read.
MAX_STUDY_BYTES = 1 << 20


def _read_text(path: Path, src: str) -> str:
    """The file's text: a regular file of at most :data:`MAX_STUDY_BYTES`, UTF-8 (StudyError
    otherwise; OSError when it cannot be read)."""
    with open(path, "rb") as f:
        st = os.fstat(f.fileno())
        if not stat.S_ISREG(st.st_mode):
            raise StudyError([f"{src}: file: not a regular file (a study is a TOML text file)"])
        data = f.read(MAX_STUDY_BYTES + 1)
    if len(data) > MAX_STUDY_BYTES:
        raise StudyError([f"{src}: file: larger than {MAX_STUDY_BYTES} bytes (1 MiB): not a "
                          "study file"])
    return data.decode("utf-8")


def load_study(path, invalid: str | None = None) -> Study:
    """Read, validate and expand a study file (``invalid``: overrides ``[grid] invalid``,
    :func:`parse_study`).

    Raises
    ------
    StudyError
        Unreadable file, TOML syntax error (one line with line and column) or any problem
        found by :func:`parse_study`.
    """
    path = Path(path)
    src = path.name
    try:
        text = _read_text(path, src)
    except OSError as err:
        raise StudyError([f"{src}: file: cannot read: {err.strerror or err}"]) from None
    except UnicodeDecodeError as err:
        raise StudyError([f"{src}: file: not UTF-8 text (byte {err.start})"]) from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        msg = (str(err).splitlines() or ["invalid TOML"])[0]
        raise StudyError([f"{src}: syntax: {msg}"]) from None
    return parse_study(data, src, text=text, path=path, invalid=invalid)


def parse_study(data: dict, source="study.toml", *, text: str = "", path=None,
                invalid: str | None = None) -> Study:
    """Validate a parsed study (a dict as from :mod:`tomllib`) and expand its grid.

    Parameters
    ----------
    data : dict
    source : str or path
        Named (by its base name) at the start of every problem line.
    text, path :
        Kept as ``source_text`` and ``source_path``.
    invalid : {"refuse", "skip"} or None
        What a case outside the domain does (:data:`~.schema.GRID_KEYS`); None: the file's
        ``[grid] invalid`` (default ``"refuse"``).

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
    if invalid is not None:
        if invalid not in INVALID_CHOICES:
            raise ValueError(f"invalid = {invalid!r}: one of {', '.join(INVALID_CHOICES)}")
        spec["invalid"] = invalid
    if probs:
        raise fail()
    in_const, in_axes = _split(spec["inputs"], lambda k: spec["origin"].get(k, f"inputs.{k}"))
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
    vias = spec["vias"]
    holders = _placeholders(spec)
    via_table = None if vias is None else (
        lambda num, held, const, shape, skip: _via_table(num, held, const, shape, vias["k"],
                                                         spec["origin"], n_ot, size, probs,
                                                         holders, skip))
    # with [via_points] the one-via inputs are unused: no stand-in via point for them
    one_via = {k: v for k, v in holders.items() if k != "via" or vias is None}
    in_data = _input_table(in_const, in_axes, spec["origin"], n_ot, size, probs, one_via,
                           via_table, spec["invalid"])
    ot_data = _other_table(ot_const, ot_axes, spec["samples"], size // n_ot, size, probs,
                           design=spec["design"] is not None, robot=spec["robot"])
    if probs:
        raise fail()
    study = Study(
        name=spec["name"], description=spec["description"], source_text=text,
        source_path=Path(path) if path is not None else None, axes=axes,
        kind=spec["kind"] or _kind(spec, axes),
        solver=spec["solver"], samples=spec["samples"], baselines=spec["baselines"],
        limits_first=spec["limits_first"], limits=spec["limits"],
        design=spec["design"], robot=spec["robot"], report=spec["report"],
        invalid=spec["invalid"], _series=series_plan(in_data, ot_data), _inputs=in_data, _others=ot_data,
    )
    _check_report_cases(study, probs)
    if probs:
        raise fail()
    return study


def _structure(data, probs, base_dir=None) -> dict:
    """Check keys, types and axes of a study dict; the parsed pieces."""
    if not isinstance(data, dict):
        probs.append(("document", f"expected a table, got {_tname(data)}"))
        return {}
    top = _table(data, "", TOP_KEYS, probs)
    name, description = top.get("name"), top.get("description", "")
    if name is None:
        probs.append(("name", "missing: required (outputs go to data/<name>/ and reports/<name>/)"))
    elif name_problem(name):
        probs.append(("name", name_problem(name)))
    if not isinstance(description, str):
        probs.append(("description", f"expected a string, got {_tname(description)}"))
    kind = top.get("kind")
    if kind is not None and kind not in KINDS:
        kind = _scalar(kind, "kind", probs, tuple(KINDS), number=False)
    inputs = _table(top.get("inputs", {}), "inputs", INPUT_KEYS, probs) or {}
    entries, origin = {}, {}  # key -> parsed values, key -> key path
    for k, x in inputs.items():
        origin[k] = f"inputs.{k}"
        parsed = _values(x, origin[k], _input_parser(k, probs), probs, ranges=k != "label")
        if parsed:
            entries[k] = parsed
    vias = _via_points(top, entries, origin, probs)
    spec = {"name": name, "description": description, "kind": kind, "origin": origin,
            "vias": vias, "inputs": dict(entries),
            "groups": _zip_groups(top, entries, origin, probs, () if vias is None else vias["zip"])}
    if vias is not None:
        _check_zipped(vias, origin, probs)
        for table in ("limits",):
            if table in top:
                probs.append(("via_points", f"several via points with [{table}] are not supported "
                                            "yet: give one via point in [inputs]"))
    spec.update(_options(top, probs))
    spec["invalid"] = _grid_table(top, probs)
    spec["report"] = _report_table(top, probs)
    spec["robot"] = _robot_spec(top, origin, spec["design"], probs, base_dir)
    _check_kind(spec, probs)
    if isinstance(top.get("inputs", {}), dict):
        missing: list = []
        given = dict(origin)
        if vias is not None:  # a via input given in [via_points] (via_0 ...) is given
            given.update({key: f"via_points.{key}" for key in VIA_INPUTS
                          if component(key, 0) in origin})
        _check_required(given, entries, missing, design="design" in top, robot="robot" in top)
        if "inputs" in top or not missing:
            probs += missing
        else:  # zip groups may set every input; these do not
            given = f"the zip groups set {', '.join(origin)}" if origin else "no zip group"
            probs.append(("inputs", f"missing: required table of model inputs ({given}; missing "
                                    + ", ".join(dict.fromkeys(p.split(".")[-1] for p, _ in missing))
                                    + ")"))
    return spec


def _grid_table(top: dict, probs) -> str:
    """``[grid] invalid``: ``"refuse"`` (default) or ``"skip"``."""
    grid = _table(top.get("grid", {}), "grid", GRID_KEYS, probs) or {}
    value = grid.get("invalid", GRID_DEFAULTS["invalid"])
    if value not in INVALID_CHOICES:
        _scalar(value, "grid.invalid", probs, INVALID_CHOICES, number=False)
        return GRID_DEFAULTS["invalid"]
    return value
