"""Bad input on every public path gets a clear exception or a documented warning."""

import warnings

import gymnasium
import numpy as np
import pytest
import scipy.linalg

import bcast_env
from bcast_env import (
    ActionBoundsWarning,
    AssumptionError,
    AssumptionWarning,
    Fault,
    Plant,
    broadcast_tracking_v0,
)
from bcast_env.policies import ASC, ASSC, Integral

SHORT = dict(t_final=0.01)


def _acts(env, value):
    return {a: np.array([value], np.float32) for a in env.agents}


# ---------------------------------------------------------------- construction
@pytest.mark.parametrize(
    "kwargs, exc, match",
    [
        (dict(dt=0.0), ValueError, "dt must be a finite positive"),
        (dict(dt=-1e-4), ValueError, "dt must be a finite positive"),
        (dict(dt=float("nan")), ValueError, "dt must be a finite positive"),
        (dict(t_final=0.0), ValueError, "t_final must be a finite positive"),
        (dict(t_final=1e-5), ValueError, r"t_final \(1e-05\) must be >= dt"),
        (dict(n_agents=0), ValueError, "n_agents must be an integer >= 1"),
        (dict(n_agents=2.5), ValueError, "n_agents must be an integer >= 1"),
        (dict(u_min=3.0, u_max=0.0), ValueError, "u_min must be <= u_max"),
        (dict(u_min=[0.0] * 3), ValueError, r"u_min must be a scalar or have shape \(10,\)"),
        (dict(u_max=float("inf")), ValueError, "u_max must be finite"),
        (dict(render_mode="ansi"), ValueError, "render_mode must be None or one of"),
        (dict(plant="paper"), ValueError, "plant must be a bcast_env.Plant"),
        (dict(x0=[0.0]), ValueError, "x0 must be 2 finite numbers"),
        (dict(x0=[0.0, float("nan")]), ValueError, "x0 must be 2 finite numbers"),
        (dict(reference="high"), ValueError, "reference must be a number"),
        (dict(reference=[(0.1, 10.0)]), ValueError, "first piece must start at t = 0"),
        (dict(reference=[(0.0, 10.0), (0.0, 5.0)]), ValueError, "strictly increasing"),
        (dict(reference=[(0.0, float("nan"))]), ValueError, "piece 0 level must be a finite real number"),
        (dict(faults=[(10, 0.1)]), ValueError, "agent index 10 is out of range"),
        (dict(faults=[(0, 0.1, "melted")]), ValueError, "kind must be one of"),
        (dict(faults=[(0, -1.0)]), ValueError, "t_start must be a finite time >= 0"),
        (dict(faults=[(0, 0.1, "scale", -2.0)]), ValueError, "value must be >= 0 for a scale fault"),
        (dict(faults=["agent_0"]), ValueError, "each fault must be a Fault"),
    ],
)
def test_constructor_rejects(kwargs, exc, match):
    with pytest.raises(exc, match=match):
        bcast_env.parallel_env(**{**SHORT, **kwargs})


def test_non_spr_plant_raises_assumption_1():
    with pytest.raises(AssumptionError, match="Assumption 1") as info:
        bcast_env.parallel_env(plant=Plant.from_tf([1.0], [1.0, 2.0, 1.0]), reference=1.0)
    assert isinstance(info.value, ValueError) and info.value.assumption == 1
    assert "relative degree" in str(info.value)


def test_nan_plant_is_rejected_at_the_plant():
    with pytest.raises(ValueError, match="A must be finite"):
        Plant([[float("nan"), 0.0], [1.0, 0.0]], [1.0, 0.0], [1.0, 1.0])


def test_unreachable_reference_raises_assumption_3_with_numbers():
    with pytest.raises(AssumptionError, match=r"Assumption 3.*u_r = 40.*\[0, 30\]") as info:
        bcast_env.parallel_env(reference=40.0)
    assert info.value.assumption == 3
    with pytest.raises(AssumptionError, match="Assumption 3"):
        bcast_env.parallel_env(reference=-1.0)


def test_check_assumptions_false_turns_errors_into_warnings():
    with pytest.warns(AssumptionWarning) as record:
        env = bcast_env.parallel_env(reference=40.0, check_assumptions=False, **SHORT)
    messages = [str(w.message) for w in record]
    assert any("check_assumptions=False" in m for m in messages)
    assert any("Assumption 3 violated" in m and "u_r = 40" in m for m in messages)
    env.reset()
    for _ in range(5):
        obs, *_ = env.step(_acts(env, 3.0))
    assert np.isfinite(obs["agent_0"][0])


