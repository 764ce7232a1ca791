"""Each metric against values computed by hand on small synthetic trajectories."""

import numpy as np
import pytest

from bcast_env import Fault, Trajectory
from bcast_env import metrics as M


def synthetic(y, y_ref, u, u_r=None, dt=0.1, faults=(), u_min=0.0, u_max=3.0):
    y, y_ref, u = np.asarray(y, float), np.asarray(y_ref, float), np.asarray(u, float)
    T, m = u.shape
    return Trajectory(
        t=np.arange(T) * dt,
        y=y,
        y_ref=y_ref,
        e=y_ref - y,
        u=u,
        u_commanded=u,
        phi=None,
        u_r=np.asarray(u_r if u_r is not None else y_ref, float),
        dt=dt,
        u_min=np.full(m, u_min),
        u_max=np.full(m, u_max),
        faults=tuple(faults),
    )


# y rises 0 -> 12 (overshoot) -> 10 on y_r = 10; then y_r = 4 from k = 6
Y = [0.0, 6.0, 12.0, 10.5, 10.1, 10.0, 9.0, 4.5, 3.95, 4.0, 4.05, 4.0]
R = [10.0] * 6 + [4.0] * 6
U = np.array(
    [[3, 0], [3, 3], [3, 3], [3, 0], [3, 0], [3, 3], [0, 0], [3, 0], [3, 0], [0, 0], [3, 0], [3, 0]], float
)


def test_iae_and_ise():
    tr = synthetic(Y, R, U)
    e = np.array(R) - np.array(Y)
    assert M.iae(tr) == pytest.approx(0.1 * np.abs(e).sum(), rel=1e-12)
    # by hand: |e| = 10, 4, 2, .5, .1, 0, 5, .5, .05, 0, .05, 0 -> sum 22.2
    assert M.iae(tr) == pytest.approx(2.22, rel=1e-12)
    assert M.ise(tr) == pytest.approx(
        0.1 * (100 + 16 + 4 + 0.25 + 0.01 + 25 + 0.25 + 0.0025 + 0.0025), rel=1e-12
    )


def test_segments_split_at_reference_switches_and_faults():
    tr = synthetic(Y, R, U, faults=[Fault(1, 0.9)])
    segs = M.segments(tr)
    assert [(s.k0, s.k1, s.cause) for s in segs] == [(0, 6, "start"), (6, 9, "reference"), (9, 12, "fault")]
    assert [s.y_target for s in segs] == [10.0, 4.0, 4.0]
    assert segs[1].t0 == pytest.approx(0.6) and segs[1].t1 == pytest.approx(0.9)


def test_a_segments_target_is_y_r_at_its_end_for_a_reference_that_moves():
    """A plant-generated reference (Assumption 2) moves after a change of u_r: y_r at the
    segment's start is still the old level, the target is y_r at its last sample."""
    y_ref = [2.0, 2.0, 2.0, 2.0, 2.4, 3.2, 3.8, 4.0]
    u_r = [2.0] * 4 + [4.0] * 4  # y_r = G(0) u_r with G(0) = 1 once settled
    y = [0.0, 1.5, 2.0, 2.0, 2.1, 3.0, 4.4, 4.0]
    tr = synthetic(y, y_ref, np.zeros((8, 1)), u_r=u_r)
    first, second = M.segments(tr)
    assert (second.k0, second.cause, second.y_target) == (4, "reference", 4.0)
    # step from y(t_4) = 2.1 to 4.0 (1.9), peak 4.4: overshoot 0.4 / 1.9 = 21.05 %
    assert M.overshoot(tr, second) == pytest.approx(100 * 0.4 / 1.9, rel=1e-12)
    # 2 % of 1.9 = 0.038: last sample outside is k = 6 (4.4) -> settled from 0.3 s after t_4
    assert M.settling_time(tr, second) == pytest.approx(0.3, rel=1e-12)


