"""The package's warnings point at the user's line, whichever entry point built the env (the
factories, the classes, Gymnasium's make and make_vec, the SB3 vec env) or stepped it."""

import warnings

import gymnasium
import numpy as np
import pytest

import bcast_env
from bcast_env import AssumptionWarning, Fault, TimeGridWarning
from bcast_env.core import ActionBoundsWarning

#: obs_delay = 5e-5 s at dt = 1e-2 s rounds to no delay, the piece from 0.101 s is replaced
#: on step 11 by the one from 0.104 s, and agent 0's fault from 0.201 s by its fault from
#: 0.202 s: three TimeGridWarnings; agents 0-8 zeroed from 0.3 s leave 3 < u_r = 8: an
#: AssumptionWarning
CFG = dict(
    obs_delay=5e-5,
    dt=1e-2,
    t_final=0.5,
    reference=[(0, 5), (0.101, 20), (0.104, 8)],
    faults=[Fault(0, 0.201, "stuck", 3.0), Fault(0, 0.202)] + [Fault(i, 0.3) for i in range(1, 9)],
)


def _sb3(**cfg):
    pytest.importorskip("stable_baselines3")
    import bcast_env.sb3

    return bcast_env.sb3.vec_env(2, **cfg)


ENTRY_POINTS = {
    "parallel_env": lambda: bcast_env.parallel_env(**CFG),
    "env": lambda: bcast_env.env(**CFG),
    "BroadcastTrackingEnv": lambda: bcast_env.BroadcastTrackingEnv(**CFG),
    "gymnasium.make": lambda: gymnasium.make(bcast_env.ENV_ID, **CFG),
    "make_vec": lambda: gymnasium.make_vec(
        bcast_env.ENV_ID, num_envs=2, vectorization_mode="vector_entry_point", **CFG
    ),
    "vector_env": lambda: bcast_env.vector_env(2, **CFG),
    "sb3.vec_env": lambda: _sb3(**CFG),
}


@pytest.mark.parametrize("name", list(ENTRY_POINTS))
def test_time_grid_warnings_point_at_the_callers_line(name):
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        ENTRY_POINTS[name]()
    grid = [w for w in rec if issubclass(w.category, TimeGridWarning)]
    assert sorted(str(w.message).split(" ")[0] for w in grid) == ["Levels:", "faults:", "obs_delay"]
    assumption = [w for w in rec if issubclass(w.category, AssumptionWarning)]
    assert [str(w.message).split(":")[0] for w in assumption] == ["Assumption 3 under faults"]
    assert {w.filename for w in grid + assumption} == {__file__}


STEPPERS = {
    "parallel_env": lambda env: env.step({a: 5.0 for a in env.agents}),
    "env": lambda env: [env.step(5.0) for _ in range(10)],  # the plant steps at the last agent's
    "gymnasium.make": lambda env: env.step(np.full(10, 5.0, np.float32)),
    "vector_env": lambda env: env.step(np.full((2, 10), 5.0, np.float32)),
}
MAKERS = {
    "parallel_env": bcast_env.parallel_env,
    "env": bcast_env.env,
    "gymnasium.make": lambda **c: gymnasium.make(bcast_env.ENV_ID, **c),
    "vector_env": lambda **c: bcast_env.vector_env(2, **c),
}


@pytest.mark.parametrize("name", list(STEPPERS))
def test_clipping_warning_points_at_the_step_call(name):
    env = MAKERS[name](t_final=0.01)
    env.reset(seed=0)
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        STEPPERS[name](env)
    clipped = [w for w in rec if issubclass(w.category, ActionBoundsWarning)]
    assert len(clipped) == 1 and clipped[0].filename == __file__


@pytest.mark.parametrize("name", list(STEPPERS))
def test_clipping_warns_once_per_env(name):
    """An unsquashed Gaussian policy sends out-of-bounds actions at nearly every step: each
    env warns the first time only (the text names the values, so Python's own once-per-line
    filter would show every step's), a new env warns again."""
    rng = np.random.default_rng(0)
    for _ in range(2):  # two envs: one warning each
        env = MAKERS[name](t_final=0.01)
        env.reset(seed=0)
        with warnings.catch_warnings(record=True) as rec:
            warnings.simplefilter("always")
            for _ in range(20):
                a = rng.normal(1.5, 3.0)
                if name == "parallel_env":
                    env.step({ag: a for ag in env.agents})
                elif name == "env":
                    env.step(a)
                elif name == "gymnasium.make":
                    env.step(np.full(10, a, np.float32))
                else:
                    env.step(np.full((2, 10), a, np.float32))
        clipped = [w for w in rec if issubclass(w.category, ActionBoundsWarning)]
        assert len(clipped) == 1, [str(w.message) for w in clipped]
        assert "later actions out of bounds are clipped without a warning" in str(clipped[0].message)


