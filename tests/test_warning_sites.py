"""The package's time-grid warnings point at the user's line, whichever entry point built
the env (the factories, the classes, Gymnasium's make and make_vec, the SB3 vec env)."""

import warnings

import gymnasium
import pytest

import bcast_env
from bcast_env import TimeGridWarning

#: obs_delay = 5e-5 s at dt = 1e-2 s rounds to no delay, and the piece from 0.101 s is
#: replaced on step 11 by the one from 0.104 s: two TimeGridWarnings
CFG = dict(obs_delay=5e-5, dt=1e-2, t_final=0.5, reference=[(0, 5), (0.101, 20), (0.104, 8)])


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
    assert sorted(str(w.message).split(" ")[0] for w in grid) == ["Levels:", "obs_delay"]
    assert {w.filename for w in grid} == {__file__}
