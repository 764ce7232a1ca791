"""The stability proofs of the paper (Appendix A.1-A.3) checked along trajectories.

Every check evaluates a storage of the agents' phases in closed form and the supply
``int v e dt`` exactly per step (``v`` is held, the output integral is Van Loan's), per
constant-reference segment (``bcast_env.theory``). The measured numbers quoted in the docstrings
come from this implementation (``python examples/theorems.py`` prints them); tolerances are
stated next to each assertion. docs/theorems.md explains the printed slips tested here.
"""

from functools import cache

import numpy as np
import pytest

import bcast_env
from bcast_env import theory as th
from bcast_env.plant import Plant
from bcast_env.policies import ASC, ASSC, Integral
from bcast_env.policies.switching import SigmaOriginWarning

PAPER = {"ASC": ASC.paper, "ASSC": ASSC.paper, "Integral": Integral.paper}


@cache
def run_paper(policy: str, dt: float, condition: int = 1, **overrides):
    """(trajectory, policy, phases (T+1, m), error states) of a paper scenario."""
    cfg = (
        bcast_env.scenarios.paper_condition_1 if condition == 1 else bcast_env.scenarios.paper_condition_2
    )(dt=dt)
    pol_kw = dict(overrides)
    cfg.update({k: pol_kw[k] for k in ("u_min", "reference", "faults") if k in pol_kw})
    pol_kw.pop("reference", None)
    pol_kw.pop("faults", None)
    pol = PAPER[policy](**pol_kw)
    traj = bcast_env.rollout(bcast_env.parallel_env(**cfg), pol)
    return traj, pol, th.trajectory_phases(traj, pol), th.error_states(traj, cfg["plant"])


PLANT = Plant.paper()


def rises_minus(report, per_step):
    """Largest rise over segments of ``D - cumsum(per_step)`` (per_step (T,))."""
    out = 0.0
    for s in report.segments:
        c = np.r_[0.0, np.cumsum(per_step[s.start : s.stop])]
        out = max(out, th.largest_rise(s.D - c))
    return out


def remainder_bound(report, traj, states, policy, phases):
    """Check the step decomposition ``D_{k+1} - D_k = q_k + r_k`` (:func:`theory.step_terms`):
    ``q_k`` (the phase step against the sampled error) is at most the float32-action term, plus
    for ASC the zero-crossing allowance, to 1e-12 of ``1 + max |V|``. Returns the largest over
    segments of ``sum max(q, 0) + sum max(r, 0)``, an upper bound of the rise of D."""
    q, r = th.step_terms(report, traj, states)
    allow = th.action_rounding(traj, policy, phases)
    if isinstance(policy, ASC):
        allow = allow + th.asc_crossing_allowance(traj, policy, phases)
    scale = 1.0 + max(float(np.max(np.abs(s.storage))) for s in report.segments)
    assert np.max(q - allow) <= 1e-12 * scale
    return max(
        float(np.maximum(q[s.start : s.stop], 0.0).sum() + np.maximum(r[s.start : s.stop], 0.0).sum())
        for s in report.segments
    )


# ====================================================================== the machinery
def test_exact_step_integral_matches_a_fine_subdivision():
    """``int e dt`` over a step from the Van Loan block equals the sum over 1000 sub-steps of
    the same exact formula (relative 1e-10): the supply has no quadrature error."""
    p = PLANT
    x0, u, dt = np.array([0.3, -2e-3]), 1.7, 1e-3
    coarse = p.discretize(dt)
    fine = p.discretize(dt / 1000)
    x, acc = x0.copy(), 0.0
    for _ in range(1000):
        acc += fine.Iy_x @ x + fine.Iy_u * u
        x = fine.Ad @ x + fine.Bd * u
    exact = coarse.Iy_x @ x0 + coarse.Iy_u * u
    assert abs(acc - exact) <= 1e-10 * abs(exact)


def test_error_states_rebuild_the_recorded_outputs_and_reject_a_wrong_plant():
    """The rebuilt ``y_p``, ``y_r`` match the trajectory (checked inside to 1e-7 relative);
    a different plant is rejected with a clear error; faults are outside the theorems."""
    traj, _pol, _, st = run_paper("ASC", 1e-4)
    assert st.x_start.shape == (len(traj.t), 2)
    # the error state jumps at the switch of y_r (0.2 s): x_r jumps to the new equilibrium
    k = round(0.2 / 1e-4)
    assert np.allclose(st.x_start[k] - st.x_end[k - 1], PLANT.equilibrium(10.0 - 28.0))
    with pytest.raises(ValueError, match="rebuilt outputs differ"):
        th.error_states(traj, Plant.paper(alpha1=90.0))
    faulty = bcast_env.rollout(
        bcast_env.parallel_env(**bcast_env.scenarios.paper_condition_2(t_final=0.05)), ASC.paper()
    )
    with pytest.raises(ValueError, match="faults"):
        th.error_states(faulty, PLANT)


def test_error_states_read_the_reference_kind_from_the_trajectory():
    """A ``PlantGenerated`` reference moves ``x_r`` with the plant, not by jumps: the rollout
    records that (``reference_jumps``), so the rebuild needs no flag; forcing jumps fails."""
    env = bcast_env.parallel_env(
        reference=bcast_env.PlantGenerated([(0.0, 20.0), (0.01, 10.0)]), t_final=0.02, dt=1e-4
    )
    traj = bcast_env.rollout(env, ASC.paper())
    assert traj.reference_jumps is False
    assert bcast_env.rollout(bcast_env.parallel_env(t_final=0.01), ASC.paper()).reference_jumps is True
    st = th.error_states(traj, PLANT)  # checked inside: rebuilt outputs within 1e-7 relative
    assert st.x_start.shape == (len(traj.t), 2)
    with pytest.raises(ValueError, match="rebuilt outputs differ"):
        th.error_states(traj, PLANT, reference_jumps=True)
    # one record per copy in a batch, read from the copy's own schedule
    assert [t.reference_jumps for t in bcast_env.rollout_batch(env, ASC.paper(), [0, 1])] == [False, False]


def test_shares_are_inside_the_bounds_and_add_up():
    """(A.1): proportional shares lie in [U_n^i, U_p^i] and sum to u_r; outside Assumption 3
    there are none."""
    lo, hi = np.array([0.0, -1.0, 0.5]), np.array([3.0, 1.0, 2.0])
    us = th.reference_shares(2.0, lo, hi)
    assert abs(us.sum() - 2.0) < 1e-12 and np.all((us >= lo) & (us <= hi))
    with pytest.raises(ValueError, match="Assumption 3"):
        th.reference_shares(6.5, lo, hi)


@pytest.mark.parametrize("scale", [1e-14, 1.0, 1e12])
def test_shares_refuse_an_unreachable_u_r_in_any_units(scale):
    """With an absolute tolerance floor of 1e-12, ten agents of U_p = 3e-14 (capacity 3e-13)
    got u_r = 1e-12 passed as inside Assumption 3, with shares of 0 (the bounds counted as
    equal) that add up to 0, not u_r. The tolerance is now relative to the bounds: in every
    unit u_r = 10/3 of the capacity is refused, the capacity itself (and 1e-13 beyond it)
    gives shares at U_p that add up to u_r to 1e-12, and a string u_r is refused by name."""
    lo, hi = np.zeros(10), np.full(10, 3.0 * scale)
    with pytest.raises(ValueError, match="Assumption 3 violated"):
        th.reference_shares(100.0 * scale, lo, hi)
    for u_r in (30.0 * scale, 30.0 * scale * (1 + 1e-13), 12.0 * scale):
        us = th.reference_shares(u_r, lo, hi)
        assert abs(us.sum() - u_r) <= 1e-12 * 30.0 * scale
        assert np.all((us >= lo) & (us <= hi))
    np.testing.assert_allclose(th.reference_shares(12.0 * scale, lo, hi), 1.2 * scale, rtol=1e-14)
    assert th.reference_shares(0.0, np.zeros(3), np.zeros(3)).tolist() == [0.0] * 3
    with pytest.raises(ValueError, match="u_r must be a finite real"):
        th.reference_shares("1", lo, hi)


@pytest.mark.parametrize("name", ["ASC", "ASSC", "Integral"])
def test_theory_sigma_is_the_policies_switching_function(name):
    """theory.sigma is (8), (10)/(17) or the saturation of (11), the function the policy itself
    applies, including the boundary points: ASC gives U_n at phi = 0 ((8): U_n for phi <= 0),
    ASSC 0 at phi_n = 0 and U_p = 3 at phi_p = 0.06, the clamped integrator U_n and U_p at
    its ends; and sigma_integral is its exact integral from 0 (ASSC: 3 phi^2 / (2 0.06) on the
    ramp, 0.09 + 3 (phi - 0.06) beyond it)."""
    pol = PAPER[name](n_agents=3)
    phi = np.array([-4.0, -1e-300, 0.0, 1e-300, 0.015, 0.06, 0.5, 3.0, 7.0])
    grid = np.repeat(phi[:, None], 3, axis=1)
    np.testing.assert_array_equal(th.sigma(pol, grid), pol.output(grid))
    assert th.sigma(pol, np.zeros(3)).tolist() == [0.0] * 3
    if name == "ASSC":
        ramp = np.array([[0.03] * 3, [0.1] * 3])
        np.testing.assert_allclose(th.sigma_integral(pol, ramp)[:, 0], [0.0225, 0.21], rtol=1e-12)