def test_faults_that_leave_u_r_unreachable_warn():
    with pytest.warns(AssumptionWarning, match=r"under faults: from t = 0.2 s .* \[0, 9\]"):
        bcast_env.parallel_env(reference=10.0, faults=[Fault(i, 0.2) for i in range(7)])


def test_arbitrary_signal_reference_warns_assumption_2():
    with pytest.warns(AssumptionWarning, match="Assumption 2"):
        env = bcast_env.parallel_env(reference=lambda t: 10.0 + np.sin(50 * t), **SHORT)
    obs, infos = env.reset()
    assert infos["agent_0"]["y_ref"] == pytest.approx(10.0)


# ---------------------------------------------------------------- step
def test_step_before_reset():
    env = bcast_env.parallel_env(**SHORT)
    with pytest.raises(RuntimeError, match="before reset"):
        env.step(_acts(bcast_env.parallel_env(**SHORT), 1.0))


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_action(bad):
    env = bcast_env.parallel_env(**SHORT)
    env.reset()
    acts = _acts(env, 1.0)
    acts["agent_3"] = np.array([bad])
    with pytest.raises(ValueError, match=r"finite; got NaN/inf for \['agent_3'\]"):
        env.step(acts)


def test_wrong_action_shape_and_type():
    env = bcast_env.parallel_env(**SHORT)
    env.reset()
    acts = _acts(env, 1.0)
    acts["agent_1"] = np.array([1.0, 2.0])
    with pytest.raises(ValueError, match=r"agent_1 must have shape \(1,\).*\(2,\)"):
        env.step(acts)
    acts["agent_1"] = "one"
    with pytest.raises(ValueError, match="action for agent_1 must be a real number"):
        env.step(acts)
    with pytest.raises(ValueError, match="actions must be a dict"):
        env.step([1.0] * 10)


def test_scalar_actions_are_accepted():
    env = bcast_env.parallel_env(**SHORT)
    env.reset()
    o1, *_ = env.step({a: 1.5 for a in env.agents})
    env2 = bcast_env.parallel_env(**SHORT)
    env2.reset()
    o2, *_ = env2.step(_acts(env2, 1.5))
    assert o1["agent_0"][0] == o2["agent_0"][0]


def test_missing_and_unknown_agent_keys():
    env = bcast_env.parallel_env(**SHORT)
    env.reset()
    acts = _acts(env, 1.0)
    del acts["agent_9"]
    with pytest.raises(KeyError, match="missing for agent.*agent_9"):
        env.step(acts)
    acts = _acts(env, 1.0)
    acts["agent_10"] = np.array([1.0])
    with pytest.raises(KeyError, match="unknown agent.*agent_10"):
        env.step(acts)


def test_out_of_bounds_action_is_clipped_with_warning():
    env = bcast_env.parallel_env(**SHORT)
    env.reset()
    acts = _acts(env, 1.0)
    acts["agent_2"] = np.array([5.0])
    acts["agent_4"] = np.array([-1.0])
    with pytest.warns(ActionBoundsWarning, match=r"clipped for 2 agent\(s\), e.g. agent_2: 5"):
        _, _, _, _, infos = env.step(acts)
    assert infos["agent_2"]["u_applied"] == 3.0
    assert infos["agent_4"]["u_applied"] == 0.0
    # within the tolerance 1e-6 max(1, |U_n|, |U_p|) = 3e-6 of the bounds: clipped without a
    # warning (a new env: the one above has shown its one warning), 2e-6 above U_p = 3 and 1e-7
    # below U_n = 0
    env = bcast_env.parallel_env(**SHORT)
    env.reset()
    with warnings.catch_warnings():
        warnings.simplefilter("error", ActionBoundsWarning)
        env.step(_acts(env, np.float32(3.0)))
        _, _, _, _, infos = env.step(_acts(env, 3.0 + 2e-6))
        assert infos["agent_0"]["u_applied"] == 3.0
        _, _, _, _, infos = env.step(_acts(env, -1e-7))
        assert infos["agent_0"]["u_applied"] == 0.0
    # beyond the tolerance 1e-6 max(1, |U_p|) = 3e-6 of the bounds (and float32 rounding at 3,
    # 2.4e-7): 1e-4 above U_p = 3 warns and is clipped to 3 (a new env: each warns once)
    env = bcast_env.parallel_env(**SHORT)
    env.reset()
    acts = _acts(env, 1.0)
    acts["agent_1"] = np.array([3.0 + 1e-4])
    with pytest.warns(ActionBoundsWarning, match="agent_1"):
        _, _, _, _, infos = env.step(acts)
    assert infos["agent_1"]["u_applied"] == 3.0