def test_overshoot_settling_ripple_by_hand():
    tr = synthetic(Y, R, U)
    first, second = M.segments(tr)
    # step 0 -> 10, peak 12: 20 %; step 9 -> 4 (y at the switch is 9), undershoot to 3.95: 1 %
    assert M.overshoot(tr, first) == pytest.approx(20.0)
    assert M.overshoot(tr, second) == pytest.approx(100 * 0.05 / 5.0)
    # 2 % of the step 10 = 0.2: last sample outside is k = 3 (10.5) -> settled from t = 0.4 s
    assert M.settling_time(tr, first) == pytest.approx(0.4)
    # 2 % of the step 5 = 0.1: |e| = 5, .5, .05, 0, .05, 0 -> last outside k = 7 -> 0.2 s
    assert M.settling_time(tr, second) == pytest.approx(0.2)
    # last quarter of 6 samples = 2 samples: y = 10.1, 10.0 -> 0.1; of the second: 4.05, 4.0
    assert M.ripple(tr, first) == pytest.approx(0.1)
    assert M.ripple(tr, second) == pytest.approx(0.05)


def test_settling_is_nan_when_still_outside_at_the_end():
    tr = synthetic([0, 5, 8, 9], [10] * 4, np.zeros((4, 1)))
    assert np.isnan(M.settling_time(tr, M.segments(tr)[0]))
    flat = synthetic([10, 10, 10], [10] * 3, np.zeros((3, 1)))
    assert np.isnan(M.overshoot(flat, M.segments(flat)[0]))  # no step
    # a fault segment has no step to overshoot, however far y is from the target at its start
    y = list(Y)
    y[9] = 3.9  # 0.1 below the target when the fault starts, 4.05 at the next step
    faulty = synthetic(y, R, U, faults=[Fault(1, 0.9)])
    seg = M.segments(faulty)[2]
    assert seg.cause == "fault" and seg.y_target - float(faulty.y[seg.k0]) == pytest.approx(0.1)
    assert np.isnan(M.overshoot(faulty, seg))  # was 50 % of that 0.1
    assert M.settling_time(flat, M.segments(flat)[0]) == 0.0


def test_per_agent_input_metrics_by_hand():
    tr = synthetic(Y, R, U)
    # agent 1: on x6, off, on x2, off, on x2 (10 of 12 on); agent 2: on at k = 1, 2, 5
    np.testing.assert_allclose(M.mean_input(tr), [3 * 10 / 12, 3 * 3 / 12])
    np.testing.assert_allclose(M.active_fraction(tr), [10 / 12, 3 / 12])
    # agent 1: off at 6 and 9 -> 4 transitions; agent 2: 0 3 3 0 0 3 0 ... -> 4
    assert M.starts_stops(tr).tolist() == [4, 4]
    assert M.starts_stops(tr, slice(0, 3)).tolist() == [0, 1]


def test_roles_in_the_steady_part():
    u = np.array([[3, 0, 1.5, 0]] * 6 + [[3, 0, 0.0, 3]] * 2, float)  # last quarter: 2 rows
    tr = synthetic([10] * 8, [10] * 8, u)
    seg = M.segments(tr)[0]
    assert M.roles(tr, seg) == {"on": [0, 3], "off": [1, 2], "modulating": [], "faulted": []}
    assert M.roles(tr, seg, tail=0.5) == {"on": [0], "off": [1], "modulating": [2, 3], "faulted": []}


def test_role_tolerance_is_relative_to_the_bounds():
    # the paper's [0, 3]: 1e-6 of the span plus one float32 ulp of U_p
    np.testing.assert_allclose(M.role_tol(np.zeros(2), np.full(2, 3.0)), 3e-6 + 3 * 2.0**-23, rtol=1e-15)
    for scale in (1e-7, 1.0, 15.2, 1e7):
        lo, hi = 0.0, 3.0 * scale
        at_hi = float(np.float32(hi))  # what an "on" agent applies through the float32 actions
        u = np.array([[at_hi, lo, 0.5 * hi, hi * (1 - 1e-5)]] * 4)
        tr = synthetic([10] * 4, [10] * 4, u, u_min=lo, u_max=hi)
        assert M.roles(tr, M.segments(tr)[0], tail=1.0) == {
            "on": [0],
            "off": [1],
            "modulating": [2, 3],
            "faulted": [],
        }, scale
        assert M.active_fraction(tr).tolist() == [1.0, 0.0, 1.0, 1.0], scale
        # a tiny input just above U_n (1e-5 of the span) is active at every scale
        assert M.active_inputs(np.array([lo + 1e-5 * hi]), np.array([lo]), np.array([hi])).tolist() == [True]
    # bounds away from 0 and negative ones: the span's share plus the float32 rounding of the
    # larger bound; per agent, broadcast over (T, m)
    lo, hi = np.array([-2.0, 100.0, 5.0]), np.array([-1.0, 103.0, 5.0])  # the last agent has no span
    tol = M.role_tol(lo, hi)
    np.testing.assert_allclose(tol, [1e-6 + 2 * 2.0**-23, 3e-6 + 103 * 2.0**-23, 5 * 2.0**-23], rtol=1e-15)
    u = np.array([[-1.0 - 2e-7, float(np.float32(103.0 - 1e-5)), 5.0], [-2.0 + 2e-6, 100.0 + 5e-5, 5.0]])
    assert M.active_inputs(u, lo, hi).tolist() == [[True, True, False], [True, True, False]]
    tr = synthetic([10] * 2, [10] * 2, u[:, :2], u_min=lo[:2], u_max=hi[:2])
    assert M.roles(tr, M.segments(tr)[0], tail=1.0) == {
        "on": [],
        "off": [],
        "modulating": [0, 1],
        "faulted": [],
    }
    tr1 = synthetic([10] * 2, [10] * 2, np.array([[-1.0 + 1e-7], [-1.0]]), u_min=-2.0, u_max=-1.0)
    assert M.roles(tr1, M.segments(tr1)[0], tail=1.0) == {
        "on": [0],
        "off": [],
        "modulating": [],
        "faulted": [],
    }


