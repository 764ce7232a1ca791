"""The policies' boundary: per-copy gains against the batch size, the public ``advance`` /
``output`` and ``rollout_batch``'s seeds get clear errors, never a wrong shape or a numpy crash."""

import warnings
from fractions import Fraction

import numpy as np
import pytest

import bcast_env
from bcast_env import paper
from bcast_env.policies import ASC, ASSC, BroadcastPolicy, Integral, StochasticOnOff
from bcast_env.validation import ParameterTypeError

CLASSES = [ASC, ASSC]


def _env(t_final: float = 0.01):
    return bcast_env.parallel_env(**bcast_env.scenarios.paper_condition_1(t_final=t_final))


# ====================================================================== per-copy gains
@pytest.mark.parametrize("cls", CLASSES)
def test_reset_refuses_per_copy_gains_for_another_number_of_copies(cls):
    pol = cls.paper(k_lower=np.ones((3, 10)))
    msg = r"k_lower has per-copy gains for 3 copies \(shape \(3, 10\)\) but n_envs = 1"
    with pytest.raises(ValueError, match=msg):
        pol.reset(n_envs=1, dt=1e-4)
    assert pol.phi is None and pol.dt is None  # nothing changed
    pol.reset(n_envs=3, dt=1e-4)
    assert pol.act_array([1.0, 1.0, 1.0]).shape == (3, 10)


@pytest.mark.parametrize(
    "make, name",
    [(lambda g: ASC(g), "k_lower"), (lambda g: ASSC(g), "k_lower"), (lambda g: Integral(g), "gains")],
)
@pytest.mark.parametrize("gains", [[], [[]], np.zeros((3, 0))])
def test_no_gains_name_the_gains_not_n_agents(make, name, gains):
    if name == "gains" and np.ndim(gains) == 2:
        gains = np.zeros(0)  # Integral has no per-copy gains
    with pytest.raises(ValueError, match=rf"^{name} must give one gain per agent \(at least one\), got"):
        make(gains)


def test_set_gains_after_reset_refuses_another_number_of_copies():
    pol = ASC.paper(n_agents=2, dt=1e-3)
    pol.reset(n_envs=3)
    with pytest.raises(ValueError, match=r"k_lower has per-copy gains for 2 copies .* reset with n_envs = 3"):
        pol.set_gains(np.ones((2, 2)))
    np.testing.assert_array_equal(pol.k_lower, paper.k_lower(2))  # the old gains kept
    with pytest.raises(ValueError, match=r"k_upper_on has per-copy gains for 4 copies"):
        pol.set_gains(np.ones((1, 2)), k_upper_on=np.full((4, 2), 2.0))
    pol.set_gains(np.ones((3, 2)))  # one row per copy: accepted


def test_per_copy_gains_must_agree_in_the_number_of_copies():
    with pytest.raises(ValueError, match=r"same number of copies N.*k_lower \(3, 2\), k_upper_on \(2, 2\)"):
        ASC(np.ones((3, 2)), k_upper_on=np.ones((2, 2)))


def test_one_row_of_gains_acts_on_every_copy_as_per_agent_gains():
    """Gains of shape (1, m) broadcast over the copies: the phases of (m,) gains, bit for bit."""
    e = np.array([1.0, -0.5, 2.0])
    row = ASC.paper(k_lower=paper.k_lower(10)[None, :], dt=1e-3)
    flat = ASC.paper(dt=1e-3)
    for pol in (row, flat):
        pol.reset(n_envs=3)
        pol.act_array(e)
    assert row.phi.shape == (3, 10)
    np.testing.assert_array_equal(row.phi, flat.phi)


def test_rollout_batch_refuses_gains_for_another_number_of_copies():
    with pytest.raises(ValueError, match=r"k_lower has per-copy gains for 3 copies .* but n_envs = 2"):
        bcast_env.rollout_batch(_env(), ASC.paper(k_lower=np.ones((3, 10))), [0, 1])


