"""The paper's constants live in bcast_env.paper and every preset reads them."""

import numpy as np
import pytest

import bcast_env
from bcast_env import paper
from bcast_env.costs import CostModel
from bcast_env.policies import ASC, ASSC, Integral
from bcast_env.scenarios import SCENARIOS, Scenario


def test_gains_16_for_ten_agents_are_the_printed_values():
    i = np.arange(1, 11)
    np.testing.assert_allclose(paper.k_lower(10), 5 * (2 - 0.2 * (i - 1)), rtol=1e-15)
    np.testing.assert_allclose(paper.k_upper_on(10), paper.k_lower(10) * (1 + 0.2 * (i - 1)), rtol=1e-15)
    assert paper.k_lower(10)[0] == 10.0 and paper.k_lower(10)[-1] == pytest.approx(1.0, abs=1e-14)


def test_presets_read_the_paper_module():
    asc, assc, integ = ASC.paper(), ASSC.paper(), Integral.paper()
    np.testing.assert_array_equal(asc.k_lower, paper.k_lower(10))
    np.testing.assert_array_equal(asc.k_upper_on, paper.k_upper_on(10))
    np.testing.assert_array_equal(asc.k_upper_off, paper.k_lower(10))
    np.testing.assert_array_equal(integ.gains, paper.integral_gains(10))
    assert np.all(assc.phi_p == paper.ASSC_PHI_P) and np.all(assc.phi_n == paper.ASSC_PHI_N)
    for pol in (asc, assc, integ):
        assert np.all(pol.u_min == paper.U_N) and np.all(pol.u_max == paper.U_P)
    p = bcast_env.Plant.paper()
    G0 = paper.PLANT["beta0"] / paper.PLANT["alpha0"]
    assert p.dc_gain == pytest.approx(G0, rel=1e-12)
    env = bcast_env.parallel_env()
    assert (env.n_agents, env.dt, env.t_final) == (paper.N_AGENTS, paper.DT, paper.T_FINAL)
    assert env.y_ref == 28.0 and paper.CONDITION_1_REFERENCE == ((0.0, 28.0), (0.2, 10.0))
    cm = CostModel.paper_tendencies()
    np.testing.assert_allclose(cm.per_unit, 1 + 0.1 * paper.spread(10), rtol=1e-15)


def test_the_default_episode_is_condition_1s_span():
    """Condition 1 sets y_r = 28 for 0 <= t < 0.2 s and 10 for 0.2 <= t < 0.4 s: the episode
    ends at 0.4 s, with as many steps after the switch as before it (Condition 2's faults start
    at the same 0.2 s)."""
    assert paper.T_FINAL == pytest.approx(0.4, abs=1e-15)
    env = bcast_env.parallel_env()
    n_steps = round(env.t_final / env.dt)
    switch = round(paper.CONDITION_1_REFERENCE[1][0] / env.dt)
    assert n_steps == 2 * switch == round(0.4 / paper.DT)
    assert paper.CONDITION_2_FAULT_TIME == pytest.approx(0.2, abs=1e-15)


def test_scenario_registry_descriptions_sit_with_their_scenarios():
    assert len(SCENARIOS) == 15
    doc = bcast_env.scenarios.__doc__
    for name, sc in SCENARIOS.items():
        assert isinstance(sc, Scenario) and sc.name == name
        assert 0 < len(sc.description) <= 60, name
        assert f"``{name}``" in doc and sc.description in doc
        cfg = sc(t_final=0.01)  # overrides pass through
        assert cfg["t_final"] == 0.01
    assert SCENARIOS["many_agents_1000"]()["n_agents"] == 1000
    c2 = SCENARIOS["paper_condition_2"]()
    assert [f.agent for f in c2["faults"]] == list(paper.CONDITION_2_FAULTED_AGENTS)
    assert {f.t_start for f in c2["faults"]} == {paper.CONDITION_2_FAULT_TIME}