def test_sampled_feedthrough_is_the_non_telescoping_part_of_the_stale_feedthrough():
    """Per step, the stale feedthrough adds ``v_k d dt (u_p(t_k) - u_p(t_{k-1}))`` to a defect
    (``u_p(t_{-1}) = 0``); with ``u_r`` constant, ``v_k (v_k - v_{k-1}) = (v_k - v_{k-1})^2 / 2 +
    (v_k^2 - v_{k-1}^2) / 2``, a square plus a telescoping sum. By hand for u_p = 3, 3, 0, 6 with
    d = 0.5, dt = 0.1 s: (d dt / 2) (3, 0, -3, 6)^2 = 0.225, 0, 0.225, 0.9."""
    from bcast_env import Trajectory

    u = np.array([[3.0, 0.0], [1.0, 2.0], [0.0, 0.0], [3.0, 3.0]])
    T, dt, u_r = 4, 0.1, 2.0
    z = np.zeros(T)
    traj = Trajectory(
        t=np.arange(T) * dt,
        y=z,
        y_ref=z,
        e=z,
        u=u,
        u_commanded=u,
        phi=None,
        u_r=np.full(T, u_r),
        dt=dt,
        u_min=np.zeros(2),
        u_max=np.full(2, 3.0),
        faults=(),
    )
    plant = Plant([[-1.0]], [1.0], [1.0], 0.5)
    F = th.sampled_feedthrough(traj, plant)
    np.testing.assert_allclose(F, [0.225, 0.0, 0.225, 0.9], rtol=1e-12)
    v = u.sum(axis=1) - u_r
    v_prev = np.r_[-u_r, v[:-1]]  # u_p(t_{-1}) = 0
    gain = v * 0.5 * dt * (v - v_prev)
    np.testing.assert_allclose(gain, F + 0.5 * 0.5 * dt * (v**2 - v_prev**2), rtol=1e-12, atol=1e-15)


def test_plant_storage_dissipates_at_least_the_supply_exactly_per_step():
    """From eq. (2): ``d/dt x'Px/2 <= e u = -v e``; over a step with ``u`` held the exact
    integral gives ``x_{k+1}'Px_{k+1}/2 - x_k'Px_k/2 <= -v_k int e dt``. Asserted on every step
    of Condition 1 (ASC) to 1e-9 of the step's ``|x'Px|/2`` (rounding)."""
    _traj, _, _, st = run_paper("ASC", 1e-4)
    dW = th.plant_storage(PLANT, st.x_end) - th.plant_storage(PLANT, st.x_start)
    slack = dW + th.step_supply(st)
    scale = 1e-9 * (1.0 + th.plant_storage(PLANT, st.x_start))
    assert np.all(slack <= scale)
    assert slack.min() < -1e-3  # strict: SPR dissipates (min over steps measured -0.027)


def test_eq_14_15_equilibrium_of_the_controllable_form():
    """Eq. (14) prints ``x_r(0) = -[0, 1]^T u_r`` and (15) ``y_r = -beta_0 u_r``; for (12) in
    the form (13) ``-A^-1 b = [0, 1/alpha_0]^T`` and ``y_r = beta_0 u_r / alpha_0`` (= u_r for
    the paper's values). Exact to 1e-12."""
    p = Plant.paper()
    u_r = 28.0
    x = p.equilibrium(u_r)
    assert np.allclose(x, [0.0, u_r / 4900.0], rtol=0, atol=1e-12)
    assert np.allclose(p.A @ x + p.b * u_r, 0.0, atol=1e-10)
    assert abs(p.dc_gain - 1.0) < 1e-12 and abs(p.c @ x - u_r) < 1e-9
    printed = -np.array([0.0, 1.0]) * u_r  # (14) as printed
    assert np.linalg.norm(p.A @ printed + p.b * u_r) > 1e5  # not an equilibrium
    assert p.c @ printed == pytest.approx(-4900.0 * u_r)  # (15) as printed: -beta_0 u_r


# ====================================================================== Theorem 1
@pytest.mark.parametrize("dt, rise, w_rise", [(1e-4, 4.819e-3, 2.40e-4), (1e-5, 4.945e-4, 1.80e-5)])
def test_theorem1_asc_defect_rises_only_by_a_first_order_term(dt, rise, w_rise):
    """ASC on Condition 1 with ``V_c`` of (A.3), ``L_i = k_lower_i``, proportional shares.
    The defect ``D = V_c - int v e`` rises by at most 4.819e-3 (dt = 1e-4 s) and 4.945e-4
    (1e-5 s) (4.957e-5 at 1e-6 s, slow test); asserted to 3 %. Each step's increment is
    ``q_k + r_k``: the phase step against the sampled error (``q_k <= 0`` except at zero
    crossings against k_upper, which stay within their allowance) and the sampling of e over
    the held step (``r_k``); the rise stays below ``sum max(q, 0) + sum max(r, 0)``.
    ``V_c >= 0`` (A.3). The total storage
    ``W = x'Px/2 + V_c`` rises by 2.40e-4 and 1.80e-5 (asserted to 5 %)."""
    traj, pol, ph, st = run_paper("ASC", dt)
    rep = th.theorem1_defect(traj, PLANT, pol, states=st, phases=ph)
    assert rep.largest_rise == pytest.approx(rise, rel=0.03)
    assert rep.largest_rise <= remainder_bound(rep, traj, st, pol, ph) + 1e-12
    assert rep.storage_min >= 0.0
    # the first segment's rise is the lag of the held input: v dt e(0) / 2 = 2 * 28 dt / 2
    assert rep.segments[0].rise == pytest.approx(28.0 * dt, rel=0.01)
    w = th.theorem1_total_storage(traj, PLANT, pol, states=st, phases=ph)
    assert w.largest_rise == pytest.approx(w_rise, rel=0.05)
    assert w.largest_rise <= rep.largest_rise + 1e-12


def test_theorem1_asc_defect_shrinks_linearly_with_dt():
    """Ratio of the largest rise of D between dt = 1e-4 and 1e-5 s: measured 9.75 (asserted
    >= 5); for W measured 13.3 (asserted >= 5)."""
    r, w = [], []
    for dt in (1e-4, 1e-5):
        traj, pol, ph, st = run_paper("ASC", dt)
        r.append(th.theorem1_defect(traj, PLANT, pol, states=st, phases=ph))
        w.append(th.theorem1_total_storage(traj, PLANT, pol, states=st, phases=ph))
    assert r[0].largest_rise / r[1].largest_rise >= 5.0
    assert w[0].largest_rise / w[1].largest_rise >= 5.0


@pytest.mark.slow
def test_theorem1_asc_defect_at_dt_1e_6():
    """dt = 1e-6 s: largest rise 4.957e-5 (asserted to 3 %), 1e-5 / 1e-6 ratio >= 5
    (measured 9.97); W rises by 3.09e-6 (to 10 %)."""
    traj, pol, ph, st = run_paper("ASC", 1e-6)
    rep = th.theorem1_defect(traj, PLANT, pol, states=st, phases=ph)
    assert rep.largest_rise == pytest.approx(4.957e-5, rel=0.03)
    t5 = run_paper("ASC", 1e-5)
    r5 = th.theorem1_defect(t5[0], PLANT, t5[1], states=t5[3], phases=t5[2])
    assert r5.largest_rise / rep.largest_rise >= 5.0
    w = th.theorem1_total_storage(traj, PLANT, pol, states=st, phases=ph)
    assert w.largest_rise == pytest.approx(3.09e-6, rel=0.1)


def test_theorem1_storage_a3_does_not_cover_the_assc():
    """(A.3) with the ASSC ramp: the paper itself notes (A.14)-(A.16) that it is not a storage.
    Measured: ``min V_c = -0.182`` and the defect rises by 0.0972 (dt = 1e-4) and 0.0944
    (1e-5): it does not shrink with dt (asserted: min V_c < -0.15, both rises > 0.08, ratio
    < 1.5). Theorem 2's corrected storage is needed."""
    rises = []
    for dt in (1e-4, 1e-5):
        traj, pol, ph, st = run_paper("ASSC", dt)
        rep = th.theorem1_defect(traj, PLANT, pol, states=st, phases=ph)
        assert rep.storage_min < -0.15
        rises.append(rep.largest_rise)
    assert min(rises) > 0.08 and rises[0] / rises[1] < 1.5


