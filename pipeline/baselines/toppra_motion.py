"""A toppra retiming as a motion: toppra's grid segments of constant path acceleration between
quadratic rest phases, evaluated vectorized (profiles, times at path points, peaks).

Built by :mod:`pipeline.baselines.toppra_path` (1-DOF, with trimmed end stretches as joint-space
phases) and :mod:`pipeline.baselines.toppra_joints` (several joints along one path).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import PPoly

__all__ = ["Motion", "core_motion", "evaluate_motion", "motion_peaks", "motion_segments", "rest_motion",
           "segment_profiles"]

_SAMPLES_PER_SEGMENT = 8


@dataclass(frozen=True)
class Motion:
    """The retimed motion: quadratic pre phases, toppra's path segments, quadratic post phases.

    Joint quantities are per joint (dof,); the pre and post phases exist for one joint only.
    """

    q_ref: np.ndarray
    scale_q: np.ndarray
    tau: float
    seg_t: np.ndarray  # dimensionless start time of each path segment (from the core's start)
    seg_dt: np.ndarray
    seg_s: np.ndarray
    seg_sd: np.ndarray
    seg_u: np.ndarray
    seg_piece: np.ndarray
    pps: tuple  # vector-valued PPolys q~(s) per piece
    pre: tuple  # ((t0, dt, q0, v0, acc), ...) physical, joint space
    post: tuple
    core_t0: float  # physical start time of the path segments
    core_dt: float  # physical duration of the path segments
    q_first: np.ndarray  # exact end positions (the first and last samples)
    q_last: np.ndarray
    s_lo: float = 0.0  # physical path parameter: s = s_lo + s_span * s~
    s_span: float = 1.0

    @property
    def duration(self):
        end = self.post[-1] if self.post else None
        return end[0] + end[1] if end else self.core_t0 + self.core_dt

    def locate(self, piece, s):
        """Segment index and dimensionless local time at which piece ``piece`` reaches ``s``."""
        segs = np.flatnonzero(self.seg_piece == piece)
        i = segs[np.clip(np.searchsorted(self.seg_s[segs], s, side="right") - 1, 0, segs.size - 1)]
        ds = np.maximum(s - self.seg_s[i], 0.0)
        sd0, u = self.seg_sd[i], self.seg_u[i]
        den = sd0 + np.sqrt(np.maximum(sd0 * sd0 + 2.0 * u * ds, 0.0))  # ds = sd0 t + u t^2/2
        with np.errstate(divide="ignore", invalid="ignore"):
            tau = np.where(den > 0, 2.0 * ds / den, 0.0)
        return i, np.clip(tau, 0.0, self.seg_dt[i])

    def joint(self, seg, tau_in, order):
        """Joint derivatives 0..order (physical) at local dimensionless times of segments.

        Shape ``(order + 1, dof, len(seg))``.
        """
        sd0, u = self.seg_sd[seg], self.seg_u[seg]
        s = self.seg_s[seg] + sd0 * tau_in + 0.5 * u * tau_in**2
        sd = sd0 + u * tau_in
        d = np.zeros((order + 1, self.q_ref.size, s.size))
        for k, pp in enumerate(self.pps):
            m = self.seg_piece[seg] == k
            if m.any():
                for nu in range(order + 1):
                    d[nu][:, m] = pp(s[m], nu).T
        q_ref, scale_q = self.q_ref[:, None], self.scale_q[:, None]
        out = [q_ref + scale_q * d[0]]
        if order >= 1:
            out.append(d[1] * sd)
        if order >= 2:
            out.append(d[2] * sd**2 + d[1] * u)
        if order >= 3:  # u is constant in a segment; its jumps at gridpoints are Dirac jerks
            out.append(d[3] * sd**3 + 3.0 * d[2] * sd * u)
        for nu in range(1, order + 1):
            out[nu] = out[nu] * scale_q / self.tau**nu
        return np.stack(out)

    def evaluate(self, t, order):
        """Profiles (order + 1, dof, len(t)) at physical times t; one-sided limits at 0 and T,
        rest outside [0, T]."""
        out = np.zeros((order + 1, self.q_ref.size, t.size))
        T = self.duration
        out[0] = np.where(t < 0, self.q_first[:, None], self.q_last[:, None])
        inside = (t >= 0) & (t <= T)

        def phases(items, m_of):
            for t0, dt, q0, v0, acc in items:
                m = inside & m_of(t0, dt)
                if m.any():
                    x = t[m] - t0
                    vals = [q0 + v0 * x + 0.5 * acc * x * x, v0 + acc * x,
                            np.full(x.size, acc), np.zeros(x.size)]
                    out[:, 0, m] = np.stack(vals[: order + 1])

        phases(self.pre, lambda t0, dt: (t >= t0) & (t <= t0 + dt))
        core = inside & (t >= self.core_t0) & (t <= self.core_t0 + self.core_dt)
        if core.any():
            tt = (t[core] - self.core_t0) / self.tau
            seg = np.clip(np.searchsorted(self.seg_t, tt, side="right") - 1, 0, self.seg_t.size - 1)
            out[:, :, core] = self.joint(seg, np.clip(tt - self.seg_t[seg], 0.0,
                                                      self.seg_dt[seg]), order)
        phases(self.post, lambda t0, dt: (t > t0) & (t <= t0 + dt))
        if self.pre:  # the exact start, also where the core would round it
            out[0][:, t == 0] = self.q_first[:, None]
        if self.post or T > 0:
            out[0][:, t == T] = self.q_last[:, None]
        return out

    def pieces(self):
        """The consecutive pieces of the motion (quadratic pre phases, toppra's grid segments,
        quadratic post phases): start times, durations (P,) and the states (q, v, a, j) at the
        start and end of each (4, dof, P), as :func:`pipeline.baselines.result.piece_knots`
        takes them. The path acceleration is constant per segment and the joint acceleration
        ``q~'' sd^2 + q~' u`` jumps with ``u`` at every gridpoint."""
        seg = np.arange(self.seg_t.size)
        parts = [(self.core_t0 + self.seg_t * self.tau, self.seg_dt * self.tau,
                  self.joint(seg, np.zeros(seg.size), 3), self.joint(seg, self.seg_dt, 3))]

        def phases(items):
            if not items:
                return None
            t0, dt, q0, v0, acc = (np.array(x, float) for x in zip(*items, strict=True))
            zero = np.zeros(t0.size)
            start = np.stack([q0, v0, acc, zero])[:, None, :]
            end = np.stack([q0 + v0 * dt + 0.5 * acc * dt * dt, v0 + acc * dt, acc, zero])[:, None, :]
            return t0, dt, start, end

        parts = [p for p in (phases(self.pre), *parts, phases(self.post)) if p is not None]
        return tuple(np.concatenate(x, axis=-1) for x in zip(*parts, strict=True))

    def time_at(self, s):
        """Physical times at which the path segments reach the physical path parameters s."""
        x = (np.asarray(s, dtype=float) - self.s_lo) / self.s_span
        starts = np.array([pp.x[0] for pp in self.pps])
        piece = np.clip(np.searchsorted(starts, x, side="right") - 1, 0, len(self.pps) - 1)
        out = np.empty(x.size)
        for k in np.unique(piece):
            m = piece == k
            i, tau_k = self.locate(k, x[m])
            out[m] = self.core_t0 + (self.seg_t[i] + tau_k) * self.tau
        return out

    def via_time(self, q_via):
        for t0, dt, q0, v0, acc in self.pre:
            r = _quadratic_first_root(q0 - q_via, v0, 0.5 * acc, dt)
            if r is not None:
                return t0 + r
        y = (q_via - self.q_ref[0]) / self.scale_q[0]
        for k, pp in enumerate(self.pps):
            pp = PPoly(pp.c[..., 0], pp.x)  # one joint
            roots = np.atleast_1d(pp.solve(y, extrapolate=False))
            roots = roots[np.isfinite(roots)]
            if pp(pp.x[0]) == y:
                roots = np.append(roots, pp.x[0])
            if roots.size:
                i, tau_i = self.locate(k, np.array([roots.min()]))
                return self.core_t0 + (self.seg_t[i[0]] + tau_i[0]) * self.tau
        for t0, dt, q0, v0, acc in self.post:
            r = _quadratic_first_root(q0 - q_via, v0, 0.5 * acc, dt)
            if r is not None:
                return t0 + r
        return np.nan


