"""Metrics of sampled trajectories, vectorized over cases.

A trajectory is given as a profile function ``f(t, side) -> (4, N, M)`` (position, velocity,
acceleration, jerk of ``N`` cases at times ``t`` of shape ``(N, M)``; ``side`` selects the
left or right limit at ``t_v``).  The two sides ``[0, t_v]`` and ``[t_v, t_end]`` are sampled
on ``samples`` points each (the first also on ``GEOMETRIC * samples`` geometric points towards
t = 0, where a base near 1 puts narrow peaks), and every extremum is then refined by a
vectorized golden-section search on the bracket around its best sample, so peaks are exact to
~1e-12 relative for smooth profiles, not just to the grid.  Jumps at ``t_v`` are right minus
left limits, evaluated exactly.  A piecewise motion (a baseline) gives its ``knots``, the times
where its pieces meet: their one-sided limits count in the peaks, and a jump of the velocity or
acceleration there makes the next derivative's peak unbounded (:func:`_at_knots`).  ``jerk_cost``
is the integral of j^2 (:mod:`pipeline.core.jerk_cost`), ``inf`` where the acceleration jumps.

Point-to-point cases have ``t_v = NaN``: one side, no jumps, continuity ``"-"``.

:func:`trajectory_metrics` takes any profile function (polynomials, baselines) and is the
reference; :func:`step_metrics` computes the same metrics of sums of unit steps (the homotopy)
with a compiled kernel and Newton refinement.
"""

from __future__ import annotations

import functools

import numpy as np

from . import jerk_cost as quadrature

__all__ = ["METRICS", "MULTI_METRICS", "trajectory_metrics", "step_metrics", "multi_via_metrics",
           "continuity_class"]

#: Names of the metrics returned by :func:`trajectory_metrics` (suffix 1: [0, t_v], 2: [t_v, t_end]).
METRICS = (
    "q_max", "t_q_max", "q_min", "t_q_min", "overshoot", "overshoot_1", "overshoot_2",
    "v_peak", "v_peak_1", "v_peak_2", "a_peak", "a_peak_1", "a_peak_2",
    "j_peak", "j_peak_1", "j_peak_2", "jerk_max", "jerk_min", "jerk_cost",
    "dv_tv", "da_tv", "dj_tv", "v_end", "a_end", "continuity", "sign_changes",
)

_GOLD = (np.sqrt(5.0) - 1.0) / 2.0


def continuity_class(dv, da, v_peak, a_peak, ctol=1e-4):
    """``"C2"``, ``"C1"`` or ``"C0"`` at ``t_v``: a jump counts as zero when it is at most
    ``ctol`` times the trajectory's peak of that derivative; ``"-"`` where jumps are NaN."""
    dv, da = np.abs(np.asarray(dv, float)), np.abs(np.asarray(da, float))
    c1 = dv <= ctol * np.asarray(v_peak, float)
    c2 = c1 & (da <= ctol * np.asarray(a_peak, float))
    out = np.where(c2, "C2", np.where(c1, "C1", "C0")).astype(object)
    out[np.isnan(dv)] = "-"
    return out


#: The side that starts at t = 0 gets this many extra samples per sample, geometrically spaced
#: from ``NEAR_ZERO * hi`` to ``hi``: a term with base m near 1 rises like m**(-T/t) within
#: t ~ T ln m of 0 (n_v = 1.0086, t_v = 1: a jerk spike at t = 0.0011 s that uniform samples miss).
GEOMETRIC = 0.25
NEAR_ZERO = 1e-7


def _grid(lo, hi, samples):
    """``samples`` uniform times on [lo, hi]; where lo = 0, geometric ones towards 0 as well."""
    u = np.linspace(0.0, 1.0, samples)
    t = lo[:, None] + (hi - lo)[:, None] * u
    if GEOMETRIC and np.any(lo == 0):
        g = np.geomspace(NEAR_ZERO, 1.0, max(2, int(GEOMETRIC * samples)))
        near = np.where(lo[:, None] == 0, hi[:, None] * g, t[:, -1:])  # others: repeat hi
        t = np.sort(np.concatenate([t, near], axis=1), axis=1)
    return t


