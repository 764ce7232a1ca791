"""The paper's controllers: presets, gain regions (9)/(16), switching functions, anti-windup."""

import numpy as np
import pytest
from pettingzoo.utils.wrappers import BaseParallelWrapper

import bcast_env
from bcast_env import paper as paper_constants
from bcast_env.paper import spread as paper_spread
from bcast_env.policies import ASC, ASSC, Integral, StochasticOnOff


def test_paper_presets_are_section_iv_values():
    i = np.arange(1, 11)
    k_lower = 5 * (2 - 0.2 * (i - 1))  # (16)
    asc = ASC.paper()
    np.testing.assert_allclose(asc.k_lower, k_lower, rtol=1e-15)
    np.testing.assert_allclose(asc.k_upper_on, k_lower * (1 + 0.2 * (i - 1)), rtol=1e-15)
    np.testing.assert_allclose(asc.k_upper_off, k_lower, rtol=1e-15)
    assert asc.u_max.tolist() == [3.0] * 10 and asc.u_min.tolist() == [0.0] * 10
    assert asc.phi0.tolist() == [0.0] * 10
    assssc = ASSC.paper()
    assert assssc.phi_n.tolist() == [0.0] * 10 and assssc.phi_p.tolist() == [0.06] * 10  # (17)
    np.testing.assert_allclose(Integral.paper().gains, k_lower, rtol=1e-15)  # Section IV.B
    np.testing.assert_allclose(paper_spread(10), i - 1, rtol=1e-15)


def test_paper_presets_spread_over_many_agents():
    asc = ASC.paper(n_agents=100)
    assert asc.k_lower[0] == pytest.approx(10.0) and asc.k_lower[-1] == pytest.approx(1.0)
    assert np.all(np.diff(asc.k_lower) < 0) and np.all(asc.k_lower > 0)
    assert ASC.paper(n_agents=1).k_lower.tolist() == [10.0]


@pytest.mark.parametrize("cls", [ASC, ASSC])
def test_paper_preset_with_own_k_lower_keeps_the_structure_of_16(cls):
    """An overridden ``k_lower`` carries (16)'s upper gains with it: ``k_upper_on = k_lower
    (1 + 0.2 s_i)``, ``k_upper_off = k_lower`` (the preset's upper gains of its own k_lower
    would break (9) or the structure); the default preset is the paper's, bit for bit."""
    s = paper_spread(10)
    pol = cls.paper(k_lower=0.5)
    np.testing.assert_array_equal(pol.k_lower, np.full(10, 0.5))
    np.testing.assert_allclose(pol.k_upper_on, 0.5 * (1.0 + 0.2 * s), rtol=1e-15)
    np.testing.assert_array_equal(pol.k_upper_off, np.full(10, 0.5))
    # k_lower = 1 everywhere: the preset's k_upper_off (0.9999999999999998 for agent 9) broke (9)
    np.testing.assert_array_equal(cls.paper(k_lower=1.0).k_upper_off, np.ones(10))
    given = cls.paper(k_lower=2.0, k_upper_on=7.0)  # upper gains given: kept as given
    assert given.k_upper_on.tolist() == [7.0] * 10 and given.k_upper_off.tolist() == [2.0] * 10
    per_copy = cls.paper(k_lower=np.full((3, 10), 2.0))  # (N, m) gains, as set_gains takes
    np.testing.assert_allclose(per_copy.k_upper_on, np.tile(2.0 * (1.0 + 0.2 * s), (3, 1)), rtol=1e-15)
    assert per_copy.k_upper_off.shape == (3, 10)
    default = cls.paper()
    np.testing.assert_array_equal(default.k_upper_on, paper_constants.k_upper_on(10))
    np.testing.assert_array_equal(default.k_upper_off, paper_constants.k_lower(10))


def test_eq_9_violation_names_the_agent_and_both_values():
    with pytest.raises(ValueError, match=r"agents \[1\] \(agent 1: k_upper_off = 1.5 < k_lower = 2.0\)"):
        ASC(k_lower=[1.0, 2.0], k_upper_off=[1.0, 1.5])


