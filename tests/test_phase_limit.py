"""The optional phase limit of ASC and ASSC (``phi_limit``): checks, bits, tracking, long holds.

``phi_limit = None`` (default) is the paper's unbounded phase (8)/(10); a limit clamps every
agent's phase to ``[-phi_limit, phi_limit]`` after each update. ``paper_limited`` is the preset
with ``phi_limit = 0.2 k_lower``. Measured numbers quoted in the docstrings come from this
implementation (``python examples/phase_limit.py`` prints them, docs/phase_limit.md); each
assertion states its tolerance.
"""

from functools import cache

import numpy as np
import pytest

import bcast_env
from baselines import suite
from bcast_env import metrics
from bcast_env import theory as th
from bcast_env.plant import Plant
from bcast_env.policies import ASC, ASSC

CLASSES = {"ASC": ASC, "ASSC": ASSC}
PLANT = Plant.paper()


# ====================================================================== boundary
@pytest.mark.parametrize(
    "value",
    [
        True,
        np.bool_(True),
        "1.0",
        1 + 1j,
        [1.0] * 9 + [True],
        0,
        -1.0,
        np.inf,
        np.nan,
        [1.0, 2.0],
        [[1.0] * 10],
    ],
)
@pytest.mark.parametrize("cls", [ASC, ASSC])
def test_bad_phase_limits_are_rejected_with_the_argument_named(cls, value):
    with pytest.raises(ValueError, match="phi_limit must"):
        cls.paper(phi_limit=value)


@pytest.mark.parametrize("cls", [ASC, ASSC])
def test_good_phase_limits_are_stored_per_agent_and_read_only(cls):
    assert cls.paper().phi_limit is None  # the preset keeps the paper's unbounded phase
    p = cls.paper(phi_limit=np.float32(2.5))
    np.testing.assert_array_equal(p.phi_limit, np.full(10, 2.5))
    p = cls.paper(phi_limit=list(range(1, 11)))
    np.testing.assert_array_equal(p.phi_limit, np.arange(1.0, 11.0))
    with pytest.raises(ValueError):
        p.phi_limit[0] = 5.0  # read-only
    lim = cls.paper_limited()
    np.testing.assert_allclose(lim.phi_limit, 0.2 * lim.k_lower, rtol=0, atol=0)
    np.testing.assert_array_equal(lim.k_lower, cls.paper().k_lower)


def test_assc_limit_must_lie_beyond_its_ramp():
    """The ramp of the preset is [0, 0.06]: 0.06 and below are rejected, 0.07 accepted; with
    phi_n = -0.02 a limit of 0.02 is rejected for the lower side."""
    for v in (0.06, 0.05, [0.1] * 9 + [0.06]):
        with pytest.raises(ValueError, match=r"phi_limit must lie beyond the ramp \[phi_n, phi_p\]"):
            ASSC.paper(phi_limit=v)
    assert ASSC.paper(phi_limit=0.07).phi_limit[0] == 0.07
    with pytest.raises(ValueError, match="phi_n = -0.02"):
        ASSC.paper(u_min=-1.0, phi_n=-0.02, phi_p=0.06, phi_limit=0.02)
    ASSC.paper(u_min=-1.0, phi_n=-0.02, phi_p=0.06, phi_limit=0.061)


@pytest.mark.parametrize("cls", [ASC, ASSC])
def test_initial_phase_must_lie_within_the_limit(cls):
    with pytest.raises(ValueError, match=r"phi0 must lie in \[-phi_limit, phi_limit\]"):
        cls.paper(phi_limit=1.0, phi0=[0.0] * 9 + [-1.5])
    assert cls.paper(phi_limit=1.0, phi0=-1.0).phi0[0] == -1.0


@pytest.mark.parametrize("value", [True, 0.0, -0.1, np.inf, "0.2", None, [0.2, 0.3]])
def test_paper_limited_checks_its_error_limit(value):
    with pytest.raises(ValueError, match="error_limit must be a finite real > 0"):
        ASC.paper_limited(error_limit=value)