def test_a_role_holds_at_every_sample_within_the_tolerance_and_the_last_agent_can_be_faulted():
    """``on``/``off`` need U_p/U_n at every sample of the window, to within :func:`role_tol`
    (4.66e-6 for [-1.3, 3]: 1e-6 x 4.3 + 3 x 2^-23): an agent at ``float32(-1.3)`` (4.8e-8
    above U_n, the float32 action of an agent at U_n) is off; one that leaves U_p for a single
    sample of 20 modulates. A fault on the last agent counts as any other."""
    lo, hi = -1.3, 3.0
    at_lo = float(np.float32(lo))
    assert 0.0 < at_lo - lo < 1e-7
    u = np.array([[hi, at_lo, hi, hi]] * 20)
    u[7, 2] = lo  # one sample off
    tr = synthetic([10] * 20, [10] * 20, u, u_min=lo, u_max=hi, faults=[Fault(3, 0.0)])
    tol = M.role_tol(np.array([lo]), np.array([hi]))[0]
    assert tol == pytest.approx(4.3e-6 + 3 * 2.0**-23, rel=1e-12, abs=0)
    assert M.window_roles(tr, slice(None)) == {"on": [0], "off": [1], "modulating": [2], "faulted": [3]}
    assert M.faulted_agents(tr, slice(None)).tolist() == [False, False, False, True]


def test_agents_under_a_fault_take_no_role():
    """A fault in effect at some sample of the window puts the agent in ``faulted`` only: a
    zeroed agent at U_n = 0 is not "off", one stuck at U_p not "on", a scaled one not
    "modulating". A fault from t = 0.45 s acts from step 5, one from 0.65 s from step 7 (the last;
    dt = 0.1 s, k dt >= t_start)."""
    from bcast_env import Fault

    u = np.array([[3, 0, 1.5, 3, 0]] * 8, float)
    faults = (Fault(0, 0.45, "stuck", 3.0), Fault(1, 0.0), Fault(2, 0.2, "scale", 0.5), Fault(3, 0.65))
    tr = synthetic([10] * 8, [10] * 8, u, faults=faults)
    assert M.faulted_agents(tr, slice(0, 5)).tolist() == [False, True, True, False, False]
    assert M.faulted_agents(tr, slice(0, 6)).tolist() == [True, True, True, False, False]
    assert M.faulted_agents(tr, slice(7, 8)).tolist() == [True, True, True, True, False]
    assert M.faulted_agents(tr, slice(3, 3)).tolist() == [False] * 5  # an empty window
    assert M.window_roles(tr, slice(0, 5)) == {"on": [0, 3], "off": [4], "modulating": [], "faulted": [1, 2]}
    assert M.window_roles(tr, slice(6, 7)) == {"on": [3], "off": [4], "modulating": [], "faulted": [0, 1, 2]}
    assert M.window_roles(tr, slice(None)) == {
        "on": [],
        "off": [4],
        "modulating": [],
        "faulted": [0, 1, 2, 3],
    }