#: The extrema refined per side: (derivative, sign), sign 0 for the largest magnitude.
_TARGETS = ((0, 1), (0, -1), (1, 0), (2, 0), (3, 0), (3, 1), (3, -1))


def _vertex(t, y):
    """Quadratic (3-point, any spacing) estimate of the peak at every strict sampled local
    maximum of ``y`` (N, E, M) on times ``t`` (N, M); -inf elsewhere.  Boundary maxima keep
    their sample value; a sample that is not a local maximum, or inside a plateau, is -inf."""
    M = y.shape[2]
    up, down = y[..., 1:] > y[..., :-1], y[..., 1:] < y[..., :-1]  # strict steps
    peak = np.ones(y.shape, bool)
    peak[..., 1:] &= ~down  # y_m >= y_{m-1}
    peak[..., :-1] &= ~up  # y_m >= y_{m+1}
    strict = np.zeros(y.shape, bool)
    strict[..., 1:] |= up
    strict[..., :-1] |= down
    n, e, m = np.nonzero(peak & strict)
    est = np.full(y.shape, -np.inf)
    est[n, e, m] = y[n, e, m]
    inner = (m > 0) & (m < M - 1)
    n, e, m = n[inner], e[inner], m[inner]
    y0, y1, y2 = y[n, e, m - 1], y[n, e, m], y[n, e, m + 1]
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        h1, h2 = t[n, m] - t[n, m - 1], t[n, m + 1] - t[n, m]
        d1, d2 = (y1 - y0) / h1, (y2 - y1) / h2
        a = (d2 - d1) / (h1 + h2)
        b = d2 - a * h2
        top = y1 - b * b / (4.0 * a)
        est[n, e, m] = np.where((a < 0) & np.isfinite(top), np.maximum(top, y1), y1)
    return est


#: Sampled local maxima refined per extremum, the most promising first (:func:`_vertex`).
CANDIDATES = 2


def _extremes(f, side, t, Y, lo, hi, iters=40, targets=_TARGETS):
    """Every extremum of ``targets`` at once: the most promising samples, then golden section.

    The samples refined are the :data:`CANDIDATES` strict local maxima whose 3-point quadratic
    peaks are highest (:func:`_vertex`), not merely the highest sample: a boundary sample
    (q(0) = q0) can hide an interior peak a few 1e-6 higher that no sample shows.  All
    candidates of all extrema and cases are refined together (times of shape
    ``(N, E * CANDIDATES)``), so one profile evaluation per golden-section step serves them all.
    Returns ``{(k, sign): (t*, y*)}`` where ``y*`` is ``max Y[k]`` (sign 1), ``min Y[k]``
    (sign -1) or ``max |Y[k]|`` (sign 0).
    """
    N, M = t.shape
    C = min(CANDIDATES, M)
    E = len(targets)
    ks = np.array([k for k, _ in targets])
    sg = np.array([s for _, s in targets], dtype=float)

    def score(y, w):  # y (N, E', ...) of derivatives -> what is maximized, w the signs (E',)
        w = w.reshape((1, w.size) + (1,) * (y.ndim - 2))
        y = np.where(w == 0, np.abs(y), w * y)
        return np.where(np.isnan(y), -np.inf, y)

    y = score(Y[ks].transpose(1, 0, 2), sg)  # (N, E, M)
    est = _vertex(t, y)
    picks = []
    for _ in range(C):  # the C most promising local maxima (repeats if there are fewer)
        j = est.argmax(axis=2)
        picks.append(j)
        np.put_along_axis(est, j[..., None], -np.inf, axis=2)
    i = np.stack(picks, axis=2)  # (N, E, C)
    samp = np.take_along_axis(y, i, axis=2).reshape(N, E * C)
    i = i.reshape(N, E * C)
    ks, sg = np.repeat(ks, C), np.repeat(sg, C)
    tt = np.broadcast_to(t[:, None, :], (N, E * C, M))

    def at(j):
        return np.take_along_axis(tt, j[..., None], axis=2)[..., 0]

    best_t, best_y = at(i), samp
    a = np.maximum(at(np.maximum(i - 1, 0)), lo[:, None])
    b = np.minimum(at(np.minimum(i + 1, M - 1)), hi[:, None])
    flat = ~(b > a)  # no bracket: evaluate harmlessly at the sample
    a, b = np.where(flat, best_t, a), np.where(flat, best_t, b)
    cols = np.arange(sg.size)

    def val(tq):
        return score(f(tq, side)[ks, :, cols].T, sg)

    c = b - _GOLD * (b - a)
    d = a + _GOLD * (b - a)
    fc, fd = val(c), val(d)
    for _ in range(iters):
        left = fc >= fd  # keep [a, d]
        a, b = np.where(left, a, c), np.where(left, d, b)
        c_new = np.where(left, b - _GOLD * (b - a), d)
        d_new = np.where(left, c, a + _GOLD * (b - a))
        f_new = val(np.where(left, c_new, d_new))
        fc, fd = np.where(left, f_new, fd), np.where(left, fc, f_new)
        c, d = c_new, d_new
    t_ref = np.where(fc >= fd, c, d)
    y_ref = np.maximum(fc, fd)
    better = (y_ref > best_y) & ~flat
    best_t = np.where(better, t_ref, best_t).reshape(N, -1, C)
    best_y = np.where(better, y_ref, best_y).reshape(N, -1, C)
    j = best_y.argmax(axis=2)[..., None]
    best_t = np.take_along_axis(best_t, j, axis=2)[..., 0]
    best_y = np.take_along_axis(best_y, j, axis=2)[..., 0]
    top_i = y.argmax(axis=2)  # never report less than the best sample
    top = np.take_along_axis(y, top_i[..., None], axis=2)[..., 0]
    worse = best_y < top
    best_t = np.where(worse, np.take_along_axis(t, top_i, axis=1), best_t)
    best_y = np.where(worse, top, best_y)
    return {tg: (best_t[:, e], best_y[:, e] if tg[1] >= 0 else -best_y[:, e])
            for e, tg in enumerate(targets)}


