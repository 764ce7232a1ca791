"""The boundary layer, table by table: each keyword x each bad value -> the exception type and a
message that names the argument (and the value); good values of every accepted type still pass.
"""

from __future__ import annotations

import importlib.util
import re
import warnings
from fractions import Fraction

import gymnasium
import numpy as np
import pytest

import bcast_env
from bcast_env import AssumptionError, AssumptionWarning, Fault, Levels, Plant, Signal, core, scenarios
from bcast_env.dynamics import MAX_STEPS, grid_step
from bcast_env.policies import ASC, ASSC, Integral, StochasticOnOff
from bcast_env.validation import (
    ParameterTypeError,
    check_bool,
    check_count,
    check_real,
    check_seed,
    real_array,
)

#: The SB3 view needs the `rl` extra; its cases are marked, and mixed tests check it when present.
HAVE_SB3 = importlib.util.find_spec("stable_baselines3") is not None


def vec_env(*args, **kwargs):
    from bcast_env.sb3 import vec_env as make

    return make(*args, **kwargs)


SHORT = dict(t_final=0.01)
PTE = ParameterTypeError
VE = ValueError

# Values that Python's float()/int()/bool() would convert silently, and non-finite values.
NOT_REAL = ["0.1", b"0.1", True, False, np.bool_(True), 0.1 + 0j, np.complex128(0.1), None, [0.1], object()]
NOT_FINITE = [float("nan"), float("inf"), -float("inf"), np.float32("nan")]
NOT_COUNT = [True, np.bool_(True), 2.0, np.float64(10.0), 2.5, "10", None, 1 + 0j]
NOT_BOOL = ["False", "True", "", 0, 1, 1.0, None, np.array([True]), [True]]
NOT_SEED = [True, np.bool_(False), 1.5, 1.0, "1", b"1", 1 + 0j, [1]]


def _cases(keyword, values, exc):
    return [pytest.param(keyword, v, exc, id=f"{keyword}={v!r:.30}") for v in values]


def _cfg_value(keyword, value):
    return {**SHORT, keyword: value}


ENV_KEYWORD_CASES = (
    [
        c
        for kw in ("dt", "t_final", "obs_noise_std", "obs_delay", "spr_rtol")
        for c in _cases(kw, NOT_REAL, PTE)
    ]
    + [
        c
        for kw in ("dt", "t_final", "obs_noise_std", "obs_delay", "spr_rtol")
        for c in _cases(kw, NOT_FINITE, VE)
    ]
    + _cases("dt", [0.0, -1e-4], VE)
    + _cases("t_final", [0.0, -1.0], VE)
    + _cases("obs_noise_std", [-1.0], VE)
    + _cases("obs_delay", [-1e-3, 0.0100001, 1e3], VE)
    + _cases("spr_rtol", [0.0, -1e-9, 2e-3], VE)
    + _cases("n_agents", NOT_COUNT, PTE)
    + _cases("n_agents", [0, -1, core.MAX_AGENTS + 1], VE)
    + _cases("check_assumptions", NOT_BOOL, PTE)
    + _cases("obs_noise_shared", NOT_BOOL, PTE)
    + _cases(
        "u_max",
        [
            "3",
            b"3",
            True,
            3 + 0j,
            None,
            [3.0] * 9 + ["3"],
            [3.0] * 9 + [True],
            np.ones(10, bool),
            np.full(10, 3 + 0j),
        ],
        PTE,
    )
    + _cases("u_max", [float("nan"), [3.0] * 9 + [float("inf")], [3.0] * 3, 1e39, np.ones((10, 1))], VE)
    + _cases("u_min", ["0", np.zeros(10, dtype=object), [0j] * 10], PTE)
    + _cases("u_min", [-1e39, 4.0], VE)
    + _cases("x0", ["ab", [True, False], [1j, 0.0], ["1", "2"], np.array([1, 2], dtype="U1")], PTE)
    + _cases("x0", [[0.0], [0.0, float("nan")], [[0.0, 0.0, 0.0]], [1e36, 0.0]], VE)
    + _cases("reference", [[(0.0, "28")], [(0.0, True)], [("0", 28.0)], [(0.0, 28 + 0j)]], PTE)
    + _cases("reference", ["high", b"x", True, np.bool_(True), 1 + 0j], PTE)
    + _cases(
        "reference",
        [
            [],
            [(0.1, 10.0)],
            [(0.0, 10.0), (0.0, 5.0)],
            [(0.0, 1.0, 2.0)],
        ],
        VE,
    )
    + _cases("reference", [[(0.0, float("nan"))], [(0.0, 10.0), (float("inf"), 5.0)]], VE)
    + _cases(
        "faults",
        [
            [(True, 0.1)],
            [(0.0, 0.1)],
            [(0, "0.1")],
            [(0, True)],
            [(0, 0.1, "stuck", "1")],
            [(0, 0.1, "stuck", True)],
            [(0, 0.1, "stuck", 1j)],
            [dict(agent=np.bool_(False), t_start=0.1)],
            "zero",  # a string is iterable, but no list of faults
            True,
            3.0,
        ],
        PTE,
    )
    + _cases(
        "faults",
        [
            [(10, 0.1)],
            [(-1, 0.1)],
            [(0, float("nan"))],
            [(0, -0.1)],
            [(0, 0.1, b"zero")],
            [(0, 0.1, ["zero"])],
            [(0, 0.1, "melted")],
            [(0, 0.1, "scale", -1.0)],
            [(0, 0.1, "stuck", float("inf"))],
            ["agent_0"],
        ],
        VE,
    )
    + _cases("plant", ["paper", 1.0, np.eye(2)], PTE)
    + _cases("render_mode", ["ansi", 1, True, ["human"]], VE)
)