# ====================================================================== Theorem 2
def test_theorem2_printed_u_tilde_makes_v_u_negative():
    """(A.18) as printed (``u~ = sigma`` for every ``phi < sigma^-1(u_ri)``) gives
    ``V_ui = u_ri phi < 0`` once ``phi < 0``: along Condition 1 (ASSC preset, dt = 1e-4)
    ``min V_ui = -0.628`` (agent 5; asserted < -0.5 and within 3 %); 9 of 10 agents go negative
    (asserted >= 8)."""
    traj, pol, ph, _ = run_paper("ASSC", 1e-4)
    vu = th.theorem2_vu(traj, pol, "printed", phases=ph)
    assert vu.min() == pytest.approx(-0.628, rel=0.03)
    assert np.count_nonzero(vu.min(axis=0) < -0.01) >= 8


@pytest.mark.parametrize("dt, excess", [(1e-4, 0.192), (1e-5, 0.226)])
def test_theorem2_corrected_storages_and_bound_a38(dt, excess):
    """Corrected ``u~`` (``sigma`` only between 0 and ``sigma^-1(u_ri)``): ``V_ui >= 0``
    (to -1e-12), ``V_ci`` of (A.17) ``>= 0``, ``sum_i V_ui`` in [0, 0.784] — the bound
    ``m u_ri^2 (phi_p - phi_n) / (2 (U_p - U_n))`` for ``u_ri = 2.8``, reached while all agents
    are past ``sigma^-1(u_ri)`` (asserted: max within 1e-9 of 0.784). (A.38): the largest
    ``V_c(t1) - V_c(t0) - int v e`` is 0.192 (dt = 1e-4) and 0.226 (1e-5), asserted to 5 % and
    ``<= C_u = m kh Delta_u phi_m = 10 * 1 * 3 * 0.06 = 1.8``."""
    traj, pol, ph, st = run_paper("ASSC", dt)
    vu = th.theorem2_vu(traj, pol, phases=ph)
    assert vu.min() >= -1e-12
    assert abs(vu.sum(axis=1).max() - 10 * 2.8**2 * 0.06 / 6.0) < 1e-9
    rep = th.theorem2_excess(traj, PLANT, pol, states=st, phases=ph)
    assert rep.storage_min >= -1e-12
    cu = th.theorem2_cu(pol)
    assert cu == pytest.approx(1.8, rel=1e-12)
    assert rep.largest_rise == pytest.approx(excess, rel=0.05)
    assert rep.largest_rise <= cu


def test_theorem2_positive_part_of_dvu_is_not_the_net_change():
    """(A.33) -> (A.34) equates ``int max(dV_ui/dt, 0) dt`` with ``V_ui(t1) - V_ui(t0)``.
    Along Condition 1 (ASSC, dt = 1e-4): the positive part sums to 1.264 while the largest net
    change of ``sum V_ui`` is 0.784 (asserted: ratio > 1.5, values to 2 %)."""
    traj, pol, ph, _ = run_paper("ASSC", 1e-4)
    pos, net = th.vu_variation(th.theorem2_vu(traj, pol, phases=ph))
    assert pos == pytest.approx(1.264, rel=0.02) and net == pytest.approx(0.784, rel=0.02)
    assert pos > 1.5 * net


@pytest.mark.parametrize("dt", [1e-4, 1e-5])
def test_theorem2_assc_block_alone_is_not_passive_when_k_upper_exceeds_k_lower(dt):
    """Open loop: one ASSC agent (ramp 0..3 over phi in [0, 0.06], k_lower = 1,
    k_upper_on = 3), u_r = 2.4 (sigma^-1 = 0.048), driven by a held error that moves phi
    from 0.01 up to 0.04 with k_lower and back with k_upper. Each cycle returns to the same
    phase and loses ``(1/k_lower - 1/k_upper) int_0.01^0.04 (u_r - sigma) ds = 0.023`` of
    supply, so ``int v e`` -> -infinity: no storage bounded below exists. Asserted: after 10
    and 20 cycles the supply is -0.23 and -0.46 to 1 % (measured -0.2285/-0.457 at dt = 1e-4,
    -0.22985/-0.4597 at 1e-5), and the phase is back at 0.01 to 1e-9."""
    pol = ASSC(k_lower=[1.0], k_upper_on=[3.0], phi_n=0.0, phi_p=0.06, u_min=0.0, u_max=3.0, phi0=0.01)
    gain = th.cycle_gain(pol, 0, 2.4, 0.01, 0.04)
    assert gain == pytest.approx(0.023, rel=1e-12)
    cyc = th.cycle_error(1.0, 3.0, 1.0, 0.03, dt)
    phi, supply = th.open_loop_supply(pol, np.tile(cyc, 20), 2.4, dt)
    n = cyc.size
    assert abs(phi[10 * n, 0] - 0.01) < 1e-9 and abs(phi[-1, 0] - 0.01) < 1e-9
    assert phi.max() == pytest.approx(0.04, abs=1e-9)
    assert supply[10 * n] == pytest.approx(-10 * gain, rel=0.01)
    assert supply[-1] == pytest.approx(-20 * gain, rel=0.01)


def test_cycle_helpers_and_largest_rise_check_their_arguments():
    """``cycle_error`` with ``amplitude = 0`` raised ZeroDivisionError, a negative amplitude
    numpy's "negative dimensions", ``k_upper < k_lower`` (against eq. 9) gave a cycle that
    does not return; ``cycle_gain`` with an agent out of range raised IndexError and
    ``phi_low > phi_high`` returned -0.0; ``largest_rise`` of a series with a NaN was NaN.
    Each now raises ``ValueError`` naming the argument; good arguments give the same numbers
    (the cycle of the open-loop test: 300 steps up, 100 down at dt = 1e-4)."""
    cyc = th.cycle_error(1.0, 3.0, 1.0, 0.03, 1e-4)
    assert (np.sum(cyc > 0), np.sum(cyc < 0)) == (300, 100)
    for args, name in (
        ((1.0, 3.0, 0.0, 0.03, 1e-4), "amplitude"),
        ((1.0, 3.0, -1.0, 0.03, 1e-4), "amplitude"),
        ((1.0, 3.0, 1.0, 0.03, float("nan")), "dt"),
        ((0.0, 3.0, 1.0, 0.03, 1e-4), "k_lower"),
        ((3.0, 1.0, 1.0, 0.03, 1e-4), r"k_upper must be a finite real >= k_lower = 3 \(eq. 9\)"),
        ((1.0, 3.0, 1.0, -0.03, 1e-4), "swing"),
        ((1.0, 3.0, 1.0, 1e-6, 1e-4), "swing = 1e-06 is less than half of one step"),
        ((1.0, 1000.0, 1.0, 0.03, 1e-4), r"k_upper = 1000 makes n_up k_lower / k_upper = 0.3 steps down"),
        (
            (1.0, 600.0, 1.0, 0.03, 1e-4),
            r"k_upper = 600 .* = 0.5 steps down \(n_up = 300 steps up\), which rounds",
        ),
    ):
        with pytest.raises(ValueError, match=f"cycle_error: {name}"):
            th.cycle_error(*args)
    pol = ASSC(k_lower=[1.0], k_upper_on=[3.0])
    assert th.cycle_gain(pol, 0, 2.4, 0.01, 0.04) == pytest.approx(0.023, rel=1e-12)
    with pytest.raises(ValueError, match=r"cycle_gain: agent must be in \[0, 0\] for 1 agents, got 3"):
        th.cycle_gain(pol, 3, 2.4, 0.01, 0.04)
    with pytest.raises(ValueError, match="cycle_gain: agent must be an integer"):
        th.cycle_gain(pol, 0.0, 2.4, 0.01, 0.04)
    with pytest.raises(ValueError, match=r"cycle_gain: phi_low must be < phi_high, got \[0.04, 0.01\]"):
        th.cycle_gain(pol, 0, 2.4, 0.04, 0.01)
    with pytest.raises(ValueError, match="cycle_gain: u_share must be"):
        th.cycle_gain(pol, 0, float("nan"), 0.01, 0.04)
    with pytest.raises(ValueError, match=r"cycle_gain: k_upper must be a finite real >= k_lower = 1"):
        th.cycle_gain(pol, 0, 2.4, 0.01, 0.04, k_upper=0.5)
    with pytest.raises(ValueError, match="cycle_gain: policy must be an ASC or ASSC"):
        th.cycle_gain(Integral.paper(n_agents=1), 0, 2.4, 0.01, 0.04)
    assert th.largest_rise(np.array([0.0, 1.0, -1.0, 2.0, 0.5])) == 3.0
    with pytest.raises(ValueError, match=r"largest_rise: D must be finite, got D\[1\] = nan"):
        th.largest_rise(np.array([0.0, np.nan, 1.0]))
    with pytest.raises(ValueError, match="largest_rise: D must be a 1-D series"):
        th.largest_rise(np.zeros((2, 2)))
    for bad in (["a"], [True, False, True], np.array([1j])):  # numpy's message; a rise from bools
        with pytest.raises(ValueError, match="largest_rise: D must be real numbers"):
            th.largest_rise(bad)
    import array

    assert th.largest_rise(range(5)) == 4.0  # array-likes as before
    assert th.largest_rise(array.array("d", [1.0, 0.0, 2.0])) == 2.0
    assert th.cycle_error(1.0, 599.0, 1.0, 0.03, 1e-4).tolist() == [1.0] * 300 + [-1.0]  # 0.501: one


