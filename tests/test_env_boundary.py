"""Boundary behaviour of the env views: step counts, calls out of order, times off the grid."""

import pathlib
import re
import warnings

import gymnasium
import numpy as np
import pytest

import bcast_env
from bcast_env.env.tracking import CONFIG_ATTRS

DOC = pathlib.Path(__file__).resolve().parents[1] / "docs" / "env.md"


def _episode(env):
    """Steps of one episode of a Gymnasium env and the last info."""
    env.reset(seed=0)
    n = 0
    while True:
        _, _, _, truncated, info = env.step(np.ones(env.action_space.shape))
        n += 1
        if truncated:
            return n, info


@pytest.mark.parametrize(
    ("dt", "t_final", "steps"),
    [
        (3e-4, 1e-3, 4),
        (1e-4, 0.4, 4000),
        (1e-3, 0.01, 10),
        (3e-4, 0.9, 3000),
        (3e-4, 9e-4, 3),
        (1e-4, 1e-4, 1),
    ],
)
def test_n_steps_is_the_first_grid_step_at_or_after_t_final_in_every_view(dt, t_final, steps):
    """ceil(t_final / dt) up to a 1e-9 slack (0.9 / 3e-4 = 3000.0000000000005 gives 3000, not 3001),
    the same in every view and equal to the steps an episode runs; t_final = dt (the shortest
    episode allowed, t_final >= dt) is one step."""
    cfg = dict(dt=dt, t_final=t_final)
    env = gymnasium.make(bcast_env.ENV_ID, **cfg)
    assert env.unwrapped.n_steps == env.get_wrapper_attr("n_steps") == steps
    n, info = _episode(env)
    assert n == steps
    assert info["t"] == pytest.approx(steps * dt, rel=1e-12)
    assert bcast_env.parallel_env(**cfg).n_steps == steps
    assert bcast_env.env(**cfg).unwrapped.n_steps == steps
    venv = bcast_env.vector_env(2, **cfg)
    assert venv.n_steps == venv.episode_steps == steps
    assert bcast_env.vector_env(2, max_episode_steps=2, **cfg).n_steps == steps
    assert bcast_env.core.make_params(**cfg).n_steps == steps


def test_n_steps_is_read_only():
    env = gymnasium.make(bcast_env.ENV_ID, t_final=0.01).unwrapped
    with pytest.raises(AttributeError):
        env.n_steps = 5
    with pytest.raises(AttributeError):
        bcast_env.vector_env(1, t_final=0.01).n_steps = 5
    with pytest.raises(AttributeError, match="n_steps is fixed when the env is built"):
        bcast_env.parallel_env(t_final=0.01).n_steps = 5
    with pytest.raises(AttributeError, match="n_steps is fixed when the env is built"):
        bcast_env.env(t_final=0.01).unwrapped.n_steps = 5


@pytest.mark.parametrize("name", CONFIG_ATTRS)
def test_config_attributes_are_read_only_in_the_single_views(name):
    """The parallel env's config names were plain attributes: env.n_steps = 5 made rollout
    return 5 steps of a 100-step episode, env.dt = 1e-3 put a wrong info["t"], and
    SyncVectorEnv.set_attr("t_final", ...) was accepted on an outer wrapper and changed
    nothing, where the native vector env refuses it."""
    cfg = dict(t_final=0.01, obs_delay=2e-4)
    par = bcast_env.parallel_env(**cfg)
    before = getattr(par, name)
    with pytest.raises(AttributeError, match=f"{name} is fixed when the env is built"):
        setattr(par, name, 5)
    assert getattr(par, name) is before
    central = gymnasium.make(bcast_env.ENV_ID, **cfg)
    inner = central.unwrapped  # the central view forwards its parallel env's, read-only
    assert central.get_wrapper_attr(name) is getattr(inner.par, name)
    if name not in ("plant", "reference"):  # objects built anew by the second env
        assert np.array_equal(getattr(inner, name), before)
    with pytest.raises(AttributeError, match=f"{name} is fixed when the env is built"):
        setattr(inner, name, 5)
    sync = gymnasium.make_vec(bcast_env.ENV_ID, num_envs=2, vectorization_mode="sync", **cfg)
    with pytest.raises(AttributeError, match=f"{name} is fixed when the env is built"):
        sync.set_attr(name, 5)
    with pytest.raises(AttributeError, match=f"{name} is fixed when the vector env is built"):
        bcast_env.vector_env(2, **cfg).set_attr(name, 5)


