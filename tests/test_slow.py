"""Slow checks (``pytest -m slow``): the paper's findings at a finer step."""

import numpy as np
import pytest

import bcast_env
from bcast_env.policies import ASC


@pytest.mark.slow
def test_asc_roles_at_a_ten_times_finer_step():
    """The division of roles in Condition 1 at dt = 1e-5 s (measured, dt = 1e-6 s agrees): with
    y_r = 28 agents 1-9 are on and agent 10 alone switches (mean 0.99: u_r = 28 = 9 x 3 + 1);
    at the paper's dt = 1e-4 s agent 9 is drawn into the switching too (mean 2.76), which is
    what the paper's Fig. 7 shows. With y_r = 10 the sets are those of the paper at every dt:
    1-3 on, 4 switching, 5-10 off."""
    cfg = bcast_env.scenarios.paper_condition_1(dt=1e-5)
    traj = bcast_env.rollout(bcast_env.parallel_env(**cfg), ASC.paper())
    k = lambda t: int(round(t / 1e-5))  # noqa: E731
    u1 = traj.u[k(0.15) : k(0.2)]
    u2 = traj.u[k(0.3) : k(0.4)]
    assert np.all(u1[:, :9] == 3.0)
    assert 0.8 < u1[:, 9].mean() < 1.2 and np.any(u1[:, 9] == 0.0)  # measured 0.99
    assert np.abs(traj.e[k(0.15) : k(0.2)]).mean() < 0.005  # measured 0.0012 (0.0175 at 1e-4)
    assert np.all(u2[:, :3] == 3.0) and np.all(u2[:, 4:] == 0.0)
    assert 0.3 < u2[:, 3].mean() < 2.7 and np.any(u2[:, 3] == 0.0)  # measured 0.85
    assert np.abs(traj.e[k(0.3) : k(0.4)]).mean() < 0.35  # still settling: 0.255 (0.249 at 1e-4)