def test_rollout_batch_with_one_row_of_gains_per_seed_reproduces_rollout():
    env = _env()
    per_copy = np.stack([paper.k_lower(10), 0.5 * paper.k_lower(10)])
    batch = bcast_env.rollout_batch(env, ASC.paper(k_lower=per_copy), [0, 1])
    for i in range(2):
        single = bcast_env.rollout(env, ASC.paper(k_lower=per_copy[i]), seed=i)
        np.testing.assert_array_equal(batch[i].phi, single.phi)
    assert not np.array_equal(batch[0].phi, batch[1].phi)


@pytest.mark.parametrize("cls", CLASSES)
def test_the_number_of_agents_of_2d_gains_is_their_last_axis(cls):
    pol = cls(np.ones((3, 4)))
    assert pol.n_agents == 4 and pol.k_lower.shape == (3, 4)
    assert cls(np.ones(12)).n_agents == 12


@pytest.mark.parametrize("cls", CLASSES)
def test_paper_refuses_per_copy_gains_for_another_number_of_agents(cls):
    msg = r"k_lower must be .*\(N, 10\) for n_agents = 10, got shape \(3, 4\)"
    with pytest.raises(ValueError, match=msg):
        cls.paper(k_lower=np.ones((3, 4)))
    assert cls.paper(n_agents=4, k_lower=np.ones((3, 4))).k_upper_on.shape == (3, 4)


def test_set_gains_names_the_allowed_shapes_for_2d_gains():
    msg = r"k_upper_off must be a scalar, one per agent \(2,\) or .*got shape \(3, 4\)"
    with pytest.raises(ValueError, match=msg):
        ASC(np.ones(2)).set_gains(1.0, k_upper_off=np.ones((3, 4)))


@pytest.mark.parametrize("cls", CLASSES)
def test_paper_limited_needs_per_agent_k_lower(cls):
    with pytest.raises(ValueError, match=r"paper_limited needs per-agent k_lower \(10,\).*shape \(3, 10\)"):
        cls.paper_limited(k_lower=np.ones((3, 10)))
    given = cls.paper_limited(k_lower=np.ones((3, 10)), phi_limit=1.0)  # own limit: no k_lower needed
    assert given.phi_limit.tolist() == [1.0] * 10


# ====================================================================== advance / output
def test_advance_takes_e_per_copy_as_act_array_does():
    """``e`` (N,) is one error per copy, broadcast over the agents (not along the agent axis)."""
    pol = ASC.paper(n_agents=3, dt=1e-2)
    e = np.array([1.0, -1.0, 0.0])
    nxt = pol.advance(np.zeros((3, 3)), e)
    want = 1e-2 * pol.k_lower[None, :] * e[:, None]  # phi = 0: K = k_lower (9)
    np.testing.assert_array_equal(nxt, want)
    np.testing.assert_array_equal(pol.advance(np.zeros((3, 3)), e[:, None]), want)
    pol.reset(n_envs=3)
    np.testing.assert_array_equal(pol.act_array(e), pol.output(want))
    np.testing.assert_array_equal(pol.phi, want)


@pytest.mark.parametrize("cls", [ASC, ASSC, Integral])
def test_advance_refuses_bad_e(cls):
    pol = cls.paper(n_agents=3, dt=1e-2)
    with pytest.raises(ValueError, match=r"e must be finite, got e\[1, 0\] = nan \(of shape \(3, 1\)\)"):
        pol.advance(np.zeros((3, 3)), np.array([1.0, np.nan, 0.0]))
    big = np.zeros(100_000)
    big[[7, 99_999]] = np.inf
    pol.reset(n_envs=100_000)
    with pytest.raises(ValueError, match=r"got e\[7, 0\] = inf, e\[99999, 0\] = inf \(of shape") as info:
        pol.act_array(big)
    assert len(str(info.value)) < 200  # the first non-finite entries, not the whole batch
    with pytest.raises(ValueError, match=r"e must have shape \(3,\) or \(3, 3\), got \(3, 2\)"):
        pol.advance(np.zeros((3, 3)), np.zeros((3, 2)))
    with pytest.raises(ParameterTypeError, match="e must hold real numbers"):
        pol.advance(np.zeros((3, 3)), ["a", "b", "c"])