def test_asc_gain_regions_of_eq_9_and_16():
    asc = ASC.paper(n_agents=10)
    phi = np.array([[0.1, -0.1, 0.1, -0.1, 0.0, 0.0, 0.1, -0.1, 0.0, 0.0]])
    e = np.array([[-1.0, 1.0, 1.0, -1.0, 1.0, -1.0, 0.0, 0.0, 0.0, 0.0]])
    K = asc.gain(phi, e)[0]
    kl, kon = asc.k_lower, asc.k_upper_on
    assert K[0] == kon[0]  # phi > 0, e < 0: k_upper (16, second case)
    assert K[1] == kl[1]  # phi < 0, e > 0: k_upper = k_lower (16, first case)
    assert K[2] == kl[2] and K[3] == kl[3]  # phi e > 0: k_lower
    assert np.all(K[4:] == kl[4:])  # phi e = 0: k_lower (9)


def test_switching_functions():
    asc = ASC.paper(n_agents=4)
    phi = np.array([[-0.5, 0.0, 1e-9, 0.5]])
    np.testing.assert_array_equal(asc._output(phi), [[0.0, 0.0, 3.0, 3.0]])  # (8)
    assc = ASSC.paper(n_agents=5)
    phi = np.array([[-0.1, 0.0, 0.015, 0.06, 0.2]])
    np.testing.assert_allclose(assc._output(phi), [[0.0, 0.0, 0.75, 3.0, 3.0]], rtol=1e-12)  # (17)
    shifted = ASSC(k_lower=[1.0], u_min=-1.0, u_max=1.0, phi_n=-0.1, phi_p=0.1)
    np.testing.assert_allclose(shifted._output(np.array([[0.0]])), [[0.0]], atol=1e-15)


def test_phase_advances_with_the_latest_error_before_the_output():
    """phi_{k+1} = phi_k + dt K(phi_k, e_k) e_k, then u_k = sigma(phi_{k+1}) (base.act_array)."""
    pol = ASC.paper(n_agents=2, dt=1e-3)
    pol.reset()
    u0 = pol.act_array(np.array([2.0]))
    # phi(0) = 0, e = 2 > 0: the phase is already positive -> U_p at this very step
    np.testing.assert_allclose(pol.phi, [[1e-3 * 10 * 2.0, 1e-3 * 1.0 * 2.0]], rtol=1e-12)
    np.testing.assert_array_equal(u0, [[3.0, 3.0]])
    u1 = pol.act_array(np.array([-1.0]))
    # phi > 0, e < 0: k_upper_on = k_lower (1 + 0.2 * 9) = 1 * 2.8 for the second agent, whose
    # phase crosses zero in this step and whose input drops at once; the first stays positive
    np.testing.assert_allclose(pol.phi[0], [2e-2 - 1e-3 * 10.0, 2e-3 - 1e-3 * 2.8], rtol=1e-12)
    np.testing.assert_array_equal(u1, [[3.0, 0.0]])


@pytest.mark.parametrize("make", [ASC.paper, ASSC.paper, Integral.paper, StochasticOnOff.paper])
def test_the_action_at_step_k_depends_on_the_error_at_step_k(make):
    """Two copies share the history e_0..e_{k-1} and differ only in e_k: their u_k differ."""
    pol = make(n_agents=3, dt=1e-3)
    if isinstance(pol, StochasticOnOff):
        pol = StochasticOnOff(n_agents=3, gain_on=1e6, gain_off=1e6, dt=1e-3)
    pol.reset(n_envs=2, seed=0)
    for _ in range(5):
        pol.act_array(np.array([0.5, 0.5]))
    u = pol.act_array(np.array([40.0, -40.0]))
    # a large error of either sign moves every agent at this step (ASSC: 0.06-wide ramp)
    assert np.all(u[0] > u[1]), u


def test_integral_anti_windup_clamps_the_integrator():
    clamp = Integral(gains=[100.0], u_min=0.0, u_max=3.0, dt=1e-3)
    free = Integral(gains=[100.0], u_min=0.0, u_max=3.0, dt=1e-3, anti_windup=False)
    for pol in (clamp, free):
        pol.reset()
        for _ in range(1000):  # 1 s of e = 1: the integral reaches 100
            pol.act_array(np.array([1.0]))
    assert clamp.phi[0, 0] == 3.0 and free.phi[0, 0] == pytest.approx(100.0)
    # e turns negative: the clamped agent leaves saturation at once, the free one stays
    u_clamp = [clamp.act_array(np.array([-1.0]))[0, 0] for _ in range(3)]
    u_free = [free.act_array(np.array([-1.0]))[0, 0] for _ in range(3)]
    np.testing.assert_allclose(u_clamp, [2.9, 2.8, 2.7], rtol=1e-12)
    assert u_free == [3.0, 3.0, 3.0]