def trajectory_metrics(f, t_v, t_end, q0, via, final, samples=501, ctol=1e-4, refine=40,
                       knots=None):
    """All :data:`METRICS` of ``N`` trajectories; arrays of shape ``(N,)`` in a dict.

    Parameters
    ----------
    f : callable
        ``f(t, side)`` with ``t`` of shape ``(N, M)``, returns ``(4, N, M)``.
    t_v, t_end : array_like, shape (N,)
        Via time (NaN for point to point) and duration.
    q0, via, final : array_like, shape (N,)
        Waypoints (``via`` NaN for point to point), for the overshoot.
    samples : int
        Samples per side before refinement.
    ctol : float
        Relative tolerance of :func:`continuity_class`.
    refine : int
        Golden-section steps per extremum (each shrinks the bracket of two sample spacings by
        0.618; fewer is faster and coarser, as in the design search).
    knots : array_like, shape (N, K), optional
        A piecewise polynomial motion (NaN-padded): the times inside ``(0, t_end)`` where its
        pieces meet, at which ``f`` gives exact one-sided limits (:func:`_at_knots`);
        ``jerk_cost`` is then exact on each piece.  None: each side is smooth (the homotopy),
        ``jerk_cost`` by the graded quadrature.
    """
    t_v, t_end, q0, via, final = (
        np.atleast_1d(np.asarray(x, float)) for x in (t_v, t_end, q0, via, final)
    )
    N = t_end.shape[0]
    has_via = ~np.isnan(t_v)
    tv = np.where(has_via, t_v, t_end)  # point to point: the whole trajectory is side 1
    zero = np.zeros(N)
    sides = {1: (zero, tv, "left"), 2: (tv, t_end, "right")}
    exts, vals_v = [], []
    for lo, hi, side in sides.values():
        t = _grid(lo, hi, samples)
        Y = f(t, side)
        vals_v.append(Y[1])
        exts.append(_extremes(f, side, t, Y, lo, hi, refine))
    at_tv = tv[:, None]
    jumps = f(at_tv, "right")[1:, :, 0] - f(at_tv, "left")[1:, :, 0]
    end = f(t_end[:, None], "left")[:, :, 0]
    out = _report(exts, has_via, q0, via, final, jumps, end[1:3], ctol)
    out["sign_changes"] = _sign_changes(np.concatenate(vals_v, axis=1), out["v_peak"])
    breaks, kind = np.stack([zero, tv, t_end], axis=1), quadrature.GRADED
    if knots is not None:
        knots = np.asarray(knots, float).reshape(N, -1)
        _at_knots(out, f, knots, tv, has_via, ctol)
        breaks = np.sort(np.concatenate([breaks, knots], axis=1), axis=1)  # NaN last
        kind = quadrature.POLYNOMIAL
    out["jerk_cost"] = np.full(N, np.inf)
    smooth = _smooth(out["continuity"])
    if smooth.any():  # the others' rows integrate nothing: all their nodes at 0
        t, w = quadrature.nodes(np.where(smooth[:, None], breaks, 0.0), kind)
        out["jerk_cost"][smooth] = quadrature.integrate(f(t, "left")[3], w)[smooth]
    return {k: out[k] for k in METRICS}


