"""The cost model and the unit-commitment oracle against brute-force enumeration."""

import itertools

import numpy as np
import pytest

import bcast_env
from bcast_env import Fault
from bcast_env.costs import CostModel, oracle_split, running_cost
from bcast_env.policies import ASC


def brute_force(u_r, u_min, u_max, fixed, per_unit):
    """Enumerate every set of active agents; fill each set greedily by per-unit cost (the
    exact LP for a fixed set: inactive agents sit at U_n)."""
    m = len(fixed)
    best = np.inf
    for active in itertools.product([0, 1], repeat=m):
        act = np.array(active, bool)
        u = u_min.copy()
        need = u_r - u.sum()
        if need < -1e-12 or need > (u_max - u_min)[act].sum() + 1e-12:
            continue
        for i in sorted(np.flatnonzero(act), key=lambda i: per_unit[i]):
            take = min(need, u_max[i] - u_min[i])
            u[i] += take
            need -= take
        cost = fixed[act].sum() + per_unit @ u
        best = min(best, cost)
    return best


@pytest.mark.parametrize("seed", range(12))
def test_oracle_matches_brute_force(seed):
    rng = np.random.default_rng(seed)
    m = int(rng.integers(2, 7))
    u_min = np.zeros(m)
    u_max = rng.uniform(0.5, 3.0, m)
    fixed = rng.uniform(0.0, 2.0, m)
    per_unit = rng.uniform(0.5, 2.0, m)
    u_r = float(rng.uniform(0.1, 0.95) * u_max.sum())
    got = oracle_split(u_r, u_min, u_max, CostModel(fixed, per_unit))
    assert got.feasible and got.optimal
    assert got.cost == pytest.approx(brute_force(u_r, u_min, u_max, fixed, per_unit), rel=1e-9)
    assert got.u.sum() == pytest.approx(u_r, rel=1e-9)
    assert np.all(got.u >= -1e-9) and np.all(got.u <= u_max + 1e-9)


def test_oracle_with_nonzero_lower_bounds_matches_brute_force():
    u_min = np.array([0.5, 0.2, 0.0, 1.0])
    u_max = np.array([2.0, 3.0, 1.0, 2.5])
    fixed = np.array([1.0, 0.3, 2.0, 0.1])
    per_unit = np.array([1.0, 1.5, 0.2, 1.1])
    model = CostModel(fixed, per_unit)
    for u_r in (1.7, 3.0, 5.5, 8.0):
        got = oracle_split(u_r, u_min, u_max, model)
        assert got.cost == pytest.approx(brute_force(u_r, u_min, u_max, fixed, per_unit), rel=1e-9)


def test_paper_tendencies_oracle_is_the_papers_division_of_roles():
    model = CostModel.paper_tendencies(10)
    np.testing.assert_allclose(model.fixed[[0, -1]], [1.0, 2.0])
    np.testing.assert_allclose(model.per_unit[[0, -1]], [1.0, 1.9])
    got = oracle_split(10.0, 0.0, 3.0, model)
    # agents 1-3 at U_p and agent 4 at 1: 3 + 3 + 3 + 1 = 10
    np.testing.assert_allclose(got.u, [3, 3, 3, 1, 0, 0, 0, 0, 0, 0], atol=1e-9)
    fixed = 1 + np.arange(4) / 9
    assert got.cost == pytest.approx(fixed.sum() + 3 * 1.0 + 3 * 1.1 + 3 * 1.2 + 1 * 1.3)


def test_oracle_respects_faults():
    model = CostModel.paper_tendencies(4)
    faults = [Fault(0, 0.1, "zero"), Fault(1, 0.1, "stuck", 3.0), Fault(2, 0.1, "scale", 0.5)]
    got = oracle_split(5.0, 0.0, 3.0, model, faults, t=0.2)
    # agent 1 produces 0 (free), agent 2 pays for a stuck 3, agent 3 reaches only 1.5
    assert got.u[0] == 0.0 and got.u[1] == pytest.approx(3.0) and got.u[2] <= 1.5 + 1e-9
    assert got.u.sum() == pytest.approx(5.0)
    brute = brute_force(2.0, np.zeros(2), np.array([1.5, 3.0]), model.fixed[2:], model.per_unit[2:])
    assert got.cost == pytest.approx(model.fixed[1] + 3.0 * model.per_unit[1] + brute, rel=1e-9)
    before = oracle_split(5.0, 0.0, 3.0, model, faults, t=0.05)  # faults not yet active
    assert before.cost < got.cost
    assert not oracle_split(9.5, 0.0, 3.0, model, faults, t=0.2).feasible