def test_clamped_integral_started_outside_its_bounds_applies_the_nearer_bound():
    """The default ``phi0 = 0`` under ``U_n = 1``: the first input is ``U_n`` and the phase is
    clamped into ``[U_n, U_p]`` after the first step (0 + 0.01 * 10 * 1 = 0.1 -> 1.0); the free
    integrator keeps its phase (0.1) with the same clipped input."""
    clamp = Integral(gains=[10.0], u_min=1.0, u_max=3.0, dt=0.01)
    free = Integral(gains=[10.0], u_min=1.0, u_max=3.0, dt=0.01, anti_windup=False)
    for pol in (clamp, free):
        pol.reset()
        assert pol.act_array(np.array([1.0]))[0, 0] == 1.0
    assert clamp.phi[0, 0] == 1.0
    assert free.phi[0, 0] == pytest.approx(0.1, rel=1e-15)


def test_array_and_dict_interfaces_agree_and_batching_is_independent():
    a, b = ASSC.paper(dt=1e-4), ASSC.paper(dt=1e-4)
    a.reset(n_envs=1)
    b.reset(n_envs=3)
    rng = np.random.default_rng(0)
    for _ in range(200):
        e = rng.normal(size=3) * 5
        ua = a.act({f"agent_{i}": np.array([e[1]], np.float32) for i in range(10)})
        ub = b.act_array(e.astype(np.float32))
        np.testing.assert_allclose([ua[f"agent_{i}"][0] for i in range(10)], ub[1], rtol=1e-6)
        assert ua["agent_0"].dtype == np.float32 and ua["agent_0"].shape == (1,)
    per_agent = ASC.paper(dt=1e-4)
    per_agent.reset(n_envs=2)
    per_agent.act_array(np.tile(np.linspace(-1, 1, 10), (2, 1)))  # (N, m): one e per agent
    assert np.all(np.sign(per_agent.phi[0]) == np.sign(np.linspace(-1, 1, 10)))


def test_rollout_records_phases_and_applied_inputs():
    env = bcast_env.parallel_env(**bcast_env.scenarios.paper_condition_2(t_final=0.3))
    traj = bcast_env.rollout(env, ASC.paper())
    assert traj.t.shape == (3000,) and traj.u.shape == (3000, 10) and traj.phi.shape == (3000, 10)
    np.testing.assert_allclose(traj.t, np.arange(3000) * 1e-4, atol=1e-12)
    np.testing.assert_allclose(traj.e, traj.y_ref - traj.y, atol=0)
    assert traj.phi[0].tolist() == [0.0] * 10
    # ASC inputs are the switching function (8) of the phase after the step's update, before
    # faults: u_k = sigma(phi_{k+1}), and phi[k] is the phase at t_k
    np.testing.assert_array_equal(traj.u_commanded[:-1], np.where(traj.phi[1:] > 0, 3.0, 0.0))
    assert np.all(traj.u[2000:, :5] == 0.0) and np.any(traj.u_commanded[2000:, :5] > 0)


def test_rollout_array_path_equals_dict_path():
    cfg = bcast_env.scenarios.paper_condition_2(t_final=0.25, obs_noise_std=0.2)
    fast = bcast_env.rollout(bcast_env.parallel_env(**cfg), ASSC.paper(), seed=7)
    wrapped = BaseParallelWrapper(bcast_env.parallel_env(**cfg))  # forces the dict path
    slow = bcast_env.rollout(wrapped, ASSC.paper(), seed=7)
    for name in ("y", "y_ref", "e", "u", "u_commanded", "phi", "u_r", "t"):
        np.testing.assert_array_equal(getattr(fast, name), getattr(slow, name), err_msg=name)
    assert fast.faults == slow.faults and fast.u_max.tolist() == [3.0] * 10