def _smooth(continuity) -> np.ndarray:
    """Where the jerk is a function, (N,): no velocity or acceleration jump (``continuity`` not
    ``"C0"`` or ``"C1"``, at any via point for (N, k)).  Elsewhere the jerk has a Dirac part
    and ``jerk_cost`` is ``inf`` without a quadrature."""
    jumps = np.isin(np.asarray(continuity, object), ("C0", "C1"))
    return ~(jumps.any(axis=1) if jumps.ndim == 2 else jumps)


def _at_knots(out, f, knots, tv, has_via, ctol):
    """The metrics ``out`` of piecewise motions made honest at their ``knots`` (N, K), in place.

    The one-sided limits of v, a, j at every knot (``f(knots, "left")``, ``"right"``) count in
    the peaks of the side they bound (side 1 up to ``t_v``, side 2 from it) and in
    ``jerk_max``, ``jerk_min``.  A jump (right minus left) is one when it is above ``ctol``
    times the motion's peak of that derivative, as for :func:`continuity_class`: an
    acceleration jump is a Dirac jerk, so ``j_peak`` (of the side and overall) is ``inf``,
    ``jerk_max`` ``inf`` (``jerk_min`` ``-inf``) for a rise (drop), and ``continuity`` at most
    ``"C1"``; a velocity jump makes ``a_peak`` and ``j_peak`` ``inf``, ``jerk_max``,
    ``jerk_min`` infinite and ``continuity`` ``"C0"`` (also point to point, whose class is
    otherwise ``"-"``)."""
    if not knots.shape[1]:
        return
    valid = np.isfinite(knots)
    t = np.where(valid, knots, tv[:, None])
    left, right = f(t, "left"), f(t, "right")
    sides = {1: valid & (knots <= tv[:, None]),
             2: valid & (knots >= tv[:, None]) & has_via[:, None]}
    for k, name in ((1, "v"), (2, "a"), (3, "j")):
        mag = np.fmax(np.abs(left[k]), np.abs(right[k]))
        for s, m in sides.items():
            key = f"{name}_peak_{s}"
            out[key] = np.where(m.any(axis=1), np.fmax(out[key], np.max(np.where(m, mag, 0.0), axis=1)),
                                out[key])
        out[f"{name}_peak"] = np.fmax(out[f"{name}_peak_1"], out[f"{name}_peak_2"])
    top = np.where(valid, np.fmax(left[3], right[3]), -np.inf).max(axis=1, initial=-np.inf)
    low = np.where(valid, np.fmin(left[3], right[3]), np.inf).min(axis=1, initial=np.inf)
    out["jerk_max"], out["jerk_min"] = np.fmax(out["jerk_max"], top), np.fmin(out["jerk_min"], low)
    dv, da = (np.where(valid, right[k] - left[k], 0.0) for k in (1, 2))
    v_jump = np.abs(dv) > ctol * out["v_peak"][:, None]
    a_jump = np.abs(da) > ctol * out["a_peak"][:, None]
    for s, m in sides.items():
        v_s, a_s = (v_jump & m).any(axis=1), ((a_jump | v_jump) & m).any(axis=1)
        out[f"a_peak_{s}"] = np.where(v_s, np.inf, out[f"a_peak_{s}"])
        out[f"j_peak_{s}"] = np.where(a_s, np.inf, out[f"j_peak_{s}"])
    v_any, a_any = v_jump.any(axis=1), a_jump.any(axis=1)
    out["a_peak"] = np.where(v_any, np.inf, out["a_peak"])
    out["j_peak"] = np.where(v_any | a_any, np.inf, out["j_peak"])
    out["jerk_max"] = np.where(v_any | (a_jump & (da > 0)).any(axis=1), np.inf, out["jerk_max"])
    out["jerk_min"] = np.where(v_any | (a_jump & (da < 0)).any(axis=1), -np.inf, out["jerk_min"])
    cont = np.asarray(out["continuity"], object).copy()
    for i in np.flatnonzero(v_any | a_any):
        knot_class = "C0" if v_any[i] else "C1"
        cont[i] = knot_class if cont[i] == "-" else min(cont[i], knot_class)  # "C0" < "C1"
    out["continuity"] = cont


