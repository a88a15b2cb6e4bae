"""The article's figures and claims, and the table that checks each claim against the model.

Every claim is recomputed from the model (nothing here is a stored result): the figure's
parameters are solved, its metrics measured, and the value compared with the article's printed
number at the precision it was printed.  Where the article cannot be reproduced the table says
so, with the reason.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from .baselines.williams import EQ27, polynomial_profile, williams_coefficients
from .core.metrics import trajectory_metrics
from .core.solvers import solve, solve_batch

__all__ = ["FIGURES", "FIG1", "Claim", "claims", "reproduction_table", "figure_metrics", "format_table"]

#: Parameters of the article's via-point figures (q0, via, final, t_v, t_s, n, a, n_v, a_v).
FIGURES = {
    "fig2": dict(q0=-12.0, via=5.0, final=30.0, t_v=1.5, t_s=3.0, n=2.5, a=-1.4, n_v=2.0, a_v=0.05),
    "fig3": dict(q0=-12.0, via=5.0, final=30.0, t_v=1.5, t_s=3.0, n=2.5, a=-1.4, n_v=2.0,
                 a_v=1.2481),
    "fig4": dict(q0=10.0, via=25.0, final=62.0, t_v=2.6, t_s=3.0, n=1.8, a=1.2, n_v=1.7, a_v=0.05),
    "fig6": dict(q0=10.0, via=25.0, final=62.0, t_v=2.6, t_s=3.0, n=70.0, a=2.2, n_v=125.0,
                 a_v=-100.0),
    "fig8": dict(q0=30.0, via=180.0, final=120.0, t_v=1.5, t_s=3.0, n=81.7467, a=2.4, n_v=1.91,
                 a_v=0.8734),
    "fig9": dict(q0=30.0, via=180.0, final=120.0, t_v=1.5, t_s=3.0, n=5.0, a=1.95, n_v=5.0,
                 a_v=0.5865),
}
#: Figure 1: a point-to-point trajectory that is a probability generating function.
FIG1 = dict(q0=0.0, final=4.0, t_s=3.0, n=2.0, a=0.0)
#: The article's printed iteration counts.
ARTICLE_ITERATIONS = {"fig2": 40, "fig4": 7067, "fig6": 58, "fig8": 12, "fig9": 28}


@dataclass(frozen=True)
class Claim:
    """One claim of the article and what the model gives."""

    where: str
    claim: str
    article: float | str
    model: float | str
    reproduced: bool
    reason: str = ""


def figure_metrics(name: str) -> dict:
    """Solution and metrics of one of :data:`FIGURES` (closed form), as plain floats."""
    p = FIGURES[name]
    b = solve_batch({k: [v] for k, v in p.items()})
    m = trajectory_metrics(b.profiles, [p["t_v"]], [p["t_s"]], [p["q0"]], [p["via"]],
                           [p["final"]])
    out = {k: (v[0] if isinstance(v[0], str) else float(v[0])) for k, v in m.items()}
    out.update(S_v=float(b.S_v[0]), zeta=float(b.zeta[0]), zeta_v=float(b.zeta_v[0]),
               r=float(b.r[0]))
    return out


def _poly_metrics(coefficients) -> dict:
    c = np.asarray(coefficients, float)[None, :]
    m = trajectory_metrics(lambda t, side: polynomial_profile(c, t), [1.5], [3.0], [30.0],
                           [180.0], [120.0])
    return {k: (v[0] if isinstance(v[0], str) else float(v[0])) for k, v in m.items()}


def _close(model: float, article: float, decimals: int) -> bool:
    return abs(model - article) <= 0.5 * 10.0 ** (-decimals) + 1e-12


def claims() -> list[Claim]:
    """Every checkable claim of the article, recomputed."""
    out: list[Claim] = []

    def num(where, what, article, model, decimals, reason_if_not=""):
        ok = _close(model, article, decimals)
        out.append(Claim(where, what, article, round(model, decimals + 2), ok,
                         "" if ok else reason_if_not))

    # Figure 1: S(1) = 1 because S_f - q0 = n**(t_s - 1)
    s1 = solve(FIG1["q0"], None, FIG1["final"], None, FIG1["t_s"], FIG1["n"], FIG1["a"])
    num("Fig. 1", "PGF property S(1) = 1", 1.0, float(s1.evaluate(1.0)), 6)

    printed = {
        "fig2": dict(zeta_v=5.4327, zeta=-4.0586, S_v=-11.9635),
        "fig3": dict(S_v=-27.2749),
        "fig4": dict(zeta_v=-16.6294, zeta=-14.8052),
        "fig6": dict(zeta_v=-0.7130, zeta=-1.0328, S_v=-21.2603),
        "fig8": dict(zeta_v=-6.0657, zeta=-0.9204),
        "fig9": dict(zeta_v=-3.0399, zeta=-2.6193),
    }
    fm = {name: figure_metrics(name) for name in FIGURES}
    for fig, values in printed.items():
        where = f"Fig. {fig[3:]}"
        for key, article in values.items():
            reason = ""
            if fig == "fig3":
                reason = "S_v* = (via - r S_f)/(1 - r) does not depend on a_v: same as Fig. 2"
            num(where, key, article, fm[fig][key], 4, reason)
    for fig, article in ARTICLE_ITERATIONS.items():
        p = FIGURES[fig]
        s = solve(**p, method="fixed-point", tol=0.0)
        ok = s.iterations == article
        out.append(Claim(
            f"Fig. {fig[3:]}", "iterations (S_v0 = via, until S_v stops changing)", article,
            s.iterations, ok,
            "" if ok else f"stopping rule not stated; r = {s.r:.5f}, tol = 1e-12 rule gives "
            f"{solve(**p, method='fixed-point').iterations}",
        ))
    out.append(Claim("Fig. 6", "no oscillation (velocity sign changes)", 0,
                     int(fm["fig6"]["sign_changes"]), fm["fig6"]["sign_changes"] == 0))
    # Figure 7: the printed polynomial (27) and the one solved from Williams' conditions
    exact = williams_coefficients(30.0, 180.0, 120.0, 1.5, 3.0)
    num("Fig. 7", "eq. (27) = Williams polynomial (max |coefficient difference|)", 0.0,
        float(np.max(np.abs(exact - EQ27))), 2)
    w, pw = _poly_metrics(exact), _poly_metrics(EQ27)
    printed_note = "; the printed two-decimal eq. (27) gives {:.2f}"
    num("Fig. 7", "max position (deg)", 185.4, w["q_max"], 1,
        f"the exact maximum is {w['q_max']:.2f} deg" + printed_note.format(pw["q_max"]))
    num("Fig. 7", "time of max position (s)", 1.74, w["t_q_max"], 2,
        f"the exact maximum is at {w['t_q_max']:.3f} s" + printed_note.format(pw["t_q_max"]))
    num("Fig. 7", "jerk max (deg/s^3)", 1693.0, w["jerk_max"], 0)
    num("Fig. 7", "jerk min (deg/s^3)", -1294.0, w["jerk_min"], 0,
        f"the exact minimum is {w['jerk_min']:.2f}" + printed_note.format(pw["jerk_min"]))
    f8 = fm["fig8"]
    out.append(Claim("Fig. 8", "continuity at t_v", "C1", f8["continuity"],
                     f8["continuity"] == "C1"))
    num("Fig. 8", "acceleration gap at t_v (deg/s^2)", 219.824, abs(f8["da_tv"]), 2)
    num("Fig. 8", "max position (deg)", 180.4, f8["q_max"], 1)
    f9 = fm["fig9"]
    out.append(Claim(
        "Fig. 9", "continuous acceleration at t_v", 0.0, round(abs(f9["da_tv"]), 2),
        abs(f9["da_tv"]) < 1e-6 * f9["a_peak"],
        "with the via term held after t_v (the reading that reproduces Fig. 8) the gap is "
        f"{abs(f9['da_tv']):.1f} deg/s^2; the velocity jumps by {abs(f9['dv_tv']):.1f} deg/s",
    ))
    num("Fig. 9", "jerk max (deg/s^3)", 1394.0, f9["jerk_max"], 0,
        "the model gives a larger jerk peak")
    num("Fig. 9", "jerk min (deg/s^3)", -1177.0, f9["jerk_min"], 0,
        "the model gives a deeper jerk minimum")
    r4 = fm["fig4"]["r"]
    out.append(Claim("Prop. 1", "iteration converges for a < t_s, a_v < t_v", "always",
                     "iff r < 1", False,
                     f"affine map with rate r (Fig. 4: r = {r4:.5f}); r > 1 diverges, and "
                     "a < t_s does not exclude poles (n = 2, a = 2.8, t_s = 3: poles at "
                     "t = 1.119 and 2.681)"))
    return out


def reproduction_table() -> pd.DataFrame:
    """:func:`claims` as a DataFrame: where, claim, article, model, reproduced, reason."""
    df = pd.DataFrame([c.__dict__ for c in claims()])
    df["reproduced"] = df["reproduced"].map({True: "reproduced", False: "not reproduced"})
    return df


def format_table(df: pd.DataFrame) -> str:
    """Plain-text rendering for the terminal."""
    def cell(x):
        if isinstance(x, float) and math.isfinite(x):
            return f"{x:.6g}"
        return str(x)

    rows = [[cell(x) for x in row] for row in df.itertuples(index=False)]
    head = list(df.columns)
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(head)]
    widths[-1] = len(head[-1])  # the reason column is left free
    fmt = "  ".join(f"{{:<{w}}}" for w in widths)
    lines = [fmt.format(*head), fmt.format(*("-" * w for w in widths))]
    lines += [fmt.format(*r) for r in rows]
    return "\n".join(line.rstrip() for line in lines)