def test_condition_2_roles_name_the_failed_agents_faulted_whatever_u_min():
    """The paper's Condition 2: agents 1-5 fail at 0.2 s. With U_n = 0 they apply U_n and read
    "off" by value; with U_n = -1 they apply 0, inside the span, and read "modulating". Both are
    the fault's input, not a role: they are ``faulted``, and the healthy agents keep theirs."""
    import bcast_env
    from bcast_env.policies import ASSC

    for u_min, policy in ((0.0, ASSC.paper()), (-1.0, ASSC.paper(u_min=-1.0, phi_n=-0.02))):
        env = bcast_env.parallel_env(**bcast_env.scenarios.paper_condition_2(u_min=u_min))
        tr = bcast_env.rollout(env, policy)
        ro = M.roles(tr, M.segments(tr)[-1])
        assert ro["faulted"] == [0, 1, 2, 3, 4], u_min
        assert not set(ro["on"] + ro["off"] + ro["modulating"]) & set(ro["faulted"])
        assert sorted(ro["on"] + ro["off"] + ro["modulating"]) == [5, 6, 7, 8, 9]
        assert M.roles(tr, M.segments(tr)[0])["faulted"] == []  # before 0.2 s: no fault yet


@pytest.mark.parametrize("scale", [1e-7, 15.2, 1e7])
def test_roles_of_asc_do_not_depend_on_the_units_of_the_input(scale):
    """Condition 1 in other units (U_p = 3 scale, y_r scaled alike; the errors and phases scale
    too, and ASC switches on the phases' signs): the same roles, active fractions and
    starts/stops as in the paper's units. With the earlier absolute tolerance of 1e-6,
    U_p = 45.6 had no agent "on" (float32(45.6) is 1.5e-6 below it) and U_p = 3e-7 had every
    agent both on and off."""
    import bcast_env
    from bcast_env.policies import ASC

    def run(s):
        cfg = bcast_env.scenarios.paper_condition_1(
            u_max=3.0 * s, reference=[(0.0, 28.0 * s), (0.2, 10.0 * s)]
        )
        tr = bcast_env.rollout(bcast_env.parallel_env(**cfg), ASC.paper(u_max=3.0 * s))
        seg = M.segments(tr)[-1]
        return M.roles(tr, seg), M.active_fraction(tr), M.starts_stops(tr)

    roles, frac, switches = run(scale)
    roles1, frac1, switches1 = run(1.0)
    assert roles == roles1 == {"on": [0, 1, 2], "off": [4, 5, 6, 7, 8, 9], "modulating": [3], "faulted": []}
    np.testing.assert_allclose(frac, frac1, atol=0.02)
    # agents 3 (modulating after the switch), 8 and 9 (modulating before it) chatter: their
    # counts follow the inputs' last bits (an "on" agent applies float32(U_p), not U_p)
    steady = [0, 1, 2, 4, 5, 6, 7]
    assert switches[steady].tolist() == switches1[steady].tolist() == [0, 2, 4, 3, 3, 3, 3]


def test_recovery_time_uses_the_moving_average():
    dt = 0.001
    T = 200
    e = np.zeros(T)
    e[100:130] = 1.5  # 30 ms dip of 1.5 after a fault at 0.1 s, on y_r = 10 (band 0.2)
    y_ref = np.full(T, 10.0)
    tr = synthetic(y_ref - e, y_ref, np.zeros((T, 1)), dt=dt, faults=[Fault(0, 0.1)])
    # 5-sample mean leaves the band while >= 1 of the 5 samples is in the dip; the last window
    # touching the dip starts at sample 129, so it is back for good at 129 - 100 + 5 = 34 ms
    assert M.recovery_time(tr, 0.1) == pytest.approx(0.034)
    # a chatter of +-0.5 around zero averages out in a 5-sample window: recovered at once
    chatter = np.where(np.arange(T) % 2 == 0, 0.5, -0.5)
    tr2 = synthetic(y_ref - chatter, y_ref, np.zeros((T, 1)), dt=dt, faults=[Fault(0, 0.1)])
    assert M.recovery_time(tr2, 0.1, window=0.004) == 0.0
    never = np.concatenate([np.zeros(100), np.ones(100)])
    tr3 = synthetic(y_ref - never, y_ref, np.zeros((T, 1)), dt=dt, faults=[Fault(0, 0.1)])
    assert np.isnan(M.recovery_time(tr3, 0.1))
    with pytest.raises(ValueError, match="outside the trajectory"):
        M.recovery_time(tr, 5.0)