def _report(exts, has_via, q0, via, final, jumps, end, ctol):
    """The metrics (all but ``sign_changes``) from each side's extrema ``exts[s - 1]``
    (``{(k, sign): (t, y)}``, as :func:`_extremes` returns them), the jumps of v, a, j at t_v
    (3, N) and v, a at the end (2, N)."""
    zero = np.zeros(has_via.shape)
    out: dict[str, np.ndarray] = {}
    pos: dict[str, list] = {"max": [], "min": []}  # (t, q) of the position extremes per side
    for s, ext in enumerate(exts, start=1):
        a_wp = q0 if s == 1 else np.where(has_via, via, final)
        b_wp = np.where(has_via, via, final) if s == 1 else final
        pos["max"].append(ext[0, 1])
        pos["min"].append(ext[0, -1])
        q_hi, q_lo = pos["max"][-1][1], pos["min"][-1][1]
        out[f"overshoot_{s}"] = np.maximum.reduce(
            [zero, q_hi - np.maximum(a_wp, b_wp), np.minimum(a_wp, b_wp) - q_lo]
        )
        for k, name in ((1, "v"), (2, "a"), (3, "j")):
            out[f"{name}_peak_{s}"] = ext[k, 0][1]
        out[f"_j_max_{s}"] = ext[3, 1][1]
        out[f"_j_min_{s}"] = ext[3, -1][1]
    # point-to-point: side 2 is the empty interval [t_end, t_end]; drop it
    for key in ("overshoot_2", "v_peak_2", "a_peak_2", "j_peak_2", "_j_max_2", "_j_min_2"):
        out[key] = np.where(has_via, out[key], np.nan)
    for which, sign in (("max", 1.0), ("min", -1.0)):
        (t1, q1), (t2, q2) = pos[which]
        second = has_via & (sign * q2 > sign * q1)
        out[f"q_{which}"] = np.where(second, q2, q1)
        out[f"t_q_{which}"] = np.where(second, t2, t1)
    out["overshoot"] = np.fmax(out["overshoot_1"], out["overshoot_2"])
    for name in ("v", "a", "j"):
        out[f"{name}_peak"] = np.fmax(out[f"{name}_peak_1"], out[f"{name}_peak_2"])
    out["jerk_max"] = np.fmax(out.pop("_j_max_1"), out.pop("_j_max_2"))
    out["jerk_min"] = np.fmin(out.pop("_j_min_1"), out.pop("_j_min_2"))
    jumps = np.where(has_via, jumps, np.nan)
    out["dv_tv"], out["da_tv"], out["dj_tv"] = jumps
    out["v_end"], out["a_end"] = end
    out["continuity"] = continuity_class(out["dv_tv"], out["da_tv"], out["v_peak"],
                                         out["a_peak"], ctol)
    return out


