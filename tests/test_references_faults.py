"""Reference components, fault schedules and the Assumption 1-3 checks."""

import re
import warnings

import numpy as np
import pytest

import bcast_env
from bcast_env import AssumptionWarning, Fault, Levels, Plant, PlantGenerated
from bcast_env.faults import FaultSchedule, FaultTable, make_faults
from bcast_env.references import make_reference


def test_levels_in_y_r_convert_through_dc_gain():
    plant = Plant.from_tf([2.0], [1.0, 1.0])  # G(0) = 2
    ref = Levels([(0.0, 4.0), (0.5, 1.0)])
    assert ref.u_pieces(plant) == [(0.0, 2.0), (0.5, 0.5)]
    assert Levels([(0.0, 4.0)], kind="u_r").u_pieces(plant) == [(0.0, 4.0)]
    sched = ref.compile(plant, 0.1)
    assert sched.start_steps.tolist() == [[0, 5]] and sched.jump.tolist() == [True]
    assert [sched.piece_at(k).tolist() for k in (0, 4, 5, 9)] == [[0], [0], [1], [1]]
    assert sched.events == frozenset({5})


def test_switch_between_grid_points_takes_effect_at_next_step():
    sched = Levels([(0.0, 1.0), (0.00025, 2.0)]).compile(Plant.paper(), 1e-4)
    assert sched.start_steps.tolist() == [[0, 3]]


def test_make_reference_accepts_documented_forms():
    assert make_reference(28) == Levels(28.0)
    assert make_reference([(0, 28), (0.2, 10)]).pieces == ((0.0, 28.0), (0.2, 10.0))
    gen = PlantGenerated([(0, 5.0)])
    assert make_reference(gen) is gen and not gen.compile(Plant.paper(), 1e-4).jump


def test_u_r_reference_levels_in_env():
    env = bcast_env.parallel_env(reference=Levels([(0.0, 12.0)], kind="u_r"), t_final=0.01)
    _, infos = env.reset()
    assert infos["agent_0"]["u_r"] == 12.0 and infos["agent_0"]["y_ref"] == pytest.approx(12.0)


def test_fault_schedule_applies_in_time_order():
    faults = make_faults(
        [(1, 0.2, "stuck", 3.0), Fault(0, 0.1, "scale", 0.5), dict(agent=1, t_start=0.3, kind="zero")],
        n_agents=3,
    )
    assert [f.t_start for f in faults] == [0.1, 0.2, 0.3]
    sched = FaultSchedule.compile(faults, 0.01)
    u = np.array([2.0, 1.0, 1.0])
    assert sched.apply(u, 9) is u  # nothing active yet
    np.testing.assert_array_equal(sched.apply(u, 10), [1.0, 1.0, 1.0])
    np.testing.assert_array_equal(sched.apply(u, 20), [1.0, 3.0, 1.0])
    np.testing.assert_array_equal(sched.apply(u, 30), [1.0, 0.0, 1.0])  # later fault wins
    np.testing.assert_array_equal(u, [2.0, 1.0, 1.0])  # input untouched
    batched = sched.apply(np.ones((4, 3)), 30)
    assert batched.shape == (4, 3) and np.all(batched[:, 1] == 0.0)
    assert sorted(sched.active(0.25, 3)) == [0, 1]
    # a fault is in effect from its t_start on, that instant included
    assert sched.active(0.1, 3) == {0: faults[0]} and sched.active(0.3, 3)[1] == faults[2]
    assert sched.active(0.0999, 3) == {}


def _applied_in_order(faults, u, k, dt):
    """The fault table applied fault by fault in time order (the definition)."""
    out = u.copy()
    for f in sorted(faults, key=lambda f: f.t_start):
        if k >= round(f.t_start / dt):
            out[..., f.agent] = f.applied(u[..., f.agent])
    return out