# ====================================================================== bits
@pytest.mark.parametrize("name", list(CLASSES))
def test_default_step_is_the_unclamped_euler_step_bit_for_bit(name):
    """``phi_limit=None``: ``advance`` is ``phi + dt K(phi, e) e`` (8)/(10) exactly; with a limit,
    steps that stay inside give the same bits and the others end exactly on ``+-phi_limit``."""
    rng = np.random.default_rng(0)
    phi = rng.normal(0.0, 1.0, size=(64, 10))
    e = rng.normal(0.0, 30.0, size=(64, 10))
    free = CLASSES[name].paper(dt=1e-3)
    ref = phi + free.dt * free.gain(phi, e) * e
    np.testing.assert_array_equal(free.advance(phi, e), ref)
    lim = np.linspace(0.5, 2.0, 10)
    clamped = CLASSES[name].paper(dt=1e-3, phi_limit=lim).advance(phi, e)
    inside = np.abs(ref) <= lim
    assert 0 < inside.sum() < inside.size  # both kinds of step occur
    np.testing.assert_array_equal(clamped[inside], ref[inside])
    np.testing.assert_array_equal(np.abs(clamped[~inside]), np.broadcast_to(lim, ref.shape)[~inside])
    np.testing.assert_array_equal(np.sign(clamped[~inside]), np.sign(ref[~inside]))


@pytest.mark.parametrize("name", list(CLASSES))
def test_a_limit_that_is_never_reached_changes_no_bit(name):
    """Condition 1 at dt = 1e-4 s: the default (None) and ``phi_limit = 1e300`` give identical
    outputs, inputs and phases."""
    cfg = bcast_env.scenarios.paper_condition_1()
    a = bcast_env.rollout(bcast_env.parallel_env(**cfg), CLASSES[name].paper())
    b = bcast_env.rollout(bcast_env.parallel_env(**cfg), CLASSES[name].paper(phi_limit=1e300))
    for field in ("y", "u", "phi"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))


# ====================================================================== the paper's settings
@cache
def paper_run(name: str, scenario: str, limited: bool):
    cls = CLASSES[name]
    pol = cls.paper_limited() if limited else cls.paper()
    cfg = bcast_env.scenarios.SCENARIOS[scenario]()
    return bcast_env.rollout(bcast_env.parallel_env(**cfg), pol), pol


def segment_roles(traj):
    return [metrics.roles(traj, s) for s in metrics.segments(traj)]


@pytest.mark.parametrize("name", list(CLASSES))
@pytest.mark.parametrize("scenario", ["paper_condition_1", "long_condition_1"])
def test_condition_1_tracks_as_well_with_the_limit(name, scenario):
    """Condition 1 (0.4 s and the 2 s version) with ``paper_limited``: the limit is reached in
    the first transient (largest ``|phi| / k_lower`` 0.220 for ASC, 0.228 for ASSC, above 0.2),
    the roles of every segment are the same (8 on / 2 modulating, then 1-3 on, 4 modulating),
    IAE within 2 % (measured -0.6 % ASC, -0.5 % ASSC on both). On the 2 s version the mean
    ``|e|`` over the last quarter is within 10 % for ASC (0.0116 vs 0.0121: chatter) and below
    1e-5 for ASSC (7.3e-7 vs 7.0e-7)."""
    free, pol_f = paper_run(name, scenario, False)
    lim, pol_l = paper_run(name, scenario, True)
    assert np.max(np.abs(free.phi) / pol_f.k_lower) > 0.2  # the limit binds
    assert np.all(np.abs(lim.phi) <= pol_l.phi_limit)
    assert segment_roles(lim) == segment_roles(free)
    assert metrics.iae(lim) == pytest.approx(metrics.iae(free), rel=0.02)
    if scenario == "long_condition_1":
        steady = metrics.segments(free)[-1].steady()
        e_f, e_l = np.abs(free.e[steady]).mean(), np.abs(lim.e[steady]).mean()
        if name == "ASC":
            assert e_l == pytest.approx(e_f, rel=0.10)
        else:
            assert max(e_f, e_l) < 1e-5