def test_time_sharing_oracle_is_the_lp_relaxation():
    # with time sharing each agent costs fixed/U_p + per_unit per unit of input on average:
    # 1 + 1/3, 1.1 + 1.111/3, ... -> agents fill in that order; 10 = 3 + 3 + 3 + 1/3 of agent 4
    model = CostModel.paper_tendencies(10)
    shared = oracle_split(10.0, 0.0, 3.0, model, time_sharing=True)
    static = oracle_split(10.0, 0.0, 3.0, model)
    eff = model.fixed / 3.0 + model.per_unit
    assert shared.cost == pytest.approx(3 * eff[:3].sum() + 1.0 * eff[3], rel=1e-9)
    assert shared.cost < static.cost
    np.testing.assert_allclose(shared.u, [3.0, 3.0, 3.0, 1.0] + [0.0] * 6, atol=1e-9)
    # agent 4 is on a third of the time (duty 1/3): active, as every agent with a nonzero duty
    assert shared.active.tolist() == [True] * 4 + [False] * 6


def test_asc_reaches_the_time_sharing_optimum_in_steady_state():
    env = bcast_env.parallel_env(**bcast_env.scenarios.long_condition_1())
    traj = bcast_env.rollout(env, ASC.paper())
    model = CostModel.paper_tendencies(10)
    tail = slice(15000, 20000)
    cost = running_cost(traj, model, tail)
    shared = oracle_split(10.0, 0.0, 3.0, model, time_sharing=True)
    assert cost == pytest.approx(shared.cost, rel=0.01)  # measured within 0.1 %


def test_cost_model_validation():
    with pytest.raises(ValueError, match="fixed must be >= 0"):
        CostModel([-1.0, 1.0], [1.0, 1.0])
    with pytest.raises(ValueError, match=r"the same agents: got shapes \(2,\) and \(3,\)"):
        CostModel([1.0, 1.0], [1.0, 1.0, 1.0])
    with pytest.raises(ValueError, match=r"per_unit must be a scalar or have shape \(2,\)"):
        CostModel([1.0, 1.0], [1.0, 1.0, 1.0], n_agents=2)
    with pytest.raises(ValueError, match=r"fixed must be a scalar or have shape \(4,\)"):
        CostModel([[1.0, 1.0], [1.0, 1.0]], 1.0)  # a (2, 2) table is not one per agent
    env = bcast_env.parallel_env(t_final=0.01)
    traj = bcast_env.rollout(env, ASC.paper())
    with pytest.raises(ValueError, match="cost model has 3 agents but the trajectory has 10"):
        running_cost(traj, CostModel.paper_tendencies(3))
    # m from whichever is given per agent (a scalar fixed cost is every agent's)
    model = CostModel(1.0, [1.0, 2.0, 3.0])
    assert model.n_agents == 3 and model.fixed.tolist() == [1.0] * 3
    with pytest.raises(
        ValueError, match=r"per_unit must be a scalar or one value per agent \(at least one\)"
    ):
        CostModel(1.0, [])


@pytest.mark.parametrize(
    "args, kwargs, error, match",
    [
        ((5.0, [0.0, 0.0], 3.0), {}, ValueError, r"u_min must be a scalar or have shape \(10,\)"),
        (
            (5.0, [2.0] + [0.0] * 9, [1.0] + [3.0] * 9),
            {},
            ValueError,
            r"u_min must be <= u_max.*agents \[0\]",
        ),
        ((float("nan"), 0.0, 3.0), {}, ValueError, "u_r must be a finite real number"),
        (("5", 0.0, 3.0), {}, TypeError, "u_r must be a finite real number"),
        ((5.0, 0.0, 3.0), {"t": float("nan")}, ValueError, "t must be a real time"),
        ((5.0, 0.0, 3.0), {"faults": [Fault(12, 0.0, "zero")]}, ValueError, "agent"),
    ],
)
def test_oracle_checks_its_arguments_as_the_env_does(args, kwargs, error, match):
    """A bad bound, demand, time or fault raises naming it (a NaN demand or U_n > U_p had
    given feasible=False, a bound of the wrong length a numpy broadcast error, an agent
    beyond m an IndexError)."""
    with pytest.raises(error, match=match):
        oracle_split(*args, CostModel.paper_tendencies(10), **kwargs)
    with pytest.raises(TypeError, match="model must be a CostModel, got dict"):
        oracle_split(5.0, 0.0, 3.0, {"fixed": 1.0})


def _near_equal_costs(m: int = 100):
    """100 agents whose costs differ by at most 20 %: HiGHS needs a few nodes to close it."""
    rng = np.random.default_rng(0)
    u_max = rng.uniform(0.9, 1.1, m)
    model = CostModel(rng.uniform(0.9, 1.1, m), rng.uniform(0.9, 1.1, m))
    return 0.537 * u_max.sum(), u_max, model