@pytest.mark.parametrize("cached_rows", [None, 0, 3])
def test_fault_schedules_match_the_table_at_every_step_in_any_order(cached_rows, monkeypatch):
    """The compiled schedules (live set cached per interval, up to ``CACHED_LIVE_ROWS`` rows
    in all, pinned values precomputed) give what applying each fault in time order gives, bit
    for bit, whatever order the steps come in, with every live set kept, none or a few; the
    batch schedule gives every copy its own list's result."""
    from bcast_env import faults as faults_module
    from bcast_env.faults import BatchFaultSchedule

    if cached_rows is not None:
        monkeypatch.setattr(faults_module, "CACHED_LIVE_ROWS", cached_rows)

    rng = np.random.default_rng(3)
    dt, m = 0.01, 4
    kinds = ["zero", "stuck", "scale"]
    lists = []
    for _ in range(5):
        drawn = {  # one fault per agent and start time (make_faults refuses two)
            (int(rng.integers(m)), float(rng.integers(0, 12)) * dt): (
                kinds[rng.integers(3)],
                float(rng.uniform(0, 2)),
            )
            for _ in range(int(rng.integers(0, 6)))
        }
        faults = [Fault(a, t, kind, 0.0 if kind == "zero" else v) for (a, t), (kind, v) in drawn.items()]
        lists.append(make_faults(faults, n_agents=m))
    lists += [
        (),  # no faults
        # three faults of agent 1 on one step (3): the last replaces the others there
        make_faults([(1, 0.0298, "stuck", 2.0), (1, 0.0299, "scale", 0.5), (1, 0.03, "zero")], m),
        make_faults([(2, 0.05, "scale", 0.7), (3, 99.0, "stuck", 1.0), (2, 0.08, "stuck", 0.1)], m),
    ]
    u = rng.uniform(-1.0, 3.0, (len(lists), m))
    u0 = u.copy()
    with pytest.warns(bcast_env.TimeGridWarning, match="2 faults never act"):
        batch = BatchFaultSchedule.compile(lists, dt, t_final=0.12)  # 99 s: after t_final, never fires
    with pytest.warns(bcast_env.TimeGridWarning, match="2 faults never act"):
        singles = [FaultSchedule.compile(fs, dt, t_final=0.12) for fs in lists]
    steps = rng.permutation(np.r_[np.arange(13), np.arange(13)])  # the episode's steps, repeated, any order
    for k in steps.tolist():
        want = np.stack([_applied_in_order(fs, u[i], k, dt) for i, fs in enumerate(lists)])
        np.testing.assert_array_equal(batch.apply(u, k), want, err_msg=f"batch, k = {k}")
        for i, sch in enumerate(singles):
            np.testing.assert_array_equal(
                sch.apply(u[i : i + 1], k), want[i : i + 1], err_msg=f"copy {i}, k = {k}"
            )
    np.testing.assert_array_equal(u, u0)  # the commanded inputs are never written to
    cap = faults_module.CACHED_LIVE_ROWS
    for sch in [batch, *singles]:  # the rows kept, counted, within the cap
        assert sch._cached_rows == sum(live.agent.size for live in sch._intervals.values()) <= cap
    assert any(f.kind == "scale" for fs in lists for f in fs)
    assert batch.apply(u, 3)[-2, 1] == 0.0  # of three faults at one step, the last listed wins


def test_assumption_3_with_per_agent_bounds():
    # capacities 1 + 2 + 3 = 6 >= u_r = 5.5: fine; 6.5 is not
    bcast_env.parallel_env(n_agents=3, u_max=[1.0, 2.0, 3.0], reference=5.5, t_final=0.01)
    # per-agent bounds: the summed range is named as a sum, not as m U_p
    with pytest.raises(
        bcast_env.AssumptionError, match=r"u_r = 6.5, outside \[sum U_n, sum U_p\] = \[0, 6\]"
    ):
        bcast_env.parallel_env(n_agents=3, u_max=[1.0, 2.0, 3.0], reference=6.5, t_final=0.01)
    with pytest.raises(bcast_env.AssumptionError, match=r"outside \[m U_n, m U_p\] = \[0, 6\] for 3 agents"):
        bcast_env.parallel_env(n_agents=3, u_max=2.0, reference=6.5, t_final=0.01)


def test_assumption_3_bounds_u_r_from_below_and_checks_every_piece_that_runs():
    """Assumption 3 is ``m U_n <= u_r <= m U_p`` for every piece from t = 0 to t_final: the
    paper's plant has G(0) = 1, so y_r = 8 needs u_r = 8 < m U_n = 10 with U_n = 1, and y_r = -5
    needs u_r = -5 < 0; a piece from 0.3 s of a 0.4 s episode runs for 0.1 s and is checked."""
    with pytest.raises(bcast_env.AssumptionError, match=r"u_r = 8, outside \[m U_n, m U_p\] = \[10, 30\]"):
        bcast_env.parallel_env(u_min=1.0, reference=8.0, t_final=0.01)
    with pytest.raises(bcast_env.AssumptionError, match=r"u_r = -5, outside \[m U_n, m U_p\] = \[0, 30\]"):
        bcast_env.parallel_env(reference=-5.0, t_final=0.01)
    with pytest.raises(bcast_env.AssumptionError, match=r"piece from t = 0.3 s needs u_r = 40"):
        bcast_env.parallel_env(reference=[(0.0, 10.0), (0.3, 40.0)], t_final=0.4)


def test_levels_after_the_episode_are_not_checked():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        bcast_env.parallel_env(reference=[(0.0, 10.0), (1.0, 100.0)], t_final=0.5)


def test_condition_2_faults_leave_enough_capacity_without_warning():
    with warnings.catch_warnings():
        warnings.simplefilter("error", AssumptionWarning)
        bcast_env.parallel_env(**bcast_env.scenarios.paper_condition_2())


def test_stuck_at_u_p_fault_counts_toward_capacity():
    # 9 agents stuck at U_p = 3 apply 27 > u_r = 10 even with the last agent at 0: warn
    with pytest.warns(AssumptionWarning, match=r"\[27, 30\]"):
        bcast_env.parallel_env(reference=10.0, faults=[Fault(i, 0.1, "stuck", 3.0) for i in range(9)])