# which word of the message must appear for each keyword (the keyword itself unless noted)
NAME_IN_MESSAGE = {"faults": "Fault", "reference": "reference|Levels|piece"}


@pytest.mark.parametrize("keyword, value, exc", ENV_KEYWORD_CASES)
def test_env_keyword_rejects(keyword, value, exc):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", AssumptionWarning)
        with pytest.raises(exc) as info:
            bcast_env.parallel_env(**_cfg_value(keyword, value))
    msg = str(info.value)
    if keyword in NAME_IN_MESSAGE:
        assert re.search(NAME_IN_MESSAGE[keyword] + "|faults", msg), msg
    elif keyword in ("u_max", "u_min") and "u_min must be <= u_max" in msg:
        pass  # the pair is named
    elif keyword == "x0" and "|e|" in msg:
        assert "x0" in msg
    else:
        assert keyword in msg, msg
    if exc is PTE:  # a wrong type is both a TypeError and (for old callers) a ValueError
        assert isinstance(info.value, TypeError) and isinstance(info.value, ValueError)
    if isinstance(value, (str, bytes, float, int, bool, complex, np.generic)):  # the value is repeated
        assert repr(value) in msg or str(value) in msg, msg


#: A subset of the table through every view: each passes its keywords to make_params.
VIEW_CASES = [
    ("dt", "1e-4", PTE),
    ("dt", True, PTE),
    ("t_final", 0.01 + 0j, PTE),
    ("n_agents", 2.0, PTE),
    ("check_assumptions", "False", PTE),
    ("obs_noise_shared", 1, PTE),
    ("u_max", [3.0] * 9 + [True], PTE),
    ("obs_delay", 1e3, VE),
    ("dt", 1e-300, VE),
    ("spr_rtol", "1e-9", PTE),
]


def _view(name, **cfg):
    if name == "parallel":
        return bcast_env.parallel_env(**cfg)
    if name == "aec":
        return bcast_env.env(**cfg)
    if name == "raw_aec":
        return bcast_env.raw_env(**cfg)
    if name == "central":
        return gymnasium.make(bcast_env.ENV_ID, **cfg)
    if name == "vector":
        return bcast_env.vector_env(2, **cfg)
    if name == "make_vec":
        return gymnasium.make_vec(bcast_env.ENV_ID, num_envs=2, **cfg)
    if name == "sb3":
        return vec_env(2, **cfg)
    raise AssertionError(name)


VIEWS = [
    "parallel",
    "aec",
    "raw_aec",
    "central",
    "vector",
    "make_vec",
    pytest.param("sb3", marks=pytest.mark.requires_sb3),
]


@pytest.mark.parametrize("view", VIEWS)
@pytest.mark.parametrize("keyword, value, exc", VIEW_CASES, ids=[f"{k}={v!r}" for k, v, _ in VIEW_CASES])
def test_every_view_rejects_through_make_params(view, keyword, value, exc):
    with pytest.raises(exc, match=re.escape(keyword)):
        _view(view, **_cfg_value(keyword, value))