@pytest.mark.parametrize("name", list(CLASSES))
def test_condition_2_is_unchanged_by_the_limit(name):
    """Condition 2 (y_r = 10, agents 1-5 fail at 0.2 s): the phases stay below 0.2 k_lower
    (largest ``|phi| / k_lower`` 0.038 ASC, 0.078 ASSC, asserted < 0.1), so ``paper_limited``
    gives the same trajectory bit for bit, and the remaining agents take over as without."""
    free, pol = paper_run(name, "paper_condition_2", False)
    lim, _ = paper_run(name, "paper_condition_2", True)
    assert np.max(np.abs(free.phi) / pol.k_lower) < 0.1
    np.testing.assert_array_equal(lim.y, free.y)
    np.testing.assert_array_equal(lim.u, free.u)


# ====================================================================== long holds
def hold_scenario(t_hold: float, warmup=None) -> suite.BenchScenario:
    """Hold y_r = 28 for ``t_hold`` s at dt = 1e-3 s (or run ``warmup``), then y_r = 10 for
    1 s at dt = 1e-4 s from the held plant state and phases (the bench's ``long_hold``)."""
    return suite.BenchScenario(
        f"hold_{t_hold:g}",
        suite.long_hold_step,
        "",
        warmup=warmup or (lambda: suite.long_hold_warmup(t_hold, 1e-3)),
    )


@cache
def hold_run(policy: str, t_hold: float) -> dict:
    return suite.run_scenario(hold_scenario(t_hold), policy)


def step_metrics(rec: dict) -> tuple[float, float, dict]:
    seg = rec["metrics"]["segments"][-1]
    return rec["metrics"]["iae"], seg["settling_time_s"], seg["roles"]


def test_long_hold_winds_asc_up_and_the_limit_removes_the_slowdown():
    """y_r = 28 held 100 s at dt = 1e-3 s, then the step to 10 measured for 1 s at the paper's
    dt = 1e-4 s (the hold runs at 1e-3 s to keep this test short; ASC's phase drift is
    proportional to dt, so this winds up about as far as 1000 s at 1e-4 s; at 1e-3 s the roles
    after the step are not reproducible, hence the finer step). Measured:

    ========================  =========  ===========  ===============
    run                       IAE        settling s   largest phase
    ========================  =========  ===========  ===============
    ASC, 1 s hold             0.384      0.157        2.66
    ASC, 100 s hold           3.430      0.892        88.9
    limited, 1 s hold         0.377      0.158        2.0 (= limit)
    limited, 100 s hold       0.464      0.167        2.0 (= limit)
    ========================  =========  ===========  ===============

    Asserted: without the limit the long hold winds the phase past 80 and costs more than 5x
    the IAE and 4x the settling time of the short hold; with it every agent's phase stays
    within its limit (exactly at it for the agents that reach it), IAE within 30 % and
    settling within 15 % of the limited short hold, and the same roles (1-3 on, 4 modulating,
    5-10 off) in all four runs.
    """
    short, long_ = hold_run("asc", 1.0), hold_run("asc", 100.0)
    short_l, long_l = hold_run("asc_limited", 1.0), hold_run("asc_limited", 100.0)
    iae_s, set_s, roles_s = step_metrics(short)
    iae_w, set_w, roles_w = step_metrics(long_)
    iae_sl, set_sl, roles_sl = step_metrics(short_l)
    iae_l, set_l, roles_l = step_metrics(long_l)
    assert max(long_["warmup"]["max_abs_phi"]) > 80.0  # measured 88.9 (agent 1)
    assert iae_w > 5 * iae_s and set_w > 4 * set_s  # measured 8.9x and 5.7x
    limit = ASC.paper_limited().phi_limit
    for rec in (short_l, long_l):
        assert np.all(np.asarray(rec["warmup"]["max_abs_phi"]) <= limit)
    np.testing.assert_array_equal(long_l["warmup"]["max_abs_phi"], limit)  # all agents reach it
    assert iae_l <= 1.30 * iae_sl  # measured 1.23
    assert set_l <= 1.15 * set_sl  # measured 1.06
    assert iae_sl == pytest.approx(iae_s, rel=0.05)  # measured -1.9 %
    expected = {"on": [0, 1, 2], "modulating": [3], "off": [4, 5, 6, 7, 8, 9], "faulted": []}
    for roles in (roles_s, roles_w, roles_sl, roles_l):
        assert roles == expected


