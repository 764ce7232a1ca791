"""rollout_batch: N seeds in one batched loop reproduce N single rollouts bit for bit."""

import warnings

import numpy as np
import pytest

import bcast_env
from bcast_env import ParameterTypeError, metrics
from bcast_env.faults import Fault
from bcast_env.policies import ASC, ASSC, Integral, StochasticOnOff


def _config() -> dict:
    # noise, delay and faults: every stochastic and stateful part of the step
    return bcast_env.scenarios.paper_condition_2(
        t_final=0.05,
        obs_noise_std=0.2,
        obs_noise_shared=False,
        obs_delay=3e-4,
        faults=[Fault(0, 0.01, "zero"), Fault(3, 0.02, "stuck", 3.0), Fault(5, 0.03, "scale", 0.5)],
    )


@pytest.mark.parametrize("make", [ASC.paper, ASSC.paper, Integral.paper], ids=["asc", "assc", "integral"])
def test_batch_equals_single_rollouts_bit_for_bit(make):
    env = bcast_env.parallel_env(**_config())
    seeds = [0, 7, 123]
    batch = bcast_env.rollout_batch(env, make(), seeds)
    assert len(batch) == 3
    for s, tb in zip(seeds, batch, strict=True):
        ts = bcast_env.rollout(env, make(), seed=s)
        for name in ("t", "y", "y_ref", "e", "u", "u_commanded", "phi", "u_r"):
            np.testing.assert_array_equal(getattr(tb, name), getattr(ts, name), err_msg=name)
        assert tb.dt == ts.dt and tb.faults == ts.faults
        np.testing.assert_array_equal(tb.u_min, ts.u_min)
    # different seeds draw different noise
    assert not np.array_equal(batch[0].y, batch[1].y)


def test_batch_metrics_match_and_copies_are_independent():
    env = bcast_env.parallel_env(**bcast_env.scenarios.paper_condition_1(t_final=0.05))
    a, b = bcast_env.rollout_batch(env, ASC.paper(), [1, 1])  # no noise: identical copies
    np.testing.assert_array_equal(a.y, b.y)
    assert metrics.iae(a) == metrics.iae(b) > 0


def test_stochastic_policy_runs_batched_with_finite_values():
    env = bcast_env.parallel_env(**bcast_env.scenarios.paper_condition_1(t_final=0.02))
    trajs = bcast_env.rollout_batch(env, StochasticOnOff.paper(), [0, 1])
    assert all(np.isfinite(tr.y).all() for tr in trajs)
    assert trajs[0].phi is None


@pytest.mark.parametrize("seeds", [[], [0.5], [True], ["1"]])
def test_bad_seeds_raise_naming_seeds(seeds):
    env = bcast_env.parallel_env(t_final=0.01)
    with pytest.raises(ValueError, match="seeds must be"):
        bcast_env.rollout_batch(env, ASC.paper(), seeds)


def test_a_0d_array_of_seeds_is_refused_by_name():
    with pytest.raises(
        bcast_env.ParameterTypeError, match=r"seeds must be .*an array of them 1-D\), got ndarray"
    ):
        bcast_env.rollout_batch(bcast_env.parallel_env(t_final=0.01), ASC.paper(), np.array(3))
    trajs = bcast_env.rollout_batch(bcast_env.parallel_env(t_final=1e-3), ASC.paper(), np.arange(2))
    assert len(trajs) == 2 and trajs[1].y.shape == (10,)


def test_records_beyond_max_trajectory_floats_are_refused_before_allocating(monkeypatch):
    """A record of N T (3 m + 5) floats above the cap raises ValueError naming the sizes (numpy
    had raised MemoryError, or the kernel killed the process on arrays allocated lazily); an
    endless iterator of seeds is read only one seed past the cap."""
    import importlib
    import itertools

    rollout_module = importlib.import_module("bcast_env.rollout")  # bcast_env.rollout is the function

    assert bcast_env.MAX_TRAJECTORY_FLOATS == 10**9
    long = bcast_env.parallel_env(t_final=1e6)  # 1e10 steps of the default dt
    with pytest.raises(
        ValueError, match=r"= 3.5e\+11 floats \(2.8e\+03 GB\) for N = 1 copies of T = 10000000000 steps"
    ):
        bcast_env.rollout(long, ASC.paper())
    env = bcast_env.parallel_env(t_final=1e-3)  # T = 10, 35 floats a step: 350 a copy
    monkeypatch.setattr(rollout_module, "MAX_TRAJECTORY_FLOATS", 1000)
    assert len(bcast_env.rollout_batch(env, ASC.paper(), range(2))) == 2  # 700 floats
    with pytest.raises(
        ValueError, match=r"= 1.05e\+03 floats .* for N = 3 copies of T = 10 steps and m = 10"
    ):
        bcast_env.rollout_batch(env, ASC.paper(), range(3))
    with pytest.raises(ValueError, match=r"for N = more than 2 copies"):
        bcast_env.rollout_batch(env, ASC.paper(), itertools.count())
    monkeypatch.setattr(rollout_module, "MAX_TRAJECTORY_FLOATS", 349)
    with pytest.raises(ValueError, match=r"for N = 1 copies"):
        bcast_env.rollout(env, ASC.paper())