@pytest.mark.parametrize("cls", [ASC, ASSC, Integral])
def test_advance_and_output_refuse_bad_phi(cls):
    pol = cls.paper(dt=1e-2)
    for call in (pol.output, lambda p: pol.advance(p, np.zeros(len(p)))):
        with pytest.raises(ValueError, match=r"phi must have shape \(N, 10\) .*got shape \(2, 5\)"):
            call(np.zeros((2, 5)))
        with pytest.raises(ValueError, match=r"phi must have shape \(N, 10\) .*got shape \(10,\)"):
            call(np.zeros(10))
        with pytest.raises(ValueError, match=r"phi must be finite, got \[inf\]"):
            call(np.where(np.arange(10) == 3, np.inf, 0.0)[None, :])


def test_advance_needs_dt():
    with pytest.raises(RuntimeError, match="ASC: dt is not set; pass dt to the constructor or to reset"):
        ASC.paper(n_agents=3).advance(np.zeros((3, 3)), np.array([1.0, -1.0, 0.0]))


def test_advance_refuses_phases_for_another_number_of_copies_than_the_gains():
    pol = ASC.paper(k_lower=np.ones((3, 10)), dt=1e-3)
    with pytest.raises(ValueError, match=r"k_lower has per-copy gains for 3 copies .* but phi has 2 rows"):
        pol.advance(np.zeros((2, 10)), np.zeros(2))
    assert pol.advance(np.zeros((3, 10)), np.ones(3)).shape == (3, 10)


def test_output_of_a_list_equals_that_of_the_array():
    pol = ASSC.paper()
    phi = [[0.03] * 10]
    np.testing.assert_allclose(pol.output(phi), np.full((1, 10), 1.5), rtol=1e-15)  # (17): mid-ramp


def test_stochastic_advance_needs_reset():
    pol = StochasticOnOff.paper(dt=1e-3)
    with pytest.raises(RuntimeError, match=r"call reset\(\) before advance\(\)"):
        pol.advance(np.zeros((1, 10)), np.ones(1))
    pol.reset(seed=0)
    assert set(np.unique(pol.advance(np.zeros((1, 10)), np.full(1, 1e4)))) == {1.0}  # p_on ~ 1


# ====================================================================== seeds
@pytest.mark.parametrize(("seeds", "where"), [([-1], r"seeds\[0\] = -1"), ([0, 3, -5], r"seeds\[2\] = -5")])
def test_rollout_batch_refuses_negative_seeds_naming_the_entry(seeds, where):
    with pytest.raises(ValueError, match=r"seeds must be integers >= 0 .*" + where):
        bcast_env.rollout_batch(_env(), ASC.paper(), seeds)
    with pytest.raises(ValueError, match="seed must be None or an integer >= 0, got -1"):
        bcast_env.rollout(_env(), ASC.paper(), seed=-1)


def test_integral_refuses_two_dimensional_gains():
    """Integral has per-agent gains only: a (3, 4) array is refused by its shape, not read as
    12 agents."""
    with pytest.raises(
        ValueError, match=r"gains must be a scalar or one per agent, shape \(m,\), got shape \(3, 4\)"
    ):
        Integral(np.ones((3, 4)))
    assert Integral(np.ones(4)).n_agents == 4


