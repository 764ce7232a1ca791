"""The AEC env, with and without the order-enforcing wrapper: ``step``, ``last`` and
``observe`` before ``reset``, and ``step`` and ``last`` once no agent is left, raise
``RuntimeError`` in the parallel env's words; the normal protocol (``step(None)`` for each
truncated agent while agents remain) and PettingZoo's api_test and seed_test are unchanged."""

import re

import numpy as np
import pytest
from pettingzoo import AECEnv
from pettingzoo.test import api_test, seed_test

import bcast_env
from bcast_env.env.tracking import BroadcastTrackingAEC

SHORT = dict(t_final=0.001)  # 10 steps
MAKERS = pytest.mark.parametrize("make", [bcast_env.raw_env, bcast_env.env], ids=["raw_env", "env"])
BEFORE = "called before reset(); call reset() first"
ENDED = re.escape("called after the episode ended (10 steps, t = 0.001 s); call reset()")


def _run_episode(aec) -> None:
    for agent in aec.agent_iter():
        _, _, term, trunc, _ = aec.last()
        aec.step(None if term or trunc else aec.action_space(agent).sample())


@MAKERS
def test_before_reset(make):
    aec = make(**SHORT)
    with pytest.raises(RuntimeError, match=re.escape(f"step() {BEFORE}")):
        aec.step(np.ones(1, np.float32))
    with pytest.raises(RuntimeError, match=re.escape(f"last() {BEFORE}")):
        aec.last()
    with pytest.raises(RuntimeError, match=re.escape(f"observe() {BEFORE}")):
        aec.observe("agent_0")
    aec.reset(seed=0)  # nothing was changed: the env runs
    _run_episode(aec)
    assert aec.agents == []


def test_same_words_as_parallel():
    par = bcast_env.parallel_env(**SHORT)
    with pytest.raises(RuntimeError) as par_before:
        par.step({})
    for make in (bcast_env.raw_env, bcast_env.env):
        with pytest.raises(RuntimeError) as aec_before:
            make(**SHORT).step(None)
        assert str(aec_before.value) == str(par_before.value)
    par.reset(seed=0)
    while par.agents:
        par.step({a: np.ones(1, np.float32) for a in par.agents})
    with pytest.raises(RuntimeError) as par_ended:
        par.step({})
    for make in (bcast_env.raw_env, bcast_env.env):
        aec = make(**SHORT)
        aec.reset(seed=0)
        _run_episode(aec)
        with pytest.raises(RuntimeError) as aec_ended:
            aec.step(None)
        assert str(aec_ended.value) == str(par_ended.value)


@MAKERS
@pytest.mark.parametrize(
    "action", [None, np.array([np.nan]), np.ones(1, np.float32)], ids=["None", "nan", "valid"]
)
def test_after_end(make, action):
    aec = make(**SHORT)
    aec.reset(seed=0)
    _run_episode(aec)
    final = aec.observe("agent_0")  # observe after the end: the final observation, as before
    with pytest.raises(RuntimeError, match=f"step\\(\\) {ENDED}"):
        aec.step(action)
    with pytest.raises(RuntimeError, match=f"last\\(\\) {ENDED}"):
        aec.last()
    np.testing.assert_array_equal(aec.observe("agent_0"), final)
    aec.reset(seed=0)  # a reset continues
    fresh = make(**SHORT)
    fresh.reset(seed=0)
    np.testing.assert_array_equal(aec.last()[0], fresh.last()[0])


@MAKERS
def test_dead_steps_while_agents_remain(make):
    """At the last plant step every agent is truncated; each ``step(None)`` retires one and
    the others stay (the AEC protocol), only the step after the last one raises."""
    aec = make(**SHORT)
    aec.reset(seed=0)
    while not any(aec.truncations.values()):
        aec.step(np.ones(1, np.float32))
    n = len(aec.agents)
    assert n == 10
    for left in range(n - 1, -1, -1):
        assert aec.last()[3]
        aec.step(None)
        assert len(aec.agents) == left
    with pytest.raises(RuntimeError, match=ENDED):
        aec.step(None)