@pytest.mark.parametrize(
    "factory, exc, name",
    [
        (lambda: bcast_env.vector_env(True, **SHORT), PTE, "num_envs"),
        (lambda: bcast_env.vector_env(2.0, **SHORT), PTE, "num_envs"),
        (lambda: bcast_env.vector_env(0, **SHORT), VE, "num_envs"),
        (lambda: bcast_env.vector_env(10**8, **SHORT), VE, "num_envs"),
        pytest.param(lambda: vec_env(True, **SHORT), PTE, "num_envs must be", marks=pytest.mark.requires_sb3),
        pytest.param(
            lambda: vec_env(10**8, **SHORT),
            VE,
            "n_copies (vec_env's num_envs) = ",
            marks=pytest.mark.requires_sb3,
        ),
        (lambda: core.reset(core.make_params(**SHORT), 10**8), VE, "n = 100000000"),
    ],
)
def test_batch_sizes_are_checked_before_allocating(factory, exc, name):
    with pytest.raises(exc, match=re.escape(name)):
        factory()


# ---------------------------------------------------------------- good values still pass
@pytest.mark.parametrize(
    "cfg, attr, expected",
    [
        (dict(dt=np.float32(1e-4)), "dt", float(np.float32(1e-4))),
        (dict(dt=np.float64(2e-4)), "dt", 2e-4),
        (dict(dt=Fraction(1, 10000)), "dt", 1e-4),
        (dict(dt=np.array(1e-4)), "dt", 1e-4),
        (dict(t_final=np.int64(1), dt=0.01), "t_final", 1.0),
        (dict(t_final=1), "t_final", 1.0),
        (dict(n_agents=np.int64(10)), "n_agents", 10),
        (dict(n_agents=np.uint8(10)), "n_agents", 10),
        (dict(check_assumptions=np.bool_(True)), "check_assumptions", True),
        (dict(obs_noise_shared=np.bool_(False), obs_noise_std=np.float32(0.5)), "obs_noise_shared", False),
        (dict(obs_noise_std=np.float16(0.5)), "obs_noise_std", 0.5),
        (dict(obs_delay=np.float64(1e-3)), "obs_delay", 1e-3),
        (dict(obs_delay=0.01), "obs_delay", 0.01),  # the whole episode is the largest delay
        (dict(spr_rtol=1e-3), "n_agents", 10),
    ],
)
def test_good_scalars_are_accepted(cfg, attr, expected):
    env = bcast_env.parallel_env(**{**SHORT, **cfg})
    got = getattr(env, attr)
    assert type(got) is type(expected)
    assert got == pytest.approx(expected, rel=1e-12, abs=1e-15)


@pytest.mark.parametrize(
    "u_max",
    [
        [3.0] * 10,
        [3] * 10,
        tuple([3.0] * 10),
        np.full(10, 3.0),
        np.full(10, 3, np.int32),
        np.full(10, 3.0, np.float32),
    ],
)
def test_good_arrays_are_accepted(u_max):
    env = bcast_env.parallel_env(u_max=u_max, x0=np.array([0, 0]), **SHORT)
    assert env.u_max.dtype == np.float64 and np.array_equal(env.u_max, np.full(10, 3.0))
    assert np.array_equal(env.x0, [0.0, 0.0])


def test_good_references_and_faults_are_accepted():
    env = bcast_env.parallel_env(
        reference=np.array([[0.0, 10.0], [0.005, 5.0]]),
        faults=[(np.int64(0), np.float32(0.005)), dict(agent=1, t_start=0, kind="stuck", value=np.int8(1))],
        **SHORT,
    )
    assert env.reference.pieces == ((0.0, 10.0), (0.005, 5.0))
    assert env.faults[0] == Fault(1, 0.0, "stuck", 1.0)  # sorted by start time
    assert env.faults[1].t_start == pytest.approx(0.005, rel=1e-7)  # float32(0.005)
    assert bcast_env.parallel_env(reference=np.float32(12.0), **SHORT).reference.pieces == ((0.0, 12.0),)


# ---------------------------------------------------------------- the helpers themselves
@pytest.mark.parametrize("value", NOT_REAL)
def test_check_real_rejects_non_reals(value):
    with pytest.raises(PTE, match=r"^speed must be .*got "):
        check_real("speed", value)