# ====================================================================== a policy of one's own
def test_a_subclass_that_skips_the_base_init_is_told_so():
    """An __init__ without super().__init__ failed with a bare AttributeError ('_phi',
    'n_agents') at the first reset or step."""

    class NoBase(bcast_env.policies.BroadcastPolicy):
        def __init__(self):
            self.k = 1.0

        def _advance(self, phi, e):
            return phi + self.k * e

        def _output(self, phi):
            return np.clip(phi, 0.0, 3.0)

    told = r"NoBase has no (n_agents|_phi): its __init__ must call super\(\).__init__\(n_agents, dt\)"
    p = NoBase()
    with pytest.raises(AttributeError, match=told):
        p.reset(1, dt=1e-4)
    with pytest.raises(AttributeError, match=told):
        p.act_array(np.zeros(1))
    with pytest.raises(ParameterTypeError, match="policy: " + told):
        bcast_env.rollout(bcast_env.parallel_env(t_final=1e-3), p)
    with pytest.raises(AttributeError, match="^'NoBase' object has no attribute 'other'$"):
        p.other  # noqa: B018 -- any other name: Python's own message
    assert not hasattr(ASC.paper(), "other") and ASC.paper().n_agents == 10


class _OwnPolicy(bcast_env.policies.BroadcastPolicy):
    """A subclass as a user writes one: an integrator with its own initial phases."""

    def __init__(self, phi0):
        super().__init__(10)
        self.phi0 = phi0

    def initial_phi(self):
        return self.phi0

    def _advance(self, phi, e):
        return phi + self.dt * e

    def _output(self, phi):
        return np.clip(phi, 0.0, 3.0)


@pytest.mark.parametrize(
    ("phi0", "text"),
    [
        (0.0, r"_OwnPolicy.initial_phi\(\) must return one phase per agent, shape \(10,\), got shape \(\)"),
        (np.zeros(3), r"shape \(10,\), got shape \(3,\)"),
        (np.full(10, np.nan), r"_OwnPolicy.initial_phi\(\) must be finite, got \[nan"),
    ],
)
def test_a_subclass_initial_phi_of_the_wrong_shape_is_refused_at_reset(phi0, text):
    """Before: a scalar gave phases (N, 1) and then "e must have shape (1,) or (1, 1), got
    (1, 10)" at the first act; length 3 a numpy broadcast error inside rollout; NaN an error
    about the actions only later."""
    pol = _OwnPolicy(phi0)
    with pytest.raises(ValueError, match=text):
        pol.reset(dt=1e-4)
    with pytest.raises(ValueError, match=text):
        bcast_env.rollout(_env(0.001), pol)


def test_a_subclass_with_per_agent_initial_phases_runs():
    """phi0 = 1 for every agent: the first input is 1 + dt e(0) = 1 + 1e-4 x 28 (to float32)."""
    traj = bcast_env.rollout(_env(0.001), _OwnPolicy(np.ones(10)))
    np.testing.assert_allclose(traj.u[0], 1.0028, rtol=0, atol=1e-6)
    np.testing.assert_array_equal(traj.phi[0], 1.0)


# ---------------------------------------------------------------- policy authors (audit)
def test_a_copied_or_unpickled_policy_keeps_read_only_gains_and_builds_its_own_tables():
    """A copy's gains were writable, and writing into them changed nothing (the copied tables
    still matched by identity): now they are read-only as the original's, and a copy steps
    as the original, bit for bit."""
    import copy
    import pickle

    for policy in (ASC.paper(dt=1e-4), ASSC.paper(dt=1e-4)):
        policy.reset(n_envs=3)
        policy.act_array(np.array([1.0, -2.0, 0.5]))
        for twin in (
            copy.deepcopy(policy),
            pickle.loads(pickle.dumps(policy)),
            pickle.loads(pickle.dumps(policy, protocol=5)),  # arrays on the pickle's bytes
        ):
            assert twin._tables == {}  # built anew from the copy's own arrays
            assert not twin.k_lower.flags.writeable and not twin.u_max.flags.writeable
            with pytest.raises(ValueError, match="read-only"):
                twin.k_lower[:] = 100.0
            e = np.array([0.3, -0.1, 2.0])
            np.testing.assert_array_equal(twin.act_array(e), copy.deepcopy(policy).act_array(e))
            assert twin._tables  # kept for the next steps (read-only arrays, bytes buffers)