@pytest.mark.parametrize("scale", [1.0, 1e-6, 1e-10])
def test_assumption_3_tolerance_is_relative_to_the_input_units(scale):
    """The tolerance had an absolute floor of 1e-9 input units: with U_p = 3e-10 per agent and
    8 of 10 agents failed, u_r = 1.5e-9 (2.5 times the 6e-10 the healthy two can apply) built
    without a warning, and u_r = 3.9e-9 (1.3 times m U_p) without the error."""
    faults = [Fault(i, 0.1) for i in range(8)]
    with pytest.warns(AssumptionWarning, match="Assumption 3 under faults"):
        bcast_env.parallel_env(u_max=3.0 * scale, reference=15.0 * scale, faults=faults, t_final=0.2)
    with pytest.raises(bcast_env.AssumptionError, match="Assumption 3 violated"):
        bcast_env.parallel_env(u_max=3.0 * scale, reference=39.0 * scale, t_final=0.2)
    with warnings.catch_warnings():  # at capacity, as in the paper's units: silent
        warnings.simplefilter("error", AssumptionWarning)
        bcast_env.parallel_env(u_max=3.0 * scale, reference=30.0 * scale, t_final=0.2)
        bcast_env.parallel_env(u_max=3.0 * scale, reference=6.0 * scale, faults=faults, t_final=0.2)


def test_stacked_reference_schedule_follows_each_row_at_every_step():
    """One implementation for a shared and a per-copy reference: the stacked schedule's row
    ``i`` switches at the same steps, to the same levels, with the same state jumps as copy
    ``i``'s own one-row schedule (a piece mapped onto step 0 after the first starts at step 1
    in both)."""
    from bcast_env.references import ReferenceSchedule

    plant, dt = Plant.paper(), 1e-3
    refs = [
        Levels([(0.0, 28.0), (0.005, 10.0), (0.0071, 20.0)]),
        PlantGenerated([(0.0, 20.0), (0.003, 5.0)]),
        Levels([(0.0, 12.0), (1e-13, 20.0)]),  # the second piece maps onto step 0
        Levels(15.0),
    ]
    singles = [r.compile(plant, dt, t_final=0.01) for r in refs]
    batch = ReferenceSchedule.stack(singles)
    assert batch.start_steps.shape == (4, 3) and batch.jump.tolist() == [True, False, True, True]
    assert batch.events == frozenset({1, 3, 5, 8})
    n = len(refs)
    x_b = np.zeros((n, plant.n_states))
    x_s = [np.zeros((1, plant.n_states)) for _ in refs]
    piece_b, u_b = batch.initial_piece(), batch.initial_levels(n)
    pieces_s = [s.initial_piece() for s in singles]
    u_s = [s.initial_levels(1) for s in singles]
    switched = []
    for k in range(1, 11):
        new_b = batch.switch(plant, k, piece_b, x_b)
        u_b = batch.level(new_b, piece_b, u_b)
        piece_b = new_b
        for i, s in enumerate(singles):
            new = s.switch(plant, k, pieces_s[i], x_s[i])
            u_s[i] = s.level(new, pieces_s[i], u_s[i])
            if new is not pieces_s[i]:
                switched.append((i, k))
            pieces_s[i] = new
        assert piece_b.tolist() == [int(p[0]) for p in pieces_s], k
        np.testing.assert_array_equal(u_b, np.concatenate(u_s))
        np.testing.assert_array_equal(x_b, np.concatenate(x_s))
    assert switched == [(2, 1), (1, 3), (0, 5), (0, 8)]
    # the jumps: Levels rows sit at their last level's equilibrium, PlantGenerated kept its 0
    np.testing.assert_array_equal(x_b[0], plant.equilibrium(plant.input_for_output(20.0)))
    np.testing.assert_array_equal(x_b[1], 0.0)
    assert piece_b.tolist() == [2, 1, 1, 0]


def test_signal_start_beyond_capacity_warns_assumption_3():
    """A signal has no pieces, but its value at t = 0 is known when the env is built: one
    that needs more than m U_p warns (Assumption 3) beside Assumption 2's warning."""
    from bcast_env import Signal

    with pytest.warns(AssumptionWarning) as rec:
        bcast_env.parallel_env(reference=Signal(lambda t: 100.0), t_final=0.01)
    msgs = [str(w.message) for w in rec]
    a3 = [m for m in msgs if m.startswith("Assumption 3")]
    assert len(a3) == 1 and "y_r(0) = 100, which needs u_r = 100, outside [m U_n, m U_p] = [0, 30]" in a3[0]
    with pytest.warns(AssumptionWarning) as rec:
        bcast_env.parallel_env(reference=Signal(lambda t: 20.0 + t), t_final=0.01)
    assert not [w for w in rec if str(w.message).startswith("Assumption 3")]


