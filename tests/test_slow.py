"""Slow checks (``pytest -m slow``): the paper's findings at a finer step."""

import numpy as np
import pytest

import bcast_env
from bcast_env.policies import ASC


@pytest.mark.slow
def test_asc_roles_persist_at_a_ten_times_finer_step():
    """The division of roles in Condition 1 is not an artefact of dt = 1e-4 s: at dt = 1e-5 s
    the same agents are on, off and switching in the last 0.05 s of each half."""
    cfg = bcast_env.scenarios.paper_condition_1(dt=1e-5)
    traj = bcast_env.rollout(bcast_env.parallel_env(**cfg), ASC.paper())
    k = lambda t: int(round(t / 1e-5))  # noqa: E731
    u1 = traj.u[k(0.15):k(0.2)]
    u2 = traj.u[k(0.35):k(0.4)]
    assert np.all(u1[:, :8] == 3.0)
    assert np.all((u1[:, 8:].mean(0) > 0.5) & (u1[:, 8:].mean(0) < 2.5))
    assert np.all(u2[:, :3] == 3.0) and np.all(u2[:, 4:] == 0.0)
    assert 0.3 < u2[:, 3].mean() < 2.7
    assert np.abs(traj.e[k(0.35):k(0.4)]).mean() < 0.25