def test_parameters_that_can_change_in_place_are_read_every_step():
    """A list, a writable array and a read-only view of a writable array assigned by hand are
    read at each step (a list was kept in the tables, and edits to it were ignored)."""
    for n in (1, 4):
        p = ASC.paper(dt=1e-4)
        p.reset(n_envs=n)
        p._phi = np.ones((n, 10))  # every agent on
        p.u_max = [3.0] * 10
        assert p.act_array(np.ones(n))[0, 0] == 3.0
        p.u_max[0] = 1.0
        assert p.act_array(np.ones(n))[0, 0] == 1.0
        base = np.full(10, 3.0)
        p.u_max = np.broadcast_to(base, (10,))  # read-only, but its base is not
        assert p.act_array(np.ones(n))[0, 0] == 3.0
        base[0] = 2.0
        assert p.act_array(np.ones(n))[0, 0] == 2.0


def test_a_gain_override_that_makes_the_phase_not_finite_is_refused_at_the_step():
    class NanGain(ASC):
        def gain(self, phi, e):
            return np.full(phi.shape, np.nan)

    g = NanGain.paper(dt=1e-4)
    g.reset()
    with pytest.raises(ValueError, match=r"NanGain.gain gives a phase that is not finite: copy 0, agent 0"):
        g.act_array(1.0)

    class Doubled(ASC):
        def gain(self, phi, e):
            return 2.0 * super().gain(phi, e)

    class InfGain(ASC):  # inf phases clipped to the limit are finite: allowed, as before
        def gain(self, phi, e):
            return np.full(phi.shape, np.inf)

    limited = InfGain.paper_limited(dt=1e-4)
    limited.reset()
    limited.act_array(1.0)
    np.testing.assert_array_equal(limited.phi[0], limited.phi_limit)

    d, a = Doubled.paper(dt=1e-4), ASC.paper(dt=1e-4)
    d.reset()
    a.reset()
    d.act_array(0.5)
    a.act_array(0.5)
    np.testing.assert_allclose(d.phi, 2.0 * a.phi, rtol=1e-15)  # phi_1 = dt 2K e from 0


def test_a_gain_override_of_the_wrong_shape_or_type_is_refused_naming_the_hook():
    """A gain of 11 values for 10 agents crashed inside numpy ("operands could not be broadcast
    together"), a string raised numpy's TypeError, and a complex gain made the phases complex
    (only a ComplexWarning from the rollout); each now raises ``ValueError`` naming the hook.
    Gains of every shape that broadcasts to the phases act as before: ``(m,)``, ``(N, 1)``, a
    scalar or a list give ``phi_1 = dt K e`` (here 1e-4 x 2 x 0.5 = 1e-4)."""

    def override(value):
        class Own(ASC):
            def gain(self, phi, e):
                return value(phi) if callable(value) else value

        p = Own.paper(dt=1e-4)
        p.reset(n_envs=2)
        return p

    for good in (2.0, [2.0] * 10, np.full(10, 2.0), np.full((2, 1), 2.0), np.full((2, 10), 2.0), np.int64(2)):
        p = override(good)
        p.act_array(np.full(2, 0.5))
        np.testing.assert_allclose(p.phi, 1e-4, rtol=1e-15)
    for bad, shape in (
        (np.ones(11), r"\(11,\)"),
        (np.ones((3, 10)), r"\(3, 10\)"),
        (np.ones((2, 10, 1)), r"\(2, 10, 1\)"),
    ):
        with pytest.raises(
            ValueError,
            match=r"Own.gain must return gains that broadcast to the phases' shape \(2, 10\).*got shape "
            + shape,
        ):
            override(bad).act_array(np.full(2, 0.5))
    for bad in ("a", np.ones(10, dtype=complex), [1j] * 10, None):
        with pytest.raises(ParameterTypeError, match=r"Own.gain \(K_i of eq. 9\) must"):
            override(bad).act_array(np.full(2, 0.5))
    with pytest.raises(ValueError, match="Own.gain must return gains that broadcast"):
        override(np.ones(11)).advance(np.zeros((1, 10)), np.ones(1))