class _Repeat(BaseParallelWrapper):
    """Steps the env ``times`` times per step() with the same actions (SuperSuit's
    ``frame_skip_v0`` does so), and ``at_reset`` times after reset() (with inputs 1)."""

    def __init__(self, env, times=1, at_reset=0):
        super().__init__(env)
        self.times, self.at_reset = times, at_reset

    def reset(self, seed=None, options=None):
        out = self.env.reset(seed=seed, options=options)
        for _ in range(self.at_reset):
            out = self.env.step({a: np.ones(1, np.float32) for a in self.env.agents})[::4]
        return out

    def step(self, actions):
        for _ in range(self.times):
            out = self.env.step(actions)
        return out


@pytest.mark.parametrize(
    "times, at_reset, call",
    [(2, 0, r"step\(\) number 1 .* 2 steps, not 1"), (1, 3, r"reset\(\) .* 3 steps, not 0")],
)
def test_rollout_refuses_a_wrapper_that_does_not_step_the_env_once_per_step(times, at_reset, call):
    """One row of the trajectory per step of the env: a wrapper that steps it twice per call
    (as SuperSuit's frame_skip_v0 does) would otherwise run into the env's end halfway
    (RuntimeError 'step() called after the episode ended'), and one that steps at reset would
    shift every row unnoticed."""
    env = _Repeat(bcast_env.parallel_env(t_final=0.01), times, at_reset)
    with pytest.raises(ValueError, match="env: rollout records one row per step .*" + call):
        bcast_env.rollout(env, ASC.paper(), seed=0)
    ref = bcast_env.rollout(bcast_env.parallel_env(t_final=0.01), ASC.paper(), seed=0)
    ok = bcast_env.rollout(_Repeat(bcast_env.parallel_env(t_final=0.01)), ASC.paper(), seed=0)
    np.testing.assert_array_equal(ok.y, ref.y)  # stepping once per call: the same, bit for bit


def test_integral_variants_on_condition_1_match_fig_6_only_when_literal():
    """Section IV.B / Fig. 6: "the change patterns of the agents were the same even if the
    agents had different gains". Condition 1 at dt = 1e-4 s; measured (Integral docstring):
    pairwise correlation of the ten input trajectories mean 0.948 / min 0.863 for the literal
    variant (free integrator), 0.734 / 0.334 with the clamped integrator; the literal inputs are
    ordered by gain at every sample and are scaled copies sat(K_i int e) of one signal."""
    cfg = bcast_env.scenarios.paper_condition_1()
    free_pol = Integral.paper_free()
    assert not free_pol.anti_windup and Integral.paper().anti_windup
    np.testing.assert_array_equal(free_pol.gains, Integral.paper(anti_windup=False).gains)
    runs = {
        aw: bcast_env.rollout(bcast_env.parallel_env(**cfg), Integral.paper(anti_windup=aw))
        for aw in (True, False)
    }
    clamp, free = runs[True].u, runs[False].u
    np.testing.assert_array_equal(clamp[:2000], free[:2000])  # e > 0 until 0.2 s: no unwinding

    def corr(u):
        c = np.corrcoef(u.T)[~np.eye(10, dtype=bool)]
        return c.mean(), c.min()

    assert corr(free)[0] == pytest.approx(0.948, abs=0.02) and corr(free)[1] > 0.83
    assert corr(clamp)[0] == pytest.approx(0.734, abs=0.03) and corr(clamp)[1] < 0.45
    # literal: u_1 >= u_2 >= ... >= u_10 at every sample (1e-6: float32 actions)
    assert np.all(np.diff(free, axis=1) <= 1e-6)
    unsat = np.all((free > 1e-6) & (free < 3.0 - 1e-6), axis=1)
    scaled = free[unsat] / free_pol.gains
    assert unsat.sum() > 1000 and np.ptp(scaled, axis=1).max() < 1e-6 * scaled.max()
    # clamped: the ordering is lost in the second half; agent 1 ends lowest, agent 8 highest
    assert np.all(np.diff(clamp[:2000], axis=1) <= 1e-6)
    assert not np.any(np.all(np.diff(clamp[2500:], axis=1) <= 1e-6, axis=1))
    assert np.argmin(clamp[-1]) == 0 and np.argmax(clamp[-1]) == 7
    np.testing.assert_allclose(free[-1], 0.1826 * free_pol.gains, rtol=0.01)  # u_i(0.4) ~ K_i
    # the clamped agents 1-7 all leave U_p at the first step after 0.2 s; the free ones staggered
    for u, lo, hi in ((clamp, 0.2, 0.2001), (free, 0.21, 0.245)):
        leave = [0.2 + 1e-4 * (np.flatnonzero(u[2000:, i] >= 3.0).max(initial=-1) + 1) for i in range(7)]
        assert lo - 1e-9 <= min(leave) and max(leave) <= hi, leave