def test_storage_a40_checks_u_r():
    """A NaN u_r gave a NaN storage and a string crashed in numpy; both name u_r now. A good
    one gives (A.40): (sum u_pi - u_r)^2 / (2 K_s) with every agent at 0, K_s = sum K_i."""
    integ = Integral.paper()
    expected = 10.0**2 / (2.0 * float(np.sum(integ.gains)))
    assert th.storage_a40(integ, np.zeros(10), 10.0) == pytest.approx(expected, rel=1e-14)
    for bad in (float("nan"), "1"):
        with pytest.raises(ValueError, match="storage_a40: u_r must be"):
            th.storage_a40(integ, np.zeros(10), bad)
    # one u_r per row of phases, as before the check
    u_rs = np.array([10.0, 12.0, 15.0])
    np.testing.assert_allclose(
        th.storage_a40(integ, np.zeros((3, 10)), u_rs),
        u_rs**2 / (2.0 * float(np.sum(integ.gains))),
        rtol=1e-14,
    )
    with pytest.raises(
        ValueError, match=r"storage_a40: u_r must be a finite real or one per phase row, shape \(3,\)"
    ):
        th.storage_a40(integ, np.zeros((3, 10)), np.ones(4))


def test_shares_take_every_reference_the_env_takes():
    """The env takes u_r within 1e-9 of the bounds' scale beyond sum U_p (30 + 1e-8 for the
    paper's ten agents of U_p = 3); the shares allowed only 1e-12, so Theorem 1's defect of
    such a run raised "Assumption 3 violated". One tolerance now serves both; 2e-8 beyond is
    refused by both."""
    env = bcast_env.parallel_env(reference=30.0 + 1e-8, t_final=0.01)
    pol = ASC.paper()
    rep = th.theorem1_defect(bcast_env.rollout(env, pol), env.plant, pol)
    np.testing.assert_allclose(rep.segments[0].u_share, 3.0, rtol=1e-15)
    with pytest.raises(bcast_env.AssumptionError, match="Assumption 3"):
        bcast_env.parallel_env(reference=30.0 + 1e-7, t_final=0.01)
    with pytest.raises(ValueError, match="Assumption 3 violated"):
        th.reference_shares(30.0 + 1e-7, np.zeros(10), np.full(10, 3.0))


def test_storages_check_the_phases():
    """A phase array of the wrong width crashed in numpy's broadcasting ("operands could not be
    broadcast together with shapes (10,) (3,9)") and a NaN phase gave a NaN storage; both raise
    ``ValueError`` naming phi. Good phases give the closed forms: ASC with ``u_ri = 1`` and
    ``phi = 0.1`` for every agent stores ``sum_i (3 - 1) 0.1 / k_lower_i``."""
    asc, assc, integ = ASC.paper(), ASSC.paper(), Integral.paper()
    us = np.ones(10)
    expected = float(np.sum(2.0 * 0.1 / asc.k_lower))
    assert th.storage_a3(asc, np.full((1, 10), 0.1), us)[0] == pytest.approx(expected, rel=1e-12)
    assert th.storage_a3(asc, [0.1] * 10, us) == pytest.approx(expected, rel=1e-12)
    calls = (
        lambda phi: th.sigma(assc, phi),
        lambda phi: th.sigma_integral(assc, phi),
        lambda phi: th.storage_a3(asc, phi, us),
        lambda phi: th.storage_u(assc, phi, us),
        lambda phi: th.storage_a17(assc, phi, us),
        lambda phi: th.storage_a40(integ, phi, 10.0),
        lambda phi: th.storage_integral(integ, phi, us),
    )
    for call in calls:
        wrong_width = r"one phase per agent on its last axis, shape \(\.\.\., 10\), got shape \(3, 9\)"
        with pytest.raises(ValueError, match="theory: phi must hold " + wrong_width):
            call(np.zeros((3, 9)))
        with pytest.raises(ValueError, match="theory: phi must hold one phase per agent"):
            call(0.0)
        with pytest.raises(ValueError, match=r"theory: phi must be finite, got \[nan\]"):
            call(np.r_[np.nan, np.zeros(9)])
        with pytest.raises(ValueError, match="theory: phi must hold real numbers"):
            call(["0"] * 10)
    # a NaN share gave NaN storages (and, through the clipped phase, a message naming phi)
    bad = np.r_[1.0, 1.0, 1.0, np.nan, np.ones(6)]
    phi = np.zeros((1, 10))
    for call in (
        lambda: th.share_phase(assc, bad),
        lambda: th.storage_a3(asc, phi, bad),
        lambda: th.storage_u(assc, phi, bad),
        lambda: th.storage_a17(assc, phi, bad),
        lambda: th.storage_integral(integ, phi, bad),
    ):
        with pytest.raises(ValueError, match=r"theory: u_share must be finite, got \[1.0, 1.0, 1.0, nan"):
            call()
    with pytest.raises(ValueError, match="theory: u_share must hold real numbers"):
        th.storage_a3(asc, phi, ["1"] * 10)


@pytest.mark.parametrize(
    "overrides, reference",
    [
        ({"u_min": 0.5}, None),  # U_n > 0: sigma(0) = 0.5
        ({"phi_n": -0.03, "phi_p": 0.03}, None),  # phi_n != 0: sigma(0) = 1.5
        (
            {"u_min": -1.0, "phi_n": -0.02, "phi_p": 0.04},  # U_n < 0, a share u_ri <= 0 (A.19)
            ((0.0, 12.0), (0.2, -5.0)),
        ),
    ],
)
def test_theorem2_corrected_argument_needs_no_sigma_origin(overrides, reference):
    """The corrected ``u~`` needs only ``sigma`` non-decreasing and ``u_ri`` in [U_n, U_p], not
    ``sigma_c(0) = 0`` or ``U_n <= 0``. Shifted ASSC presets on Condition 1 (dt = 1e-4):
    ``V_ui >= 0`` and ``V_ci >= 0`` (to -1e-12), (A.38) excess ``<= C_u`` (measured 0.155/1.5,
    0.037/0.9, 0.020/1.6), while the printed ``u~`` still gives ``V_ui < -0.3`` (measured
    -0.403, -0.631, -1.52). The constructor warns (SigmaOriginWarning)."""
    kw = dict(overrides)
    if reference is not None:
        kw["reference"] = reference
    with pytest.warns(SigmaOriginWarning):
        traj, pol, ph, st = run_paper("ASSC", 1e-4, **kw)
    vu = th.theorem2_vu(traj, pol, phases=ph)
    assert vu.min() >= -1e-12
    rep = th.theorem2_excess(traj, PLANT, pol, states=st, phases=ph)
    assert rep.storage_min >= -1e-12
    assert 0.0 < rep.largest_rise <= th.theorem2_cu(pol)
    assert th.theorem2_vu(traj, pol, "printed", phases=ph).min() < -0.3
    if reference is not None:
        assert rep.segments[1].u_share[0] == pytest.approx(-0.5)  # the (A.19) branch


# ====================================================================== Theorem 3
@pytest.mark.parametrize("dt, rise", [(1e-4, 1.446e-4), (1e-5, 1.446e-5)])
def test_theorem3_clamped_integrator_storage(dt, rise):
    """Clamped integral controller (11) (anti_windup=True, the preset) on Condition 1 with
    ``V_c = sum (phi_i - u_ri)^2 / (2 K_i)``: the defect rises by 1.446e-4 (dt = 1e-4) and
    1.446e-5 (1e-5), asserted to 3 %; the phase step is passive for the sampled error
    (``q_k <= 0``, :func:`theory.step_terms`); ``V_c`` equals the
    closed form ``sum (phi - u_ri)^2 / (2 K)`` to 1e-12 (phases stay in [U_n, U_p])."""
    traj, pol, ph, st = run_paper("Integral", dt)
    rep = th.theorem3_defect(traj, PLANT, pol, states=st, phases=ph)
    assert rep.largest_rise == pytest.approx(rise, rel=0.03)
    assert rep.largest_rise <= remainder_bound(rep, traj, st, pol, ph) + 1e-12
    s0 = rep.segments[0]
    direct = ((ph[s0.start : s0.stop + 1] - s0.u_share) ** 2 / (2 * pol.gains)).sum(axis=1)
    assert np.allclose(s0.storage, direct, rtol=0, atol=1e-12)


