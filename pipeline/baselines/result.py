"""What a baseline run on one case gives: :class:`BaselineResult`, the one result type every
registry entry (:mod:`pipeline.baselines.registry`) returns, whatever the algorithm behind it."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

__all__ = ["TRUSTED", "BaselineResult", "evaluate_many", "recording_times", "piece_knots"]

#: Statuses of a trusted duration: ``"ok"``, or ``"refined"`` (a certified baseline that met its
#: tolerance after refinement, e.g. toppra against the exact optimum). Anything else (``"n/a"``,
#: ``"inaccurate (+x.x %)"``, a solver's code, ``"error: ..."``) has no duration.
TRUSTED = ("ok", "refined")


@dataclass(frozen=True)
class BaselineResult:
    """One baseline's answer on one case.

    Attributes
    ----------
    duration : float
        The baseline's duration (s); nan unless :attr:`ok`.
    status : str
        ``"ok"``, ``"refined"`` (see :data:`TRUSTED`) or why not (``"n/a: ..."``,
        ``"skipped: ..."``, ``"inaccurate (+x.x %)"``, a solver's code, ``"error: ..."``).
    solve_time : float
        Wall time of the solve (nan where not measured).
    via_time : float
        When the motion passes the via point; nan without one (point to point, or not known).
    extras : dict
        The method's own result columns by suffix (``gridpoints`` for ``toppra_path_gridpoints``),
        as :attr:`pipeline.baselines.registry.Method.columns` lists them; missing ones are nan.
    profile : callable or None
        ``profile(t) -> (4, M)`` at times ``t`` (M,); None for a duration only.
    knots : np.ndarray
        A piecewise motion's times inside ``(0, duration)`` where its pieces meet (sorted,
        unique; :func:`piece_knots`), empty for a smooth one: the metrics take the one-sided
        limits there, see the jumps and integrate j^2 exactly piece by piece
        (:func:`pipeline.core.metrics.trajectory_metrics`).
    knot_limits : np.ndarray or None
        ``(2, 4, K)``: left and right limits of position, velocity, acceleration, jerk at the
        knots, from the pieces themselves (exact, not from nearby times).
    """

    duration: float = np.nan
    status: str = "ok"
    solve_time: float = np.nan
    via_time: float = np.nan
    extras: dict = field(default_factory=dict)
    profile: Callable[[np.ndarray], np.ndarray] | None = field(default=None, repr=False,
                                                                compare=False)
    knots: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False, compare=False)
    knot_limits: np.ndarray | None = field(default=None, repr=False, compare=False)

    @property
    def ok(self) -> bool:
        """The duration is trusted (status in :data:`TRUSTED`)."""
        return self.status in TRUSTED

    def evaluate(self, t, side=None) -> np.ndarray | None:
        """Position, velocity, acceleration, jerk at times ``t``: ``(4, M)``; None for a
        duration-only method (or a result without a motion).  ``side`` ``"left"`` or
        ``"right"``: at a time that is one of the :attr:`knots` the one-sided limit there
        (None: whatever the profile gives)."""
        if self.profile is None:
            return None
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = self.profile(t)
        if side is None or self.knot_limits is None or not self.knots.size:
            return out
        i = np.clip(np.searchsorted(self.knots, t), 0, self.knots.size - 1)
        hit = self.knots[i] == t
        if hit.any():
            out = np.array(out, dtype=float)
            out[:, hit] = self.knot_limits[0 if side == "left" else 1][:, i[hit]]
        return out

    def sample_times(self, samples: int) -> np.ndarray:
        """Times at which a recording samples the profile: ``samples`` uniform on [0, duration]."""
        return np.linspace(0.0, self.duration, samples)

    @staticmethod
    def evaluate_batch(results: Sequence[BaselineResult], t: np.ndarray, side=None) -> np.ndarray:
        """Profiles ``(4, N, M)`` of ``N`` results at their times ``t`` (N, M), one by one
        (``side`` as :meth:`evaluate`); a subclass whose results share a closed form evaluates
        them at once."""
        return np.stack([r.evaluate(row, side) for r, row in zip(results, t, strict=True)], axis=1)


def evaluate_many(results: Sequence[BaselineResult], t: np.ndarray, side=None) -> np.ndarray:
    """Profiles ``(4, N, M)`` of results of one method at times ``t`` (N, M)."""
    return type(results[0]).evaluate_batch(results, t, side)


def piece_knots(t0, dt, first, last) -> dict:
    """``knots`` and ``knot_limits`` of a motion made of consecutive pieces, as keyword
    arguments of :class:`BaselineResult`: piece ``i`` starts at ``t0[i]``, lasts ``dt[i]``, with
    the state (q, v, a, j) ``first[:, i]`` at its start and ``last[:, i]`` at its end (4, P).
    Pieces of no duration are left out; a knot is where one piece ends and the next begins."""
    t0, dt = np.asarray(t0, float), np.asarray(dt, float)
    keep = dt > 0
    t0, first, last = t0[keep], np.asarray(first, float)[:, keep], np.asarray(last, float)[:, keep]
    knots, i = np.unique(t0[1:], return_index=True)
    return {"knots": knots, "knot_limits": np.stack([last[:, :-1][:, i], first[:, 1:][:, i]])}


def recording_times(t_v, t_end, samples: int) -> np.ndarray:
    """``samples`` times on [0, t_end] plus t_v itself (left limit), per case: (N, samples + 1)."""
    t = np.linspace(0.0, 1.0, samples)[None, :] * t_end[:, None]
    t = np.concatenate([t, np.where(np.isnan(t_v), t_end, t_v)[:, None]], axis=1)
    return np.sort(t, axis=1)