def test_assc_winds_up_while_the_reference_is_out_of_reach_and_the_limit_recovers():
    """ASSC settles on its ramp when y_r is reachable (no drift), but winds up like any
    integrator while ``e`` keeps its sign: y_r = 35 > m U_p = 30 (Assumption 3 violated) for 2 s
    at dt = 1e-4 s, then y_r = 10 for 1 s. Measured: phases up to 101.5 (agent 1) and IAE 6.39,
    settling 0.830 s without the limit; 0.526 and 0.166 s with ``paper_limited``, which then
    tracks (mean |e| over the last quarter 1.4e-6; agents 1-3 on, 4 and 5 on the ramp).
    Asserted: phase > 100 and IAE > 5 and settling > 0.5 s without; within the limit, IAE <
    0.6, settling < 0.2 s and mean |e| < 1e-5 with."""

    def saturate():
        return bcast_env.scenarios.assumption_3_violated(t_final=2.0)

    sc = hold_scenario(2.0, warmup=saturate)
    free = suite.run_scenario(sc, "assc")
    lim = suite.run_scenario(sc, "assc_limited")
    iae_f, set_f, _ = step_metrics(free)
    iae_l, set_l, roles = step_metrics(lim)
    assert max(free["warmup"]["max_abs_phi"]) > 100.0
    assert iae_f > 5.0 and set_f > 0.5
    assert np.all(np.asarray(lim["warmup"]["max_abs_phi"]) <= ASSC.paper_limited().phi_limit)
    assert iae_l < 0.6 and set_l < 0.2
    assert lim["metrics"]["segments"][-1]["mean_abs_error_steady"] < 1e-5
    assert roles["on"] == [0, 1, 2]


# ====================================================================== Theorem 1
@cache
def clamped_asc(dt: float):
    """ASC on Condition 1 with a tight limit, ``phi_limit = 0.05 k_lower``, so that many steps
    end on the limit (278 at dt = 1e-4 s, 2556 at 1e-5 s)."""
    pol = ASC.paper_limited(error_limit=0.05)
    traj = bcast_env.rollout(bcast_env.parallel_env(**bcast_env.scenarios.paper_condition_1(dt=dt)), pol)
    ph = th.trajectory_phases(traj, pol)
    st = th.error_states(traj, PLANT)
    return traj, pol, ph, st


def test_theorem1_storage_covers_the_clamped_phase():
    """(A.3) with ``L_i = k_lower_i`` on a clamped ASC (dt = 1e-4 s): ``V_c >= 0``; every step's
    phase term ``q_k`` (:func:`theory.step_terms`) stays within the zero-crossing and float32
    allowances (to 1e-12 of ``1 + max V``), as without a limit; every step that ends on the
    limit has ``q_k < 0`` (the clamp drops storage: largest -1.7e-7, sum -0.73); the total
    storage ``W = x'Px/2 + V_c`` rises by at most the defect. The defect's rise, 9.1245e-3
    (unclamped 4.819e-3), is asserted to 3 %."""
    traj, pol, ph, st = clamped_asc(1e-4)
    rep = th.theorem1_defect(traj, PLANT, pol, states=st, phases=ph)
    assert rep.storage_min >= 0.0
    q, _ = th.step_terms(rep, traj, st)
    allow = th.action_rounding(traj, pol, ph) + th.asc_crossing_allowance(traj, pol, ph)
    scale = 1.0 + max(float(np.max(np.abs(s.storage))) for s in rep.segments)
    assert np.max(q - allow) <= 1e-12 * scale
    on_limit = np.any(np.abs(ph[1:]) >= pol.phi_limit, axis=1)
    assert on_limit.sum() > 100  # measured 278
    assert np.max(q[on_limit]) < 0.0
    assert rep.largest_rise == pytest.approx(9.1245e-3, rel=0.03)
    w = th.theorem1_total_storage(traj, PLANT, pol, states=st, phases=ph)
    assert w.largest_rise <= rep.largest_rise + 1e-12