def test_config_attributes_are_every_keyword_of_the_config():
    """Every keyword of the env's config (make_params' but spr_rtol, a tolerance of the
    check), and n_steps (t_final / dt), is a read-only name of the single views, and the
    vector env refuses to set each."""
    import inspect

    from bcast_env.env.vector import FIXED_ATTRS

    keywords = set(inspect.signature(bcast_env.core.make_params).parameters) - {"spr_rtol"}
    assert set(CONFIG_ATTRS) == keywords | {"n_steps"}
    assert len(CONFIG_ATTRS) == len(keywords) + 1  # no name twice
    assert keywords | {"spr_rtol", "channel"} <= FIXED_ATTRS


def test_rollout_and_infos_follow_the_params_after_a_refused_assignment():
    env = bcast_env.parallel_env(t_final=0.01)
    for name, value in (("n_steps", 5), ("dt", 1e-3)):
        with pytest.raises(AttributeError):
            setattr(env, name, value)
    traj = bcast_env.rollout(env, bcast_env.policies.ASC.paper())
    assert len(traj.t) == 100 and traj.t[-1] == pytest.approx(99e-4, rel=1e-12)
    env.reset(seed=0)
    infos = env.step({a: np.ones(1, np.float32) for a in env.agents})[4]
    assert infos["agent_0"]["t"] == pytest.approx(1e-4, rel=1e-12)  # dt = 1e-4 s, as built


def test_x0_is_read_only_in_every_view_and_the_callers_array_stays_writable():
    """The error bound is checked for the configured x0 at construction; an in-place write to
    env.x0 (the params' array) used to start the next episode from a state no check had seen."""
    x0 = np.zeros(2)
    env = bcast_env.parallel_env(x0=x0, t_final=0.01)
    assert x0.flags.writeable and env.x0 is not x0
    with pytest.raises(ValueError, match="read-only"):
        env.x0[0] = 1e30
    env.reset(seed=0)
    np.testing.assert_array_equal(env.state()[:2], [0.0, 0.0])
    for params in (
        bcast_env.core.make_params(),
        bcast_env.vector_env(2, t_final=0.01).params,
        gymnasium.make(bcast_env.ENV_ID, t_final=0.01).unwrapped.par.params,
    ):
        assert not params.x0.flags.writeable


def test_the_step_count_example_of_docs_env_md_runs():
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(), flags=re.S)
    block = next(b for b in blocks if "max_episode_steps=n" in b)
    ns: dict = {}
    exec(compile(block, "docs/env.md step-count block", "exec"), ns)
    assert ns["n"] == 4
    n, info = _episode(ns["env"])
    assert n == 4
    assert info["t"] == pytest.approx(0.0012, rel=1e-12)


def test_central_step_before_reset_says_reset_was_not_called():
    env = gymnasium.make(bcast_env.ENV_ID, t_final=0.01)
    with pytest.raises(RuntimeError, match=r"^step\(\) called before reset\(\); call reset\(\) first$"):
        env.unwrapped.step(np.ones(10))
    env.reset(seed=0)
    for _ in range(100):
        env.unwrapped.step(np.ones(10))
    ended = r"^step\(\) called after the episode ended \(100 steps, t = 0\.01 s\); call reset\(\)$"
    with pytest.raises(RuntimeError, match=ended):
        env.unwrapped.step(np.ones(10))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env.reset()
        env.unwrapped.step(np.ones(10))  # runs again after the reset