def test_theorem3_a40_fails_under_saturation():
    """(A.40) ``(sum u_pi - u_r)^2 / (2 K_s)``: its derivative is ``(K_free / K_s) v e``, not
    ``v e``, while agents sit at a bound. On Condition 1 the first segment saturates (agents at
    U_p = 3 while y_r = 28) and the A.40 defect rises by 1.726 (dt = 1e-4) and 1.737 (1e-5):
    O(1), not O(dt) (asserted: both > 1.5, ratio < 1.2), while the clamped storage rises by
    1.4e-4 / 1.4e-5. Without saturation (y_r = 5: no agent reaches a bound) A.40 is fine:
    rise < 1e-4 (measured 1.8e-5)."""
    rises = []
    for dt in (1e-4, 1e-5):
        traj, pol, ph, st = run_paper("Integral", dt)
        assert np.any(ph[1:2000] >= 3.0)  # saturation is active in the first segment
        rises.append(th.theorem3_defect(traj, PLANT, pol, "a40", states=st, phases=ph).largest_rise)
    assert min(rises) > 1.5 and rises[0] / rises[1] < 1.2
    traj, pol, ph, st = run_paper("Integral", 1e-4, reference=5.0)
    assert ph.max() < 3.0 and ph[1:].min() > 0.0  # no agent at a bound
    assert th.theorem3_defect(traj, PLANT, pol, "a40", states=st, phases=ph).largest_rise < 1e-4


def test_theorem3_free_integrator_with_clipped_output():
    """anti_windup=False: ``phi`` integrates freely and only ``u = sat(phi)`` is clipped.
    The sector storage ``int_{u_ri}^phi (sat(s) - u_ri) / K ds`` still works: rise 1.515e-4 at
    dt = 1e-4 (asserted to 3 %; ``q_k <= 0`` at every step because ``sat`` is
    non-decreasing), while phases leave [U_n, U_p] (asserted max phi > 3.1)."""
    traj, pol, ph, st = run_paper("Integral", 1e-4, anti_windup=False)
    assert ph.max() > 3.1
    rep = th.theorem3_defect(traj, PLANT, pol, states=st, phases=ph)
    assert rep.largest_rise == pytest.approx(1.515e-4, rel=0.03)
    assert rep.largest_rise <= remainder_bound(rep, traj, st, pol, ph) + 1e-12


# ====================================================================== random plants
CASES = th.random_cases(2024, 14)


@cache
def run_case(j: int, policy: str, dt: float, t_final: float):
    c = CASES[j]
    pol = {"ASC": c.asc, "ASSC": c.assc, "Integral": c.integral}[policy]()
    traj = bcast_env.rollout(bcast_env.parallel_env(**c.env_kwargs(dt, t_final)), pol)
    return traj, pol, th.trajectory_phases(traj, pol), th.error_states(traj, c.plant)


def dt_tolerance(states, plant, dt):
    """``dt max|v| TV(c x)``: first order in dt (TV of the state part of e converges)."""
    cx = states.x_start @ plant.c
    return dt * float(np.max(np.abs(states.v))) * float(np.abs(np.diff(cx)).sum())


def test_random_cases_are_spr_and_inside_assumption_3():
    """14 seeded cases (bcast_env.theory.random_cases(2024, 14)): orders 1-3, 7 with d > 0,
    m in 2..12, u_r strictly inside [m U_n, m U_p], gains satisfying (9)."""
    assert {c.plant.n_states for c in CASES} == {1, 2, 3}
    assert sum(c.plant.d > 0 for c in CASES) == 7
    for c in CASES:
        assert bcast_env.check_spr(c.plant).is_spr
        assert 2 <= c.n_agents <= 12
        assert c.u_min.sum() < c.u_r < c.u_max.sum()
        g = c.gains
        assert np.all(g["k_lower"] > 0) and np.all(g["k_upper_on"] >= g["k_lower"])
        assert np.all(g["k_upper_off"] >= g["k_lower"])


@pytest.mark.parametrize("j", range(len(CASES)))
def test_random_case_theorems(j):
    """dt = 1e-4 s, 0.2 s, constant y_r = G(0) u_r, no faults. Tolerance ``tol = dt max|v|
    TV(c x)`` (first order in dt).

    * Theorem 1 (ASC, A.3): ``q_k`` within its allowance at every step (to 1e-12, see
      ``remainder_bound``), the rise below ``sum max(q, 0) + sum max(r, 0)``, and ``D - F``
      rises by at most ``tol``, where ``F`` (:func:`theory.sampled_feedthrough`) is 0 for
      d = 0 and, for d > 0, the term of the one-step-old feedthrough in the broadcast e;
      the same for ``W - F`` (``W = x'Px/2 + V_c``), and ``V_c >= 0``.
      Measured rise(D - F) / tol <= 0.46.
    * Theorem 2 (ASSC): corrected ``V_ui >= 0``, ``V_ci >= 0`` (to -1e-12), (A.38) excess
      ``<= C_u`` (largest measured excess / C_u: 0.088, case 4: 0.175 / 2.0).
    * Theorem 3 (clamped integral, gains 5 k_lower): ``q_k <= 0`` (to rounding and the
      float32 actions), rise <= ``sum max(q, 0) + sum max(r, 0)`` and <= tol.
    """
    c = CASES[j]
    dt, tf = 1e-4, 0.2
    traj, pol, ph, st = run_case(j, "ASC", dt, tf)
    tol = dt_tolerance(st, c.plant, dt)
    rep = th.theorem1_defect(traj, c.plant, pol, states=st, phases=ph)
    F = th.sampled_feedthrough(traj, c.plant)
    assert rep.storage_min >= 0.0
    assert rep.largest_rise <= remainder_bound(rep, traj, st, pol, ph) + 1e-12
    assert rises_minus(rep, F) <= tol
    w = th.theorem1_total_storage(traj, c.plant, pol, states=st, phases=ph)
    assert rises_minus(w, F) <= tol

    traj, pol, ph, st = run_case(j, "ASSC", dt, tf)
    assert th.theorem2_vu(traj, pol, phases=ph).min() >= -1e-12
    ex = th.theorem2_excess(traj, c.plant, pol, states=st, phases=ph)
    assert ex.storage_min >= -1e-12
    assert ex.largest_rise <= th.theorem2_cu(pol)

    traj, pol, ph, st = run_case(j, "Integral", dt, tf)
    rep = th.theorem3_defect(traj, c.plant, pol, states=st, phases=ph)
    assert rep.largest_rise <= remainder_bound(rep, traj, st, pol, ph) + 1e-12
    assert rep.largest_rise <= dt_tolerance(st, c.plant, dt)


# cases with a measurable defect: d = 0 (4, 8, 12), d > 0 (1, 9) for ASC; saturating integral (4)
@pytest.mark.parametrize(
    "j, policy", [(4, "ASC"), (8, "ASC"), (1, "ASC"), (9, "ASC"), (4, "Integral"), (13, "Integral")]
)
def test_random_case_defect_is_first_order_in_dt(j, policy):
    """dt = 1e-4 vs 1e-5 s over 0.1 s: the rise of ``D - F`` shrinks by >= 5 (measured 9.9-10.6).
    For the d > 0 ASC cases (1, 9) the raw D does *not* shrink (measured 0.065 -> 0.060,
    0.34 -> 0.37; asserted ratio < 1.5): ASC chatters at ~1/dt and each switch adds
    ``d dt Delta u_p^2 / 2``, the sliding motion's supply (see the feedthrough tests below)."""
    r = []
    raw = []
    for dt in (1e-4, 1e-5):
        traj, pol, ph, st = run_case(j, policy, dt, 0.1)
        plant = CASES[j].plant
        if policy == "ASC":
            rep = th.theorem1_defect(traj, plant, pol, states=st, phases=ph)
        else:
            rep = th.theorem3_defect(traj, plant, pol, states=st, phases=ph)
        r.append(rises_minus(rep, th.sampled_feedthrough(traj, plant)))
        raw.append(rep.largest_rise)
    assert r[0] / r[1] >= 5.0
    if policy == "ASC" and CASES[j].plant.d > 0:
        assert raw[0] / raw[1] < 1.5 and raw[1] > 0.05


# ---------------------------------------------------------------- ASC with feedthrough d > 0
def _feedthrough_plant(d: float) -> Plant:
    base = Plant.paper()
    return Plant(base.A, base.b, base.c, d)


def _one_agent_asc(plant: Plant, k_upper_on: float, dt: float):
    """One agent (U_n = 0, U_p = 30, k_lower = k_upper_off = 10), y_r = 12, 0.6 s."""
    env = bcast_env.parallel_env(plant=plant, n_agents=1, u_max=30.0, reference=12.0, t_final=0.6, dt=dt)
    pol = ASC(k_lower=10.0, k_upper_on=k_upper_on, k_upper_off=10.0, u_min=0.0, u_max=30.0)
    traj = bcast_env.rollout(env, pol)
    tail = slice(int(round(0.4 / dt)), None)
    return traj.u[tail, 0].mean() / 30.0, traj.e[tail].mean(), traj, pol