def test_check_real_ranges_and_huge_ints():
    assert check_real("x", 10**400, finite=False) == float("inf")
    with pytest.raises(VE, match="x must be a finite real number, got 1000"):
        check_real("x", 10**400)
    with pytest.raises(VE, match=r"x must be a finite real number > 0 and <= 1, got 0"):
        check_real("x", 0, minimum=0, strict_min=True, maximum=1)
    assert check_real("x", np.float32(0.5), minimum=0, maximum=1) == 0.5


@pytest.mark.parametrize("value", NOT_COUNT)
def test_check_count_rejects(value):
    with pytest.raises(PTE, match=r"^k must be an integer >= 1"):
        check_count("k", value)


@pytest.mark.parametrize("value", NOT_BOOL)
def test_check_bool_rejects(value):
    with pytest.raises(PTE, match=r"^flag must be True or False"):
        check_bool("flag", value)


@pytest.mark.parametrize("value", NOT_SEED)
def test_check_seed_rejects_types(value):
    with pytest.raises(PTE, match=r"^seed must be None or an integer >= 0"):
        check_seed("seed", value)


def test_check_seed_values():
    assert check_seed("seed", None) is None
    assert check_seed("seed", np.int64(7)) == 7 and type(check_seed("seed", np.int64(7))) is int
    with pytest.raises(VE, match="seed must be None or an integer >= 0, got -1"):
        check_seed("seed", -1)


@pytest.mark.parametrize(
    "value", [[1.0, "2"], [1.0, True], [[1.0], [np.bool_(True)]], [1.0, 1j], np.array(["1"]), np.array([1j])]
)
def test_real_array_rejects_hidden_non_reals(value):
    with pytest.raises(PTE, match="^arr must"):
        real_array("arr", value)


# ---------------------------------------------------------------- seeds on every path
@pytest.mark.parametrize("seed", NOT_SEED + [-1])
def test_reset_seeds_are_checked(seed):
    exc = VE if seed == -1 else PTE
    with pytest.raises(exc, match="seed"):
        bcast_env.parallel_env(**SHORT).reset(seed=seed)
    with pytest.raises(exc, match="seed"):
        gymnasium.make(bcast_env.ENV_ID, **SHORT).reset(seed=seed)
    with pytest.raises(exc, match="seed"):
        bcast_env.vector_env(2, **SHORT).reset(seed=seed if np.ndim(seed) == 0 else [seed, 1])
    if HAVE_SB3:
        with pytest.raises(exc, match="seed"):
            vec_env(1, **SHORT).seed(seed)
    with pytest.raises(exc, match="seed"):
        ASC.paper().reset(dt=1e-4, seed=seed)
    with pytest.raises(exc, match="seed"):
        bcast_env.rollout(bcast_env.parallel_env(**SHORT), ASC.paper(), seed=seed)


def test_numpy_integer_seeds_reproduce_int_seeds():
    env = bcast_env.parallel_env(obs_noise_std=0.5, **SHORT)
    a, _ = env.reset(seed=np.int64(3))
    b, _ = env.reset(seed=3)
    assert a["agent_0"][0] == b["agent_0"][0]
    vec = bcast_env.vector_env(2, obs_noise_std=0.5, **SHORT)
    o1, _ = vec.reset(seed=[np.int32(4), 5])
    o2, _ = vec.reset(seed=4)
    assert np.array_equal(o1, o2)


