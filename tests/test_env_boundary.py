"""Boundary behaviour of the env views: step counts, calls out of order, times off the grid."""

import pathlib
import re
import warnings

import gymnasium
import numpy as np
import pytest

import bcast_env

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
    [(3e-4, 1e-3, 4), (1e-4, 0.4, 4000), (1e-3, 0.01, 10), (3e-4, 0.9, 3000), (3e-4, 9e-4, 3)],
)
def test_n_steps_is_the_first_grid_step_at_or_after_t_final_in_every_view(dt, t_final, steps):
    """ceil(t_final / dt) up to a 1e-9 slack (0.9 / 3e-4 = 3000.0000000000005 gives 3000, not 3001),
    the same in every view and equal to the steps an episode runs."""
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
    with pytest.raises(RuntimeError, match=r"step\(\) called after the episode ended"):
        env.unwrapped.step(np.ones(10))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env.reset()
        env.unwrapped.step(np.ones(10))  # runs again after the reset
