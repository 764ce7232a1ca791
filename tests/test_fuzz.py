"""Fuzzing the boundary with hypothesis: random configs (good values mixed with strings, bools,
complex numbers, None, NaN/inf, huge and far-future values) through the parallel, AEC, central
(``gymnasium.make``) and vector views, and random ``step`` actions.

What may happen, and nothing else:

* construction raises ``ValueError`` (its subclasses ``AssumptionError`` and
  ``ParameterTypeError`` included) or succeeds, warning only with ``AssumptionWarning``;
* an accepted config runs a short episode with finite observations, rewards and infos, warning
  only with ``AssumptionWarning`` / ``ActionBoundsWarning``; a ``FloatingPointError`` is
  allowed only for a plant that is not Hurwitz (possible only with ``check_assumptions=False``,
  documented in the env's spec table);
* a step with a bad action raises ``ValueError`` or ``KeyError`` and changes nothing (the next
  valid step proceeds from the same time).

The examples are derandomized by the suite's default Hypothesis profile (the same examples on
every run; ``--hypothesis-profile=explore`` draws fresh ones, tests/conftest.py); no deadline.
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import gymnasium
import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

import bcast_env
from bcast_env import ActionBoundsWarning, AssumptionWarning, Levels, Plant, PlantGenerated
from bcast_env.dynamics import TimeGridWarning

FUZZ = settings(
    max_examples=60,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)

ALLOWED_WARNINGS = (AssumptionWarning, ActionBoundsWarning, TimeGridWarning)
MAX_STEPS_RUN = 25

PLANTS = [
    Plant.paper(),
    Plant.from_tf([50.0], [1.0, 50.0]),
    Plant.from_tf([1.0, 3.0], [1.0, 3.0, 2.0]),  # (s + 3) / ((s + 1)(s + 2)): SPR
    Plant.from_tf([1.0], [1.0, 2.0, 1.0]),  # relative degree 2: not SPR, Hurwitz
    Plant.from_tf([1.0], [1.0, -1.0]),  # unstable: not SPR, not Hurwitz
]

junk = st.one_of(
    st.none(),
    st.booleans(),
    st.text(max_size=3),
    st.binary(max_size=2),
    st.complex_numbers(max_magnitude=10, allow_nan=False),
    st.sampled_from([np.bool_(True), np.complex64(1.0), "0.1", "False", b"1", object(), {}, [None]]),
)
any_number = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(-1e40, 1e40),
    st.integers(-(10**400), 10**400),
    st.sampled_from([0, -1, 1e308, -1e308, 1e-300, np.float32(0.5), np.int64(3)]),
)


BAD_SIGNALS = [lambda t: 1e31, lambda t: "x", lambda t: float("nan"), lambda t: True]


def _per_agent(draw, lo: float, hi: float, m: int):
    """A scalar, a list of ``m`` values or an array (float32 or int) in ``[lo, hi]``."""
    kind = draw(st.sampled_from(["scalar", "list", "array32", "numpy"]))
    if kind == "scalar":
        return draw(st.floats(lo, hi))
    values = draw(st.lists(st.floats(lo, hi), min_size=m, max_size=m))
    if kind == "list":
        return values
    return np.array(values, np.float32) if kind == "array32" else np.float64(values[0])


@st.composite
def good_configs(draw) -> dict[str, Any]:
    """A config built to be valid (each keyword present or left at its default), with a few
    edge values (far-future faults and pieces, large x0, delay up to t_final)."""
    cfg: dict[str, Any] = {}
    plant = draw(st.sampled_from(PLANTS))
    spr = bool(bcast_env.check_spr(plant).is_spr)
    if not spr or draw(st.booleans()):
        cfg["plant"] = plant
    if not spr:
        cfg["check_assumptions"] = draw(st.sampled_from([False, np.bool_(False)]))
    elif draw(st.booleans()):
        cfg["check_assumptions"] = draw(st.sampled_from([True, np.bool_(True)]))
    m = draw(st.integers(1, 12) | st.sampled_from([np.int64(4), np.uint8(2)]))
    cfg["n_agents"] = m
    lo = _per_agent(draw, -2.0, 0.0, int(m))
    hi = _per_agent(draw, 0.5, 5.0, int(m))
    cfg["u_min"], cfg["u_max"] = lo, hi
    dt = draw(st.sampled_from([1e-4, 5e-4, 1e-3]) | st.floats(1e-5, 1e-3))
    t_final = draw(st.floats(max(dt, 1e-3), 5e-3))
    cfg["dt"], cfg["t_final"] = dt, t_final
    lo_sum = float(np.sum(np.broadcast_to(lo, (int(m),))))
    hi_sum = float(np.sum(np.broadcast_to(hi, (int(m),))))
    g0 = plant.dc_gain
    level = st.floats(lo_sum, hi_sum).map(lambda u: u * g0)
    n_pieces = draw(st.integers(1, 3))
    times = sorted(
        draw(
            st.lists(
                st.floats(1e-4, t_final) | st.just(1e308),
                min_size=n_pieces - 1,
                max_size=n_pieces - 1,
                unique=True,
            )
        )
    )
    pieces = [(0.0, draw(level))] + [(t, draw(level)) for t in times]
    cfg["reference"] = draw(
        st.sampled_from(
            [
                pieces[0][1],
                pieces,
                Levels(pieces),
                PlantGenerated(pieces),
                lambda t: pieces[0][1] + math.sin(t),
            ]
        )
    )
    cfg["faults"] = draw(
        st.lists(
            st.tuples(
                st.integers(0, int(m) - 1),
                st.floats(0.0, t_final) | st.just(1e308),
                st.sampled_from(["zero", "stuck", "scale"]),
                st.floats(0.0, 3.0),
            ),
            max_size=4,
        )
    )
    if draw(st.booleans()):
        cfg["x0"] = draw(
            st.lists(st.floats(-1e3, 1e3) | st.just(1e30), min_size=plant.n_states, max_size=plant.n_states)
        )
    if draw(st.booleans()):
        cfg["obs_noise_std"] = draw(st.floats(0.0, 2.0))
        cfg["obs_noise_shared"] = draw(st.booleans())
    if draw(st.booleans()):
        cfg["obs_delay"] = draw(st.floats(0.0, t_final))
    if draw(st.booleans()):
        cfg["spr_rtol"] = draw(st.floats(1e-12, 1e-3))
    return cfg


KEYWORDS = [
    "plant", "n_agents", "u_min", "u_max", "dt", "t_final", "reference", "faults", "x0",
    "check_assumptions", "obs_noise_std", "obs_noise_shared", "obs_delay", "spr_rtol",
]  # fmt: skip
BAD_VALUES = st.one_of(
    junk,
    any_number,
    st.sampled_from(
        [[("0", 1.0)], [(0, 0.1, "stuck", "1")], [[1.0, True]], [1e36, 1e36], [(0, 1e308, "zero")]]
    ),
    st.sampled_from(BAD_SIGNALS),
)
#: a valid config (half the examples) or one with a keyword replaced by junk or an arbitrary value
configs = st.one_of(
    good_configs(),
    st.tuples(good_configs(), st.sampled_from(KEYWORDS), BAD_VALUES).map(lambda c: {**c[0], c[1]: c[2]}),
)


def _check_warnings(record: list[warnings.WarningMessage]) -> None:
    for w in record:
        if issubclass(w.category, ALLOWED_WARNINGS):
            continue
        if "WARN:" in str(w.message) and "gymnasium" in w.filename:  # the passive env checker
            continue
        raise AssertionError(f"undocumented warning {w.category.__name__}: {w.message}")


def _build(view: str, cfg: dict[str, Any]):
    if view == "parallel":
        return bcast_env.parallel_env(**cfg)
    if view == "aec":
        return bcast_env.env(**cfg)
    if view == "central":
        return gymnasium.make(bcast_env.ENV_ID, **cfg)
    return bcast_env.vector_env(2, **cfg)


def _hurwitz(cfg: dict[str, Any]) -> bool:
    plant = cfg.get("plant", PLANTS[0])
    return bool(np.linalg.eigvals(plant.A).real.max() < 0)


def _finite_info(info: dict) -> None:
    for key, value in info.items():
        arr = np.asarray(value, dtype=np.float64)
        assert np.isfinite(arr).all(), (key, value)


def _episode(view: str, env, rng: np.random.Generator) -> int:
    """Up to MAX_STEPS_RUN steps with random actions in and around the bounds; returns the
    number of plant steps."""
    par = env.unwrapped.par if view == "central" else env.unwrapped if view != "vector" else None
    env.reset(seed=int(rng.integers(1000)))
    lo, hi = (env.params.u_min, env.params.u_max) if view == "vector" else (par.u_min, par.u_max)
    steps = 0
    for _ in range(MAX_STEPS_RUN):
        u = rng.uniform(lo - 0.5, hi + 0.5).astype(np.float32)
        if view == "parallel":
            if not env.agents:
                break
            obs, rew, term, trunc, info = env.step(
                {a: u[i : i + 1] for i, a in enumerate(env.possible_agents)}
            )
            assert all(np.isfinite(o).all() for o in obs.values())
            assert all(math.isfinite(r) for r in rew.values())
            for i in info.values():
                _finite_info(i)
        elif view == "aec":
            if not env.agents or any(env.truncations.values()):
                with pytest.raises(ValueError, match="truncated .* must be None"):
                    env.step(u[:1])
                break
            for i in range(len(env.agents)):
                env.step(u[i : i + 1])
            o, r, term, trunc, i = env.last()
            assert np.isfinite(o).all() and math.isfinite(r)
            _finite_info(i)
        elif view == "central":
            if not par.agents:
                break
            obs, rew, term, trunc, info = env.step(u)
            assert np.isfinite(obs).all() and math.isfinite(rew)
            _finite_info(info)
        else:
            obs, rew, term, trunc, info = env.step(np.stack([u, u]))
            assert np.isfinite(obs).all() and np.isfinite(rew).all()
            _finite_info({k: v for k, v in info.items() if not k.startswith("_")})
            if trunc.any():  # the plant stepped: count it, then stop (the next step autoresets)
                steps += 1
                break
        steps += 1
    return steps


@pytest.mark.parametrize("view", ["parallel", "aec", "central", "vector"])
@FUZZ
@given(cfg=configs, seed=st.integers(0, 2**32 - 1))
def test_fuzz_configs(view, cfg, seed):
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        try:
            env = _build(view, cfg)
        except ValueError as exc:
            _check_warnings(record)
            event(f"rejected: {type(exc).__name__}")
            return
        _check_warnings(record)
        record.clear()
        try:
            steps = _episode(view, env, np.random.default_rng(seed))
            event("accepted: finite episode")
            assert steps >= 1
        except FloatingPointError:
            assert not _hurwitz(cfg), "FloatingPointError for a Hurwitz plant: the config should be rejected"
            event("accepted: FloatingPointError (plant not Hurwitz)")
        _check_warnings(record)


# ---------------------------------------------------------------- actions
actions = st.one_of(
    st.floats(-1.0, 4.0).map(lambda v: np.array([v], np.float32)),
    st.floats(-1.0, 4.0),
    st.integers(-1, 4),
    st.sampled_from(
        [
            np.array([np.nan]),
            np.array([np.inf], np.float32),
            np.array([1.0, 2.0]),
            np.ones((1, 1)),
            np.array([True]),
            np.array([1 + 0j]),
            np.array(["1"]),
            np.array([1.0], dtype=object),
            [1.0],
            [True],
            (1.0,),
        ]
    ),
    junk,
    any_number,
)

CFG = dict(n_agents=3, reference=5.0, t_final=2e-3)


def _valid(n: int) -> np.ndarray:
    return np.ones(n, np.float32)


@FUZZ
@given(seq=st.lists(st.tuples(st.integers(0, 2), actions), min_size=1, max_size=10))
def test_fuzz_parallel_actions(seq):
    env = bcast_env.parallel_env(**CFG)
    env.reset(seed=0)
    for agent, action in seq:
        acts = {a: np.ones(1, np.float32) for a in env.agents}
        acts[f"agent_{agent}"] = action
        t = env.t
        with warnings.catch_warnings(record=True) as record:
            warnings.simplefilter("always")
            try:
                obs, rew, *_ = env.step(acts)
            except (ValueError, KeyError):
                assert env.t == t
                event("rejected")
                continue
        _check_warnings(record)
        assert env.t == pytest.approx(t + 1e-4, rel=1e-9)
        assert np.isfinite(obs["agent_0"]).all() and math.isfinite(rew["agent_0"])
        if not env.agents:
            env.reset()


@FUZZ
@given(seq=st.lists(actions, min_size=1, max_size=12))
def test_fuzz_aec_actions(seq):
    env = bcast_env.env(**CFG)
    env.reset(seed=0)
    for action in seq:
        selected, t = env.agent_selection, env.unwrapped.t
        with warnings.catch_warnings(record=True) as record:
            warnings.simplefilter("always")
            try:
                env.step(action)
            except (ValueError, KeyError):
                assert env.agent_selection == selected and env.unwrapped.t == t
                env.step(_valid(1))  # the same agent continues the cycle
        _check_warnings(record)
        o, r, term, trunc, info = env.last()
        assert np.isfinite(o).all() and math.isfinite(r)
        if not env.agents or all(env.truncations.values()):
            env.reset()


@pytest.mark.parametrize("view", ["central", "vector"])
@FUZZ
@given(seq=st.lists(actions | st.lists(st.floats(-1.0, 4.0) | junk, min_size=3, max_size=3), max_size=8))
def test_fuzz_array_actions(view, seq):
    env = gymnasium.make(bcast_env.ENV_ID, **CFG) if view == "central" else bcast_env.vector_env(2, **CFG)
    env.reset(seed=0)
    k = 0
    for action in seq:
        a = action
        if view == "vector" and isinstance(action, list) and len(action) == 3:
            a = [action, action]
        with warnings.catch_warnings(record=True) as record:
            warnings.simplefilter("always")
            try:
                obs, rew, term, trunc, info = env.step(a)
            except (ValueError, KeyError):
                continue
        _check_warnings(record)
        k += 1
        assert np.isfinite(obs).all() and np.isfinite(rew).all()
        if np.any(trunc):
            env.reset()
            k = 0
    t = env.unwrapped.par.t if view == "central" else env.core_state.k * env.params.dt
    assert t == pytest.approx(k * 1e-4, rel=1e-9, abs=1e-12)