def test_asc_feedthrough_bias_is_the_limit_of_the_sampled_loop():
    """d = 0.2, k_upper_on = 12 > k_upper_off = 10: the predicted sliding equilibrium (duty
    0.32645, mean e 0.24769) is what the env's loop converges to as dt shrinks (measured mean e
    0.25115 at 1e-4, 0.24809 at 1e-5: first order), so the bias is ASC's, not the sampling's."""
    plant = _feedthrough_plant(0.2)
    pred = th.asc_feedthrough_bias(plant, 12.0 / plant.dc_gain, 0.0, 30.0, 12.0, 10.0)
    assert pred.duty == pytest.approx(0.326453, abs=1e-6)
    assert pred.mean_error == pytest.approx(0.247686, abs=1e-6)
    errs = []
    for dt in (1e-4, 1e-5):
        duty, mean_e, traj, _ = _one_agent_asc(plant, 12.0, dt)
        assert duty == pytest.approx(pred.duty, rel=3e-3)
        assert mean_e == pytest.approx(pred.mean_error, rel=2e-2)
        assert traj.u[int(round(0.4 / dt)) :, 0].mean() == pytest.approx(pred.mean_input, rel=3e-3)
        errs.append(abs(mean_e - pred.mean_error))
    assert errs[1] < errs[0] / 3  # 3.5e-3 -> 4.0e-4


def test_asc_feedthrough_bias_vanishes_with_symmetric_gains_or_without_d():
    """k_upper_on = k_upper_off, or d = 0: no bias (predicted 0; measured |mean e| 1e-3 at dt = 1e-4)."""
    plant = _feedthrough_plant(0.2)
    sym = th.asc_feedthrough_bias(plant, 10.0, 0.0, 30.0, 10.0, 10.0)
    assert sym.mean_error == pytest.approx(0.0, abs=1e-12) and sym.duty == pytest.approx(1 / 3, rel=1e-12)
    no_d = th.asc_feedthrough_bias(_feedthrough_plant(0.0), 10.0, 0.0, 30.0, 12.0, 10.0)
    assert no_d.mean_error == pytest.approx(0.0, abs=1e-12) and no_d.duty == pytest.approx(1 / 3, rel=1e-12)
    _, mean_e, _, _ = _one_agent_asc(plant, 10.0, 1e-4)
    assert abs(mean_e) < 2e-3


def test_asc_feedthrough_bias_solves_the_sliding_conditions_and_grows_with_the_asymmetry():
    """Over d in {0.05, 0.2, 1}, u_r in {3, 10, 25} (U_p = 30) and k_upper_on in {10.5, 12, 30}
    (k_upper_off = 10): the duty lies in (0, 1), e_on < 0 < e_off, the phase's mean drift
    ``alpha k_on e_on + (1 - alpha) k_off e_off`` is 0 (to 1e-9 of its terms), the mean error
    is G(0) times the input missing from u_r, and it grows with k_upper_on and with d."""
    for u_r in (3.0, 10.0, 25.0):
        by_d = []
        for d in (0.05, 0.2, 1.0):
            plant = _feedthrough_plant(d)
            biases = []
            for kon in (10.5, 12.0, 30.0):
                p = th.asc_feedthrough_bias(plant, u_r, 0.0, 30.0, kon, 10.0)
                assert 0.0 < p.duty < 1.0 and p.error_on < 0.0 < p.error_off
                terms = (p.duty * kon * p.error_on, (1.0 - p.duty) * 10.0 * p.error_off)
                assert abs(sum(terms)) <= 1e-9 * max(abs(t) for t in terms)
                assert p.mean_error == pytest.approx(plant.dc_gain * (u_r - p.mean_input), rel=1e-9)
                biases.append(p.mean_error)
            assert 0.0 < biases[0] < biases[1] < biases[2]
            by_d.append(biases[1])
        assert by_d[0] < by_d[1] < by_d[2]


def test_asc_feedthrough_defect_is_the_sliding_supply():
    """The defect of (A.3) that does not shrink for d > 0 rises at the rate of the sliding
    motion's supply ``-(alpha v_on e_on + (1 - alpha) v_off e_off)`` (39.63 per s here; measured
    39.61 at dt = 1e-4): on the sliding surface V_c stays put while v e < 0 on both sides, so the
    block is not passive there, in continuous time as in the env."""
    plant = _feedthrough_plant(0.2)
    pred = th.asc_feedthrough_bias(plant, 10.0, 0.0, 30.0, 12.0, 10.0)
    a = pred.duty
    rate = -(a * (30.0 - 10.0) * pred.error_on + (1 - a) * (0.0 - 10.0) * pred.error_off)
    assert rate == pytest.approx(39.6298, abs=1e-3)
    dt = 1e-4
    _, _, traj, pol = _one_agent_asc(plant, 12.0, dt)
    D = th.theorem1_defect(traj, plant, pol).segments[0].D
    i0 = int(round(0.4 / dt))
    assert (D[-1] - D[i0]) / (traj.t.size - i0) / dt == pytest.approx(rate, rel=2e-3)


def test_asc_feedthrough_bias_of_the_paper_agents_does_not_shrink_with_dt():
    """The paper's 10 agents and gains (16) on Plant.paper() with d = 0.2, y_r = 10 G(0): mean e
    over [0.4, 0.5] s is 0.100 at dt = 1e-4 and 0.108 at 1e-5 (d = 0: 0.0018, 0.0002)."""
    plant = _feedthrough_plant(0.2)
    means = []
    for dt in (1e-4, 1e-5):
        env = bcast_env.parallel_env(plant=plant, reference=10.0 * plant.dc_gain, t_final=0.5, dt=dt)
        traj = bcast_env.rollout(env, ASC.paper())
        means.append(float(traj.e[int(round(0.4 / dt)) :].mean()))
    assert means[0] == pytest.approx(0.100, abs=0.005) and means[1] == pytest.approx(0.108, abs=0.005)


def test_asc_feedthrough_bias_checks_its_inputs():
    plant = _feedthrough_plant(0.2)
    with pytest.raises(ValueError, match=r"u_r - u_others = 40.0 must lie strictly inside \(u_min, u_max\)"):
        th.asc_feedthrough_bias(plant, 40.0, 0.0, 30.0, 12.0, 10.0)
    with pytest.raises(ValueError, match=r"k_upper_on must be a finite real > 0 \(eq. 9\), got -1.0"):
        th.asc_feedthrough_bias(plant, 10.0, 0.0, 30.0, -1.0, 10.0)
    with pytest.raises(ValueError, match="u_r must be a finite real number.*got nan"):
        th.asc_feedthrough_bias(plant, float("nan"), 0.0, 30.0, 12.0, 10.0)
    with pytest.raises(ValueError, match="u_min must be < u_max"):
        th.asc_feedthrough_bias(plant, 10.0, 30.0, 30.0, 12.0, 10.0)
    with pytest.raises(ValueError, match=r"plant.d must be >= 0, got -0.2: .* no sliding mode"):
        th.asc_feedthrough_bias(_feedthrough_plant(-0.2), 10.0, 0.0, 30.0, 12.0, 10.0)
    with pytest.raises(bcast_env.ParameterTypeError, match=r"plant must be a bcast_env.Plant \(.*got str"):
        th.asc_feedthrough_bias("plant", 10.0, 0.0, 30.0, 12.0, 10.0)
    with pytest.raises(bcast_env.ParameterTypeError, match="u_r must be a finite real"):
        th.asc_feedthrough_bias(plant, "10", 0.0, 30.0, 12.0, 10.0)
    unstable = Plant(np.array([[1.0]]), np.array([1.0]), np.array([1.0]), 0.5)
    with pytest.raises(ValueError, match="plant must be stable"):
        th.asc_feedthrough_bias(unstable, 0.1, 0.0, 30.0, 12.0, 10.0)


def test_theory_inputs_are_checked_at_the_boundary():
    """Misfit inputs are named: x_p0 of the wrong size, bounds of different shapes, a policy
    outside Theorem 2, and a Signal trajectory (outside Theorems 1-3)."""
    cfg = bcast_env.scenarios.paper_condition_1(dt=1e-3, t_final=0.02)
    traj = bcast_env.rollout(bcast_env.parallel_env(**cfg), ASC.paper())
    with pytest.raises(
        ValueError, match=r"x_p0 must be finite with 2 entries \(the plant's states\), got \[0.0\]"
    ):
        th.error_states(traj, cfg["plant"], x_p0=np.zeros(1))
    with pytest.raises(ValueError, match=r"shape \(m,\) each, got \(10,\) and \(3,\)"):
        th.reference_shares(4.0, np.zeros(10), np.full(3, 3.0))
    with pytest.raises(ValueError, match="u_r must be a finite real, got nan"):
        th.reference_shares(float("nan"), np.zeros(3), np.full(3, 3.0))
    with pytest.raises(TypeError, match="theorem2_cu takes an ASC or ASSC policy .* got Integral"):
        th.theorem2_cu(Integral.paper())
    with pytest.warns(bcast_env.AssumptionWarning):
        env = bcast_env.parallel_env(reference=bcast_env.Signal(lambda t: 10.0 + t), dt=1e-3, t_final=0.02)
    sig = bcast_env.rollout(env, ASC.paper())
    with pytest.raises(ValueError, match="A Signal reference is not generated by the plant"):
        th.error_states(sig, Plant.paper())