def test_the_bounds_are_a_closed_interval_and_inputs_on_them_pass_unchanged():
    """core.in_bounds is U_n <= u <= U_p (the ends included); clip_actions returns
    such an input itself, without a copy or a warning."""
    params = bcast_env.core.make_params(**SHORT)
    for u in (np.zeros((2, 10)), np.full((2, 10), 3.0), np.linspace(0.0, 3.0, 20).reshape(2, 10)):
        assert bcast_env.core.in_bounds(params, u)
        assert bcast_env.core.clip_actions(params, u) is u
    assert not bcast_env.core.in_bounds(params, np.full((2, 10), np.nextafter(3.0, 4.0)))
    assert not bcast_env.core.in_bounds(params, np.full((2, 10), -1e-300))


def test_central_view_bad_actions():
    env = bcast_env.CentralEnv(**SHORT)
    env.reset()
    with pytest.raises(ValueError, match=r"shape \(10,\)"):
        env.step(np.ones(3))
    with pytest.raises(ValueError, match="finite"):
        env.step(np.full(10, np.nan))
    with pytest.warns(ActionBoundsWarning):
        env.step(np.full(10, 4.0))


def test_no_silent_nan_on_a_long_saturated_run():
    env = bcast_env.parallel_env(reference=30.0, t_final=0.2)
    env.reset()
    while env.agents:
        obs, *_ = env.step(_acts(env, 3.0))
    assert np.isfinite(obs["agent_0"][0]) if obs else True
    assert np.all(np.isfinite(env.state()))


# ---------------------------------------------------------------- policies
@pytest.mark.parametrize(
    "factory, match",
    [
        (lambda: ASC(k_lower=[1.0, -1.0]), "k_lower must be > 0"),
        (lambda: ASC(k_lower=[1.0, 1.0], k_upper_on=[0.5, 1.0]), "k_upper_on must be >= k_lower"),
        (lambda: ASC(k_lower=[1.0, np.nan]), "k_lower must be finite"),
        (lambda: ASSC(k_lower=[1.0], phi_n=0.1, phi_p=0.1), "phi_p must be > phi_n"),
        (lambda: Integral(gains=[1.0, 0.0]), "gains must be > 0"),
        (lambda: Integral(gains=[1.0], u_min=2.0, u_max=1.0), "u_min must be <= u_max"),
        (lambda: ASC.paper(n_agents=0), "n_agents must be an integer >= 1"),
        (lambda: ASC.paper(dt=-1.0), "dt must be a finite positive"),
    ],
)
def test_policy_parameters_are_validated(factory, match):
    with pytest.raises(ValueError, match=match):
        factory()


def test_policy_act_errors():
    pol = ASC.paper()
    with pytest.raises(RuntimeError, match="call reset"):
        pol.act_array(np.zeros(1))
    pol.reset()
    with pytest.raises(RuntimeError, match="dt is not set"):
        pol.act_array(np.zeros(1))
    pol.reset(dt=1e-4)
    with pytest.raises(ValueError, match=r"e must have shape \(1,\) or \(1, 10\)"):
        pol.act_array(np.zeros((2, 3)))
    with pytest.raises(ValueError, match="e must be finite"):
        pol.act_array(np.array([np.nan]))
    with pytest.raises(KeyError, match="missing for"):
        pol.act({"agent_0": np.zeros(1, np.float32)})


def test_rollout_rejects_mismatched_policy_and_wrong_env():
    env = bcast_env.parallel_env(**SHORT)
    with pytest.raises(ValueError, match="policy has 5 agents but the env has 10"):
        bcast_env.rollout(env, ASC.paper(n_agents=5))
    with pytest.raises(TypeError, match="parallel env"):
        bcast_env.rollout(bcast_env.env(**SHORT), ASC.paper())


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(obs_noise_std=-1.0), "obs_noise_std must be a finite number >= 0"),
        (dict(obs_noise_std=float("nan")), "obs_noise_std must be a finite number >= 0"),
        (dict(obs_delay=-1e-3), "obs_delay must be a finite number >= 0 s"),
        (dict(obs_delay=None), "obs_delay must be a finite number >= 0 s"),
        (dict(obs_noise_std="x"), "obs_noise_std must be a finite number >= 0"),
        (dict(x0="ab"), "x0 must be 2 finite numbers"),
    ],
)
def test_observation_channel_parameters_are_validated(kwargs, match):
    with pytest.raises(ValueError, match=match):
        bcast_env.parallel_env(**{**SHORT, **kwargs})