def test_theorem1_defect_of_the_clamped_phase_is_first_order_in_dt():
    """The same at dt = 1e-5 s: rise 9.1423e-4 (to 3 %), ratio to dt = 1e-4 s >= 5 (measured
    9.98): the clamp adds no defect that survives dt -> 0."""
    r = []
    for dt in (1e-4, 1e-5):
        traj, pol, ph, st = clamped_asc(dt)
        r.append(th.theorem1_defect(traj, PLANT, pol, states=st, phases=ph).largest_rise)
    assert r[1] == pytest.approx(9.1423e-4, rel=0.03)
    assert r[0] / r[1] >= 5.0


def test_cycle_gain_rejects_a_cycle_past_the_limit():
    pol = ASSC(k_lower=[1.0], k_upper_on=[3.0], phi_limit=0.1)
    assert th.cycle_gain(pol, 0, 2.4, 0.01, 0.04) == pytest.approx(
        th.cycle_gain(ASSC(k_lower=[1.0], k_upper_on=[3.0]), 0, 2.4, 0.01, 0.04), rel=0, abs=0
    )
    with pytest.raises(ValueError, match="reaches past its phase limit"):
        th.cycle_gain(pol, 0, 2.4, 0.01, 0.2)


# ====================================================================== bench
def test_bench_runs_the_limited_variants_and_the_long_hold_where_they_belong():
    assert suite.runs_on("long_hold", "asc_limited") and suite.runs_on("paper_condition_2", "assc_limited")
    assert not suite.runs_on("noisy_broadcast", "asc_limited")
    assert not suite.runs_on("long_hold", "integral") and not suite.runs_on("long_hold", "model:x")
    assert suite.runs_on("long_hold", "asc") and suite.runs_on("noisy_broadcast", "asc")
    from baselines import bench

    tasks = bench.suite_tasks(list(suite.SCENARIOS), list(suite.POLICIES))
    pairs = [args[:2] for fn, args in tasks]
    assert pairs[:4] == [("long_hold", p) for p in ("asc", "assc", "asc_limited", "assc_limited")]
    assert sorted(s for s, p in pairs if p == "asc_limited") == sorted(suite.LIMITED_SCENARIOS)
    assert len(pairs) == len(set(pairs)) == 15 * 5 + 4 + 2 * 2


def test_a_warm_up_with_a_policy_without_phases_says_what_carries_over():
    """The stochastic policy has no phases (its state is which units are on): after a warm-up
    only the plant state carries over, and the record's warnings say so; a phase policy
    carries its phases (phi0 = the warm-up's last phases) and gets no such warning."""
    sc = hold_scenario(0.2)
    rec = suite.run_scenario(sc, "stochastic")
    (note,) = (w for w in rec["warnings"] if "has no phases" in w)
    assert "'stochastic'" in note and "only the plant state x0 carries over" in note
    assert rec["warmup"]["phi_end"] is None and rec["warmup"]["max_abs_phi"] is None
    asc = suite.run_scenario(sc, "asc")
    assert not any("has no phases" in w for w in asc["warnings"])
    assert len(asc["warmup"]["phi_end"]) == 10
    # the warm-ups track the held y_r = 28 (measured y_end 27.00 and 27.61 at dt = 1e-3 s)
    for r in (rec, asc):
        assert abs(r["warmup"]["y_end"] - 28.0) < 1.5