def test_signal_start_beyond_capacity_under_faults_at_t0_warns():
    """The signal's y_r(0) is checked against what the agents can apply under the faults in
    effect at t = 0: y_r(0) = 25 needs u_r = 25, inside [0, 30] but outside [0, 24] with two
    agents zeroed from t = 0; a fault from t = 0.005 s does not count."""
    from bcast_env import Signal

    faults = [Fault(0, 0.0, "zero"), Fault(1, 0.0, "zero")]
    with pytest.warns(AssumptionWarning) as rec:
        bcast_env.parallel_env(reference=Signal(lambda t: 25.0), t_final=0.01, faults=faults)
    a3 = [str(w.message) for w in rec if str(w.message).startswith("Assumption 3")]
    assert len(a3) == 1
    assert "u_r = 25, outside [0, 24], what the 10 agents can apply under the faults" in a3[0]
    assert "([m U_n, m U_p] = [0, 30] without them)" in a3[0]
    later = [Fault(0, 0.005, "zero"), Fault(1, 0.005, "zero")]
    with pytest.warns(AssumptionWarning) as rec:
        bcast_env.parallel_env(reference=Signal(lambda t: 25.0), t_final=0.01, faults=later)
    assert not [w for w in rec if str(w.message).startswith("Assumption 3")]


def test_assumption_3_skips_a_piece_that_never_runs():
    """dt = 1e-2: the pieces from 0.101 s and 0.104 s both start at step 11, so the level 40
    (beyond m U_p = 30) never runs: a TimeGridWarning, no AssumptionError; the same level on a
    step of its own is refused, also for a per-copy reference of the vector env."""
    from bcast_env.dynamics import TimeGridWarning

    with pytest.warns(TimeGridWarning, match=r"from t = 0.101 s \(y_r = 40\) is replaced at step 11"):
        env = bcast_env.parallel_env(dt=1e-2, t_final=0.5, reference=[(0, 5), (0.101, 40), (0.104, 8)])
    assert env.n_steps == 50
    with pytest.raises(bcast_env.AssumptionError, match="the reference piece from t = 0.2 s needs u_r = 40"):
        bcast_env.parallel_env(dt=1e-2, t_final=0.5, reference=[(0, 5), (0.101, 8), (0.2, 40)])
    with pytest.warns(TimeGridWarning):
        bcast_env.vector_env(
            2,
            dt=1e-2,
            t_final=0.5,
            reference=bcast_env.PerCopy([[(0, 5), (0.101, 40), (0.104, 8)], [(0, 5), (0.2, 8)]]),
        )


def test_two_faults_on_one_agent_at_one_time_warn_and_the_later_acts():
    """Equal t_start on one agent: the later in the list acts (it did, silently); the env warns
    as for any fault replaced on its own step, and Assumption 3 counts only the one that acts
    (agents 0-8 stuck at 3 then zeroed at one time: capacity 3 < 8, one AssumptionWarning)."""
    pair = [Fault(0, 0.1, "stuck", 3.0), Fault(0, 0.1, "zero")]
    with pytest.warns(bcast_env.TimeGridWarning, match="1 fault never acts"):
        env = bcast_env.parallel_env(reference=10.0, faults=pair)
    env.reset(seed=0)
    for _ in range(1005):
        *_, infos = env.step({a: 2.0 for a in env.agents})
    assert infos["agent_0"]["u_applied"] == 0.0
    both = [Fault(i, 0.1, "stuck", 3.0) for i in range(9)] + [Fault(i, 0.1, "zero") for i in range(9)]
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        bcast_env.parallel_env(reference=8.0, faults=both)
    assumption = [str(w.message) for w in rec if issubclass(w.category, bcast_env.AssumptionWarning)]
    assert len(assumption) == 1 and "[0, 3]" in assumption[0], assumption


def test_a_fault_replaced_on_its_own_step_warns_and_never_acts():
    """At dt = 1e-2 s, faults from 0.201 s and 0.202 s on agent 0 both start at step 21: the
    later one acts from there, the earlier never (shadowed_faults lists it); a fault after
    t_final is not listed."""
    from bcast_env.faults import shadowed_faults

    faults = [
        Fault(0, 0.201, "stuck", 3.0),
        Fault(0, 0.202),
        Fault(0, 0.6),
        Fault(0, 0.6001),
        Fault(1, 0.201),
    ]
    assert shadowed_faults(faults, 1e-2, 0.5) == [(faults[0], faults[1], 21)]
    assert shadowed_faults(faults, 1e-4, 0.5) == []
    # the inputs of steps k < n_steps are the only ones applied: faults on the last step
    # n_steps (here 10001: t_final = 1.00005 s) or later never act anyway, and are not listed
    late = [
        Fault(0, 1.00006),
        Fault(0, 1.00008, "stuck", 1.0),
        Fault(1, 0.99996),
        Fault(1, 1.0, "stuck", 1.0),
    ]
    assert shadowed_faults(late, 1e-4, 1.00005) == [(late[2], late[3], 10000)]
    assert shadowed_faults(late[2:], 1e-4, 1.0) == []  # step 10000 = n_steps: never applied
    with pytest.warns(bcast_env.TimeGridWarning, match=r"1 fault never acts: .* replaced at step 21"):
        env = bcast_env.parallel_env(dt=1e-2, t_final=0.5, faults=faults[:2])
    env.reset(seed=0)
    for _ in range(25):
        *_, infos = env.step({a: 2.0 for a in env.agents})
    assert infos["agent_0"]["u_applied"] == 0.0  # the zero fault, not the stuck one


