"""The default prior box of issue 14: every corner and edge answers, and answers right.

k = 3 kN/m, load 80 mN, beta 5e4 N s/m, tau in {0.01, ..., 100} s and alpha in
{1e4, ..., 1e8} 1/m by decades: the 16 grid points on the box's edges, for models I
and II. ``calib phase`` once hung at tau = 0.01 s and took seconds wherever k >= k_max.
The timeouts are generous (seconds for work that takes milliseconds) and catch hangs
without asserting on speed; the thread method is used because a hang inside the
compiled kernel never returns to Python, where a signal would be handled.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from calib.analysis.phase import phase_point
from calib.analysis.transitions import critical_velocity_up, stick_window
from calib.cli import main
from calib.laws import PAPER_PARAMETERS, get_law
from calib.simulation import kernel, protocols

K = 3000.0  # N/m
LOAD, BETA = 0.08, 5e4  # N, N s/m
TAUS = (0.01, 0.1, 1.0, 10.0, 100.0)  # s
ALPHAS = (1e4, 1e5, 1e6, 1e7, 1e8)  # 1/m
EDGES = [
    (tau, alpha)
    for tau in TAUS
    for alpha in ALPHAS
    if tau in (TAUS[0], TAUS[-1]) or alpha in (ALPHAS[0], ALPHAS[-1])
]
MODELS = ("I", "II")


def params_at(tau, alpha):
    return PAPER_PARAMETERS.replace(tau=tau, alpha=alpha, load=LOAD, beta=BETA)


@pytest.mark.timeout(120, method="thread")
@pytest.mark.parametrize("model", MODELS)
def test_box_edges_answer_as_the_closed_forms_say(model):
    """No Hopf point (k >= k_max): stable at every V, nothing to compute. A Hopf point:
    V_c(down) = V_H of eqs. (17)/(25) as printed (theta_M = 1 here) and V_c(up) >= V_H,
    within the tolerance of V_H for model I (no hysteresis)."""
    assert len(EDGES) == 16
    problems, n_stable = [], 0
    for tau, alpha in EDGES:
        p = params_at(tau, alpha)
        point = phase_point(model, p, K)
        where = f"tau = {tau:g} s, alpha = {alpha:g}/m"
        kmax = float(get_law(model).k_max(params_at(tau, alpha)))
        vh = float(get_law(model).printed_hopf_velocity(tau, alpha, K, load=LOAD, beta=BETA))
        if kmax <= K:
            n_stable += 1
            if not point.stable_at_all_velocities:
                problems.append(f"{where}: k >= k_max = {kmax:.4g} N/m but not reported stable")
            if not all(math.isnan(x) for x in (point.V_H, point.Vc_up, point.Vc_down)):
                problems.append(f"{where}: stable, yet a V_c is given")
            # (eq. 17 as printed turns positive again where k_max < 0: sigma alpha < beta/tau)
            if kmax > 0 and not (math.isnan(vh) or vh <= 0):
                problems.append(f"{where}: eq. (17/25) gives V_H = {vh:.4g} > 0 above k_max")
            if "stable at every drive velocity" not in point.message:
                problems.append(f"{where}: message {point.message!r}")
            continue
        if point.stable_at_all_velocities or not vh > 0:
            problems.append(f"{where}: k < k_max = {kmax:.4g} N/m but no Hopf point")
            continue
        if not (point.Vc_down == point.V_H and math.isclose(point.V_H, vh, rel_tol=1e-9)):
            problems.append(f"{where}: V_c(down) {point.Vc_down:.6g}, eq. (17/25) {vh:.6g}")
        if not point.Vc_up >= point.V_H:
            problems.append(f"{where}: V_c(up) = {point.Vc_up:.6g} < V_H = {point.V_H:.6g}")
        if model == "I" and not point.Vc_up <= point.V_H + point.tolerance:
            problems.append(f"{where}: model I V_c(up) - V_H = {point.hysteresis:.3g} m/s")
    assert not problems, "\n".join(problems)
    assert 0 < n_stable < len(EDGES)  # both kinds of answer are exercised


def _stable_cycle_margin(law, nd) -> tuple[float, int]:
    """min over a (V, theta) grid of P(theta) - theta on orbits that restick, and how many
    resticked: a stable stick-slip cycle needs P(theta) - theta to fall through 0."""
    worst, returned = math.inf, 0
    ceiling = 1.0 / (4.0 * nd.tau)  # above it a sliding block cannot stick
    for V in ceiling * np.geomspace(1e-4, 0.999, 10):
        lo, hi = stick_window(V, nd.tau)
        width = hi - lo
        # uniform, and crowding the upper edge, where cycles stick near V_c(up)
        thetas = np.concatenate(
            [np.linspace(lo, hi, 9)[1:-1], hi - width * np.geomspace(1e-5, 0.05, 5)]
        )
        for theta in thetas:
            t_max = 2000.0 * (1.0 + nd.tau + 1.0 / nd.alpha) + 20.0 / V
            back, _, _, _ = kernel.return_map(
                theta, V, nd.tau, nd.alpha, law.exponent, 1e-8, 1e-11, t_max
            )
            if not math.isnan(back):
                returned += 1
                worst = min(worst, back - theta)
    return worst, returned


@pytest.mark.timeout(300, method="thread")
@pytest.mark.parametrize("model", MODELS)
def test_where_there_is_no_hopf_point_no_stable_stick_slip_cycle_exists(model):
    """The independent check of the immediate answer: integrate stick-to-stick return maps
    over the whole stick window at ten drives from 1e-4 of the ceiling to the ceiling.
    No orbit comes back to a lower stick onset, so there is no stable cycle. Also just
    above k_max with the paper's parameters, where the hysteresis loop closes."""
    law = get_law(model)
    cases = [
        (f"tau = {t:g} s, alpha = {a:g}/m", law.dimensionless(params_at(t, a), K)) for t, a in EDGES
    ]
    p = PAPER_PARAMETERS
    kmax = float(law.k_max(p))
    cases += [(f"paper, k = {r} k_max", law.dimensionless(p, r * kmax)) for r in (1.001, 1.1)]
    checked = 0
    for where, nd in cases:
        if law.hopf_velocity(nd.tau, nd.alpha) > 0:
            continue
        worst, returned = _stable_cycle_margin(law, nd)
        assert worst > 0, f"{where}: an orbit returned lower by {worst:.3g}"
        if where.startswith("paper"):
            assert returned > 40  # there orbits do restick, each higher than it started
        checked += 1
    assert checked == 10
    # the same scan does find the cycle where there is one (paper, 3.5 kN/m)
    worst, _ = _stable_cycle_margin(law, law.dimensionless(PAPER_PARAMETERS, 3500.0))
    assert worst < 0