@pytest.mark.parametrize("value", [2**70, Fraction(1, 2), np.array(0.2), np.float32(0.5)])
def test_phi_limit_and_error_limit_take_the_real_numbers_every_parameter_takes(value):
    p = ASC.paper(phi_limit=value)
    np.testing.assert_allclose(p.phi_limit, float(value), rtol=1e-15)
    if value != 2**70:
        q = ASC.paper_limited(error_limit=value)
        np.testing.assert_allclose(q.phi_limit, float(value) * q.k_lower, rtol=1e-15)


@pytest.mark.parametrize("value", ["a", True, 1j, "0.2", None])
def test_phi_limit_and_error_limit_of_another_type_are_parameter_type_errors(value):
    if value is not None:
        with pytest.raises(ParameterTypeError, match="phi_limit"):
            ASC.paper(phi_limit=value)
    with pytest.raises(ParameterTypeError, match="error_limit"):
        ASC.paper_limited(error_limit=value)


def test_an_error_limit_whose_phase_limit_overflows_names_error_limit():
    with pytest.raises(ValueError, match=r"error_limit = 1e\+308 times k_lower overflows"):
        ASC.paper_limited(error_limit=1e308)
    with pytest.raises(ValueError, match="phi_limit must be None or a finite real > 0.*agents"):
        ASC.paper(phi_limit=[1.0] * 9 + [-1.0])


def test_gains_of_zero_copies_are_refused_when_set():
    with pytest.raises(ValueError, match=r"k_lower must have at least one row \(copy\), got shape \(0, 4\)"):
        ASC(np.ones((0, 4)), n_agents=4)
    p = ASC.paper(n_agents=4)
    with pytest.raises(ValueError, match="at least one row"):
        p.set_gains(np.ones((0, 4)))


def test_an_assc_subclass_may_set_its_own_attributes_after_super_init():
    class Scaled(ASSC):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            self.scale = 0.5

        def _output(self, phi):
            return self.scale * super()._output(phi)

    s = Scaled.paper(dt=1e-4)
    s.reset()
    s._phi = np.full((1, 10), 1.0)  # beyond the ramp: U_p
    np.testing.assert_array_equal(s.act_array(0.0), np.full((1, 10), 1.5))


def test_rollout_names_policy_bounds_of_another_shape():
    p = ASC.paper()
    p.u_max = np.full((2, 10), 3.0)
    with pytest.raises(
        ValueError, match=r"the policy's u_min and u_max must be .* got shapes \(10,\) and \(2, 10\)"
    ):
        bcast_env.rollout(bcast_env.parallel_env(t_final=0.001), p)


def test_the_own_policy_example_of_the_controllers_page_runs_and_its_gain_changes_the_run(capsys):
    """docs/controllers.md "Writing your own": both subclasses run through ``rollout``;
    halving the gains while |e| > 5 changes the output at 0.05 s (24.09 against ASC's)."""
    import pathlib
    import re

    page = pathlib.Path(__file__).resolve().parents[1] / "docs" / "controllers.md"
    blocks = re.findall(r"```python\n(.*?)```", page.read_text(), flags=re.S)
    (block,) = [b for b in blocks if "class Cautious(ASC)" in b]
    namespace: dict = {}
    exec(compile(block, "controllers.md", "exec"), namespace)
    bang, cautious = map(float, capsys.readouterr().out.split())
    assert bang == pytest.approx(27.868840044792726, rel=1e-9)
    assert cautious == pytest.approx(24.08944646191628, rel=1e-9)
    asc = bcast_env.rollout(bcast_env.parallel_env(t_final=0.05), ASC.paper()).y[-1]
    assert abs(asc - cautious) > 0.1