def test_a_defect_report_prints_its_numbers_not_its_sample_arrays():
    env = bcast_env.parallel_env(t_final=0.05)
    pol = ASC.paper()
    report = th.theorem1_defect(bcast_env.rollout(env, pol), env.plant, pol)
    (seg,) = report.segments
    assert seg.D.shape == seg.storage.shape == (501,)  # the arrays are there ...
    text = repr(report)
    assert "rise=" in text and "u_r=28.0" in text
    assert "D=" not in text and "storage=" not in text and len(text) < 400  # ... not in the repr


def test_random_cases_check_the_count_and_the_seed():
    """``random_cases(0, 10**30)`` ran without end, ``random_cases(0, -1)`` returned [] and a
    negative seed raised from numpy's bit generator; the count is an integer in [0,
    MAX_RANDOM_CASES] and the seed None or an integer >= 0, each named. Good arguments draw
    the same cases as before (the first two of the 14 above, for a numpy seed too)."""
    assert th.MAX_RANDOM_CASES == 10_000
    for bad in (-1, 10_001, 10**30):
        with pytest.raises(
            ValueError, match=rf"random_cases: n must be an integer >= 0 and <= 10,000, got {bad}$"
        ):
            th.random_cases(0, bad)
    for bad in (2.0, True, "2", None):
        with pytest.raises(bcast_env.ParameterTypeError, match="random_cases: n must be an integer >= 0"):
            th.random_cases(0, bad)
    with pytest.raises(ValueError, match=r"random_cases: seed must be None or an integer >= 0, got -1$"):
        th.random_cases(-1, 1)
    for bad in (1.5, "0", True):
        with pytest.raises(
            bcast_env.ParameterTypeError, match="random_cases: seed must be None or an integer"
        ):
            th.random_cases(bad, 1)
    assert th.random_cases(0, 0) == []
    first = th.random_cases(np.int64(2024), 2)
    for got, want in zip(first, CASES[:2], strict=True):
        assert got.u_r == want.u_r and got.n_agents == want.n_agents
        np.testing.assert_array_equal(got.plant.A, want.plant.A)
        np.testing.assert_array_equal(got.gains["k_lower"], want.gains["k_lower"])
    assert len(th.random_cases(None, 1)) == 1


def test_random_tendencies_and_plants_check_their_arguments():
    """``random_tendencies(rng, nan)`` raised inside numpy, ``gain_scale=nan`` gave NaN gains and
    ``gain_scale=-1`` negative ones; ``random_spr_plant`` took a float order into numpy and an
    int for ``rng`` raised AttributeError. Each is named now. Good arguments give the gains of
    the same draws: ``k_lower`` in [1, 10] x gain_scale, the upper gains within (9)."""
    rng = np.random.default_rng(7)
    with pytest.raises(bcast_env.ParameterTypeError, match="random_tendencies: n_agents must be an integer"):
        th.random_tendencies(rng, float("nan"))
    with pytest.raises(
        ValueError, match="random_tendencies: n_agents must be an integer >= 1 and <= 100,000,000"
    ):
        th.random_tendencies(rng, 0)
    for bad in (float("nan"), -1.0, 0.0, float("inf")):
        with pytest.raises(
            ValueError, match=r"random_tendencies: gain_scale must be a finite real > 0 \(1/s per unit of e\)"
        ):
            th.random_tendencies(rng, 3, bad)
    with pytest.raises(bcast_env.ParameterTypeError, match="random_tendencies: gain_scale must be"):
        th.random_tendencies(rng, 3, "1")
    with pytest.raises(
        ValueError, match="random_tendencies: gain_scale = 1e[+]308 makes gains beyond the float64"
    ):
        th.random_tendencies(rng, 3, 1e308)
    for fn in (lambda r: th.random_tendencies(r, 3), lambda r: th.random_spr_plant(r, 2)):
        with pytest.raises(
            bcast_env.ParameterTypeError, match=r"rng must be a numpy.random.Generator .*got int"
        ):
            fn(0)
    g = th.random_tendencies(np.random.default_rng(7), 50, 2.0)
    draws = np.random.default_rng(7)
    k = 2.0 * np.exp(draws.uniform(0.0, np.log(10.0), size=50))
    np.testing.assert_array_equal(g["k_lower"], k)
    np.testing.assert_array_equal(g["k_upper_on"], k * (1.0 + draws.uniform(0.0, 2.0, size=50)))
    assert np.all((g["k_lower"] >= 2.0) & (g["k_lower"] <= 20.0))
    assert np.all((g["k_upper_off"] >= g["k_lower"]) & (g["k_upper_off"] <= 2.0 * g["k_lower"]))
    for bad in (0, 4):
        with pytest.raises(ValueError, match="random_spr_plant: order must be an integer >= 1 and <= 3"):
            th.random_spr_plant(rng, bad)
    for bad in (2.0, True):
        with pytest.raises(bcast_env.ParameterTypeError, match="random_spr_plant: order must be an integer"):
            th.random_spr_plant(rng, bad)
    with pytest.raises(
        bcast_env.ParameterTypeError, match=r"random_spr_plant: feedthrough must be True or False"
    ):
        th.random_spr_plant(rng, 2, feedthrough="no")
    with pytest.raises(ValueError, match="random_spr_plant: max_tries must be an integer >= 1, got 0"):
        th.random_spr_plant(rng, 2, max_tries=0)


def test_cycle_error_caps_the_steps_of_a_cycle():
    """``cycle_error(1e-300, 1, 1, 0.06, 1e-4)`` raised numpy's "Maximum allowed dimension
    exceeded" and moderate arguments allocated gigabytes (an underflowing ``k_lower amplitude
    dt`` raised ZeroDivisionError). At most MAX_CYCLE_STEPS = 1e6 steps up are taken; more
    raise ``ValueError`` naming the arguments that make them."""
    assert th.MAX_CYCLE_STEPS == 1_000_000
    with pytest.raises(
        ValueError,
        match=r"cycle_error: swing / \(k_lower amplitude dt\) = 0.06 / \(1e-300 x 1 x 0.0001\) = "
        r"6e\+302 steps up, more than MAX_CYCLE_STEPS = 1,000,000",
    ):
        th.cycle_error(1e-300, 1.0, 1.0, 0.06, 1e-4)
    with pytest.raises(ValueError, match=r"\(1e-300 x 1e-300 x 0.0001\) = inf steps up"):
        th.cycle_error(1e-300, 1.0, 1e-300, 0.06, 1e-4)
    with pytest.raises(ValueError, match=r"= 1000001 steps up, more than MAX_CYCLE_STEPS"):
        th.cycle_error(1.0, 1e5, 1.0, 100.0001, 1e-4)
    at_limit = th.cycle_error(1.0, 1e5, 1.0, 100.0, 1e-4)  # 1e6 steps up, 10 down
    assert (int(np.sum(at_limit > 0)), int(np.sum(at_limit < 0))) == (1_000_000, 10)


def test_vu_variation_and_plant_storage_check_their_arrays():
    """``vu_variation(1.0)`` and ``plant_storage(plant, 1.0)`` raised numpy's diff and einsum
    errors; the arrays' shapes, types and finiteness are named now. Good ones give the same
    numbers: the positive part of dV_ui and the largest net rise, and ``x^T P x / 2``."""
    for bad, shape in ((1.0, r"\(\)"), (np.zeros(3), r"\(3,\)"), (np.zeros((2, 2, 2)), r"\(2, 2, 2\)")):
        with pytest.raises(
            ValueError, match=rf"vu_variation: vu must be V_ui samples of shape \(K, m\) .*got shape {shape}"
        ):
            th.vu_variation(bad)
    with pytest.raises(ValueError, match=r"vu_variation: vu must be finite, got \[nan\]"):
        th.vu_variation([[0.0, 0.0], [np.nan, 1.0]])
    with pytest.raises(bcast_env.ParameterTypeError, match="vu_variation: vu must hold real numbers"):
        th.vu_variation([["a"]])
    assert th.vu_variation([[0.0, 0.0], [1.0, -1.0], [0.5, 0.0]]) == (2.0, 0.5)
    plant = Plant.paper()
    for bad, shape in ((1.0, r"\(\)"), (np.zeros(3), r"\(3,\)"), (np.zeros((4, 1)), r"\(4, 1\)")):
        with pytest.raises(
            ValueError,
            match=rf"plant_storage: x must hold the plant's 2 states .*\(\.\.\., 2\), got shape {shape}",
        ):
            th.plant_storage(plant, bad)
    with pytest.raises(ValueError, match=r"plant_storage: x must be finite, got \[inf\]"):
        th.plant_storage(plant, [np.inf, 0.0])
    with pytest.raises(bcast_env.ParameterTypeError, match="plant_storage: x must hold real numbers"):
        th.plant_storage(plant, ["1", "0"])
    P = bcast_env.check_spr(plant).certificate.P
    x = np.array([[1.0, 2.0], [0.0, -3.0], [0.5, 0.5]])
    np.testing.assert_allclose(th.plant_storage(plant, x), 0.5 * np.sum(x @ P * x, axis=1), rtol=1e-14)
    assert th.plant_storage(plant, [1.0, 2.0]) == pytest.approx(0.5 * x[0] @ P @ x[0], rel=1e-14)