def test_non_finite_signal_reference_is_rejected():
    with pytest.warns(AssumptionWarning):
        with pytest.raises(ValueError, match=r"y_r\(0 s\) = nan, must be finite"):
            bcast_env.parallel_env(reference=lambda t: float("nan"), **SHORT)
    with pytest.warns(AssumptionWarning):
        env = bcast_env.parallel_env(reference=lambda t: 10.0 if t < 0.0005 else float("inf"), **SHORT)
    env.reset()
    with pytest.raises(ValueError, match=r"y_r\(0.0005 s\) = inf"):
        for _ in range(10):
            env.step(_acts(env, 1.0))


@pytest.mark.parametrize(
    "faults, match",
    [
        ([(0, "soon")], "Fault: t_start must be a finite time >= 0 s .*'soon' \\(str\\)"),
        ([(0, 0.1, "stuck", None)], "Fault: value must be a finite real number .*None \\(NoneType\\)"),
        ([(0, 0.1, "zero", 0.0, "extra")], r"a tuple is \(agent, t_start"),
        ([dict(agent=0, t_start=0.1, when=2)], r"unknown fault fields \['when'\]"),
    ],
)
def test_malformed_faults_get_clear_errors(faults, match):
    with pytest.raises(ValueError, match=match):
        bcast_env.parallel_env(faults=faults, **SHORT)


def test_policy_dict_adapter_errors():
    pol = ASC.paper()
    with pytest.raises(RuntimeError, match="call reset"):
        pol.act({})
    pol.reset(dt=1e-4)
    obs = {f"agent_{i}": np.zeros(1, np.float32) for i in range(10)}
    obs["agent_2"] = np.zeros(2, np.float32)
    with pytest.raises(ValueError, match=r"agent_2 must hold one value \(e\), got shape \(2,\)"):
        pol.act(obs)


# ---------------------------------------------------------------- entry points' argument types
def test_rollout_refuses_what_is_not_a_policy_and_rollout_batch_seeds_that_are_no_sequence():
    from bcast_env.validation import ParameterTypeError

    env = bcast_env.parallel_env(**SHORT)
    for policy in ("asc", None, ASC):  # a name, nothing, the class itself
        with pytest.raises(
            ParameterTypeError,
            match=r"policy must be a bcast_env policy(, got the class ASC: build one| .* got (str|NoneType))",
        ):
            bcast_env.rollout(env, policy)
    for seeds in (None, 5, "01"):
        with pytest.raises(ParameterTypeError, match="seeds must be a non-empty iterable of ints"):
            bcast_env.rollout_batch(env, ASC.paper(), seeds)
    a, b = bcast_env.rollout_batch(env, ASC.paper(), (s for s in range(2)))  # any iterable
    np.testing.assert_array_equal(a.y, bcast_env.rollout(env, ASC.paper(), seed=0).y)


@pytest.mark.parametrize("options", [5, [("reset_mask", True)], "reset_mask"])
def test_reset_options_that_are_no_dict_raise_in_every_view(options):
    import gymnasium

    from bcast_env.validation import ParameterTypeError

    for env in (
        bcast_env.parallel_env(**SHORT),
        bcast_env.vector_env(2, **SHORT),
        gymnasium.make(bcast_env.ENV_ID, **SHORT),
        bcast_env.env(**SHORT),
    ):
        with pytest.raises(ParameterTypeError, match=r"options must be None or a dict, got"):
            env.reset(seed=0, options=options)
        env.reset(seed=0, options={"unknown": 1})  # keys a view does not use are ignored
    central = gymnasium.make(bcast_env.ENV_ID, **SHORT)
    central.reset(seed=3)
    before = central.unwrapped.np_random.bit_generator.state
    with pytest.raises(ParameterTypeError):
        central.reset(seed=4, options=options)
    assert central.unwrapped.np_random.bit_generator.state == before  # refused before reseeding