def test_tail_band_and_window_are_checked_not_read_silently():
    """A tail above 1 read the segments before (ripple 8 of the whole run instead of 0.1 of
    the last quarter), a NaN band gave a settling time of 0.0 s (settled at once) and a
    negative one nan, a NaN tail or window crashed in ``round``: each now raises naming it."""
    tr = synthetic(Y, R, U)
    seg = M.segments(tr)[-1]  # k = 6..12, y_r = 4
    assert M.ripple(tr, seg, tail=1.0) == pytest.approx(9.0 - 3.95, abs=1e-12)
    assert M.ripple(tr, seg, tail=0.5) == pytest.approx(4.05 - 4.0, abs=1e-12)
    for tail in (0.0, -0.25, 1.5, float("nan"), float("inf")):
        with pytest.raises(ValueError, match=r"tail must be a fraction in \(0, 1\]"):
            M.ripple(tr, seg, tail=tail)
        with pytest.raises(ValueError, match="tail must be"):
            M.roles(tr, seg, tail=tail)
        with pytest.raises(ValueError, match="tail must be"):
            seg.steady(tail)
    with pytest.raises(ValueError, match="tail must be"):
        M.ripple(tr, seg, tail="0.25")  # a ParameterTypeError, also a ValueError
    for band in (-0.02, float("nan"), float("inf")):
        with pytest.raises(ValueError, match=r"band must be a finite real >= 0"):
            M.settling_time(tr, seg, band=band)
        with pytest.raises(ValueError, match="band must be"):
            M.recovery_time(tr, 0.6, band=band)
    assert M.settling_time(tr, seg, band=0.02) == pytest.approx(0.2, abs=1e-12)  # 9, 4.5 outside 0.1
    for window in (0.0, -0.005, float("nan")):
        with pytest.raises(ValueError, match=r"window must be a finite time > 0 s"):
            M.recovery_time(tr, 0.6, window=window)
    # a window longer than the segment: no moving average, nan (1e305 s overflowed in int())
    assert np.isnan(M.recovery_time(tr, 0.6, window=1e305))
    with pytest.raises(ValueError, match="t_fault must be"):
        M.recovery_time(tr, "0.6")
    for t_fault in (float("nan"), float("-inf"), float("inf")):  # -inf: OverflowError in grid_step
        with pytest.raises(ValueError, match=r"t_fault must be a finite real number of seconds, got"):
            M.recovery_time(tr, t_fault)


def test_settling_and_overshoot_share_the_zero_step_rule():
    """A step of 5e-7 towards a target of 1e4 is below 1e-9 of the target's scale (1e-5): no
    overshoot, and the settling band is 2 % of |y_target| (200), so y within 100 of the target
    is settled from the start (a band of 2 % of the step, 1e-8, would never be met)."""
    y = [1e4 - 5e-7, 1e4 + 100.0, 1e4 - 100.0, 1e4]
    tr = synthetic(y, [1e4] * 4, np.zeros((4, 1)))
    seg = M.segments(tr)[0]
    assert np.isnan(M.overshoot(tr, seg))
    assert M.settling_time(tr, seg) == 0.0
    # a step of 2e-5 is above that scale: a real step with its own 2 % band (4e-7), met only
    # from the last sample (k = 3, exactly on target: t = 0.3 s)
    y[0] = 1e4 - 2e-5
    tr = synthetic(y, [1e4] * 4, np.zeros((4, 1)))
    assert M.overshoot(tr, M.segments(tr)[0]) == pytest.approx(100.0 / 2e-5 * 100.0, rel=1e-6)
    assert M.settling_time(tr, M.segments(tr)[0]) == pytest.approx(0.3, rel=1e-12)


@pytest.mark.parametrize("scale", [1.0, 1e-11, 1e-20])
def test_overshoot_and_settling_do_not_depend_on_the_output_units(scale):
    """The zero-step rule had an absolute floor (1e-9 max(1, |y_target|)): a step from 0 to
    2.8e-10 counted as zero, so its overshoot was nan and its settling band 2 % of |y_target|
    instead of the step's (the paper's plant with c scaled by 1e-11 under ASC: overshoots
    nan, nan and settling 0.173 s for 0.150 s in the paper's units)."""
    y = np.array([0.0, 20.0, 33.0, 27.0, 28.2, 28.0]) * scale
    tr = synthetic(y, np.full(6, 28.0 * scale), np.zeros((6, 1)))
    seg = M.segments(tr)[0]
    assert M.overshoot(tr, seg) == pytest.approx(5.0 / 28.0 * 100.0, rel=1e-9)
    assert M.settling_time(tr, seg) == pytest.approx(0.4, rel=1e-12)  # 28.2: inside 2 % of 28