def step_metrics(terms, t_v, t_end, q0, via, final, samples=501, ctol=1e-4, refine=40,
                 targets=None):
    """:func:`trajectory_metrics` of sums of held unit steps, compiled (:mod:`pipeline.core.kernels`).

    ``terms = (q0, c, T, m, b)`` as :func:`pipeline.core.model.via_point_terms` returns them (or
    the kernel's ``(q0, c, T, L, b, C)`` of :func:`pipeline.core.kernels.prepared`).  The
    samples and the candidates of every extremum are those of :func:`trajectory_metrics`; a
    candidate whose neighbouring samples resolve its peak is refined by bracketed Newton on the
    next two analytic derivatives (3-4 evaluations; the exact local maximum, its time to ~1e-12
    of a sample spacing, where golden section resolves times only to ~sqrt(eps) of the peak's
    width), one they do not resolve by the same ``refine`` golden-section steps as
    :func:`trajectory_metrics` (:func:`pipeline.core.kernels._refine` says when).  Equal to
    :func:`trajectory_metrics` to 1e-9 (``tests/core/test_kernels.py``), ~10x faster.  ``targets``:
    the metrics wanted (names of :data:`TARGETS_OF`; None: all), the extrema no wanted metric
    needs are not searched and their metrics are NaN (the design search reads one or two).
    The other arguments are those of :func:`trajectory_metrics`.
    """
    t_v, t_end, q0, via, final = (
        np.atleast_1d(np.asarray(x, float)) for x in (t_v, t_end, q0, via, final)
    )
    has_via = ~np.isnan(t_v)
    t_ext, y_ext, jumps, ends, signs = _step_extrema(terms, t_v, t_end, samples, refine, targets)
    sg = np.array([1.0 if s >= 0 else -1.0 for _, s in _TARGETS])
    y_ext = y_ext * sg  # scores back to values (the minima were maximized as -y)
    exts = [{tg: (t_ext[:, s, e], y_ext[:, s, e]) for e, tg in enumerate(_TARGETS)}
            for s in range(2)]
    out = _report(exts, has_via, q0, via, final, jumps[:, 0, :].T, ends.T, ctol)
    out["sign_changes"] = signs
    out["jerk_cost"] = _step_jerk_cost(terms, t_v, t_end, out["continuity"], targets)
    return {k: out[k] for k in METRICS}