def test_render_mode_of_the_wrong_type_is_a_type_error_and_the_central_view_wants_shape_m():
    import gymnasium

    from bcast_env.validation import ParameterTypeError

    with pytest.raises(
        ParameterTypeError, match=r"render_mode must be None or one of \['human', 'rgb_array'\], got 1"
    ):
        bcast_env.parallel_env(render_mode=1)
    with pytest.raises(ValueError, match="got 'ansi'") as info:
        bcast_env.parallel_env(render_mode="ansi")
    assert not isinstance(info.value, ParameterTypeError)
    central = gymnasium.make(bcast_env.ENV_ID, **SHORT)
    central.reset(seed=0)
    for shape in ((1, 10), (10, 1), (5,)):
        with pytest.raises(
            ValueError, match=rf"action must have shape \(10,\) \(one input per agent\), got \({shape[0]}, ?"
        ):
            central.step(np.ones(shape))
    central.step(np.ones(10))


def test_vector_env_set_attr_refuses_the_config_it_was_built_from():
    v = bcast_env.vector_env(2, **SHORT)
    for name in (
        "dt",
        "u_max",
        "u_min",
        "n_agents",
        "t_final",
        "plant",
        "reference",
        "faults",
        "obs_delay",
        "render_mode",
    ):
        with pytest.raises(
            AttributeError, match=rf"set_attr\('{name}'\): {name} is fixed when the vector env is built"
        ):
            v.set_attr(name, 1.0)
    v.set_attr("tag", "run 3")  # a name of the user's own
    assert v.get_attr("tag") == ("run 3", "run 3")


def test_a_zero_fault_takes_no_value_and_an_undecidable_plant_is_not_called_not_spr():
    with pytest.raises(ValueError, match=r"value must be 0 for a zero fault .* kind='stuck'\), got 5.0"):
        Fault(0, 0.1, "zero", 5.0)
    assert Fault(0, 0.1, "zero").value == 0.0 and Fault(0, 0.1, "zero", -0.0).value == 0.0
    marginal = Plant.from_tf([1.0, 1.0], [1.0, 0.0, 1.0])  # poles +-j: undecidable
    assert bcast_env.check_spr(marginal).verdict == "undecidable"
    with pytest.raises(
        AssumptionError, match=r"the plant is not shown strictly positive real \(the test is undecidable"
    ):
        bcast_env.parallel_env(plant=marginal)
    with pytest.raises(
        AssumptionError, match="Assumption 1 violated: the plant is not strictly positive real: "
    ):
        bcast_env.parallel_env(plant=Plant.from_tf([1.0], [1.0, -1.0]))  # unstable: not SPR


@pytest.mark.parametrize(
    "make",
    ["BroadcastTrackingVectorEnv", pytest.param("BroadcastSB3VecEnv", marks=pytest.mark.requires_sb3)],
)
def test_unknown_keywords_name_the_call_and_the_closest_keyword(make):
    if make == "BroadcastTrackingVectorEnv":
        build = bcast_env.vector_env
    else:
        from bcast_env.sb3 import vec_env as build
    expected = (
        rf"^{make}\(\) got an unexpected keyword argument 'refernce' \(did you mean 'reference'\?\); "
        r"the env's keywords are plant, n_agents, .*spr_rtol; its own are .*render_mode.*$"
    )
    with pytest.raises(TypeError, match=expected):
        build(2, refernce=5.0)
    with pytest.raises(
        bcast_env.ParameterTypeError, match=r"unexpected keyword argument 'foo'; the env's keywords"
    ):
        build(2, foo=1)


@pytest.mark.parametrize(
    "where, build",
    [
        ("parallel_env", lambda **c: bcast_env.parallel_env(**c)),
        ("env", lambda **c: bcast_env.env(**c)),
        ("raw_env", lambda **c: broadcast_tracking_v0.raw_env(**c)),
        ("CentralEnv", lambda **c: gymnasium.make(bcast_env.ENV_ID, **c)),
        (
            "CentralEnv",
            lambda **c: gymnasium.make_vec(bcast_env.ENV_ID, num_envs=2, vectorization_mode="sync", **c),
        ),
    ],
)
def test_every_view_names_an_unknown_keyword_and_the_closest(where, build):
    """The single-env views refuse a misspelt keyword as the vector envs do (a bare Python
    TypeError from the class's signature before)."""
    with pytest.raises(
        bcast_env.ParameterTypeError,
        match=rf"^{where}\(\) got an unexpected keyword argument 'n_agent' \(did you mean 'n_agents'\?\); "
        r"the env's keywords are plant, n_agents, .*spr_rtol; its own are render_mode\b",  # gymnasium adds
    ):
        build(n_agent=3)