def test_assc_warns_when_sigma_of_zero_is_not_zero():
    """(10) asks sigma_c(0) = 0 with U_n <= 0 < U_p; the line (17) through (phi_n, U_n) and
    (phi_p, U_p) is accepted anywhere, with a SigmaOriginWarning when sigma(0) != 0."""
    import warnings

    from bcast_env.policies.switching import SigmaOriginWarning

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # silent: the paper's preset and every ramp through 0
        ASSC.paper()
        ASSC.paper(n_agents=1000, u_max=0.03)
        ASSC(k_lower=[1.0], u_min=-1.0, u_max=1.0, phi_n=-0.1, phi_p=0.1)
        through_origin = ASSC.paper(u_min=-1.0, phi_n=0.06 * -1.0 / 3.0)  # phi_n = phi_p U_n/U_p
        assert np.abs(through_origin._output(np.zeros((1, 10)))).max() < 1e-15
        # the gain learner builds ASSC from the env's bounds: silent for the paper's env
        from baselines.gains.controller import ScheduledGains
        from baselines.gains.structure import GainStructure

        env = bcast_env.parallel_env(**bcast_env.scenarios.paper_condition_1())
        ScheduledGains(GainStructure.paper(), "assc", env.u_min, env.u_max)
    cases = [  # (overrides, sigma(0) of the agents that warn)
        ({"u_min": -1.0}, -1.0),  # phi_n = 0: sigma(0) = U_n
        ({"u_min": 0.5}, 0.5),  # U_n > 0: no ramp through 0 exists
        ({"phi_n": -0.02}, 3.0 * 0.02 / 0.08),  # U_n = 0, phi_n < 0: the ramp starts below 0
    ]
    for overrides, sigma0 in cases:
        with pytest.warns(SigmaOriginWarning, match=r"sigma\(0\) != 0 for agents \[0, 1, 2, 3"):
            pol = ASSC.paper(**overrides)
        np.testing.assert_allclose(pol._output(np.zeros((1, 10))), sigma0, rtol=1e-12)
        assert issubclass(SigmaOriginWarning, UserWarning)
    # only the agents concerned are named; the warned policy still works (U_n at phi <= phi_n)
    with pytest.warns(SigmaOriginWarning, match=r"agents \[9\]: sigma\(0\) = \[-1\]"):
        pol = ASSC.paper(u_min=[0.0] * 9 + [-1.0], dt=1e-3)
    pol.reset()
    assert pol.act_array(np.array([-50.0]))[0].tolist() == [0.0] * 9 + [-1.0]


def test_per_copy_gains_through_set_gains():
    """(N, m) gains act per copy; (9) is checked for every copy and agent."""
    pol = ASC.paper(n_agents=2, dt=1e-3)
    pol.reset(n_envs=2)
    pol.set_gains([[1.0, 1.0], [10.0, 10.0]])
    pol.act_array(np.array([1.0, 1.0]))
    np.testing.assert_allclose(pol.phi, [[1e-3, 1e-3], [1e-2, 1e-2]], rtol=1e-12)
    with pytest.raises(ValueError, match=r"k_upper_on must be >= k_lower.*agents \[1\]"):
        pol.set_gains([[1.0, 2.0], [1.0, 2.0]], k_upper_on=[[1.0, 1.0], [1.0, 1.0]])
    with pytest.raises(ValueError, match="k_lower must be finite and > 0"):
        pol.set_gains([[1.0, -2.0], [1.0, 2.0]])