def _build(view, **cfg):
    if view == "parallel":
        return bcast_env.parallel_env(**cfg)
    if view == "central":
        return gymnasium.make(bcast_env.ENV_ID, **cfg)
    if view == "vector":
        return bcast_env.vector_env(2, **cfg)
    pytest.importorskip("stable_baselines3")
    from bcast_env import sb3

    return sb3.vec_env(1, **cfg)


@pytest.mark.parametrize("view", ["parallel", "central", "vector", "sb3"])
@pytest.mark.parametrize(
    ("delay", "message"),
    [
        (5e-5, r"obs_delay = 5e-05 s is 0\.5 steps of dt = 0\.0001 s, not a whole number; it is "
         r"rounded to 0 steps: the observations are not delayed at all"),
        (3.5e-4, r"obs_delay = 0\.00035 s is 3\.5 steps of dt = 0\.0001 s, not a whole number; it "
         r"is rounded to 4 steps \(0\.0004 s\)"),
        (1.2e-4, r"obs_delay = 0\.00012 s is 1\.2 steps .* rounded to 1 steps \(0\.0001 s\)"),
    ],
)  # fmt: skip
def test_an_obs_delay_off_the_step_grid_warns_with_the_steps_used(view, delay, message):
    with pytest.warns(bcast_env.dynamics.TimeGridWarning, match=message):
        _build(view, obs_delay=delay, t_final=0.01, dt=1e-4)


@pytest.mark.parametrize("delay", [0.0, 1e-4, 3e-4, 7e-4, 0.01, np.float64(5e-4)])
def test_an_obs_delay_on_the_grid_does_not_warn(delay):
    """3e-4 / 1e-4 = 2.9999999999999996 and 7e-4 / 1e-4 = 6.999999999999999: on the grid."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for view in ("parallel", "central", "vector"):
            _build(view, obs_delay=delay, t_final=0.01, dt=1e-4)


def test_the_rounded_obs_delay_is_the_delay_that_runs():
    """obs_delay = 3.5e-4 s at dt = 1e-4 s observes e four steps late, as obs_delay = 4e-4 s."""
    cfg = dict(t_final=0.002, dt=1e-4, reference=10.0)
    with pytest.warns(bcast_env.dynamics.TimeGridWarning):
        half = bcast_env.vector_env(1, obs_delay=3.5e-4, **cfg)
    four = bcast_env.vector_env(1, obs_delay=4e-4, **cfg)
    none = bcast_env.vector_env(1, **cfg)
    assert half.params.channel.delay_steps == 4
    runs = []
    for env in (half, four, none):
        obs, _ = env.reset(seed=0)
        seen = [float(obs[0, 0])]
        for _ in range(8):
            seen.append(float(env.step(np.full((1, 10), 1.0))[0][0, 0]))
        runs.append(seen)
    assert runs[0] == runs[1]
    assert runs[0][4:] == runs[2][:5]  # exactly: the same e, four steps late
    assert runs[0][:4] == [runs[2][0]] * 4  # e(0) until the delay has passed


def test_copies_of_an_env_keep_x0_and_the_bounds_read_only():
    """pickle's and deepcopy's arrays are writable: copy.deepcopy(env).x0[0] = 1e30 (or a
    an unpickled env's) changed its params, the state the construction's checks had not seen."""
    import copy
    import pickle

    env = bcast_env.parallel_env(t_final=0.01)
    env.reset(seed=0)
    start = env.state()
    for clone in (copy.deepcopy(env), pickle.loads(pickle.dumps(env))):
        p = clone.params
        for arr in (p.x0, p.u_min, p.u_max, p.disc.Ad, p.disc.Bd, p.disc.Iy_x):
            with pytest.raises(ValueError, match="read-only"):
                arr[0] = 1e30
        clone.reset(seed=0)
        np.testing.assert_array_equal(clone.state(), start)