def test_unknown_keywords_suggest_and_list_the_calls_own_keywords():
    with pytest.raises(
        bcast_env.ParameterTypeError,
        match=r"'max_episode_step' \(did you mean 'max_episode_steps'\?\);.*; its own are render_mode, "
        r"max_episode_steps, autoreset_mode$",
    ):
        bcast_env.vector_env(2, max_episode_step=10)
    with pytest.raises(
        TypeError, match=r"^BroadcastTrackingVectorEnv\(\) got an unexpected keyword argument 'refernce'"
    ):
        gymnasium.make_vec(
            bcast_env.ENV_ID, num_envs=2, vectorization_mode="vector_entry_point", refernce=5.0
        )


def test_a_batch_size_beyond_the_int_to_str_limit_is_named_by_its_size():
    """A copy count of 10**5000 (beyond Python's 4,300-digit ``repr`` limit) is refused by the
    batch cap with the count shown by its size, not with int-to-str's "Exceeds the limit"."""
    params = bcast_env.core.make_params(t_final=0.01)
    text = r"^n = <int of 16610 bits> copies of \d+ floats each .* at most [\d,]+ copies$"
    with pytest.raises(ValueError, match=text):
        bcast_env.core.reset(params, n=10**5000)


@pytest.mark.parametrize(
    ("u", "exc", "text"),
    [
        (
            np.ones((4, 3)),
            ValueError,
            r"u must be a real array of shape \(4, 10\) \(copies, agents\), got shape \(4, 3\)",
        ),
        (np.ones(4), ValueError, r"got shape \(4,\)"),
        (np.ones((3, 10)), ValueError, r"got shape \(3, 10\)"),
        ([[1.0] * 10] * 4, bcast_env.ParameterTypeError, "got list"),
        (np.full((4, 10), "1"), bcast_env.ParameterTypeError, "got dtype <U1"),
    ],
)
def test_core_step_refuses_inputs_of_another_shape(u, exc, text):
    """``core.step`` (the arrays-only API of the README): an input of 3 columns for 10 agents
    was summed as it is (3 inputs drove the plant, no error); (4,) and (3, 10) crashed inside
    numpy ("not enough values to unpack", "could not broadcast")."""
    params = bcast_env.core.make_params(t_final=0.01)
    state = bcast_env.core.reset(params, n=4)
    with pytest.raises(exc, match=text):
        bcast_env.core.step(params, state, u)
    y = bcast_env.core.step(params, state, np.ones((4, 10), np.float32)).state.y
    p = Plant.paper()  # from rest, u_p = 10 held for dt: y = c int_0^dt e^(A s) b ds 10
    want = 10.0 * p.c @ scipy.linalg.expm(np.block([[p.A, p.b[:, None]], [np.zeros((1, 3))]]) * 1e-4)[:2, 2]
    np.testing.assert_allclose(y, want, rtol=1e-12)


# ---------------------------------------------------------------- extreme values (fuzz audit)
@pytest.mark.parametrize("cls", [ASC, ASSC, Integral])
def test_a_step_dt_k_beyond_float64_is_refused_instead_of_turning_the_phase_nan(cls):
    """dt K = inf (legal gain 1e308, dt = 10 s): phi + inf x 0 would be NaN, and ASC would
    read a NaN phase as off. The phases themselves are not checked per step (docs)."""
    gains = "gains" if cls is Integral else "k_lower"
    pol = cls(**{gains: 1e308}, n_agents=1, dt=10.0)  # dt K = inf: phi + inf * 0 would be NaN
    pol.reset()
    with pytest.raises(ValueError, match=r"dt = 10.0 s times a gain 1e\+308 overflows float64"):
        pol.act_array(np.array([0.0]))