def test_asc_is_invariant_to_one_factor_on_all_its_gains():
    """ASC's output (8) and gain choice (9) read only the signs of phi_i and e, so halving every
    gain halves every phase (exactly: a power of 2) and leaves the trajectory bit for bit the
    same (docs/benchmark.md); reversing the gains' order reverses the roles."""
    env = bcast_env.parallel_env(**bcast_env.scenarios.paper_condition_2(t_final=0.3))
    ref = bcast_env.rollout(env, ASC.paper(), seed=0)
    half = ASC.paper()
    half.set_gains(half.k_lower / 2, half.k_upper_on / 2, half.k_upper_off / 2)
    got = bcast_env.rollout(env, half, seed=0)
    np.testing.assert_array_equal(got.y, ref.y)
    np.testing.assert_array_equal(got.u, ref.u)
    np.testing.assert_array_equal(got.phi, ref.phi / 2)
    rev = ASC.paper()
    rev.set_gains(rev.k_lower[::-1], rev.k_upper_on[::-1], rev.k_upper_off[::-1])
    flipped = bcast_env.rollout(bcast_env.parallel_env(reference=20.0, t_final=0.2), rev, seed=0)
    plain = bcast_env.rollout(bcast_env.parallel_env(reference=20.0, t_final=0.2), ASC.paper(), seed=0)
    for traj, want in ((plain, [0, 1, 2, 3, 4, 5]), (flipped, [4, 5, 6, 7, 8, 9])):
        on = np.flatnonzero(traj.u[-200:].min(axis=0) > 0)  # on over the last 20 ms
        assert on.tolist() == want


@pytest.mark.parametrize("scale", ["reversed", "tripled", "constant"])
def test_asc_preset_with_another_k_lower_keeps_the_papers_inputs(scale):
    """A factor per agent on all three gains scales that agent's phase only (from phi0 = 0),
    and ASC.paper(k_lower=...) keeps (16)'s ratios, so the paper's inputs come out for any
    k_lower (docs/controllers.md); ASSC's ramp of fixed width phi_p does depend on it."""
    env = bcast_env.parallel_env(t_final=0.3)  # Condition 1: both levels
    ref = bcast_env.rollout(env, ASC.paper(), seed=0)
    k = paper_constants.k_lower(10)
    k_lower = {"reversed": k[::-1], "tripled": 3.0 * k, "constant": np.full(10, 0.37)}[scale]
    got = bcast_env.rollout(env, ASC.paper(k_lower=k_lower), seed=0)
    assert (got.u != ref.u).sum() == 0  # the same input at every step of every agent
    np.testing.assert_allclose(got.y, ref.y, rtol=0, atol=1e-12)
    np.testing.assert_allclose(got.phi, ref.phi * (k_lower / k), rtol=1e-9, atol=1e-12)
    assc = bcast_env.rollout(env, ASSC.paper(k_lower=k_lower), seed=0)
    assert np.abs(assc.y - bcast_env.rollout(env, ASSC.paper(), seed=0).y).max() > 0.1


def test_stochastic_units_switch_on_and_off_at_the_rates_of_the_error():
    """Over one step an OFF unit turns ON with probability ``1 - exp(-gain_on max(e, 0) dt)``
    and an ON unit turns OFF with ``1 - exp(-gain_off max(-e, 0) dt)`` (StochasticOnOff's
    docstring). With 40,000 independent units the fraction that switched is binomial: its
    standard deviation is below 1.5e-3 here, and the tolerance is 5 of them (7.5e-3)."""
    m, dt, tol = 40_000, 1e-3, 7.5e-3
    paper_units = StochasticOnOff.paper(n_agents=m, dt=dt)  # gain_on = gain_off = 20 per unit e and s
    assert (paper_units.gain_on, paper_units.gain_off) == (20.0, 20.0)
    paper_units.reset(seed=0)
    u = paper_units.act_array(np.array([5.0]))[0]
    assert set(np.unique(u)) == {0.0, 3.0}  # U_n, U_p
    assert np.mean(u == 3.0) == pytest.approx(1.0 - np.exp(-20.0 * 5.0 * dt), abs=tol)  # 0.0952
    # turning off follows gain_off, not gain_on: all units ON first (p_on = 1 - exp(-100))
    units = StochasticOnOff(n_agents=m, gain_on=1e4, gain_off=30.0, dt=dt)
    units.reset(seed=1)
    assert np.all(units.act_array(np.array([10.0])) == 3.0)
    still_on = np.mean(units.act_array(np.array([-2.0])) == 3.0)
    assert still_on == pytest.approx(np.exp(-30.0 * 2.0 * dt), abs=tol)  # 0.9418
    assert units.on[0].mean() == still_on