def test_zero_step_settles_in_the_band_of_the_target_and_a_zero_target_has_a_zero_band():
    """The module docstring's rules: a step of zero is measured against 2 % of |y_target|
    (settled at once here: 0.0, not nan); with y_target = 0 the band has zero width, so a
    settling or recovery time exists only where y is exactly on target."""
    near = synthetic([10.0, 10.1, 10.3, 10.1, 10.0], [10.0] * 5, np.zeros((5, 1)))
    # band 0.2 around 10: k = 2 (10.3) is the last sample outside -> settled from t = 0.3 s
    assert M.settling_time(near, M.segments(near)[0]) == pytest.approx(0.3, rel=1e-12)
    dt, T = 0.001, 200
    zero = np.zeros(T)
    tiny = np.full(T, 1e-12)  # any deviation from 0 is outside a band of zero width
    for y, settled in ((zero, 0.0), (tiny, None)):
        tr = synthetic(y, zero, np.zeros((T, 1)), dt=dt, faults=[Fault(0, 0.1)])
        seg = M.segments(tr)[1]
        assert seg.cause == "fault" and seg.y_target == 0.0
        for value in (M.settling_time(tr, seg), M.recovery_time(tr, 0.1)):
            assert np.isnan(value) if settled is None else value == settled, value
    # exactly on a zero target from k = 150 on: recovered 50 ms + the 5-sample window after 0.1 s
    late = np.where(np.arange(T) < 150, 1e-3, 0.0)
    tr = synthetic(late, zero, np.zeros((T, 1)), dt=dt, faults=[Fault(0, 0.1)])
    assert M.settling_time(tr, M.segments(tr)[1]) == pytest.approx(0.05, rel=1e-12)
    assert M.recovery_time(tr, 0.1) == pytest.approx(0.054, rel=1e-12)


def _recovery_by_segments(traj, t_fault, band=0.02, window=0.005):
    """``recovery_time`` from its definition over ``segments``: the moving average of ``e``
    from the fault's step to the end of the segment holding it."""
    from bcast_env.dynamics import grid_step

    k_f = grid_step(t_fault, traj.dt, limit=len(traj.t))
    seg = next(s for s in M.segments(traj) if s.k0 <= k_f < s.k1)
    w = max(1, int(round(window / traj.dt)))
    e = traj.e[k_f : seg.k1]
    if e.size < w:
        return float("nan")
    avg = np.convolve(e, np.ones(w) / w, mode="valid")
    outside = np.flatnonzero(np.abs(avg) > band * abs(seg.y_target))
    if outside.size == 0:
        return 0.0
    return float("nan") if outside[-1] == avg.size - 1 else float((outside[-1] + w) * traj.dt)


def _faulted_by_hand(traj, window):
    """Which agents a fault other than ``recover`` acts on at some sample of ``window``,
    sample by sample: the last fault started (by time, then list order) on the agent."""
    from bcast_env.dynamics import grid_step

    hit = np.zeros(traj.n_agents, bool)
    T = len(traj.t)
    starts = sorted((grid_step(f.t_start, traj.dt, limit=T + 1), j, f) for j, f in enumerate(traj.faults))
    for k in range(*window.indices(T)):
        now = {}
        for k0, _, f in starts:
            if k0 <= k:
                now[f.agent] = f
        for agent, f in now.items():
            if f.kind != "recover" and agent < traj.n_agents:
                hit[agent] = True
    return hit