@pytest.mark.parametrize("cls", [ASC, ASSC, Integral])
@pytest.mark.parametrize("bad", [np.inf, np.nan])
def test_a_gain_assigned_by_hand_that_is_not_finite_is_refused_at_any_dt(cls, bad):
    """A gain assigned by hand (not through ``set_gains``, which checks it) is read at every
    step; at dt <= 1 s as well as above, a NaN or inf gain is refused instead of turning the
    phase NaN (ASC reads a NaN phase as off). A list of finite gains still works."""
    gains = "gains" if cls is Integral else "k_lower"
    pol = cls(**{gains: 1.0}, n_agents=2, dt=1e-4)
    pol.reset()
    pol.act_array(np.array([1.0]))
    setattr(pol, gains, [2.0, 2.0])  # a list: as a writable array of the same numbers
    pol.act_array(np.array([1.0]))
    writable = np.array([1.0, 1.0])
    setattr(pol, gains, writable)
    pol.act_array(np.array([1.0]))
    writable[1] = bad  # changed in place after a step
    with pytest.raises(ValueError, match=rf"a gain is {bad!r}, must be finite"):
        pol.act_array(np.array([0.0]))


def test_ints_beyond_the_int_to_str_limit_are_named_by_their_size_in_the_scalar_checks():
    """``check_real``, ``check_count``, ``Plant.transfer`` and the SB3 slot indices formatted
    the value with ``repr``, which raises "Exceeds the limit (4300 digits)" for 10**5000."""
    big = r"<int of 16610 bits>"
    with pytest.raises(ValueError, match=rf"t_final must be .*, got {big}"):
        bcast_env.parallel_env(t_final=10**5000)
    with pytest.raises(ValueError, match=rf"n_agents must be .*, got {big}"):
        bcast_env.parallel_env(n_agents=10**5000)
    with pytest.raises(ValueError, match=rf"Plant.transfer: s must be numbers .*, got {big}"):
        Plant.paper().transfer(10**5000)


def test_a_signal_value_beyond_the_float_range_is_a_value_error_naming_the_reference():
    with pytest.warns(AssumptionWarning):
        with pytest.raises(ValueError, match=r"reference: y_r\(0 s\) = 1148130695.*must be finite"):
            bcast_env.parallel_env(reference=lambda t: 2**2000, **SHORT)


def test_an_int_beyond_the_int_to_str_limit_is_named_by_its_size():
    """10**5000 has more than Python's 4,300-digit limit, where ``repr`` itself raises
    ("Exceeds the limit (4300 digits) for integer string conversion"): the errors still
    name the reference or the method, and show the int by its size."""
    with pytest.warns(AssumptionWarning):
        with pytest.raises(ValueError, match=r"reference: y_r\(0 s\) = <int of 16610 bits>, must be finite"):
            bcast_env.parallel_env(reference=lambda t: 10**5000, **SHORT)
    refused = r"Plant.input_for_output: y must be a rectangular .* <int of 16610 bits>"
    with pytest.raises(ValueError, match=refused):
        Plant.paper().input_for_output(10**5000)


def test_a_signal_reference_state_is_the_equilibrium_of_its_level_bit_for_bit():
    """A ``Signal`` sets ``x_r`` at every step through the fast path of ``equilibrium`` and
    ``input_for_output`` for a finite float: the same bits as their checked path."""
    with pytest.warns(AssumptionWarning, match="Assumption 2"):
        params = bcast_env.core.make_params(reference=lambda t: 20.0 + 100.0 * t, t_final=0.01)
    state = bcast_env.core.reset(params, n=3)
    for _ in range(5):
        state = bcast_env.core.step(params, state, np.ones((3, 10))).state
    level = 20.0 + 100.0 * (state.k * params.dt)
    p = params.plant  # through the checked path (a numpy scalar is not a float)
    want = p.equilibrium(p.input_for_output(np.float64(level)))
    assert type(level) is float and type(p.input_for_output(np.float64(level))) is np.float64
    np.testing.assert_array_equal(state.x[:, 1], np.broadcast_to(want, (3, 2)))


def test_a_ragged_reset_mask_is_refused_naming_the_option():
    env = bcast_env.vector_env(2, **SHORT)
    match = r"options\['reset_mask'\] must be a bool array of shape \(2,\), got \[\[True"
    with pytest.raises(ValueError, match=match):
        env.reset(options={"reset_mask": [[True], [True, True]]})


def test_the_spaces_of_many_agents_are_built_when_read():
    env = bcast_env.parallel_env(n_agents=1000, u_max=np.linspace(1.0, 2.0, 1000), reference=10.0, **SHORT)
    assert env.action_spaces._built == {}  # nothing built before a space is read
    assert env.action_space("agent_999").high[0] == np.float32(2.0)
    assert env.action_space("agent_999") is env.action_spaces["agent_999"]  # kept once built
    assert len(env.observation_spaces) == 1000 and list(env.observation_spaces)[:2] == ["agent_0", "agent_1"]
    with pytest.raises(KeyError, match="agent_1000"):
        env.action_space("agent_1000")