def test_assumption_3_counts_the_same_fault_object_given_twice_once():
    """Positions, not identities: [f, f] for each agent is two faults on one step, one acts."""
    faults = [f for i in range(9) for f in [Fault(i, 0.1, "zero")] * 2]
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        bcast_env.parallel_env(reference=8.0, faults=faults)
    text = {w.category: str(w.message) for w in rec}
    assert text[bcast_env.TimeGridWarning].startswith("faults: 9 faults never act")
    assert text[bcast_env.AssumptionWarning].startswith("Assumption 3 under faults: from t = 0.1 s")


def test_the_capacity_ranges_at_many_times_are_the_ranges_at_each_time_from_each_faults_table():
    """``applied_ranges_at`` (the Assumption 3 check's path: each fault's applied inputs
    computed once) gives, at every time, what each fault's own ``applied`` gives when the
    faults in effect are applied in time order (a later fault on an agent overriding an
    earlier one), exactly; ``applied_at_bounds`` is each fault's table at ``U_n`` and ``U_p``."""
    from bcast_env.faults import applied_at_bounds, applied_ranges, applied_ranges_at

    u_min = np.array([-0.5, 0.0, 0.25, 0.0])
    u_max = np.array([3.0, 2.5, 1.75, 4.0])
    faults = [
        Fault(2, 0.3, "scale", 0.3),
        Fault(0, 0.1, "stuck", 5.0),
        Fault(2, 0.2, "zero"),
        Fault(1, 0.2, "scale", 1.7),
        Fault(0, 0.4, "scale", 0.5),
    ]
    at_min, at_max = applied_at_bounds(u_min, u_max, faults)
    assert at_min.tolist() == [f.applied(u_min[f.agent]) for f in faults]
    assert at_max.tolist() == [f.applied(u_max[f.agent]) for f in faults]
    times = [0.0, 0.1, 0.2, 0.25, 0.3, 0.4, 1.0]
    for t, (off, lo, hi, pinned) in zip(times, applied_ranges_at(u_min, u_max, faults, times), strict=True):
        want_lo, want_hi, want_pin = u_min.copy(), u_max.copy(), np.zeros(4, bool)
        for f in sorted(faults, key=lambda f: f.t_start):
            if f.t_start <= t:
                want_lo[f.agent] = f.applied(u_min[f.agent])
                want_hi[f.agent] = f.applied(u_max[f.agent])
                want_pin[f.agent] = f.kind in ("zero", "stuck")
        assert off.tolist() == lo.tolist() == want_lo.tolist(), t
        assert hi.tolist() == want_hi.tolist() and pinned.tolist() == want_pin.tolist(), t
        single = applied_ranges(u_min, u_max, faults, t)
        assert all(np.array_equal(a, b) for a, b in zip(single, (off, lo, hi, pinned), strict=True))
    # at t = 0.4: agent 0 scaled by 0.5 (the stuck fault replaced), 1 scaled by 1.7, 2 scaled by 0.3
    off, lo, hi, pinned = applied_ranges(u_min, u_max, faults, 0.4)
    np.testing.assert_allclose(hi, [1.5, 4.25, 0.525, 4.0], rtol=1e-15)
    assert pinned.tolist() == [False, False, False, False]
    off, lo, hi, pinned = applied_ranges(u_min, u_max, faults, 0.25)
    assert hi.tolist() == [5.0, 2.5 * 1.7, 0.0, 4.0] and pinned.tolist() == [True, False, True, False]


def _ranges_at_each_time(u_min, u_max, faults, t):
    """The ranges at ``t`` by a pass over every fault (what ``applied_ranges`` must give)."""
    off, hi, pinned = np.array(u_min, dtype=float), np.array(u_max, dtype=float), np.zeros(len(u_min), bool)
    for f in sorted(faults, key=lambda f: f.t_start):
        if not f.t_start > t:  # a NaN time: every fault in effect
            off[f.agent], hi[f.agent] = f.applied(u_min[f.agent]), f.applied(u_max[f.agent])
            pinned[f.agent] = f.pinned
    return off, off.copy(), hi, pinned


