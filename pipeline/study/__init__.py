"""TOML study files: parsing, validation (one-line errors) and grid expansion.

A study names model inputs (numbers, lists, inclusive ``{start, stop, num, log}`` ranges, rule
names), optional ``[zip.<group>]`` groups of equal-length lists that advance together, solver and
sampling options, baselines and optional joint limits, or the goals of a design study
(``[design]``) and a robot's joints (``robot``, ``[joints]``).  It expands into the product of its
axes, in file order: ``[inputs]`` keys, then zip groups, then ``[solver]``, ``[limits]`` and
``[design]`` lists (the first axis varies slowest).

Modules, in the order a study is read:

- :mod:`.load`: :func:`load_study`, :func:`parse_study` and the structure check;
- :mod:`.names`: what a study's ``name`` may be (also NAME of ``report`` and ``view``);
- :mod:`.schema`: the keys a file may hold, their defaults and the case table's columns;
- :mod:`.messages`, :mod:`.values`, :mod:`.axes`: problem wording, value parsers, axes;
- :mod:`.inputs`: ``[inputs]`` and zip groups, shape rules and domain of every case;
- :mod:`.options`, :mod:`.goals`, :mod:`.joints`: solver/sampling/baselines/limits, ``[design]``,
  ``robot`` and ``[joints]``;
- :mod:`.kinds`: what a study is (:data:`KINDS`);
- :mod:`.ids`: :func:`case_id`; :mod:`.study`: the :class:`Study` and its :meth:`Study.cases`.
"""

from ..errors import StudyError
from .ids import case_id
from .kinds import KINDS
from .load import load_study, parse_study
from .schema import (
    COLUMNS,
    DESIGN_AXES,
    DESIGN_COLUMNS,
    DESIGN_DEFAULTS,
    LIMIT_KEYS,
    MAX_CASES,
    SAMPLES_DEFAULT,
    SOLVER_DEFAULTS,
)
from .study import Study

__all__ = ["StudyError", "Study", "KINDS", "load_study", "parse_study", "case_id", "COLUMNS",
           "MAX_CASES", "DESIGN_COLUMNS", "DESIGN_DEFAULTS", "DESIGN_AXES", "LIMIT_KEYS",
           "SOLVER_DEFAULTS", "SAMPLES_DEFAULT"]
