"""The article's numbers as regression targets (docs/model.md, "Reproduction of the article")."""

import subprocess
import sys

import pytest

from pipeline import solve
from pipeline.paper import FIG1, FIGURES, figure_metrics, reproduction_table

PRINTED = {  # figure: (zeta_v, zeta, S_v or None)
    "fig2": (5.4327, -4.0586, -11.9635),
    "fig4": (-16.6294, -14.8052, None),
    "fig6": (-0.7130, -1.0328, -21.2603),
    "fig8": (-6.0657, -0.9204, None),
    "fig9": (-3.0399, -2.6193, None),
}


@pytest.mark.parametrize("fig", sorted(PRINTED))
@pytest.mark.parametrize("method", ["closed-form", "fixed-point"])
def test_zeta_zeta_v_and_S_v_to_four_decimals(fig, method):
    s = solve(**FIGURES[fig], method=method)
    zeta_v, zeta, S_v = PRINTED[fig]
    assert round(s.zeta_v, 4) == pytest.approx(zeta_v, abs=1e-9)
    assert round(s.zeta, 4) == pytest.approx(zeta, abs=1e-9)
    if S_v is not None:
        assert round(s.S_v, 4) == pytest.approx(S_v, abs=1e-9)


def test_contraction_rates():
    assert solve(**FIGURES["fig2"]).r == pytest.approx(0.40424, abs=5e-6)
    assert solve(**FIGURES["fig4"]).r == pytest.approx(0.99599, abs=5e-6)  # 7067 iterations


def test_figure_1_is_a_probability_generating_function():
    s = solve(FIG1["q0"], None, FIG1["final"], None, FIG1["t_s"], FIG1["n"], FIG1["a"])
    assert s.evaluate(1.0) == pytest.approx(1.0, rel=1e-14)
    assert s.evaluate(3.0) == pytest.approx(4.0, rel=1e-14)


def test_figure_8_gap_max_and_continuity():
    m = figure_metrics("fig8")
    assert abs(m["da_tv"]) == pytest.approx(219.82, abs=0.005)
    assert round(m["q_max"], 2) == pytest.approx(180.41, abs=1e-9)
    assert m["continuity"] == "C1"


def test_figure_9_is_pinned_where_the_article_is_not_reproduced():
    # The article claims continuous acceleration and jerk 1394 / -1177; the model (the reading
    # that reproduces Fig. 8) gives an acceleration gap of ~158 and jerk ~1510 / ~-1333.
    m = figure_metrics("fig9")
    assert abs(m["da_tv"]) == pytest.approx(157.979, abs=1e-3)
    assert m["jerk_max"] == pytest.approx(1509.98, abs=0.01)
    assert m["jerk_min"] == pytest.approx(-1332.90, abs=0.01)
    assert m["continuity"] == "C0"


def test_figure_3_is_pinned_as_not_reproducible():
    # The article prints S_v = -27.2749 for a_v = 1.2481; S_v* does not depend on a_v.
    assert solve(**FIGURES["fig3"]).S_v == pytest.approx(solve(**FIGURES["fig2"]).S_v, rel=1e-15)


def test_figure_6_has_no_oscillation():
    assert figure_metrics("fig6")["sign_changes"] == 0


def test_figure_7_polynomial_figures():
    from pipeline.baselines.williams import williams_coefficients
    from pipeline.paper import _poly_metrics

    w = _poly_metrics(williams_coefficients(30, 180, 120, 1.5, 3))
    assert round(w["q_max"], 1) == pytest.approx(185.6)
    assert round(w["t_q_max"], 2) == pytest.approx(1.70)
    assert round(w["jerk_max"], 1) == pytest.approx(1693.3)
    assert round(w["jerk_min"], 1) == pytest.approx(-1293.3)


def test_iteration_counts_with_float_fixed_point_rule():
    """Figs. 8 and 9's counts are the article's under 'iterate until S_v stops changing'."""
    counts = {f: solve(**FIGURES[f], method="fixed-point", tol=0.0).iterations
              for f in ("fig2", "fig4", "fig6", "fig8", "fig9")}
    assert counts == {"fig2": 41, "fig4": 7761, "fig6": 63, "fig8": 12, "fig9": 28}


def test_reproduction_table_and_cli():
    df = reproduction_table()
    assert {"where", "claim", "article", "model", "reproduced", "reason"} <= set(df.columns)
    bad = df[df["reproduced"] == "not reproduced"]
    assert (bad["reason"].str.len() > 0).all()
    out = subprocess.run([sys.executable, "-m", "pipeline", "paper"], capture_output=True,
                         text=True, check=True)
    assert "Fig. 8" in out.stdout and "claims reproduced" in out.stdout