def _quadratic_first_root(c, b, a2, dt):
    """Smallest x in [0, dt] with c + b x + a2 x^2 = 0, or None."""
    if c == 0:
        return 0.0
    roots = np.roots([a2, b, c]) if a2 != 0 else (np.array([-c / b]) if b != 0 else np.array([]))
    roots = np.real(roots[np.abs(np.imag(roots)) <= 1e-12 * (1 + np.abs(roots))])
    roots = roots[(roots >= -1e-12 * max(dt, 1e-300)) & (roots <= dt * (1 + 1e-12))]
    return float(np.clip(roots.min(), 0.0, dt)) if roots.size else None


def evaluate_motion(motion, t, order, dof):
    """``motion.evaluate`` with checks; all nan, shape (order + 1, dof, len(t)), without one."""
    t = np.atleast_1d(np.asarray(t, dtype=float))
    if not 0 <= order <= 3:
        raise ValueError(f"order = {order}: allowed 0..3")
    if motion is None:
        return np.full((order + 1, dof, t.size), np.nan)
    return motion.evaluate(t, order)


def rest_motion(q):
    """The motion of a path that does not move: at rest at ``q`` (dof,), duration 0."""
    z1 = np.zeros(1)
    zero = PPoly(np.zeros((1, 1, q.size)), [0.0, 1.0])
    return Motion(q, np.ones(q.size), 1.0, z1, z1, z1, z1, z1, np.zeros(1, int), (zero,), (), (),
                   0.0, 0.0, q, q)


