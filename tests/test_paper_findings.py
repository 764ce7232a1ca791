"""Section IV of the paper, reproduced on the paper's setting (plant (12), 10 agents, [0, 3]).

Thresholds come from runs of this implementation (dt = 1e-4 s); each test says what the paper
says and what is asserted. "Last window" is the last 0.05 s of a reference segment.
"""

from functools import cache

import numpy as np
import pytest

import bcast_env
from bcast_env.policies import ASC, ASSC, Integral

POLICIES = {"ASC": ASC, "ASSC": ASSC, "Integral": Integral}


@cache
def run(policy: str, condition: int, t_final: float = 0.4, preset: str = "paper"):
    if condition == 1:
        cfg = bcast_env.scenarios.paper_condition_1(
            reference=[(0.0, 28.0), (t_final / 2, 10.0)], t_final=t_final
        )
    else:
        cfg = bcast_env.scenarios.paper_condition_2()
    return bcast_env.rollout(bcast_env.parallel_env(**cfg), getattr(POLICIES[policy], preset)())


def window(traj, t0, t1):
    k0, k1 = int(round(t0 / traj.dt)), int(round(t1 / traj.dt))
    return traj.u[k0:k1], traj.y[k0:k1], traj.e[k0:k1]


def switches(u):
    return (np.diff(u, axis=0) != 0).sum(axis=0)


def test_asc_condition_1_divides_roles_as_in_fig_7():
    """Paper: with y_r = 28, 'agents 1-8 selected U_p and the other agents 9 and 10 switched';
    with y_r = 10, 'agents 1-3 selected U_p ... agent 4 switched ... agent 5 selected U_n',
    agents 6-10 'stopped'. Asserted on the last 0.05 s and 0.1 s of each half of Condition 1
    at the default dt = 1e-4 s (the paper prints no step size). (At dt = 1e-5 s agent 9 stays
    on as well, the limit's 9 on / 1 switching for u_r = 28: tests/test_convergence.py.)"""
    traj = run("ASC", 1)
    u, _, e = window(traj, 0.15, 0.2)
    assert np.all(u[:, :8] == 3.0)  # agents 1-8 on throughout
    sw = switches(u)
    assert np.all(sw[8:] >= 10)  # measured 34, 116 switches
    assert np.all((u[:, 8:].mean(0) > 0.5) & (u[:, 8:].mean(0) < 2.9))  # measured 2.76, 1.23
    assert np.abs(e).mean() < 0.05 and abs(e.mean()) < 0.02  # measured 0.018, 0.007
    u, _, e = window(traj, 0.3, 0.4)
    assert np.all(u[:, :3] == 3.0)  # agents 1-3 on
    assert switches(u)[3] >= 10 and 0.3 < u[:, 3].mean() < 2.7  # agent 4 switches: 34, 0.86
    assert np.all(u[:, 4:] == 0.0)  # agents 5-10 off
    # still settling at 0.4 s: a slow oscillation of agent 4 (mean |e| 0.25 at dt = 1e-4
    # and 1e-5 alike, so not the discretisation); 0.011 after 1 s (test below)
    assert np.abs(e).mean() < 0.35


def test_asc_condition_2_remaining_agents_take_over_after_faults():
    """Paper (Fig. 8): after agents 1-5 fail at 0.2 s, 'agent 6 automatically selected U_p and
    the other agents 7-10 switched' to track the reference. Here agents 6 and 7 lock on at U_p
    and 8-10 switch (the same sets at dt = 1e-5 s); u_r = 10 needs more than 3 agents' full
    input, so two locked agents is the count the continuous-time law allows."""
    traj = run("ASC", 2)
    u_pre, _, _ = window(traj, 0.15, 0.2)
    u_post, _, e_post = window(traj, 0.3, 0.4)
    assert np.all(traj.u[2000:, :5] == 0.0)  # faulted agents apply 0 from t = 0.2 s
    assert np.all(u_pre[:, 4:] == 0.0) or u_pre[:, 4].mean() < 0.1  # before: 5-10 (almost) off
    assert np.all(u_post[:, 5:7] == 3.0)  # agents 6 and 7 locked on throughout [0.3, 0.4)
    assert np.all(switches(u_post)[7:] >= 100)  # 8-10 switch: measured 324, 332, 322
    assert u_post[:, 5:].sum(1).mean() == pytest.approx(10.0, rel=0.01)  # measured 9.99
    assert np.abs(e_post).mean() < 0.05  # measured 0.027 (0.0027 at dt = 1e-5)
    assert np.abs(traj.e[2000:]).max() < 1.0  # the faults cost at most 0.83 of output