def test_the_capacity_sweep_gives_each_times_ranges_in_any_order_of_times():
    """``applied_ranges_at`` sweeps the faults once in time order (``sweep_ranges``) and gives,
    for times in any order (repeated, NaN), the ranges of a pass over every fault at each
    time, bit for bit; the sweep yields each time once, earliest first, NaN last."""
    from bcast_env.faults import applied_ranges_at, sweep_ranges

    rng = np.random.default_rng(3)
    kinds = ("zero", "stuck", "scale", "recover")
    for _ in range(300):
        m = int(rng.integers(1, 5))
        faults = []
        for _ in range(int(rng.integers(0, 10))):
            kind = kinds[int(rng.integers(4))]
            value = float(rng.uniform(0, 3)) if kind in ("stuck", "scale") else 0.0
            t = float(rng.choice([0.0, 0.1, 0.2, rng.uniform(0, 0.5)]))
            faults.append(Fault(int(rng.integers(m)), t, kind, value))
        u_min, u_max = rng.uniform(-1, 0, m), rng.uniform(1, 3, m)
        times = [
            float(t) for t in rng.choice([0.0, 0.05, 0.1, 0.2, 1.0, np.nan], size=int(rng.integers(0, 7)))
        ]
        got = applied_ranges_at(u_min, u_max, faults, times)
        assert len(got) == len(times)
        for t, ranges in zip(times, got, strict=True):
            want = _ranges_at_each_time(u_min, u_max, faults, t)
            assert all(a.dtype == b.dtype and np.array_equal(a, b) for a, b in zip(ranges, want, strict=True))
        visited = [pos for pos, *_ in sweep_ranges(u_min, u_max, faults, times)]
        assert sorted(visited) == list(range(len(times)))
        seen = [times[p] for p in visited]
        finite = [t for t in seen if not np.isnan(t)]
        assert finite == sorted(finite) and seen[len(finite) :] == [t for t in times if np.isnan(t)]


def test_assumption_3_with_hundreds_of_faults_checks_every_fault_time():
    """Assumption 3 under 400 faults (one capacity per fault time, from one sweep): the
    warnings name the times where the summed capacity falls short, as a check at each time."""
    from bcast_env.assumptions import check_assumption_3

    rng = np.random.default_rng(5)
    m = 20
    faults = [
        Fault(int(rng.integers(m)), float(t), str(rng.choice(["zero", "recover"])))
        for t in rng.uniform(0, 0.4, 400)
    ]
    u_min, u_max = np.zeros(m), np.full(m, 3.0)
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        check_assumption_3(Levels(50.0, kind="u_r"), Plant.paper(), u_min, u_max, faults, 0.4)
    times = sorted({0.0} | {f.t_start for f in faults})
    short = [t for t in times if _ranges_at_each_time(u_min, u_max, faults, t)[2].sum() < 50.0]
    assert len(short) > 4
    (message,) = [str(w.message) for w in rec]  # one warning: the first, the count, the last
    first, count, listed, last = re.fullmatch(
        r"Assumption 3 under faults: from t = (\S+) s .* the same at (\d+) later times "
        r"\(t = (\S+, \S+, \S+), \.\.\. s\), the last from t = (\S+) s: .*",
        message,
    ).groups()
    assert int(count) == len(short) - 1
    got = [float(first), *(float(t) for t in listed.split(", ")), float(last)]
    assert got == pytest.approx([*short[:4], short[-1]], rel=1e-5, abs=0)  # printed with %g