@pytest.mark.filterwarnings("ignore:Observation is a single number")
@pytest.mark.filterwarnings("ignore:Agent's m.* observation space value is")
@MAKERS
def test_pettingzoo_api_and_seed(make):
    api_test(make(t_final=0.01), num_cycles=50)
    seed_test(lambda: make(obs_noise_std=0.1, t_final=0.01), num_cycles=50)


def test_wrapper_str_unchanged():
    assert str(bcast_env.env(**SHORT)) == str(bcast_env.raw_env(**SHORT)) == "broadcast_tracking_v0"


@pytest.mark.parametrize("call", ["step", "last", "observe"])
def test_the_wrapper_refuses_before_its_own_reset_when_the_wrapped_env_was_reset(call):
    e = bcast_env.env(t_final=1e-3)
    e.env.reset(seed=0)  # the raw AEC env only: PettingZoo's wrapper has not been reset
    with pytest.raises(RuntimeError, match=rf"^{call}\(\) called before reset\(\); call reset\(\) first"):
        if call == "step":
            e.step(np.array([1.0], np.float32))
        elif call == "last":
            e.last()
        else:
            e.observe("agent_0")


def test_an_action_buffer_reused_across_the_agents_steps_gives_each_agent_its_own_value():
    """PettingZoo's conversion keeps the action objects until the plant steps: a buffer
    reused for three agents reached the plant three times with its last value, and a NaN
    written into an accepted action failed the last agent's step, and every retry, until
    reset. The env keeps the checked values."""
    env = bcast_env.env(t_final=1e-3, n_agents=3, u_max=20.0, reference=5.0)
    env.reset(seed=0)
    buf = np.zeros(1, np.float32)
    for v in (0.0, 1.0, 2.0):
        buf[0] = v
        env.step(buf)
    assert [env.infos[a]["u_commanded"] for a in env.possible_agents] == [0.0, 1.0, 2.0]
    a0 = np.array([1.0])
    env.step(a0)
    a0[0] = np.nan  # after it was accepted
    env.step(np.array([1.0]))
    env.step(np.array([1.0]))
    assert env.infos["agent_0"]["u_commanded"] == 1.0


def test_a_failed_first_reset_leaves_the_env_not_reset_with_the_documented_error():
    env = bcast_env.env()
    with pytest.raises(ValueError, match="seed"):
        env.reset(seed=-1)
    for call in (lambda: env.step(np.ones(1, np.float32)), env.last):
        with pytest.raises(RuntimeError, match=r"call reset\(\)"):
            call()
    env.reset(seed=0)
    assert env.last()[1] == 0.0 and type(env.last()[1]) is float  # a float from the start
    assert all(type(r) is float for r in env.rewards.values())
    for _ in range(13):  # a cycle and three agents of the next (PettingZoo clears rewards there)
        env.step(np.ones(1, np.float32))
        assert all(type(r) is float for r in env.rewards.values())