def test_assc_has_far_less_steady_state_ripple_than_asc():
    """Paper (Fig. 9 vs 7): ASSC suppresses the output oscillation; in steady state agents 1-3
    select U_p, agent 4 an intermediate value and agent 5 U_n. In the paper's 0.4 s window
    both are still settling after the step down (peak-to-peak y in [0.3, 0.4) s: ASC 1.86,
    ASSC 2.03), so the steady state is checked on a 1 s version of Condition 1 (switch at
    0.5 s)."""
    asc, assc = run("ASC", 1, 1.0), run("ASSC", 1, 1.0)
    for t0, t1 in ((0.45, 0.5), (0.95, 1.0)):
        _, y_asc, _ = window(asc, t0, t1)
        u, y_assc, e = window(assc, t0, t1)
        assert np.ptp(y_asc) > 0.05  # ASC chatters: measured 0.12, 0.097
        assert np.ptp(y_assc) < 0.05 * np.ptp(y_asc)  # measured 0.0002, 0.0022
        assert np.abs(e).mean() < 0.01  # measured 1e-4, 6e-4
    u, _, _ = window(assc, 0.95, 1.0)
    assert np.all(u[:, :3] == 3.0)
    assert np.all((u[:, 3] > 0.5) & (u[:, 3] < 2.5))  # agent 4 at an intermediate value (1.0)
    assert np.all(u[:, 4:] == 0.0)


@pytest.mark.parametrize("preset", ["paper", "paper_free"])
def test_integral_controller_spreads_the_load_without_roles(preset):
    """Paper (Fig. 6): the integral controller did not track in the first half ('sufficient
    input did not be generated') and 'did not generate a clear division of roles'; both the
    clamped integrator (the default) and the literal (11) with the output clipped (Fig. 6)."""
    traj = run("Integral", 1, preset=preset)
    assert traj.y[1999] < 27.0  # y_r = 28 not reached by t = 0.2 s (measured 26.55)
    long = run("Integral", 1, 1.0, preset=preset)
    u, _, e = window(long, 0.95, 1.0)
    inside = (u[-1] > 1e-3) & (u[-1] < 3.0 - 1e-3)
    assert inside.sum() >= 8  # measured 10 of 10 agents at intermediate values
    assert np.abs(e).mean() < 0.01  # it does track in steady state
    # the switching controllers leave at most one agent at an intermediate value
    for name in ("ASC", "ASSC"):
        u_s, _, _ = window(run(name, 1, 1.0), 0.95, 1.0)
        modulating = ~(np.all(u_s == 3.0, axis=0) | np.all(u_s == 0.0, axis=0))
        assert modulating.sum() == 1


def test_fidelity_judges_fig_6_claims_on_the_fig_6_controller(load_example):
    """examples/fidelity.py's Section IV.B rows ("IV.B, Fig. 6") run the integral controller
    that examples/paper_figures.py draws as Fig. 6, the literal (11) with the output clipped;
    the clamped default differs after the saturation of the first half (at 0.4 s on a
    dt = 1e-3 s grid its inputs differ by more than 0.1), so the rows would describe another
    controller than the figure."""
    fidelity, figures = load_example("fidelity"), load_example("paper_figures")
    claims = [c for c in fidelity.CLAIMS if c.where.startswith("IV.B")]
    assert len(claims) == 2 and {c.policy for c in claims} == {"Integral"}
    traj = fidelity.run("Integral", 1, 0.4, 1e-3)
    env = bcast_env.parallel_env(**bcast_env.scenarios.paper_condition_1(dt=1e-3))
    fig6 = bcast_env.rollout(env, figures.FIGURES["fig6"].make_policy())
    np.testing.assert_array_equal(traj.u, fig6.u)
    clamped = bcast_env.rollout(env, Integral.paper())
    assert np.abs(clamped.u[-1] - fig6.u[-1]).max() > 0.1