@pytest.mark.parametrize(
    "fields, match",
    [
        (dict(n_steps=10**6), r"a rollout of 400000000 samples .* too large \(at most MAX_ROLLOUT"),
        (dict(torch_threads=2**70), r"torch_threads must be an integer in \[1, 1024\], got 11805916207"),
    ],
)
def test_a_train_config_that_sizes_a_resource_beyond_the_limits_is_refused(fields, match):
    from baselines.gains.models import TrainConfig, check_config

    with pytest.raises(ValueError, match=match):
        check_config(TrainConfig(**fields))


@pytest.mark.parametrize("bad", [None, "1", True, 1j, [1.0, None]])
def test_plant_equilibrium_and_input_for_output_refuse_what_is_not_real(bad):
    """``None`` had given NaN, strings and bools were converted, complex raised an unnamed
    ``TypeError``; each now names the method and the argument."""
    p = Plant.paper()
    for method, arg in ((p.equilibrium, "u"), (p.input_for_output, "y")):
        with pytest.raises(bcast_env.ParameterTypeError, match=rf"Plant.{method.__name__}: {arg} must"):
            method(bad)
    with pytest.raises(ValueError, match=r"Plant.input_for_output: y must be finite, got nan"):
        p.input_for_output(float("nan"))
    assert p.input_for_output(28.0) == pytest.approx(28.0, rel=1e-12)  # DC gain 1
    np.testing.assert_allclose(p.equilibrium([0.0, 2.0])[1], [0.0, 2.0 / 4900], rtol=1e-15)


def test_plant_transfer_names_an_int_beyond_int64():
    """``transfer(2**70)`` said "must be numbers (int, ...)" of an int; it now says why."""
    p = Plant.paper()
    with pytest.raises(ValueError, match=r"dtype object \(an int beyond int64: give it as a float\)"):
        p.transfer(2**70)
    with pytest.raises(ValueError, match=r"got None of dtype object$"):
        p.transfer(None)
    assert p.transfer(float(2**70)) == pytest.approx(75.0 / 2**70, rel=1e-12, abs=0)  # G ~ beta1 / s


def test_core_step_takes_any_real_dtype_and_layout_as_the_float64_rows_the_views_give():
    """An int input ran the fault table in ints (stuck at 1.5 applied 1, half of 3 applied 1),
    a float32 one summed in float32, and a column-major batch of 2-31 copies was summed
    with other bits than its rows (numpy's reduction of a Fortran-ordered array does not
    sum each row pairwise): each now steps as its float64 C-ordered copy, bit for bit."""
    from bcast_env import Fault

    params = bcast_env.core.make_params(
        t_final=0.01, reference=10.0, faults=[Fault(0, 0.0, "stuck", 1.5), Fault(1, 0.0, "scale", 0.5)]
    )
    state = bcast_env.core.reset(params, n=3)
    res = bcast_env.core.step(params, state, np.full((3, 10), 3))
    assert res.u_applied.dtype == np.float64 and res.u_applied[0, :3].tolist() == [1.5, 1.5, 3.0]
    u = np.random.default_rng(0).uniform(0, 3, (3, 10))
    want = bcast_env.core.step(params, state, u).state
    for given in (np.asfortranarray(u), u.T.copy().T):  # column-major, the same numbers
        assert not given.flags.c_contiguous
        np.testing.assert_array_equal(bcast_env.core.step(params, state, given).state.x, want.x)
    u32 = u.astype(np.float32)
    np.testing.assert_array_equal(
        bcast_env.core.step(params, state, u32).state.x,
        bcast_env.core.step(params, state, u32.astype(np.float64)).state.x,
    )
    # the vector env (it converts to float64 keeping the layout) and a single env agree
    v = bcast_env.vector_env(2, t_final=0.005)
    p = bcast_env.parallel_env(t_final=0.005)
    v.reset(seed=0)
    p.reset(seed=0)
    for a in np.random.default_rng(1).uniform(0, 3, (50, 2, 10)):
        v.step(np.asfortranarray(a))
        p.step({f"agent_{i}": a[0, i : i + 1] for i in range(10)})
    np.testing.assert_array_equal(v.state()[0], p.state())