# ---------------------------------------------------------------- components
@pytest.mark.parametrize(
    "factory, exc, name",
    [
        (lambda: Plant([[True]], [1.0], [1.0]), PTE, "Plant: A"),
        (lambda: Plant([[-1.0]], ["1"], [1.0]), PTE, "Plant: b"),
        (lambda: Plant([[-1.0]], [1.0], [1j]), PTE, "Plant: c"),
        (lambda: Plant([[-1.0]], [1.0], [1.0], d="0"), PTE, "Plant: d"),
        (lambda: Plant([[-1.0]], [1.0], [1.0], d=False), PTE, "Plant: d"),
        (lambda: Plant.from_tf(["1"], [1.0, 2.0]), PTE, "Plant: num"),
        (lambda: Plant.from_tf([1.0], [1.0, True]), PTE, "Plant: den"),
        (lambda: Plant.from_tf([1j], [1.0, 2.0]), PTE, "Plant: num"),
        (lambda: Plant.paper(alpha1="98"), PTE, "Plant.paper: alpha1"),
        (lambda: Plant.paper(beta0=True), PTE, "Plant.paper: beta0"),
        (lambda: Plant.paper(alpha0=float("nan")), VE, "Plant.paper: alpha0"),
        (lambda: Plant.paper().discretize("1e-4"), PTE, "dt"),
        (lambda: Plant.paper().transfer("1j"), VE, "Plant.transfer: s"),
        (lambda: Plant.paper().transfer(complex("nan")), VE, "Plant.transfer: s must be finite"),
        (lambda: Levels("10"), VE, "Levels: pieces"),
        (lambda: Levels(True), VE, "Levels: pieces"),
        (lambda: Levels(10.0, kind="U_r"), VE, "Levels: kind"),
        (lambda: Levels(10.0, kind=["u_r"]), VE, "Levels: kind"),
        (lambda: Levels([(0.0, "1")]), PTE, "Levels: piece 0 level"),
        (lambda: Levels([(-1.0, 1.0)]), VE, "Levels: piece 0 t_start"),
        (lambda: Signal("10"), PTE, "Signal: fn"),
        (lambda: Fault(True, 0.1), PTE, "Fault: agent"),
        (lambda: Fault(0, "0.1"), PTE, "Fault: t_start"),
        (lambda: Fault(0, 0.1, "stuck", "1"), PTE, "Fault: value"),
        (lambda: Fault(0, 0.1, "stuck", 1 + 0j), PTE, "Fault: value"),
        (lambda: Fault(0, 0.1, np.str_("zero ")), VE, "Fault: kind"),
    ],
)
def test_component_constructors_reject(factory, exc, name):
    with pytest.raises(exc, match=re.escape(name)):
        factory()


@pytest.mark.parametrize(
    "fn, exc, match",
    [
        (lambda t: "10", PTE, r"reference: y_r\(0 s\)"),
        (lambda t: True, PTE, r"reference: y_r\(0 s\)"),
        (lambda t: 10 + 0j, PTE, r"reference: y_r\(0 s\)"),
        (lambda t: 1e31, VE, r"y_r\(0 s\) = 1e\+31, must be at most 1e\+30"),
    ],
)
def test_signal_values_are_checked(fn, exc, match):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", AssumptionWarning)
        with pytest.raises(exc, match=match):
            bcast_env.parallel_env(reference=fn, **SHORT)


def test_transfer_at_a_pole_is_a_value_error_not_linalgerror():
    plant = Plant.from_tf([50.0], [1.0, 50.0])
    with pytest.raises(ValueError, match=r"s = \(-50\+0j\) is a pole"):
        plant.transfer(-50.0)
    with pytest.raises(ValueError, match="is a pole"):
        plant.transfer(np.array([0.0, -50.0]))
    g = plant.transfer(-50.0 + 1e-9)  # near the pole: finite and large
    assert abs(g) == pytest.approx(5e10, rel=1e-5)
    assert plant.transfer(0.0) == pytest.approx(1.0, rel=1e-15)
    assert Plant.paper().transfer(np.int64(0)) == pytest.approx(1.0, rel=1e-12)