def test_rollouts_count_as_steps_of_their_env_and_a_pickled_copy_warns_on_its_own():
    import pickle

    from bcast_env.policies import ASC

    class Over(ASC):  # every command 5 above ASC's: out of [0, 3]
        def act_array(self, e):
            return super().act_array(e) + 5.0

    def count(run):
        with warnings.catch_warnings(record=True) as rec:
            warnings.simplefilter("always")
            run()
        return len([w for w in rec if issubclass(w.category, ActionBoundsWarning)])

    env = bcast_env.parallel_env(t_final=0.01)
    copy = pickle.loads(pickle.dumps(env))  # before any warning
    assert count(lambda: bcast_env.rollout(env, Over.paper())) == 1
    assert count(lambda: bcast_env.rollout(env, Over.paper())) == 0
    assert count(lambda: bcast_env.rollout_batch(env, Over.paper(), [0, 1])) == 0
    warned = pickle.loads(pickle.dumps(env))  # after: the copy has a fresh flag
    assert count(lambda: bcast_env.rollout_batch(warned, Over.paper(), [0, 1])) == 1
    assert count(lambda: bcast_env.rollout_batch(copy, Over.paper(), [0, 1])) == 1
    env.bounds_warning.warned = False  # to see the next one
    assert count(lambda: bcast_env.rollout(env, Over.paper())) == 1


def test_clip_actions_without_a_flag_warns_every_time():
    from bcast_env import core

    p = core.make_params(t_final=0.01)
    once = core.WarnOnce()
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        for _ in range(3):
            out = core.clip_actions(p, np.full((1, 10), 5.0))
            np.testing.assert_array_equal(out, np.full((1, 10), 3.0))
        for _ in range(3):
            core.clip_actions(p, np.full((1, 10), -5.0), once=once)
    assert len([w for w in rec if issubclass(w.category, ActionBoundsWarning)]) == 4
    assert once.warned


def test_policy_warnings_point_at_the_users_line():
    """SigmaOriginWarning from ASSC.paper (a classmethod inside the package) and
    PolicyBoundsWarning from rollout."""
    from bcast_env import PolicyBoundsWarning
    from bcast_env.policies import ASSC, SigmaOriginWarning

    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        ASSC.paper(u_min=0.5)
        bcast_env.rollout(bcast_env.parallel_env(t_final=0.001), ASSC.paper(u_max=2.5))
    origin = [w for w in rec if issubclass(w.category, SigmaOriginWarning)]
    bounds = [w for w in rec if issubclass(w.category, PolicyBoundsWarning)]
    assert len(origin) == 1 and len(bounds) == 1
    assert {w.filename for w in origin + bounds} == {__file__}


def test_warnings_raised_while_a_framework_steps_the_env_point_at_the_users_call():
    """Stepped through SuperSuit's vector env (as SB3 steps it inside model.learn), the
    clipping warning points at the user's call, not into supersuit/ (frames of the
    frameworks in bcast_env.callsite.FRAMEWORKS are skipped)."""
    ss = pytest.importorskip("supersuit")
    vec = ss.pettingzoo_env_to_vec_env_v1(bcast_env.parallel_env(t_final=0.01))
    venv = ss.concat_vec_envs_v1(vec, 1, num_cpus=0, base_class="stable_baselines3")
    venv.reset()
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        venv.step(np.full((10, 1), 5.0, np.float32))
    clipped = [w for w in rec if issubclass(w.category, ActionBoundsWarning)]
    assert len(clipped) == 1 and clipped[0].filename == __file__


def test_frames_of_torch_are_skipped():
    """TorchRL's collectors step the env under torch's decorators (torch.utils._contextlib):
    a frame whose module is in torch is skipped, as every package in FRAMEWORKS."""
    from bcast_env.callsite import FRAMEWORKS

    assert {"torch", "torchrl", "stable_baselines3", "supersuit", "ray"} <= FRAMEWORKS
    env = bcast_env.parallel_env(t_final=0.01)
    env.reset(seed=0)
    scope = {"__name__": "torch.utils._fake", "env": env}
    code = compile("def step(a):\n    return env.step(a)\n", "/fake/torch/utils/_fake.py", "exec")
    exec(code, scope)
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        scope["step"]({a: 5.0 for a in env.agents})
    clipped = [w for w in rec if issubclass(w.category, ActionBoundsWarning)]
    assert len(clipped) == 1 and clipped[0].filename == __file__