def test_dt_and_phi_limit_assigned_by_hand_are_checked():
    """A negative ``dt`` integrated the phases backwards and a negative or NaN ``phi_limit``
    pinned them, silently."""
    p = ASC.paper(dt=1e-4)
    for bad in (-1e-4, 0.0, float("nan")):
        with pytest.raises(ValueError, match="dt must be a finite positive number of seconds"):
            p.dt = bad
    with pytest.raises(ParameterTypeError, match="dt"):
        p.dt = "1e-4"
    assert p.dt == 1e-4
    for bad in (-1.0, float("nan")):
        with pytest.raises(ValueError, match="phi_limit"):
            p.phi_limit = bad
    p.phi_limit = 0.5
    np.testing.assert_array_equal(p.phi_limit, np.full(10, 0.5))
    p.phi_limit = None
    assert p.phi_limit is None


def test_phi_limit_assigned_by_hand_gets_the_constructors_checks():
    """The setter checked only ``> 0``: an ASSC limit inside the ramp (0.01 < phi_p = 0.06)
    capped every agent at 0.5 of U_p = 3 on Condition 1 (y reached 5 against y_r = 28) and a
    limit below ``|phi0|`` was taken, both refused by the constructor."""
    p = ASSC.paper()
    for bad in (0.01, 0.06):
        with pytest.raises(ValueError, match="phi_limit must lie beyond the ramp"):
            p.phi_limit = bad
    assert p.phi_limit is None
    p.phi_limit = 0.07
    np.testing.assert_array_equal(p.phi_limit, np.full(10, 0.07))
    q = ASSC.paper(phi_n=-0.02, u_min=-1.0)
    with pytest.raises(ValueError, match="beyond the ramp"):
        q.phi_limit = 0.02  # -phi_limit >= phi_n
    a = ASC.paper(phi0=0.5)
    with pytest.raises(ValueError, match="phi0 must lie in"):
        a.phi_limit = 0.1
    assert a.phi_limit is None
    a.phi_limit = 0.5
    np.testing.assert_array_equal(a.phi_limit, np.full(10, 0.5))


def test_paper_limited_names_error_limit_when_the_derived_limit_is_refused():
    """With k_lower scaled down (as docs/controllers.md advises for other units) the limit
    0.2 k_lower falls inside ASSC's ramp; the error named only phi_limit, which the caller
    never gave."""
    k_lower = 0.1 * (2.0 - 0.2 * np.arange(10))
    with pytest.raises(
        ValueError,
        match=r"^error_limit = 0.2 \(phi_limit = error_limit \* k_lower\): phi_limit must lie beyond",
    ):
        ASSC.paper_limited(k_lower=k_lower)
    ASSC.paper_limited(k_lower=k_lower, error_limit=5.0)  # limits 1.0 .. 0.1: beyond 0.06
    with pytest.raises(ValueError, match=r"^phi_limit must lie beyond the ramp"):
        ASSC.paper_limited(phi_limit=0.01)  # given: named as given


def test_a_subclass_with_its_own_dt_or_phi_limit_attribute_copies_as_it_is():
    import copy

    from bcast_env.policies import BroadcastPolicy

    class Clamped(BroadcastPolicy):
        def __init__(self, n, dt=None):
            super().__init__(n, dt)
            self.phi_limit = 1.0  # its own attribute, not ASC's checked property

        def _advance(self, phi, e):
            return np.clip(phi + self.dt * e, -self.phi_limit, self.phi_limit)

        def _output(self, phi):
            return phi

    p = Clamped(3, 1e-4)
    q = copy.deepcopy(p)
    assert q.phi_limit == 1.0 and q.dt == 1e-4
    q.reset()
    np.testing.assert_allclose(q.act_array(2.0), np.full((1, 3), 2e-4), rtol=1e-15)