@pytest.mark.parametrize(
    "factory, exc, name",
    [
        (lambda: Integral(gains="5"), PTE, "gains"),
        (lambda: Integral(gains=[1.0, True]), PTE, "gains"),
        (lambda: Integral(gains=[1.0], anti_windup="False"), PTE, "anti_windup"),
        (lambda: Integral(gains=[1.0], anti_windup=0), PTE, "anti_windup"),
        (lambda: Integral(gains=[1.0], phi0="0"), PTE, "phi0"),
        (lambda: Integral(gains=[1.0], u_max=[1j]), PTE, "u_max"),
        (lambda: Integral(gains=[1.0], n_agents=1.0), PTE, "n_agents"),
        (lambda: Integral(gains=[1.0], dt="1e-4"), PTE, "dt"),
        (lambda: ASC(k_lower=["1"]), PTE, "k_lower"),
        (lambda: ASC(k_lower=[1.0], k_upper_on=[True]), PTE, "k_upper_on"),
        (lambda: ASC(k_lower=np.ones((2, 1), bool)), PTE, "k_lower"),
        (lambda: ASC.paper(n_agents=True), PTE, "n_agents"),
        (lambda: ASC.paper(n_agents=10.0), PTE, "n_agents"),
        (lambda: ASC.paper(dt=True), PTE, "dt"),
        (lambda: ASSC.paper(phi_n="0"), PTE, "phi_n"),
        (lambda: ASSC.paper(phi_p=0.06 + 0j), PTE, "phi_p"),
        (lambda: StochasticOnOff(gain_on="20"), PTE, "gain_on"),
        (lambda: StochasticOnOff(gain_on=True), PTE, "gain_on"),
        (lambda: StochasticOnOff(gain_off=-1.0), VE, "gain_off"),
        (lambda: StochasticOnOff(n_agents=np.bool_(True)), PTE, "n_agents"),
        (lambda: ASC.paper().reset(n_envs=True), PTE, "n_envs"),
        (lambda: ASC.paper().reset(n_envs=10**8), VE, "n_envs"),
        (lambda: ASC.paper().reset(dt="1e-4"), PTE, "dt"),
    ],
)
def test_policy_constructors_reject(factory, exc, name):
    with pytest.raises(exc, match=re.escape(name)):
        factory()


def test_policy_act_rejects_non_real_errors():
    pol = ASC.paper(dt=1e-4)
    pol.reset()
    with pytest.raises(PTE, match="^e must"):
        pol.act_array(np.array(["1"]))
    with pytest.raises(PTE, match="observation of agent_0"):
        pol.act({f"agent_{i}": ("0.1" if i == 0 else np.zeros(1)) for i in range(10)})
    u = pol.act_array(np.array([1], np.int64))  # integer errors are real numbers
    assert u.shape == (1, 10) and np.isfinite(u).all()


@pytest.mark.parametrize(
    "factory, exc, name",
    [
        (lambda: scenarios.long_condition_1(t_switch="1"), PTE, "t_switch"),
        (lambda: scenarios.long_condition_1(t_switch=True), PTE, "t_switch"),
        (lambda: scenarios.long_condition_2(t_fault=True), PTE, "t_fault"),
        (lambda: scenarios.long_condition_2(t_fault=-1.0), VE, "t_fault"),
        (lambda: scenarios.noisy_broadcast(std="0.3"), PTE, "std"),
        (lambda: scenarios.delayed_broadcast(delay=True), PTE, "delay"),
        (lambda: scenarios.many_agents(n_agents=True), PTE, "n_agents"),
        (lambda: scenarios.many_agents(n_agents=100.0), PTE, "n_agents"),
    ],
)
def test_scenario_keywords_reject(factory, exc, name):
    with pytest.raises(exc, match=re.escape(name)):
        factory()


# ---------------------------------------------------------------- times to steps
def test_grid_step_never_overflows():
    assert grid_step(1e308, 1e-4, limit=10) == 10
    assert grid_step(0.3, 0.1) == 3  # 2.9999999999999996 steps, kept on its step
    with pytest.raises(ValueError, match=r"more than the 9007199254740992 \(2\*\*53\)"):
        grid_step(1e308, 1e-4)
    assert grid_step(float(MAX_STEPS), 1.0) == MAX_STEPS


def test_the_largest_episode_is_accepted_and_one_more_step_is_not():
    p = core.make_params(dt=1.0, t_final=float(MAX_STEPS))
    assert p.n_steps == MAX_STEPS
    with pytest.raises(ValueError, match=r"dt = 1.0 s is too small for t_final = 9007199254740996.0 s"):
        core.make_params(dt=1.0, t_final=float(MAX_STEPS + 4))
    with pytest.raises(ValueError, match=r"dt = 1e-300 s is too small for t_final = 0.4 s: .*4e\+299 steps"):
        core.make_params(dt=1e-300)
    with pytest.raises(ValueError, match=r"too small for t_final = 1e\+308 s"):
        core.make_params(t_final=1e308)


def test_obs_delay_is_capped_by_the_episode_and_by_memory():
    with pytest.raises(
        ValueError, match=r"obs_delay must be a finite number >= 0 s and <= 0.002 s, got 1000.0"
    ):
        bcast_env.parallel_env(t_final=2e-3, obs_delay=1e3)
    with pytest.raises(
        ValueError, match=r"obs_delay = 150.0 s is 1500000 steps .* MAX_DELAY_STEPS = 1,000,000"
    ):
        core.make_params(t_final=200.0, obs_delay=150.0, reference=10.0)
    env = bcast_env.parallel_env(t_final=2e-3, obs_delay=2e-3)  # the whole episode: 21 floats
    assert env.core_state.buffer.shape == (1, 21)


