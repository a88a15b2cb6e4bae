"""Limits-first mode: shortest durations under joint limits."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import pipeline
from pipeline.baselines.williams import polynomial_profile, williams_coefficients, williams_shortest_duration
from pipeline.core.metrics import trajectory_metrics
from pipeline.limits import shortest_duration

FIG8 = dict(q0=[30.0], via=[180.0], final=[120.0], t_v=[1.5], t_s=[3.0], n=[81.7467], a=[2.4],
            n_v=[1.91], a_v=[0.8734])


def peaks(p):
    b = pipeline.solve_batch(p)
    q = b.inputs
    m = trajectory_metrics(b.profiles, q["t_v"], q["t_s"], q["q0"], q["via"], q["final"])
    return m["v_peak"][0], m["a_peak"][0], m["j_peak"][0]


@settings(max_examples=50, deadline=None)
@given(st.floats(-90, 90), st.floats(100, 270), st.floats(-90, 90), st.floats(0.2, 0.8),
       st.floats(10, 500), st.floats(10, 5000), st.sampled_from([None, 2000.0, 1e5]))
def test_williams_shortest_duration_is_binding(q0, via, final, u, v_max, a_max, j_max):
    T = williams_shortest_duration(q0, via, final, 3.0 * u, 3.0, v_max, a_max, j_max)[0]
    c = williams_coefficients(q0, via, final, T * u, T)[None]
    Y = polynomial_profile(c, np.linspace(0, T, 20001)[None])[:, 0]
    ratios = [np.abs(Y[1]).max() / v_max, np.abs(Y[2]).max() / a_max]
    if j_max is not None:
        ratios.append(np.abs(Y[3]).max() / j_max)
    assert max(ratios) == pytest.approx(1.0, rel=1e-6)  # one limit is met exactly, none broken


def test_homotopy_shortest_duration_meets_the_limits_and_is_tight():
    scale, p, status = shortest_duration(FIG8, {}, [200.0], [500.0])
    assert status[0] == "ok"
    v, a, _ = peaks({k: v for k, v in p.items()})
    assert v <= 200.0 * (1 + 1e-9) and a <= 500.0 * (1 + 1e-9)
    assert max(v / 200.0, a / 500.0) == pytest.approx(1.0, rel=1e-6)
    shorter = {k: np.asarray(v, float) for k, v in FIG8.items()}
    shorter["t_s"] = shorter["t_s"] * scale * 0.999
    shorter["t_v"] = shorter["t_v"] * scale * 0.999
    v2, a2, _ = peaks(shorter)
    assert v2 > 200.0 or a2 > 500.0
    assert p["t_v"][0] / p["t_s"][0] == pytest.approx(0.5)


def test_rules_are_reapplied_at_the_scaled_duration():
    scale, p, status = shortest_duration(FIG8, {"a_v": np.array(["c1"])}, [150.0], [400.0])
    assert status[0] == "ok"
    s = pipeline.solve(*(p[k][0] for k in ("q0", "via", "final", "t_v", "t_s", "n", "a", "n_v",
                                           "a_v")))
    jump = s.evaluate(p["t_v"][0], 1, side="right") - s.evaluate(p["t_v"][0], 1)
    assert abs(jump) < 1e-8 * abs(s.S_v - 30.0)


def test_impossible_limits_are_a_status():
    _, _, status = shortest_duration(FIG8, {}, [1e-6], [1e-6])
    assert status[0].startswith("no feasible duration")


def test_a_row_whose_limits_cannot_be_met_is_infeasible_not_exact(tmp_path):
    """A limits study answers "the shortest t_s under the limits": a row with none is
    ``infeasible`` with the reason, never ``exact`` at the t_s it was given."""
    from pipeline.run.cases import solve_chunk
    from pipeline.study import load_study
    from tests.support.runs import ROOT

    path = tmp_path / "limits.toml"
    path.write_text((ROOT / "studies" / "limits.toml").read_text()
                    .replace("v_max = 200.0", "v_max = [200.0, 1e-6]"))
    study = load_study(path)
    rows = solve_chunk(study.cases(), None, None, study.kind)
    tiny = rows["v_max"] == 1e-6
    assert tiny.any() and (~tiny).any()
    assert (rows.loc[tiny, "status"] == "infeasible").all()
    assert rows.loc[tiny, "message"].str.startswith("limits: no feasible duration").all()
    assert rows.loc[~tiny, "status"].isin(["exact", "converged"]).all()