def test_shadowed_faults_of_many_same_step_pairs_name_the_one_that_acts():
    """Thousands of faults on one agent, two on each step: each first is replaced by the
    second of its step (the last fault mapped there), as one scan of the agent's faults finds."""
    from bcast_env.faults import shadowed_positions

    faults = [Fault(0, (k // 2) * 1e-3, "stuck", float(k)) for k in range(4000)]
    assert shadowed_positions(faults, 1e-3) == [(k, k + 1, k // 2) for k in range(0, 4000, 2)]
    triples = [Fault(1, (k // 3) * 1e-3) for k in range(300)]  # three on a step: the third acts
    assert shadowed_positions(triples, 1e-3) == sorted(
        (k + d, k + 2, k // 3) for k in range(0, 300, 3) for d in (0, 1)
    )


def test_assumption_3_tolerance_is_relative_to_the_bounds_not_their_cancelling_sums():
    """``U_n = U_p = (-0.1, -0.2, 0.3)`` sums to -5.6e-17 in float64, not 0: with a tolerance
    relative to the sums (5.6e-26) ``u_r = 0`` raised, and the batched test did not clear it."""
    from bcast_env.assumptions import assumption_3_clear

    bounds = [-0.1, -0.2, 0.3]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        bcast_env.parallel_env(n_agents=3, u_min=bounds, u_max=bounds, reference=0.0, t_final=0.01)
    u = np.array(bounds)
    assert assumption_3_clear(np.zeros((1, 1)), u, u, FaultTable.of([()])).tolist() == [True]
    with pytest.raises(bcast_env.AssumptionError, match="Assumption 3 violated"):  # still relative
        bcast_env.parallel_env(n_agents=3, u_min=bounds, u_max=bounds, reference=1e-6, t_final=0.01)


# ---------------------------------------------------------------- recovery from a fault
def _fail_and_recover(**extra):
    faults = [Fault(0, 0.2, "zero"), Fault(0, 0.3, "recover")]
    return bcast_env.parallel_env(reference=[(0.0, 28.0), (0.2, 10.0)], faults=faults, **extra)


def test_a_recover_fault_ends_the_earlier_fault_on_its_step():
    from bcast_env import metrics
    from bcast_env.policies import ASC

    tr = bcast_env.rollout(_fail_and_recover(), ASC.paper())
    k2, k3 = 2000, 3000  # 0.2 s and 0.3 s at dt = 1e-4 s
    np.testing.assert_array_equal(tr.u[:k2, 0], tr.u_commanded[:k2, 0])
    assert np.all(tr.u[k2:k3, 0] == 0.0)
    np.testing.assert_array_equal(tr.u[k3:, 0], tr.u_commanded[k3:, 0])
    # after it recovers agent 0 is on again (the cheapest of the paper's gains (16)):
    # measured roles 3 / 1 / 6 over the last segment, as without the fault
    segs = metrics.segments(tr)
    assert [(s.t0, s.cause) for s in segs] == [(0.0, "start"), (0.2, "reference"), (0.3, "recover")]
    assert metrics.roles(tr, segs[1])["faulted"] == [0]
    # no step of y_r at a recovery: no overshoot, and settling within 2 % of |y_r| = 10
    # (0.2), not of the 0.29 between y at the recovery and y_r (measured: 0.068 s)
    rec = segs[2]
    assert np.isnan(metrics.overshoot(tr, rec))
    settle = metrics.settling_time(tr, rec)
    assert 0.0 < settle < 0.1
    k_in = rec.k0 + round(settle / tr.dt)
    assert np.abs(tr.y[k_in : rec.k1] - 10.0).max() <= 0.2
    assert np.abs(tr.y[k_in - 1] - 10.0) > 0.2
    # a fault on the same step as a recovery makes it a fault event
    both = [*_fail_and_recover().faults, Fault(1, 0.3, "zero")]
    tr2 = bcast_env.rollout(
        bcast_env.parallel_env(reference=[(0.0, 28.0), (0.2, 10.0)], faults=both), ASC.paper()
    )
    assert [s.cause for s in metrics.segments(tr2)] == ["start", "reference", "fault"]
    last = metrics.roles(tr, segs[2])
    assert last["faulted"] == [] and last["on"] == [0, 1, 2] and last["modulating"] == [3]
    assert abs(tr.u[k3:, 0].mean() - 3.0) <= 1e-12
    assert metrics.faulted_agents(tr, slice(k2, k3)).tolist() == [True] + [False] * 9
    assert not metrics.faulted_agents(tr, slice(k3, None)).any()


def test_a_recover_fault_reports_healthy_in_the_infos_and_alone_changes_nothing():
    from bcast_env.policies import ASC

    env = _fail_and_recover()
    obs, _ = env.reset(seed=0)
    pol = ASC.paper()
    pol.reset(dt=env.dt)
    flags = []
    while env.agents:
        obs, _, _, _, infos = env.step(pol.act(obs))
        flags.append(infos["agent_0"]["faulted"])
    # faulted over [0.2, 0.3) s only: agent 0 commands U_p there (measured), the plant gets 0
    assert np.flatnonzero(flags).tolist() == list(range(2000, 3000))
    plain = bcast_env.rollout(bcast_env.parallel_env(reference=[(0.0, 28.0), (0.2, 10.0)]), ASC.paper())
    healed = bcast_env.rollout(
        bcast_env.parallel_env(reference=[(0.0, 28.0), (0.2, 10.0)], faults=[Fault(3, 0.1, "recover")]),
        ASC.paper(),
    )
    np.testing.assert_array_equal(plain.y, healed.y)


def test_a_recover_fault_per_copy_in_the_vector_env_is_the_single_envs():
    from bcast_env import PerCopy

    faults = [[Fault(0, 0.002), Fault(0, 0.004, "recover")], [Fault(1, 0.001, "stuck", 3.0)]]
    config = {"reference": 10.0, "t_final": 0.006}
    venv = bcast_env.vector_env(2, faults=PerCopy(faults), **config)
    venv.reset(seed=0)
    u_vec = []
    for _ in range(60):
        _, _, _, _, info = venv.step(np.full((2, 10), 3.0, np.float32))
        u_vec.append(info["u_applied"].copy())
    u_vec = np.array(u_vec)
    for c in range(2):
        env = bcast_env.parallel_env(faults=faults[c], **config)
        env.reset(seed=c)
        for k in range(60):
            u, _, _ = env.step_array(np.full(10, 3.0))
            np.testing.assert_array_equal(u, u_vec[k, c])
    assert (
        u_vec[19, 0, 0] == 3.0
        and u_vec[20, 0, 0] == 0.0
        and u_vec[39, 0, 0] == 0.0
        and u_vec[40, 0, 0] == 3.0
    )


def test_schedule_active_leaves_out_a_recovered_agent():
    sched = FaultSchedule.compile(
        (Fault(0, 0.2), Fault(1, 0.1, "stuck", 2.0), Fault(0, 0.3, "recover")), 1e-4
    )
    assert sorted(sched.active(0.25, 3)) == [0, 1]
    assert sched.active(0.35, 3) == {1: Fault(1, 0.1, "stuck", 2.0)}


def test_a_recover_fault_takes_no_value_and_assumption_3_counts_only_the_faulted_time():
    with pytest.raises(ValueError, match="value must be 0 for kind='recover'"):
        Fault(0, 0.1, "recover", 0.5)
    faults = [Fault(i, 0.1) for i in range(3)] + [Fault(i, 0.2, "recover") for i in range(3)]
    with pytest.warns(AssumptionWarning, match=r"from t = 0.1 s the agents can apply only \[0, 21\]"):
        bcast_env.parallel_env(reference=28.0, faults=faults)
    from bcast_env.faults import applied_ranges

    lo_u, hi_u = np.zeros(10), np.full(10, 3.0)
    assert applied_ranges(lo_u, hi_u, faults, 0.15)[2][:3].tolist() == [0.0, 0.0, 0.0]
    off, lo, hi, pinned = applied_ranges(lo_u, hi_u, faults, 0.25)
    assert hi.tolist() == [3.0] * 10 and not pinned.any()


def test_fault_reach_is_the_largest_magnitude_of_either_end():
    """FaultTable.reach, the input magnitude behind the a-priori bound on |e|: max(|lo|, |hi|)
    over each agent's reachable applied inputs, the faults' included (hand-computed)."""
    u_min, u_max = np.array([-5.0, 0.0, -1.0]), np.array([3.0, 3.0, 2.0])
    healthy = FaultTable.of([()]).reach(u_min, u_max, 1)
    np.testing.assert_array_equal(healthy, [[5.0, 3.0, 2.0]])  # |U_n| = 5 > U_p = 3 for agent 0
    # agent 1 scaled by 2 reaches [0, 6]; agent 2 stuck at -4 reaches [-4, 2]
    faulted = FaultTable.of([(Fault(1, 0.1, "scale", 2.0), Fault(2, 0.2, "stuck", -4.0))])
    np.testing.assert_array_equal(faulted.reach(u_min, u_max, 1), [[5.0, 6.0, 4.0]])


def test_a_signal_reports_u_r_as_its_start_level_over_the_dc_gain_throughout():
    """The info ``u_r`` of a Signal is ``y_r(0) / G(0)`` at reset and at every step (its one
    piece); G(s) = (3 s^2 + 12 s + 11) / ((s + 1)(s + 2)(s + 3)) has G(0) = 11 / 6."""
    plant = Plant.from_tf([3.0, 12.0, 11.0], [1.0, 6.0, 11.0, 6.0])
    with pytest.warns(AssumptionWarning, match="Assumption 2"):
        env = bcast_env.parallel_env(plant=plant, reference=lambda t: 10.0 + 100.0 * t, t_final=0.001)
    _, infos = env.reset()
    want = 10.0 * 6.0 / 11.0
    assert infos["agent_0"]["u_r"] == pytest.approx(want, rel=1e-12)
    for k in range(1, 4):
        _, _, _, _, infos = env.step({a: np.array([1.0], np.float32) for a in env.agents})
        assert infos["agent_0"]["u_r"] == pytest.approx(want, rel=1e-12)
        assert infos["agent_0"]["y_ref"] == pytest.approx(10.0 + 100.0 * k * 1e-4, rel=1e-12)


def test_assumption_3_reports_every_failing_time_in_one_warning_naming_the_first():
    """Thousands of faults that each leave ``u_r`` out of reach give one warning (the first
    case in full, the count and the first later times), not one per fault time; the same for
    reference pieces outside the agents' range under ``check_assumptions=False``, and the
    strict error names the later pieces too."""
    # agent 9 off from 0.1 s; then agents 8, 7, ..., 1 each off 0.1 s later: u_r = 8 needs
    # more than the 7, 6, ... agents left from t = 0.3 s on (3 each), 7 times in all
    faults = [Fault(9 - j, 0.1 * (j + 1), "zero") for j in range(9)]
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        bcast_env.parallel_env(reference=20.0, faults=faults, t_final=2.0)
    got = [str(w.message) for w in rec if issubclass(w.category, AssumptionWarning)]
    assert got == [
        "Assumption 3 under faults: from t = 0.4 s the agents can apply only [0, 18] in sum, but "
        "the reference needs u_r = 20; the output will saturate and cannot track; the same at "
        "5 later times (t = 0.5, 0.6, 0.7, ... s), the last from t = 0.9 s: [0, 3] for u_r = 20"
    ]
    levels = [(0.1 * j, 40.0 + j) for j in range(2000)]
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        bcast_env.parallel_env(reference=levels, t_final=200.0, check_assumptions=False)
    got = [str(w.message) for w in rec if "Assumption 3" in str(w.message)]
    assert got == [
        "Assumption 3 violated: the reference piece from t = 0 s needs u_r = 40, outside "
        "[m U_n, m U_p] = [0, 30] for 10 agents; so do 1,999 later pieces (from t = 0.1, 0.2, "
        "0.3, ... s) (check_assumptions=False: continuing)"
    ]
    with pytest.raises(bcast_env.AssumptionError, match=r"so do 1 later piece \(from t = 0.2 s\)$"):
        bcast_env.parallel_env(reference=[(0.0, 8.0), (0.1, 40.0), (0.2, 41.0)])