def test_registering_a_name_twice_raises():
    with pytest.raises(ValueError, match="registered twice"):
        bcast_env.scenarios._register("paper_condition_1", "again")(lambda **kw: {})


def test_agent_name_is_one_rule():
    env = bcast_env.parallel_env(n_agents=3, reference=5.0)
    assert (
        env.possible_agents
        == [bcast_env.agent_name(i) for i in range(3)]
        == ["agent_0", "agent_1", "agent_2"]
    )


def test_the_gains_of_m_agents_refuse_a_non_count_by_name():
    """``paper.k_lower(2.5)`` returned [10, 4, -2] (a negative gain (16)), ``spread(0)`` an
    empty spread and ``spread(10**11)`` a numpy MemoryError: each function of ``m`` now takes
    a count in [1, MAX_POLICY_FLOATS] (the policies' own limit) and names ``n_agents``."""
    from bcast_env.policies.base import MAX_POLICY_FLOATS

    assert MAX_POLICY_FLOATS == 10**8
    for fn in (paper.spread, paper.k_lower, paper.k_upper_on, paper.integral_gains):
        for bad in (2.5, 10.0, True, "10", None):
            with pytest.raises(bcast_env.ParameterTypeError, match="n_agents must be an integer >= 1"):
                fn(bad)
        for bad in (0, -1, 10**11, 10**30):
            with pytest.raises(
                ValueError, match=rf"n_agents must be an integer >= 1 and <= 100,000,000, got {bad}$"
            ):
                fn(bad)
    np.testing.assert_array_equal(paper.spread(np.int64(3)), [0.0, 4.5, 9.0])
    assert paper.spread(1).tolist() == [0.0] and paper.k_lower(2).tolist() == [10.0, pytest.approx(1.0)]


@pytest.mark.parametrize(
    "make",
    [ASC.paper, ASSC.paper, Integral.paper, Integral.paper_free, ASC.paper_limited, ASSC.paper_limited],
    ids=["ASC", "ASSC", "Integral", "Integral_free", "ASC_limited", "ASSC_limited"],
)
def test_the_presets_check_n_agents_before_building_arrays(make):
    """The presets built the gains (16) before the constructor's check: 10**11 agents gave a
    numpy MemoryError, 10**30 numpy's "Maximum allowed size exceeded". They refuse them now
    with the message of the plain constructor at its limit (MAX_POLICY_FLOATS = 1e8)."""
    with pytest.raises(ValueError) as plain:
        Integral(1.0, n_agents=10**8 + 1)
    assert str(plain.value) == "n_agents must be an integer >= 1 and <= 100,000,000, got 100000001"
    for n in (10**8 + 1, 10**11, 10**30):
        with pytest.raises(ValueError) as preset:
            make(n_agents=n)
        assert str(preset.value) == str(plain.value).replace("100000001", str(n))
    with pytest.raises(bcast_env.ParameterTypeError, match=r"n_agents must be .*got 2.5 \(float\)"):
        make(n_agents=2.5)
    assert make(n_agents=3).n_agents == 3


def test_the_cost_model_takes_as_many_agents_as_a_policy():
    """``CostModel.paper_tendencies(1.5)`` made 2 agents and ``CostModel(1, 1, n_agents=10**11)``
    raised numpy's MemoryError; both name n_agents now (the same limit as the policies)."""
    with pytest.raises(bcast_env.ParameterTypeError, match=r"n_agents must be an integer >= 1 .*got 1.5"):
        CostModel.paper_tendencies(1.5)
    with pytest.raises(ValueError, match="n_agents must be an integer >= 1 and <= 100,000,000, got 0"):
        CostModel.paper_tendencies(0)
    for n in (10**8 + 1, 10**11, 10**30):
        with pytest.raises(ValueError, match=f"n_agents must be an integer >= 1 and <= 100,000,000, got {n}"):
            CostModel(1.0, 1.0, n_agents=n)
    model = CostModel.paper_tendencies(2)
    assert model.fixed.tolist() == [1.0, 2.0] and model.per_unit.tolist() == [1.0, pytest.approx(1.9)]