# ====================================================================== a policy's own _advance
class _Phases(BroadcastPolicy):
    """A policy of one's own whose ``_advance`` returns ``make(phi, e)``."""

    def __init__(self, make, n_agents=10):
        super().__init__(n_agents)
        self.make = make

    def _advance(self, phi, e):
        return self.make(phi, e)

    def _output(self, phi):
        return np.where(phi > 0, 3.0, 0.0)


@pytest.mark.parametrize(
    "make, text",
    [
        (
            lambda phi, e: phi[:, :3] + e[:, :1],
            r"_Phases._advance must return the phases in their shape \(1, 10\).*got shape \(1, 3\)",
        ),
        (lambda phi, e: (phi + e)[0], r"_Phases._advance must return .*\(1, 10\).*got shape \(10,\)"),
        (
            lambda phi, e: phi + np.nan * e,
            r"_Phases._advance returned a phase that is not finite: copy 0, agent 0 has phi = nan",
        ),
        (
            lambda phi, e: phi + np.where(np.arange(10) == 7, np.inf, 0.0),
            r"copy 0, agent 7 has phi = inf \(from phi = 0.0\)",
        ),
    ],
)
def test_an_own_advance_of_the_wrong_shape_or_not_finite_is_named_at_the_step(make, text):
    # before: the wrong shapes crashed inside numpy (could not broadcast ...) or output
    # (10,) inputs; the NaN phases ran silently with every agent off
    with pytest.raises(ValueError, match=text):
        bcast_env.rollout(_env(), _Phases(make))
    pol = _Phases(make)
    pol.reset(dt=1e-4)
    with pytest.raises(ValueError, match=text):
        pol.act_array([1.0])
    with pytest.raises(ValueError, match=text):
        pol.advance(np.zeros((1, 10)), [1.0])


def test_an_own_advance_returning_a_list_runs_as_the_array():
    as_list = _Phases(lambda phi, e: (phi + e).tolist())
    as_array = _Phases(lambda phi, e: phi + e)
    a, b = (bcast_env.rollout(_env(), p) for p in (as_list, as_array))
    np.testing.assert_array_equal(a.y, b.y)
    np.testing.assert_array_equal(a.phi, b.phi)
    assert abs(a.phi[-1, 0] - b.phi[-1, 0]) == 0.0 and np.isfinite(a.phi).all()


def test_the_package_policies_skip_the_per_step_check_and_subclasses_that_keep_their_advance_do_too():
    class Output(ASC):  # _advance is ASC's: not checked again
        def _output(self, phi):
            return super()._output(phi)

    assert not ASC._check_advanced and not Integral._check_advanced and not Output._check_advanced
    assert _Phases._check_advanced


def test_a_gain_override_at_or_below_zero_warns_once_and_is_integrated_as_given():
    """Eq. (9) needs K_i > 0; a subclass returning K <= 0 gets one GainSignWarning naming the
    first copy and agent and the count, and its phase still moves by dt K e (here -1e-4 x 2 x
    0.5 = -1e-4 for agent 3); a positive override does not warn."""
    from bcast_env.policies import GainSignWarning

    class Reversed(ASC):
        def gain(self, phi, e):
            k = super().gain(phi, e).copy()
            k[:, 3] = -2.0
            k[1, 5] = 0.0
            return k

    p = Reversed.paper(dt=1e-4)
    p.reset(n_envs=2)
    first = r"Reversed.gain returned K = -2.0 <= 0 for copy 0, agent 3 \(3 of 20 gains"
    with pytest.warns(GainSignWarning, match=first):
        p.act_array(np.full(2, 0.5))
    np.testing.assert_allclose(p.phi[:, 3], -1e-4, rtol=1e-15)
    assert p.phi[1, 5] == 0.0
    with warnings.catch_warnings():
        warnings.simplefilter("error", GainSignWarning)
        p.act_array(np.full(2, 0.5))  # once per policy

        class Doubled(ASC):
            def gain(self, phi, e):
                return 2.0 * super().gain(phi, e)

        d = Doubled.paper(dt=1e-4)
        d.reset()
        d.act_array(0.5)