def test_open_loop_supply_checks_u_r_e_and_the_policy():
    """``u_r = nan`` gave a NaN supply and a string error crashed in numpy; a policy that is
    not one raised AttributeError; more than MAX_POLICY_FLOATS phases (K + 1) m are refused
    before they are allocated. A good
    ``u_r`` of any real type gives the float's supply."""
    pol = ASSC(k_lower=[1.0], k_upper_on=[3.0], phi_n=0.0, phi_p=0.06, u_min=0.0, u_max=3.0, phi0=0.01)
    with pytest.raises(
        ValueError, match=r"open_loop_supply: u_r must be a finite real number \(input units\), got nan"
    ):
        th.open_loop_supply(pol, np.ones(3), float("nan"), 1e-4)
    with pytest.raises(bcast_env.ParameterTypeError, match="open_loop_supply: u_r must be"):
        th.open_loop_supply(pol, np.ones(3), "2.4", 1e-4)
    with pytest.raises(ValueError, match=r"open_loop_supply: e must be finite, got e\[1\] = nan"):
        th.open_loop_supply(pol, [1.0, np.nan], 2.4, 1e-4)
    with pytest.raises(bcast_env.ParameterTypeError, match="open_loop_supply: e must hold real numbers"):
        th.open_loop_supply(pol, ["1"], 2.4, 1e-4)
    with pytest.raises(
        bcast_env.ParameterTypeError, match="open_loop_supply: policy must be a BroadcastPolicy, got str"
    ):
        th.open_loop_supply("ASSC", [1.0], 2.4, 1e-4)
    with pytest.raises(
        ValueError,
        match=r"open_loop_supply: 10000 errors for 10000 agents make \(K \+ 1\) m = 100,010,000 phases",
    ):
        th.open_loop_supply(ASC(1.0, n_agents=10_000), np.zeros(10_000), 1.0, 1e-4)
    cyc = th.cycle_error(1.0, 3.0, 1.0, 0.03, 1e-4)
    phi, supply = th.open_loop_supply(pol, cyc, 2.4, 1e-4)
    from fractions import Fraction

    phi32, supply32 = th.open_loop_supply(pol, cyc, Fraction(12, 5), 1e-4)
    np.testing.assert_array_equal(phi32, phi)
    np.testing.assert_array_equal(supply32, supply)
    assert supply[-1] == pytest.approx(-0.023, rel=0.01)  # one cycle's loss (the test above)


def test_storage_a40_takes_u_r_as_a_scalar_or_one_per_phase_row():
    """Broadcasting let ``u_r = [1, 2]`` with one row of phases give two storages and
    ``u_r = []`` give none; ``u_r`` must now have shape () or ``phi.shape[:-1]``."""
    integ = Integral.paper()
    k_s = float(np.sum(integ.gains))
    row = r"storage_a40: u_r must be a finite real or one per phase row, shape \(\) "
    row += r"\(phi of shape \(10,\)\); got shape"
    for bad, shape in (([1.0, 2.0], r"\(2,\)"), ([], r"\(0,\)"), ([10.0], r"\(1,\)")):
        with pytest.raises(ValueError, match=rf"{row} {shape}"):
            th.storage_a40(integ, np.zeros(10), bad)
    with pytest.raises(
        ValueError, match=r"one per phase row, shape \(3,\) \(phi of shape \(3, 10\)\); got shape \(1,\)"
    ):
        th.storage_a40(integ, np.zeros((3, 10)), [10.0])
    assert th.storage_a40(integ, np.zeros(10), np.array(10.0)) == pytest.approx(50.0 / k_s, rel=1e-14)
    assert th.storage_a40(integ, np.zeros((1, 10)), [10.0]).tolist() == [pytest.approx(50.0 / k_s, rel=1e-14)]
    np.testing.assert_allclose(
        th.storage_a40(integ, np.zeros((2, 3, 10)), np.full((2, 3), 2.0)), 2.0 / k_s, rtol=1e-14
    )


def test_the_other_theory_functions_name_bad_arguments():
    """The rest of the module's public functions, a quick pass for the same classes: a NaN
    ``rtol`` passed ``error_states``' check of the rebuilt outputs, a NaN ``u_r`` made a
    segment of every step and a 2-D one was read flattened, truthy strings were taken as
    booleans, strings crashed in numpy and phases of the wrong length broadcast there."""
    cfg = bcast_env.scenarios.paper_condition_1(dt=1e-3, t_final=0.02)
    pol = ASC.paper()
    traj = bcast_env.rollout(bcast_env.parallel_env(**cfg), pol)
    plant = cfg["plant"]
    assert th.reference_segments([1.0, 1.0, 2.0]) == [(0, 2), (2, 3)]
    with pytest.raises(ValueError, match=r"reference_segments: u_r must be finite, got u_r\[1\] = nan"):
        th.reference_segments([1.0, np.nan, np.nan])
    for bad, shape in ((np.ones((2, 2)), r"\(2, 2\)"), ([], r"\(0,\)")):
        with pytest.raises(
            ValueError, match=rf"reference_segments: u_r must be a 1-D series .*got shape {shape}"
        ):
            th.reference_segments(bad)
    with pytest.raises(bcast_env.ParameterTypeError, match="reference_shares: u_max must hold real numbers"):
        th.reference_shares(1.0, [0.0], ["3"])
    with pytest.raises(ValueError, match="error_states: rtol must be a finite real number > 0, got nan"):
        th.error_states(traj, plant, x_p0=np.ones(2), rtol=float("nan"))  # this x_p0 had passed
    with pytest.raises(ValueError, match="the rebuilt outputs differ from the trajectory's"):
        th.error_states(traj, plant, x_p0=np.ones(2))
    with pytest.raises(
        bcast_env.ParameterTypeError, match="error_states: reference_jumps must be True or False"
    ):
        th.error_states(traj, plant, reference_jumps="no")
    with pytest.raises(bcast_env.ParameterTypeError, match="x_p0 must hold real numbers"):
        th.error_states(traj, plant, x_p0=["0", "0"])
    st = th.error_states(traj, plant)
    ph = th.trajectory_phases(traj, pol)
    storage = lambda p, us, _: th.storage_a3(pol, p, us)  # noqa: E731
    with pytest.raises(
        bcast_env.ParameterTypeError, match="passivity_defect: subtract_supply must be True or False"
    ):
        th.passivity_defect(traj, plant, pol, storage, subtract_supply="no", states=st, phases=ph)
    with pytest.raises(bcast_env.ParameterTypeError, match="passivity_defect: add_plant_storage must be"):
        th.passivity_defect(traj, plant, pol, storage, add_plant_storage=1, states=st, phases=ph)
    with pytest.raises(bcast_env.ParameterTypeError, match="passivity_defect: storage must be callable"):
        th.passivity_defect(traj, plant, pol, "a3", states=st, phases=ph)
    with pytest.raises(
        bcast_env.ParameterTypeError, match="passivity_defect: states must be None or an ErrorStates"
    ):
        th.passivity_defect(traj, plant, pol, storage, states={}, phases=ph)
    short = th.ErrorStates(st.x_start[:5], st.x_end[:5], st.u[:5], st.e_int[:5])
    with pytest.raises(ValueError, match="passivity_defect: states has 5 steps but the trajectory 20"):
        th.passivity_defect(traj, plant, pol, storage, states=short, phases=ph)
    calls = (
        ("passivity_defect", lambda p: th.passivity_defect(traj, plant, pol, storage, states=st, phases=p)),
        ("theorem2_vu", lambda p: th.theorem2_vu(traj, pol, phases=p)),
        ("action_rounding", lambda p: th.action_rounding(traj, pol, p)),
        ("asc_crossing_allowance", lambda p: th.asc_crossing_allowance(traj, pol, p)),
    )
    for name, call in calls:
        with pytest.raises(
            ValueError, match=rf"{name}: phases must be \(T \+ 1, m\) = \(21, 10\) .*got shape \(20, 10\)"
        ):
            call(ph[:-1])
        with pytest.raises(ValueError, match=rf"{name}: phases must be finite, got \[nan\]"):
            call(np.where((np.arange(21)[:, None] == 3) & (np.arange(10) == 4), np.nan, ph))
    rep = th.passivity_defect(traj, plant, pol, storage, states=st, phases=ph.tolist())  # a list as the array
    assert rep.largest_rise == th.theorem1_defect(traj, plant, pol).largest_rise