def _step_jerk_cost(terms, t_v, t_end, continuity, targets):
    """``jerk_cost`` of sums of held unit steps: the graded quadrature of
    :func:`trajectory_metrics` on the intervals of :func:`_intervals` (each smooth), the jerk by
    the compiled sample loop (:func:`pipeline.core.kernels.sampled`: the nodes are sorted), in
    chunks of :data:`COST_CHUNK` cases;
    ``inf`` where ``continuity`` says the acceleration jumps; NaN unless ``targets`` (None:
    all) asks for it (the design search does not)."""
    if targets is not None and "jerk_cost" not in targets:
        return np.full(np.shape(t_end), np.nan)
    out = np.full(np.shape(t_end), np.inf)
    smooth = _smooth(continuity)
    if not smooth.any():
        return out
    from . import kernels  # numba: kept out of ``python -m pipeline --help`` (as below)

    rows = np.flatnonzero(smooth)
    breaks = _intervals(t_v, t_end)[0]
    prepared = terms if len(terms) == 6 else kernels.prepared(terms)
    for i in np.array_split(rows, -(-rows.size // COST_CHUNK)):  # in cache: ~3x faster
        t, w = quadrature.nodes(breaks[i], quadrature.GRADED)
        out[i] = quadrature.integrate(kernels.sampled(t, *(x[i] for x in prepared))[3], w)
    return out


#: Cases per pass of :func:`_step_jerk_cost` (their nodes and profiles, ~10 MB, stay in cache).
COST_CHUNK = 256


#: The extrema (indices into ``_TARGETS``) each metric needs; the others need none.
TARGETS_OF = {"q_max": (0,), "q_min": (1,), "overshoot": (0, 1), "v_peak": (2,), "a_peak": (3,),
              "j_peak": (4,), "jerk_max": (5,), "jerk_min": (6,)}


def _wanted(targets) -> np.ndarray:
    """The kernel's ``want`` (7,) for metric names ``targets`` (None: every extremum)."""
    if targets is None:
        return np.ones(len(_TARGETS), dtype=bool)
    want = np.zeros(len(_TARGETS), dtype=bool)
    for name in targets:
        want[list(TARGETS_OF.get(name, ()))] = True
    return want


def _step_extrema(terms, t_v, t_end, samples, refine, targets=None):
    """:func:`pipeline.core.kernels.extrema` on the sides of :func:`trajectory_metrics`: per side
    and target of ``_TARGETS`` the time and score (N, 2, 7), jumps, ends and sign changes.
    ``t_v`` of shape ``(N, k)``: the ``k + 1`` intervals between consecutive waypoints."""
    return _kernel_extrema(terms, *_intervals(t_v, t_end), samples, refine, _wanted(targets))


def _intervals(t_v, t_end):
    """The ends of the intervals between consecutive waypoints, ``0 = k_0 < k_1 < ...``
    (N, k + 2), NaN after ``t_end``, and how many intervals each case has (N,): ``t_v`` of
    shape ``(N,)`` or ``(N, k)``, a NaN (first) via time: point to point, one interval."""
    has_via = ~np.isnan(t_v if t_v.ndim == 1 else t_v[:, 0])
    if t_v.ndim == 1:
        tv = np.where(has_via, t_v, t_end)
        knots = np.stack([np.zeros_like(t_end), tv, np.where(has_via, t_end, np.nan)], axis=1)
    else:
        N, k = t_v.shape
        knots = np.full((N, k + 2), np.nan)
        knots[:, 0] = 0.0
        knots[has_via, 1:k + 1] = t_v[has_via]
        knots[has_via, k + 1] = t_end[has_via]
        knots[~has_via, 1] = t_end[~has_via]
    return knots, np.where(has_via, knots.shape[1] - 1, 1).astype(np.int64)


@functools.lru_cache(maxsize=8)
def _unit_grid(samples: int) -> tuple[np.ndarray, np.ndarray]:
    """The uniform and geometric parts of :func:`_grid` on [0, 1] (the kernel scales them per
    interval), made once per sample count: a design search measures thousands of small
    batches.  Shared: never written to (writable all the same, so the kernel compiles one
    signature)."""
    u = np.linspace(0.0, 1.0, samples)
    g = np.geomspace(NEAR_ZERO, 1.0, max(2, int(GEOMETRIC * samples))) if GEOMETRIC else u[:0]
    return u, g


def _kernel_extrema(terms, knots, nint, samples, refine, want):
    """:func:`pipeline.core.kernels.extrema` of the terms on the intervals between ``knots``."""
    from . import kernels  # numba (~0.5 s to import): kept out of ``python -m pipeline --help``

    u, g = _unit_grid(int(samples))
    prepared = terms if len(terms) == 6 else kernels.prepared(terms)
    return kernels.extrema(*prepared, np.ascontiguousarray(knots), nint, u, g, 1e-9, int(refine),
                           want)


#: Names of :func:`multi_via_metrics`: overall values (N,) as in :data:`METRICS`, per segment
#: between consecutive waypoints (``_seg``, N x (k + 1)) and per via point (N x k).
MULTI_METRICS = (
    "q_max", "t_q_max", "q_min", "t_q_min", "q_max_seg", "q_min_seg", "overshoot", "overshoot_seg",
    "v_peak", "v_peak_seg", "a_peak", "a_peak_seg", "j_peak", "j_peak_seg", "jerk_max", "jerk_min",
    "jerk_cost", "dv_tv", "da_tv", "dj_tv", "continuity", "v_end", "a_end", "sign_changes",
)


def multi_via_metrics(terms, t_v, t_end, q0, via, final, samples=501, ctol=1e-4, refine=40,
                      targets=None):
    """The metrics of ``k`` via points (docs/model.md, "13. Several via points"), compiled as
    :func:`step_metrics`: segment ``s`` is ``[t_s, t_(s+1)]`` between consecutive waypoints
    (``t_0 = 0``, ``t_(k+1) = t_end``; left limits at its end, right limits at its start).

    ``terms`` from :func:`pipeline.core.model.via_points_terms`; ``t_v, via`` of shape ``(N, k)`` (a
    row of NaN: point to point, one segment).  Returns :data:`MULTI_METRICS`: per segment the
    position extremes, overshoot between its two waypoints and peaks of ``|v|, |a|, |j|``
    (``(N, k + 1)``, NaN for segments a case lacks); the jumps (right minus left) and the
    :func:`continuity_class` at each via time (``(N, k)``, NaN / ``"-"`` point to point); the
    overall values as :data:`METRICS` names them (``jerk_cost`` over every segment, ``inf`` where
    the acceleration jumps at a via time).  For ``k = 1`` the values equal
    :func:`step_metrics`'s (``overshoot_seg`` = ``overshoot_1, overshoot_2``, ...);
    ``targets`` as there.
    """
    t_v, via = (np.asarray(x, float) for x in (t_v, via))
    t_end, q0, final = (np.atleast_1d(np.asarray(x, float)) for x in (t_end, q0, final))
    N, k = t_v.shape
    has_via = ~np.isnan(t_v[:, 0])
    t_ext, y_ext, jumps, ends, signs = _step_extrema(terms, t_v, t_end, samples, refine, targets)
    y_ext = y_ext * np.array([1.0 if s >= 0 else -1.0 for _, s in _TARGETS])
    ext = {tg: (t_ext[:, :, e], y_ext[:, :, e]) for e, tg in enumerate(_TARGETS)}
    path = np.concatenate([q0[:, None], np.where(has_via[:, None], via, np.nan), final[:, None]], axis=1)
    path[~has_via, 1] = final[~has_via]  # point to point: one segment q0 -> final
    lo_wp, hi_wp = np.fmin(path[:, :-1], path[:, 1:]), np.fmax(path[:, :-1], path[:, 1:])
    out = {"q_max_seg": ext[0, 1][1], "q_min_seg": ext[0, -1][1]}
    with np.errstate(invalid="ignore"):
        over = np.fmax(np.fmax(out["q_max_seg"] - hi_wp, lo_wp - out["q_min_seg"]), 0.0)
    out["overshoot_seg"] = np.where(np.isnan(out["q_max_seg"]), np.nan, over)
    for key, (d, sign) in {"v": (1, 0), "a": (2, 0), "j": (3, 0)}.items():
        out[f"{key}_peak_seg"] = ext[d, sign][1]
    for name, (tg, pick) in {"q_max": ((0, 1), 1.0), "q_min": ((0, -1), -1.0)}.items():
        t, y = ext[tg]
        s = np.where(np.isnan(y), -np.inf, pick * y).argmax(axis=1)  # the first segment on ties
        out[name], out[f"t_{name}"] = y[np.arange(N), s], t[np.arange(N), s]
    for name in ("overshoot", "v_peak", "a_peak", "j_peak"):
        seg = out["overshoot_seg" if name == "overshoot" else f"{name}_seg"]
        out[name] = np.fmax.reduce(seg, axis=1)
    out["jerk_max"] = np.fmax.reduce(ext[3, 1][1], axis=1)
    out["jerk_min"] = np.fmin.reduce(ext[3, -1][1], axis=1)
    jumps = np.where(has_via[:, None, None], jumps[:, :k, :], np.nan)
    out["dv_tv"], out["da_tv"], out["dj_tv"] = jumps[..., 0], jumps[..., 1], jumps[..., 2]
    out["continuity"] = continuity_class(out["dv_tv"], out["da_tv"], out["v_peak"][:, None],
                                         out["a_peak"][:, None], ctol)
    out["v_end"], out["a_end"] = ends.T
    out["sign_changes"] = signs
    out["jerk_cost"] = _step_jerk_cost(terms, t_v, t_end, out["continuity"], targets)
    return {key: out[key] for key in MULTI_METRICS}


def _sign_changes(v, v_peak, rel=1e-9):
    """Velocity sign changes over the samples, ignoring |v| <= rel * peak (numerical zeros)."""
    s = np.sign(np.where(np.abs(v) <= rel * v_peak[:, None], 0.0, v))
    count = np.zeros(v.shape[0], dtype=np.int64)
    last = np.zeros(v.shape[0])
    for j in range(s.shape[1]):
        sj = s[:, j]
        flip = (sj != 0) & (last != 0) & (sj != last)
        count += flip
        last = np.where(sj != 0, sj, last)
    return count