def test_pettingzoos_conversions_and_wrappers_give_the_parallel_envs_numbers():
    """The parallel env against PettingZoo's round trips of it (``aec_to_parallel`` of the AEC
    env, of ``parallel_to_aec`` of the parallel env, of the AEC env under
    ``ClipOutOfBoundsWrapper`` and ``AssertOutOfBoundsWrapper``): the same observations,
    rewards, truncations and applied inputs, bit for bit (tolerance 0), with shared noise and a
    fault, over a whole episode and the next reset, for the same seed and actions."""
    from pettingzoo.utils.conversions import aec_to_parallel, parallel_to_aec
    from pettingzoo.utils.wrappers import AssertOutOfBoundsWrapper, ClipOutOfBoundsWrapper

    cfg = dict(SHORT, obs_noise_std=0.2, faults=[bcast_env.Fault(2, 4e-4, "stuck", 1.0)])
    makers = {
        "parallel_env": lambda: bcast_env.parallel_env(**cfg),
        "aec_to_parallel(env)": lambda: aec_to_parallel(bcast_env.env(**cfg)),
        "round trip": lambda: aec_to_parallel(parallel_to_aec(bcast_env.parallel_env(**cfg))),
        "clip": lambda: aec_to_parallel(ClipOutOfBoundsWrapper(bcast_env.raw_env(**cfg))),
        "assert": lambda: aec_to_parallel(AssertOutOfBoundsWrapper(bcast_env.raw_env(**cfg))),
    }
    runs = {}
    for name, make in makers.items():
        env, rng, rows = make(), np.random.default_rng(1), []
        obs, _ = env.reset(seed=5)
        rows.append([obs[a][0] for a in env.possible_agents])
        while env.agents:
            acts = {a: rng.uniform(0.0, 3.0, 1).astype(np.float32) for a in env.agents}
            obs, rew, term, trunc, info = env.step(acts)
            for a in env.possible_agents:
                rows.append([obs[a][0], rew[a], term[a], trunc[a], info[a]["u_applied"]])
        obs, _ = env.reset()  # the next episode's noise continues the seeded stream
        rows.append([obs[a][0] for a in env.possible_agents])
        runs[name] = rows
    want = runs.pop("parallel_env")
    assert len(want) == 2 + 10 * 10
    for name, got in runs.items():
        assert got == want, name


class _PettingZooDeadStep(BroadcastTrackingAEC):
    """The AEC env with PettingZoo's own ``_was_dead_step`` and a clear of every reward at each
    call (float zeros): what the env's own ``O(1)`` dead step must reproduce."""

    def _was_dead_step(self, action):
        AECEnv._was_dead_step(self, action)

    def _clear_rewards(self):
        for agent in self.rewards:
            self.rewards[agent] = 0.0


def _aec_trace(aec, seed):
    """Everything an AEC loop sees, at every turn: the selection, ``last()``, the agents and
    the four dicts (``repr``: 0.0 and -0.0, floats and ints differ)."""
    aec.reset(seed=seed)
    rng = np.random.default_rng(seed)
    trace = []
    for agent in aec.agent_iter():
        obs, reward, term, trunc, info = aec.last()
        trace.append(
            repr((agent, obs, reward, term, trunc, info, list(aec.agents), aec.rewards))
            + repr((aec._cumulative_rewards, aec.terminations, aec.truncations))
        )
        aec.step(None if term or trunc else rng.uniform(-1, 4, 1).astype(np.float32))
    trace.append(repr((aec.agent_selection, aec.agents, aec.rewards, aec.infos)))
    return trace


@pytest.mark.parametrize("n_agents", [1, 2, 7, 40])
def test_ending_an_episode_retires_the_agents_as_pettingzoos_dead_step_does(n_agents):
    """The last cycle's truncated agents leave one per ``step(None)``: the env's dead step (one
    truncated agent found and one clear of the rewards per agent, not a pass over every agent
    left) gives PettingZoo's selections, ``last()`` values, agents and dicts at every turn, over
    episodes back to back and after a reset in the middle of the ending."""
    config = dict(
        n_agents=n_agents, t_final=0.0005, reference=0.9 * n_agents, faults=[(0, 0.0002, "stuck", 0.9)]
    )
    ours = bcast_env.raw_env(**config)
    theirs = _PettingZooDeadStep(bcast_env.parallel_env(**config))
    with pytest.warns(bcast_env.ActionBoundsWarning):
        for seed in (0, 1):
            assert _aec_trace(ours, seed) == _aec_trace(theirs, seed)
    for aec in (ours, theirs):  # a reset with truncated agents still to leave
        aec.reset(seed=2)
        for _ in range(n_agents * 5 + n_agents // 2):
            aec.step(None if aec.truncations[aec.agent_selection] else np.ones(1, np.float32))
    assert repr((ours.agent_selection, ours.agents, ours.rewards)) == repr(
        (theirs.agent_selection, theirs.agents, theirs.rewards)
    )
    assert _aec_trace(ours, 3) == _aec_trace(theirs, 3)