def test_metrics_over_every_segment_of_hundreds_of_faults_are_each_segments_own():
    """A trajectory of 300 faults and recoveries (about as many segments): each segment's
    roles, and each fault's recovery time, are what the definitions give segment by segment
    (the faults are compiled once for all the calls on the trajectory); a second trajectory
    in between, and a list of faults changed between calls, give their own answers."""
    rng = np.random.default_rng(11)
    T, m, dt = 3000, 4, 1e-3
    u_r = np.repeat([10.0, 6.0, 8.0], T // 3)
    y = u_r + rng.normal(0.0, 0.05, T) + np.where(rng.random(T) < 0.01, 1.0, 0.0)
    u = rng.choice([0.0, 1.5, 3.0], (T, m), p=[0.45, 0.1, 0.45])
    times = np.sort(rng.choice(np.arange(T) * dt, 300, replace=False))
    faults = [
        Fault(int(rng.integers(m)), float(t), "recover" if rng.random() < 0.5 else "zero") for t in times
    ]
    traj = synthetic(y, u_r, u, dt=dt, faults=faults)
    other = synthetic(y[:100], u_r[:100], u[:100], dt=dt, faults=faults[:5])
    segs = M.segments(traj)
    assert len(segs) > 250
    for seg in segs[::7]:
        window = seg.steady()
        assert M.faulted_agents(traj, window).tolist() == _faulted_by_hand(traj, window).tolist()
        assert (
            M.faulted_agents(other, slice(0, 100)).tolist() == _faulted_by_hand(other, slice(0, 100)).tolist()
        )
    for seg in segs:
        if seg.cause in M.FAULT_CAUSES:
            got, want = M.recovery_time(traj, seg.t0), _recovery_by_segments(traj, seg.t0)
            assert got == want or (np.isnan(got) and np.isnan(want)), seg
    listed = synthetic(y, u_r, u, dt=dt, faults=())
    object.__setattr__(listed, "faults", [Fault(0, 0.5)])
    assert M.faulted_agents(listed, slice(600, 700)).tolist() == [True, False, False, False]
    listed.faults[0] = Fault(1, 0.5)  # a list may change between calls: not compiled for good
    assert M.faulted_agents(listed, slice(600, 700)).tolist() == [False, True, False, False]
    with pytest.raises(ValueError, match="outside the trajectory"):
        M.recovery_time(traj, T * dt)


def test_fault_intervals_refuse_a_window_past_the_episode_they_were_compiled_for():
    """``FaultIntervals.of(faults, dt, n_steps)`` answers windows that end before step
    ``n_steps`` as ``faulted_between`` does; a later fault is capped at ``n_steps + 1``, so a
    window past the episode (which would count it in effect) raises ``ValueError`` naming
    ``last`` instead of answering True."""
    from bcast_env.faults import FaultIntervals, faulted_between

    faults = [Fault(0, 0.03), Fault(1, 0.002)]
    dt, n_steps = 1e-3, 10
    intervals = FaultIntervals.of(faults, dt, n_steps)
    for first, last in [(0, 1), (0, 2), (3, 9), (9, 9)]:
        assert (
            intervals.faulted_between(2, first, last).tolist()
            == faulted_between(faults, 2, dt, first, last).tolist()
        )
    assert faulted_between(faults, 2, dt, 0, 20).tolist() == [False, True]  # step 30 > 20
    with pytest.raises(ValueError, match=r"last = 20 must be a step before n_steps = 10"):
        intervals.faulted_between(2, 0, 20)


def test_a_trajectory_without_samples_or_of_mismatched_shapes_is_refused_by_field():
    """Trajectory checks its shapes on construction, so a hand-built one fails naming the
    field rather than inside a metric (an empty one made ``segments`` raise IndexError and the
    averages return nan with numpy's RuntimeWarning)."""
    z, u0 = np.zeros(0), np.zeros((0, 2))
    with pytest.raises(ValueError, match=r"Trajectory.t must have shape \(T,\) with T >= 1"):
        Trajectory(t=z, y=z, y_ref=z, e=z, u=u0, u_commanded=u0, phi=None, u_r=z, dt=0.1)
    tr = synthetic(Y, R, U)
    fields = {k: getattr(tr, k) for k in tr.__dataclass_fields__}
    for name, bad, match in [
        ("y", np.zeros(11), r"Trajectory.y must have shape \(12,\)"),
        ("u_commanded", np.zeros((12, 3)), r"Trajectory.u_commanded must have shape \(12, 2\)"),
        ("phi", np.zeros((12, 3)), r"Trajectory.phi must have shape \(12, 2\)"),
        ("u_max", np.zeros(3), r"Trajectory.u_max must have shape \(2,\)"),
        ("u", np.zeros((12, 0)), r"Trajectory.u must have shape \(12, m\) with m >= 1"),
        ("dt", 0.0, "Trajectory.dt"),
        ("dt", float("nan"), "Trajectory.dt"),
    ]:
        with pytest.raises(ValueError, match=match):
            Trajectory(**{**fields, name: bad})
    with pytest.raises(TypeError, match=r"Trajectory.e must be a real numpy array, got list"):
        Trajectory(**{**fields, "e": list(tr.e)})
    with pytest.raises(TypeError, match=r"Trajectory.y_ref must be a real numpy array, got dtype complex128"):
        Trajectory(**{**fields, "y_ref": tr.y_ref + 0j})
    with pytest.raises(TypeError, match=r"Trajectory.phi must be a real numpy array, got list"):
        Trajectory(**{**fields, "phi": np.zeros((12, 2)).tolist()})


def test_a_window_of_no_samples_and_missing_bounds_raise_naming_what_is_missing():
    """Averages and roles over no samples have no value: ``window_roles`` had called every
    agent "on" (``all`` of nothing is True) and ``mean_input`` returned nan; the metrics that
    read the bounds say so when the trajectory has none (the field's default)."""
    from bcast_env.costs import CostModel, running_cost

    tr = synthetic(Y, R, U)
    for f in (M.window_roles, M.mean_input, M.active_fraction, M.starts_stops):
        with pytest.raises(
            ValueError, match=r"window = slice\(3, 3, None\) selects none of the trajectory's 12"
        ):
            f(tr, slice(3, 3))
    with pytest.raises(ValueError, match="selects none"):
        running_cost(tr, CostModel(1.0, 1.0, n_agents=2), slice(12, None))
    assert M.window_roles(tr, slice(0, 1)) == {"on": [0], "off": [1], "modulating": [], "faulted": []}
    np.testing.assert_array_equal(M.faulted_agents(tr, slice(3, 3)), [False, False])  # none in effect
    fields = {k: getattr(tr, k) for k in tr.__dataclass_fields__}
    bare = Trajectory(**{**fields, "u_min": np.zeros(0), "u_max": np.zeros(0)})
    np.testing.assert_allclose(M.mean_input(bare), U.mean(axis=0), rtol=1e-15)  # no bounds needed
    for call in (lambda: M.active_fraction(bare), lambda: M.window_roles(bare, slice(0, 4))):
        with pytest.raises(ValueError, match="needs the agents' bounds"):
            call()


@pytest.mark.parametrize("window", [-1, 3, [0, 1], np.arange(3), 0.5])
def test_a_window_that_is_not_a_slice_is_refused_by_name(window):
    """An int indexed one row (``-1``: the last sample alone, silently), a float raised numpy's
    IndexError, ``window_roles`` an AttributeError about ``indices``."""
    from bcast_env.costs import CostModel, running_cost

    tr = synthetic(Y, R, U)
    calls = [M.mean_input, M.active_fraction, M.starts_stops]
    calls.append(lambda t, w: running_cost(t, CostModel(1.0, 1.0, n_agents=2), w))
    for f in calls:  # None: every sample
        with pytest.raises(TypeError, match=r"window must be a slice of the samples \(.*\) or None, got"):
            f(tr, window)
    for f in (M.window_roles, M.faulted_agents):  # a window is required
        with pytest.raises(
            TypeError,
            match=r"window must be a slice of the samples \(slice\(k0, k1\), Segment.steady\(\)\), got",
        ):
            f(tr, window)
    with pytest.raises(TypeError, match=r"Segment.steady\(\)\), got NoneType None"):
        M.window_roles(tr, None)


def test_a_trajectory_with_a_non_finite_sample_is_refused_naming_the_field_and_the_sample():
    """A NaN compares False against every band: a hand-built trajectory whose output turned NaN
    after k = 3 was "settled" at 0.3 s with overshoot 0.0, "recovered" at once after a fault,
    and its NaN inputs were an agent "modulating". Refused where it is built."""
    tr = synthetic(Y, R, U, faults=[Fault(0, 0.9)])
    fields = {k: getattr(tr, k) for k in tr.__dataclass_fields__}
    y = tr.y.copy()
    y[4:] = np.nan
    with pytest.raises(ValueError, match=r"Trajectory.y must be finite, got nan at index 4"):
        Trajectory(**{**fields, "y": y, "e": tr.y_ref - y})
    u = tr.u.copy()
    u[7, 1] = np.inf
    with pytest.raises(ValueError, match=r"Trajectory.u must be finite, got inf at index \(7, 1\)"):
        Trajectory(**{**fields, "u": u})
    for name in ("t", "y_ref", "e", "u_r", "u_commanded", "u_max"):
        bad = getattr(tr, name).astype(float)
        bad.flat[-1] = -np.inf
        with pytest.raises(ValueError, match=rf"Trajectory.{name} must be finite, got -inf at index"):
            Trajectory(**{**fields, name: bad})