def test_far_future_faults_and_pieces_are_accepted_and_never_fire():
    cfg = dict(reference=10.0, t_final=0.02)
    base = bcast_env.rollout(bcast_env.parallel_env(**cfg), ASC.paper())
    far = bcast_env.rollout(
        bcast_env.parallel_env(
            **{**cfg, "reference": [(0.0, 10.0), (1e308, 25.0)]},
            faults=[(i, 1e308) for i in range(10)] + [(0, 0.02, "stuck", 3.0)],  # at t_final: never fires
        ),
        ASC.paper(),
    )
    assert np.array_equal(base.e, far.e) and np.array_equal(base.u, far.u)
    p = core.make_params(faults=[(0, 1e308)], reference=[(0.0, 10.0), (1e308, 5.0)])
    assert p.fault_schedule.start.tolist() == [p.n_steps + 1]
    assert p.schedule.start_steps.tolist() == [[0, p.n_steps + 1]]


@pytest.mark.parametrize(
    "cfg",
    [
        dict(x0=[1e36, 0.0]),
        dict(x0=[0.0, 1e300]),
        dict(reference=1e37, u_max=1e37, check_assumptions=False),
        dict(faults=[(0, 0.005, "scale", 1e300)], reference=10.0),
        dict(faults=[(0, 0.005, "stuck", 1e300)], reference=10.0, check_assumptions=False),
        dict(obs_noise_std=1e37),
        dict(obs_noise_std=1e308),
    ],
)
def test_configs_that_could_overflow_float32_are_rejected_at_construction(cfg):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", AssumptionWarning)
        with pytest.raises(ValueError, match=r"can drive \|e\| to .* beyond the float32 range"):
            bcast_env.parallel_env(**{**SHORT, **cfg})


def test_error_bound_holds_on_the_paper_conditions():
    """The a-priori bound (2.0e5 on Condition 1) is above every |e| of the episode (max 28)."""
    for cfg in (scenarios.paper_condition_1(), scenarios.paper_condition_2()):
        p = core.make_params(**cfg)
        bound = core.error_bound(p.plant, p.x0, p.u_min, p.u_max, p.faults, p.reference, p.schedule)
        traj = bcast_env.rollout(bcast_env.parallel_env(**cfg), ASC.paper())
        assert np.abs(traj.e).max() <= bound < 1e6


def test_large_but_bounded_configs_run_finite():
    """x0 = 1e30 is accepted (bound 4.9e33 < 3.4e38) and the episode stays finite."""
    env = bcast_env.parallel_env(x0=[1e30, 0.0], t_final=0.005)
    obs, _ = env.reset()
    rewards = []
    while env.agents:
        obs, rew, *_ = env.step({a: np.ones(1, np.float32) for a in env.agents})
        rewards.append(rew["agent_0"])
    assert len(rewards) == 50 and np.isfinite(rewards).all()
    assert np.isfinite(env.state()).all() and abs(env.e) < 1e34


def test_spr_rtol_reaches_check_spr():
    """G = (s + 1e-7) / (s + 1): SPR by the default rtol (1e-9), undecidable within 1e-3."""
    plant = Plant.from_tf([1.0, 1e-7], [1.0, 1.0])
    env = bcast_env.parallel_env(plant=plant, reference=1e-7 * 5, **SHORT)
    assert env.n_agents == 10
    with pytest.raises(AssumptionError, match="Assumption 1.*undecidable"):
        bcast_env.parallel_env(plant=plant, reference=1e-7 * 5, spr_rtol=1e-3, **SHORT)


# ---------------------------------------------------------------- actions
BAD_ACTIONS = [
    (np.array([np.nan], np.float32), VE, "finite"),
    (np.array([np.inf]), VE, "finite"),
    (np.array([1.0, 2.0]), VE, r"shape \(1,\)"),
    (np.ones((1, 1)), VE, r"shape \(1,\)"),
    ("1.0", PTE, "real number"),
    (b"1", PTE, "real number"),
    (None, PTE, "real number"),
    (True, PTE, "real number"),
    (np.array([True]), PTE, "dtype bool"),
    (np.array([1 + 0j]), PTE, "dtype complex128"),
    (np.array(["1"]), PTE, "dtype <U1"),
    ([np.bool_(True)], PTE, "real numbers"),
]


