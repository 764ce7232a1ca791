"""Slow checks (``pytest -m slow``): the paper's findings at a finer step; a 1e7-step soak."""

import math
import tracemalloc

import numpy as np
import pytest

import bcast_env
from bcast_env import Fault
from bcast_env.policies import ASC, ASSC


@pytest.mark.slow
def test_asc_roles_at_a_ten_times_finer_step():
    """The division of roles in Condition 1 at dt = 1e-5 s (measured, dt = 1e-6 s agrees): with
    y_r = 28 agents 1-9 are on and agent 10 alone switches (mean 0.99: u_r = 28 = 9 x 3 + 1);
    at the default dt = 1e-4 s agent 9 is drawn into the switching too (mean 2.76), which is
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


SOAK_STEPS = 10_000_000  # 1000 s at dt = 1e-4 s
SOAK_WINDOW = 20_000  # steps traced by tracemalloc per window (tracing slows a step ~5x)
SOAK_TRACED = (0.15, 0.55, 0.95)  # where the traced windows start, as fractions of the episode


def soak(
    n_steps: int = SOAK_STEPS, progress=None, every: int = 500_000, traced: tuple[float, ...] = SOAK_TRACED
) -> dict:
    """One episode of ``n_steps`` steps (dt = 1e-4 s) through the env's array path with ASSC:
    ten reference levels (a switch every tenth of the episode), a zero, a scale and a stuck
    fault (the capacity stays above every level: 23.5 at the end), noise (std 0.01) and a
    0.2 ms delay on the broadcast. Memory is traced by
    tracemalloc over windows of SOAK_WINDOW steps starting at the fractions ``traced`` of the
    episode (by default early, in the middle and at the end, each in the middle of a reference
    piece, away from the switches and faults, whose one-off work would otherwise be counted):
    the memory still allocated at a window's end that was allocated inside it is what the
    steps keep. Returns the measurements (``progress(k, measurements)`` is called
    every ``every`` steps if given)."""
    dt = 1e-4
    t_final = n_steps * dt
    levels = [10.0, 20.0, 5.0, 25.0, 15.0, 8.0, 22.0, 12.0, 3.0, 18.0]  # all within the faulted capacity
    cfg = dict(
        reference=[(i * t_final / 10, y) for i, y in enumerate(levels)],
        faults=[
            Fault(0, 0.3 * t_final),
            Fault(1, 0.5 * t_final, "scale", 0.5),
            Fault(2, 0.7 * t_final, "stuck", 1.0),
        ],
        dt=dt,
        t_final=t_final,
        obs_noise_std=0.01,
        obs_delay=2e-4,
    )
    env = bcast_env.parallel_env(**cfg)
    env.reset(seed=0)
    pol = ASSC.paper(dt=dt)
    pol.reset(seed=0)
    windows = {int(f * n_steps) for f in traced}
    kept, peaks = [], []
    max_abs_e = 0.0
    settled_max = 0.0  # max |e| over the last 10 % of each reference piece
    piece = n_steps // 10
    k = 0
    tracing_until = -1
    while env.agents:
        if k in windows:
            tracemalloc.start()
            tracing_until = k + SOAK_WINDOW
        u = pol.act_array(env.observed[None])[0]
        env.step_array(u)
        k += 1
        e = abs(env.e)
        max_abs_e = max(max_abs_e, e)
        if k % piece >= 0.9 * piece:
            settled_max = max(settled_max, e)
        if k == tracing_until:
            current, peak = tracemalloc.get_traced_memory()
            tracemalloc.stop()
            kept.append(current)
            peaks.append(peak)
        if progress is not None and k % every == 0:
            progress(k, dict(max_abs_e=max_abs_e, settled_max=settled_max, kept=kept, peaks=peaks))
    return dict(
        steps=k,
        t=env.t,
        max_abs_e=max_abs_e,
        settled_max=settled_max,
        kept=kept,
        peaks=peaks,
        state_finite=bool(np.isfinite(env.state()).all()),
        phi_finite=bool(np.isfinite(pol.phi).all()),
    )


@pytest.mark.slow
def test_soak_ten_million_steps():
    """1e7 steps (1000 s): the episode ends on time, every value stays finite, |e| stays below
    the largest reference jump plus overshoot and settles between switches, and the steps keep no memory:
    each traced window of 2e4 steps ends with under 8 kB still allocated from inside it (a
    leak of 0.4 B per step would exceed it), the same within 1 kB early and at the end
    (measured in docs/reliability.md; 20-30 min on the shared 2-core machine). The windows lie
    inside reference pieces: a window that began at a switch also counted the switch's one-off
    work (2.9 kB against 1.7 kB at the end in one CI run)."""
    r = soak()
    assert r["steps"] == SOAK_STEPS
    assert r["t"] == pytest.approx(1000.0, rel=1e-12)
    assert r["state_finite"] and r["phi_finite"]
    assert r["max_abs_e"] < 25.0  # the largest jump is 25 - 5 = 20 (plus noise and overshoot)
    assert r["settled_max"] < 0.05  # measured 0.0125, with noise 0.01 on the broadcast and the faults
    assert len(r["kept"]) == 3
    assert max(r["kept"]) < 8_000, r["kept"]  # measured in docs/reliability.md
    assert max(r["peaks"]) < 1_000_000, r["peaks"]
    assert math.isclose(r["kept"][0], r["kept"][-1], abs_tol=1_000), r["kept"]


def test_the_soak_traces_inside_reference_pieces_away_from_switches_and_faults():
    """Each traced window of the soak lies strictly inside a reference piece (switches every
    tenth of the episode, faults at 0.3, 0.5 and 0.7): a window that met one counted its
    one-off work as memory the steps keep."""
    events = [i / 10 for i in range(11)]
    for f in SOAK_TRACED:
        start, end = f, f + SOAK_WINDOW / SOAK_STEPS
        assert all(not (start - 0.01 <= t <= end + 0.01) for t in events), (f, start, end)