def motion_segments(pieces):
    """toppra's grid segments of all pieces (dimensionless); None if one has zero path speed."""
    seg = {k: [] for k in ("t", "dt", "s", "sd", "u", "piece")}
    t_acc = 0.0
    for k, p in enumerate(pieces):
        ds = np.diff(p.ss)
        with np.errstate(divide="ignore"):
            dt = 2.0 * ds / (p.sd[1:] + p.sd[:-1])
        seg["t"].append(t_acc + np.concatenate([[0.0], np.cumsum(dt)[:-1]]))
        seg["dt"].append(dt)
        seg["s"].append(p.ss[:-1])
        seg["sd"].append(p.sd[:-1])
        seg["u"].append((p.sd[1:] ** 2 - p.sd[:-1] ** 2) / (2.0 * ds))
        seg["piece"].append(np.full(dt.size, k))
        t_acc += float(np.sum(dt))
    arr = {k: np.concatenate(x) for k, x in seg.items()}
    arr["piece"] = arr["piece"].astype(int)
    return (arr, t_acc) if np.all(np.isfinite(arr["dt"])) else (None, t_acc)


def core_motion(arr, t_acc, pps, q_ref, scale_q, tau, pre=(), post=(), q_first=None,
                 q_last=None, s_range=(0.0, 1.0)):
    t_pre = pre[-1][0] + pre[-1][1] if pre else 0.0
    return Motion(q_ref, scale_q, tau, arr["t"], arr["dt"], arr["s"], arr["sd"], arr["u"],
                   arr["piece"], tuple(pps), tuple(pre), tuple(post), t_pre, t_acc * tau,
                   q_first, q_last, s_range[0], s_range[1] - s_range[0])


def segment_profiles(motion):
    """Joint derivatives 0..3 sampled 9 times per grid segment (ends included):
    ``(4, dof, segments, 9)``."""
    frac = np.linspace(0.0, 1.0, _SAMPLES_PER_SEGMENT + 1)
    nseg, dof = motion.seg_t.size, motion.q_ref.size
    prof = motion.joint(np.repeat(np.arange(nseg), frac.size),
                        (motion.seg_dt[:, None] * frac[None, :]).ravel(), 3)
    return prof.reshape(4, dof, nseg, frac.size)


def motion_peaks(motion):
    """Per-joint peaks |v|, |a|, |j| and largest acceleration jump at a gridpoint, (dof,) each.

    Sampled 9 times per grid segment (ends included), at every path knot and knot midpoint, and
    exactly on the pre and post phases.
    """
    prof = segment_profiles(motion)
    nseg, dof = motion.seg_t.size, motion.q_ref.size
    jump = np.max(np.abs(prof[2, :, 1:, 0] - prof[2, :, :-1, -1]), axis=1) if nseg > 1 \
        else np.zeros(dof)
    if motion.pre:
        jump = np.maximum(jump, np.abs(prof[2, :, 0, 0] - motion.pre[-1][4]))
    if motion.post:
        jump = np.maximum(jump, np.abs(prof[2, :, -1, -1] - motion.post[0][4]))
    extra = [prof.reshape(4, dof, -1)]
    for k, pp in enumerate(motion.pps):
        i, tau_k = motion.locate(k, np.concatenate([pp.x, 0.5 * (pp.x[1:] + pp.x[:-1])]))
        extra.append(motion.joint(i, tau_k, 3))
    prof = np.concatenate(extra, axis=2)
    peak_v, peak_a, peak_j = (np.max(np.abs(prof[nu]), axis=1) for nu in (1, 2, 3))
    for _, dt, _, v0, acc in (*motion.pre, *motion.post):
        peak_v = np.maximum(peak_v, abs(v0) + abs(acc) * dt)
        peak_a = np.maximum(peak_a, abs(acc))
    return peak_v, peak_a, peak_j, jump