@pytest.mark.parametrize("action, exc, match", BAD_ACTIONS, ids=[repr(a)[:24] for a, _, _ in BAD_ACTIONS])
def test_parallel_env_rejects_bad_actions(action, exc, match):
    env = bcast_env.parallel_env(n_agents=3, reference=5.0, **SHORT)
    env.reset()
    acts = {a: np.ones(1, np.float32) for a in env.agents}
    acts["agent_1"] = action
    with pytest.raises(exc, match=match) as info:
        env.step(acts)
    assert "agent_1" in str(info.value)
    assert env.t == 0.0  # nothing stepped


@pytest.mark.parametrize("action, exc, match", BAD_ACTIONS, ids=[repr(a)[:24] for a, _, _ in BAD_ACTIONS])
def test_aec_env_rejects_a_bad_action_at_its_step_and_stays_usable(action, exc, match):
    """agent_1's bad action raises at agent_1's step; agent_1 stays selected; agent_0's action
    is kept; a good action for agent_1 continues the cycle; the plant then steps with exactly
    the joint action a parallel env gets."""
    cfg = dict(n_agents=3, reference=5.0, **SHORT)
    aec = bcast_env.env(**cfg)
    aec.reset(seed=0)
    aec.step(np.array([0.5], np.float32))
    assert aec.agent_selection == "agent_1"
    for _ in range(2):  # twice: a repeated bad action is rejected the same way
        with pytest.raises(exc, match=match) as info:
            aec.step(action)
        assert "agent_1" in str(info.value)
        assert aec.agent_selection == "agent_1"
        assert aec.unwrapped.t == 0.0
    aec.step(np.array([1.5], np.float32))
    assert aec.agent_selection == "agent_2"
    aec.step(np.array([2.5], np.float32))
    assert aec.agent_selection == "agent_0"
    obs_aec, rew_aec, *_ = aec.last()

    par = bcast_env.parallel_env(**cfg)
    par.reset(seed=0)
    obs, rew, *_ = par.step({f"agent_{i}": np.array([v], np.float32) for i, v in enumerate([0.5, 1.5, 2.5])})
    assert obs_aec[0] == obs["agent_0"][0]
    assert rew_aec == rew["agent_0"]
    assert aec.unwrapped.t == pytest.approx(1e-4, rel=1e-12)


def test_aec_env_runs_to_truncation_after_bad_actions():
    aec = bcast_env.env(n_agents=2, reference=3.0, t_final=1e-3)
    aec.reset(seed=1)
    steps = 0
    for _agent in aec.agent_iter():
        _, _, term, trunc, _ = aec.last()
        if term or trunc:
            aec.step(None)
            continue
        if steps % 3 == 0:
            with pytest.raises(ValueError):
                aec.step(np.array([np.nan]))
        aec.step(np.array([1.0], np.float32))
        steps += 1
    assert steps == 20  # 10 plant steps x 2 agents
    assert aec.unwrapped.t == pytest.approx(1e-3, rel=1e-9)


@pytest.mark.parametrize(
    "action, exc",
    [(np.full(10, "1"), PTE), (np.ones(10, bool), PTE), (np.ones(10) + 0j, PTE), ([1.0] * 9 + [True], PTE)],
)
def test_array_views_reject_non_real_actions(action, exc):
    env = gymnasium.make(bcast_env.ENV_ID, **SHORT)
    env.reset(seed=0)
    with pytest.raises(exc, match="action"):
        env.step(action)
    vec = bcast_env.vector_env(2, **SHORT)
    vec.reset(seed=0)
    with pytest.raises(exc, match="actions"):
        vec.step(np.stack([action, action]) if isinstance(action, np.ndarray) else [action, action])
    if HAVE_SB3:
        sb3 = vec_env(1, **SHORT)
        sb3.seed(0)
        sb3.reset()
        with pytest.raises(exc, match="actions"):
            sb3.step(np.asarray(action).reshape(10, 1) if isinstance(action, np.ndarray) else action)
    par = bcast_env.parallel_env(**SHORT)
    par.reset(seed=0)
    with pytest.raises(exc, match="^u must"):
        par.step_array(action)