@pytest.mark.timeout(300, method="thread")
@pytest.mark.parametrize(
    ("tau", "alpha"),
    [(0.1, 1e7), (1.0, 1e6), (10.0, 1e7)],  # tau~ = 0.006 (stiff healing), 0.06, 0.6
)
def test_interior_vc_up_of_model_II_against_the_paper_ramps(tau, alpha):
    """V_c(up) by the return map (default and tight tolerances) against the paper's
    protocol: ramps up in steps of 1e-4 V_c, the dwell long enough that the orbit settles.
    The ramp switches at the first grid point above the tight value."""
    law = get_law("II")
    nd = law.dimensionless(params_at(tau, alpha), K)
    fast, _ = critical_velocity_up(law, nd)
    tight, _ = critical_velocity_up(law, nd, tol=1e-8, rtol=1e-10)
    assert abs(fast - tight) <= 5e-5  # the default tolerance in V~
    assert tight > law.hopf_velocity(nd.tau, nd.alpha)  # subcritical: hysteresis
    step = 1e-4 * tight
    grid = tight + step * (np.arange(-3, 4) + 0.5)
    for dwell in (100.0, 1000.0):
        ramp = protocols.ramp(law, nd, grid, dwell=dwell, direction="up", stop_at_transition=True)
        assert ramp.transition == pytest.approx(grid[3], rel=1e-12)


@pytest.mark.timeout(120, method="thread")
def test_calib_phase_says_stable_at_every_velocity(capsys):
    argv = ["phase", "--model", "II", "--k", "3000", "--tau", "0.01", "--alpha", "1e4"]
    argv += ["--load", "80 mN", "--beta", "5e4"]
    assert main([*argv, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["stable_at_all_velocities"] is True
    assert out["Vc_up"] is None and out["V_H"] is None and out["Vc_down"] is None
    assert out["k_max"] <= 0 and "no stiffness gives stick slip" in out["message"]
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert "steady sliding is stable at every drive velocity at k = 3000 N/m" in text
    assert "nan" not in text
    # with a Hopf point the flag is false and there is no message
    assert main(["phase", "--model", "II", "--k", "3500", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["stable_at_all_velocities"] is False and "message" not in out
    assert out["Vc_up"] > out["V_H"] > 0