def test_node_limit_stops_the_search_with_a_proven_bound_and_the_same_answer_every_time():
    u_r, u_max, model = _near_equal_costs()
    full = oracle_split(u_r, 0.0, u_max, model, node_limit=None)
    assert full.optimal
    cut = [oracle_split(u_r, 0.0, u_max, model, node_limit=1) for _ in range(2)]
    assert not cut[0].optimal and cut[0].feasible
    # a feasible split no cheaper than the optimum, a bound no dearer (to HiGHS's 1e-9 gap)
    assert cut[0].cost >= full.cost * (1 - 1e-9)
    assert cut[0].lower_bound <= full.cost * (1 + 1e-9)
    assert cut[0].lower_bound < cut[0].cost
    assert cut[0].u.sum() == pytest.approx(u_r, rel=1e-9)
    # a node limit, unlike a time limit, gives the same numbers on every call
    assert (cut[1].cost, cut[1].lower_bound) == (cut[0].cost, cut[0].lower_bound)
    np.testing.assert_array_equal(cut[1].u, cut[0].u)
    # the default limit of 100 nodes closes this one
    assert oracle_split(u_r, 0.0, u_max, model).cost == pytest.approx(full.cost, rel=1e-9)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"node_limit": 0}, "node_limit must be an integer >= 1"),
        ({"node_limit": 2.0}, "node_limit must be an integer >= 1"),
        ({"node_limit": True}, "node_limit must be an integer >= 1"),
        ({"time_limit": 0.0}, "time_limit must be a finite positive number of seconds"),
        ({"time_limit": float("nan")}, "time_limit must be a finite positive number of seconds"),
        ({"time_limit": "2"}, "time_limit must be a finite positive number of seconds"),
        ({"time_limit": -np.inf}, "time_limit must be a finite positive number of seconds"),
        ({"node_limit": 2**31}, "node_limit must be an integer >= 1 and <= 2,147,483,647"),
    ],
)
def test_oracle_limits_are_checked(kwargs, match):
    with pytest.raises((ValueError, TypeError), match=match):
        oracle_split(1.0, 0.0, 3.0, CostModel.paper_tendencies(2), **kwargs)


@pytest.mark.parametrize("value", ["no", "False", 0, 1, None, np.array([True])])
def test_time_sharing_must_be_a_bool(value):
    """``time_sharing="no"`` is truthy and ran the LP relaxation; a non-bool is refused now,
    and ``numpy.bool_`` is taken as the bool it is: for u_r = 5 the MILP puts agents 1 and 2
    on (3 + 2 units: 1 + 10/9 fixed plus 3 + 2.2 per unit = 7.3111 cost/s), the relaxation
    is cheaper (6.9407, the cost the string "no" had given)."""
    model = CostModel.paper_tendencies(10)
    with pytest.raises(bcast_env.ParameterTypeError, match=r"time_sharing must be True or False \(bool\)"):
        oracle_split(5.0, 0.0, 3.0, model, time_sharing=value)
    exact = oracle_split(5.0, 0.0, 3.0, model, time_sharing=np.False_)
    shared = oracle_split(5.0, 0.0, 3.0, model, time_sharing=np.True_)
    assert exact.cost == oracle_split(5.0, 0.0, 3.0, model).cost == pytest.approx(1 + 10 / 9 + 5.2, rel=1e-9)
    assert exact.active.tolist() == [True, True] + [False] * 8
    assert shared.cost == pytest.approx(6.9407407407, rel=1e-9)


def test_an_infinite_time_limit_is_no_limit():
    """``time_limit=inf`` (HiGHS's own default) means no limit, as None does, as a float, a
    numpy scalar or a 0-d array."""
    u_r, u_max, model = _near_equal_costs()
    b = oracle_split(u_r, 0.0, u_max, model)
    for inf in (np.inf, np.float32(np.inf), np.array(np.inf)):
        a = oracle_split(u_r, 0.0, u_max, model, time_limit=inf)
        assert (a.cost, a.optimal, a.lower_bound) == (b.cost, b.optimal, b.lower_bound)


def test_a_limit_before_the_first_split_is_not_reported_as_infeasible(monkeypatch):
    """HiGHS stopped by a limit before any split was found (status 1, no x): the split is
    unknown (cost and u nan, not optimal), ``feasible`` says whether u_r is within the summed
    range (then a split exists) and the solver's bound is kept when it reports one; an
    infeasible problem (status 2) says feasible False; another failure raises. It said
    feasible False for every status."""
    import scipy.optimize

    u_r, u_max, model = _near_equal_costs(10)
    cases = (
        (1, u_r, 3.0, True),  # inside the range: a split exists, the bound kept
        (1, u_r, None, True),  # HiGHS gives no bound before a time limit's first split
        (1, 1.01 * u_max.sum(), 3.0, False),  # beyond sum U_p: none exists
        (2, u_r, None, False),
    )
    for status, target, bound, feasible in cases:
        res = scipy.optimize.OptimizeResult(x=None, status=status, fun=None, mip_dual_bound=bound)
        monkeypatch.setattr(scipy.optimize, "milp", lambda *a, res=res, **k: res)
        out = oracle_split(target, 0.0, u_max, model)
        assert out.feasible is feasible and np.isnan(out.cost) and np.isnan(out.u).all()
        assert out.optimal is (status == 2)
        if feasible and bound is not None:
            assert out.lower_bound == 3.0
        else:
            assert np.isnan(out.lower_bound)
    res = scipy.optimize.OptimizeResult(x=None, status=4, fun=None, message="HiGHS error")
    monkeypatch.setattr(scipy.optimize, "milp", lambda *a, **k: res)
    with pytest.raises(RuntimeError, match=r"oracle_split: HiGHS failed \(status 4\): HiGHS error"):
        oracle_split(u_r, 0.0, u_max, model)