def test_agent_count_mismatch_raises():
    env = bcast_env.parallel_env(n_agents=4, reference=10.0, t_final=0.01)
    with pytest.raises(ValueError, match="policy has 10 agents but the env has 4"):
        bcast_env.rollout_batch(env, ASC.paper(), [0])


@pytest.mark.parametrize("run", ["single", "batch"])
def test_policy_bounds_other_than_the_envs_warn(run):
    """A policy whose U_p (or U_n) differs from the env's warns, naming the agents and both
    intervals: the env's bounds decide Assumption 3, clipping and the roles in the metrics,
    so a policy capped at U_p = 1 on a reference that needs U_p = 3 would fail silently."""
    cfg = dict(bcast_env.scenarios.paper_condition_1(), t_final=0.01)
    go = (
        (lambda env, pol: bcast_env.rollout(env, pol, seed=0))
        if run == "single"
        else (lambda env, pol: bcast_env.rollout_batch(env, pol, [0, 1]))
    )
    with pytest.warns(
        bcast_env.PolicyBoundsWarning, match=r"agents \[0, 1, .*policy \[0.0, 1.0\], env \[0.0, 3.0\]"
    ) as rec:
        go(bcast_env.parallel_env(**cfg), ASC.paper(u_max=1.0))
    assert rec[0].filename == __file__  # points at the caller of rollout
    with pytest.warns(bcast_env.PolicyBoundsWarning, match=r"agents \[2\] \(agent 2: policy \[0.5, 3.0\]"):
        go(bcast_env.parallel_env(**cfg), ASC.paper(u_min=[0.0, 0.0, 0.5] + [0.0] * 7))
    with warnings.catch_warnings():
        warnings.simplefilter("error", bcast_env.PolicyBoundsWarning)
        go(bcast_env.parallel_env(**cfg), ASC.paper())  # the same bounds: silent
        go(bcast_env.parallel_env(**dict(cfg, u_max=1.0, reference=10.0)), ASC.paper(u_max=1.0))
        # bounds read back from the float32 action space (0.3 -> 0.30000001192...) are the env's
        env = bcast_env.parallel_env(**dict(cfg, u_max=3.3))
        go(env, ASC.paper(u_max=float(env.action_space("agent_0").high[0])))


class _Returns(ASC):
    """ASC whose act_array returns ``out(shape)`` instead of its inputs."""

    def __init__(self, out):
        base = ASC.paper()
        super().__init__(k_lower=base.k_lower, k_upper_on=base.k_upper_on, k_upper_off=base.k_upper_off)
        self.out = out

    def act_array(self, e):
        super().act_array(e)
        return self.out(self.phi.shape)


@pytest.mark.parametrize(
    "out, error, match",
    [
        (
            lambda s: np.full(s, "2.5"),
            ParameterTypeError,
            r"real array of shape \(\d+, 10\), got an array of dtype <U3",
        ),
        (lambda s: np.full(s, 2.5 + 0j), ParameterTypeError, "dtype complex128"),
        (lambda s: np.full(s, True), ParameterTypeError, "dtype bool"),
        (lambda s: [2.5] * s[1], ParameterTypeError, "got list"),
        (lambda s: None, ParameterTypeError, "got NoneType"),
        (
            lambda s: np.full(s[1], 2.5),
            ValueError,
            r"must return shape \(\d+, 10\) \(copies, agents\), got \(10,\)",
        ),
        (lambda s: np.full((s[0], 1), 2.5), ValueError, r"got \(\d+, 1\)"),
        (lambda s: np.full(s, np.nan), ValueError, "returned non-finite actions"),
    ],
)
def test_rollout_and_rollout_batch_check_what_a_policy_returns_as_the_env_checks_actions(out, error, match):
    """The loops cast the policy's output through float32 (the action space): a string or
    complex array was cast silently (u_commanded 2.5 from "2.5"), and the two loops treated
    shapes differently (rollout_batch broadcast (N, 1) and (m,), rollout refused them with the
    shape after indexing). Both now give the env's answer."""
    env = bcast_env.parallel_env(t_final=0.001)
    with pytest.raises(error, match=match):
        bcast_env.rollout(env, _Returns(out))
    with pytest.raises(error, match=match):
        bcast_env.rollout_batch(env, _Returns(out), [0, 1])
