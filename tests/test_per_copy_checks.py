"""The per-copy checks of domain randomisation, made for every copy at once: the batched
test of Assumption 3 (``assumptions.assumption_3_clear``) only clears copies that the full
check passes silently, the batched a-priori error bound (``core.error_bounds``) is each
copy's own bound bit for bit, and ``core.per_copy`` raises for the first failing copy."""

import warnings

import numpy as np
import pytest
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st

import bcast_env
from bcast_env import AssumptionError, AssumptionWarning, Fault, ParameterTypeError, Plant, core
from bcast_env.assumptions import assumption_3_clear, check_assumption_3
from bcast_env.faults import FaultTable, make_faults
from bcast_env.references import make_reference

_FAULT = st.tuples(
    st.integers(0, 3),  # agent
    st.sampled_from([0.0, 0.05, 0.1, 0.1 + 1e-12, 0.3, 2.0]),  # t_start (s): on, off and past the grid
    st.sampled_from(["zero", "stuck", "scale"]),
    st.floats(0.0, 4.0),  # value: the stuck level or the scale factor
)
_LEVELS = st.lists(st.floats(-2.0, 14.0), min_size=1, max_size=3)


def _faults(rows):
    return tuple(Fault(a, t, k, 0.0 if k == "zero" else v) for a, t, k, v in rows)


@settings(max_examples=400, deadline=None)
@given(
    levels=_LEVELS,
    rows=st.lists(_FAULT, max_size=5),
    u_min=st.floats(-1.0, 1.0),
    span=st.floats(0.0, 3.0),
    dt=st.sampled_from([1e-4, 0.05, 0.1]),
    t_final=st.sampled_from([0.2, 0.4]),
)
def test_a_copy_the_batched_test_clears_passes_the_full_check_silently(
    levels, rows, u_min, span, dt, t_final
):
    """Clearing is sufficient: a cleared copy's full Assumption 3 check neither raises nor
    warns, for any faults (pinning, scaling, replaced on the grid, after the episode), step
    and bounds (the test draws levels near and beyond the capacities, so both outcomes occur)."""
    m = 4
    lo, hi = np.full(m, u_min), np.full(m, u_min + span)
    ref = bcast_env.Levels([(0.1 * j, v) for j, v in enumerate(levels)], kind="u_r")
    faults = _faults(rows)
    plant = core.make_params().plant
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # pieces replaced on a coarse grid
        u_r = ref.compile(plant, dt, t_final).u_r  # every level, as per_copy gives them
    clear = assumption_3_clear(u_r, lo, hi, FaultTable.of([faults]))
    assert clear.shape == (1,)
    if clear[0]:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            check_assumption_3(ref, plant, lo, hi, faults, t_final, True, dt)


def test_the_batched_test_clears_the_usual_copies_and_leaves_the_rest_to_the_full_check():
    """The paper's bounds [0, 3] for 10 agents (30 in sum; u_r = y_r / G(0)): Condition 2's
    five zero faults leave 15, so a level needing 10 is cleared and one needing 20 is not (the
    full check warns); a level beyond 30 is not cleared (the full check raises); a copy
    without faults is cleared up to the bound itself."""
    params = core.make_params(t_final=0.4)
    lo, hi = params.u_min, params.u_max
    cond2 = tuple(Fault(i, 0.2) for i in range(5))
    levels = np.array([[10.0, 10.0], [10.0, 20.0], [10.0, 31.0], [0.0, 30.0]])
    table = FaultTable.of([cond2, cond2, (), ()])
    assert assumption_3_clear(levels, lo, hi, table).tolist() == [True, False, False, True]
    ref = bcast_env.Levels([(0.0, 10.0), (0.3, 20.0)], kind="u_r")
    with pytest.warns(AssumptionWarning, match=r"from t = 0.3 s the agents can apply only \[0, 15\]"):
        check_assumption_3(ref, params.plant, lo, hi, cond2, 0.4, True, params.dt)


@pytest.mark.parametrize(
    ("plant", "x0"),
    [
        (Plant.paper(), [0.3, -0.2]),
        (Plant.from_tf([3.0, 12.0, 11.0], [1.0, 6.0, 11.0, 6.0]), [0.3, -0.2, 0.1]),  # order 3
    ],
)
def test_batched_error_bounds_are_each_copys_own_bound_bit_for_bit(plant, x0):
    """40 copies at once against each copy's single-env params: the same bits; and against
    the bound written out with matrix products (eq.: sqrt(max(x0' P x0, lambda_max rho^2) /
    lambda_min) |c| + |d| U for the plant, likewise from the first equilibrium for y_r)."""
    rng = np.random.default_rng(3)
    cfg = dict(plant=plant, t_final=0.1, x0=x0, u_max=3.0 / plant.dc_gain * Plant.paper().dc_gain)
    base = core.make_params(**cfg)
    refs, fls = [], []
    for _ in range(40):
        refs.append(bcast_env.PlantGenerated([(0.0, rng.uniform(1, 25)), (0.05, rng.uniform(1, 25))]))
        fls.append(
            [
                Fault(int(rng.integers(10)), rng.uniform(0, 0.1), "scale", rng.uniform(0, 2))
                for _ in range(rng.integers(3))
            ]
        )
    stacked = core.per_copy(base, refs, fls)
    bounds = core.error_bounds(
        base.plant, base.x0, base.u_min, base.u_max, FaultTable.of(stacked.faults), stacked.schedule
    )
    singles = [core.make_params(**cfg, reference=r, faults=f) for r, f in zip(refs, fls, strict=True)]
    own = [
        core.error_bound(p.plant, p.x0, p.u_min, p.u_max, p.faults, p.reference, p.schedule) for p in singles
    ]
    assert bounds.tolist() == own  # exactly
    assert len(set(own)) > 30  # the copies differ
    P = scipy.linalg.solve_continuous_lyapunov(plant.A.T, -np.eye(plant.n_states))
    lam = np.linalg.eigvalsh(0.5 * (P + P.T))
    pb, c_norm = np.linalg.norm(P @ plant.b), np.linalg.norm(plant.c)

    def state_bound(z, u_abs):
        return np.sqrt(max(z @ P @ z, lam[-1] * (2 * pb * u_abs) ** 2) / lam[0])

    for p, got in zip(singles, own, strict=True):
        reach = np.full(10, max(abs(p.u_min[0]), abs(p.u_max[0])))
        for f in p.faults:
            reach[f.agent] = max(reach[f.agent], f.value * p.u_max[0])
        u_r = p.schedule.u_r[0]
        y_p = c_norm * state_bound(np.asarray(x0), reach.sum()) + abs(plant.d) * reach.sum()
        ur_abs = np.abs(u_r).max()
        y_r = c_norm * state_bound(plant.equilibrium(u_r[0]), ur_abs) + abs(plant.d) * ur_abs
        assert got == pytest.approx(y_p + y_r, rel=1e-12)


def test_per_copy_names_the_first_failing_copy_whatever_fails():
    """Copies are read one by one and checked together; the error is still the first failing
    copy's, in the order of the copies, as when each copy was checked in turn."""
    base = core.make_params(t_final=0.1)
    with pytest.raises(AssumptionError, match=r"^copy 1: Assumption 3"):  # before copy 2's bad type
        core.per_copy(base, [10.0, 40.0, object()], [[], [], []])
    with pytest.raises(ParameterTypeError, match=r"^copy 1: faults must be None or a list"):
        core.per_copy(base, [10.0, 10.0, 40.0], [[], 3.0, []])
    huge = [Fault(0, 0.0, "stuck", 1e40)]  # within float64, beyond what float32 observations hold
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", AssumptionWarning)  # the stuck input also exceeds u_r
        with pytest.raises(
            ValueError, match=r"^copy 1: its reference and faults can drive \|e\| to 3.5e\+43, beyond"
        ):
            core.per_copy(base, [10.0, 10.0, 40.0], [[], huge, []])
        with pytest.raises(AssumptionError, match=r"^copy 0: Assumption 3"):
            core.per_copy(base, [40.0, 10.0], [[], huge])


def test_per_copy_takes_a_plant_that_is_not_hurwitz_as_make_params_does():
    """With ``check_assumptions=False`` an unstable plant has no error bound; the single env is
    built (its steps raise FloatingPointError if it diverges) and so are its copies."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", AssumptionWarning)
        base = core.make_params(
            plant=Plant.from_tf([1.0], [1.0, -1.0]), check_assumptions=False, t_final=0.01, reference=0.5
        )
        params = core.per_copy(base, [0.5, 0.6], [[], [Fault(0, 0.0)]])
    state = core.step(params, core.reset(params, 2), np.zeros((2, 10))).state
    assert np.isfinite(state.e).all() and state.x.shape == (2, 2, 1)


def test_one_object_given_for_many_copies_is_read_once_and_each_copy_gets_it():
    base = core.make_params(t_final=0.1)
    ref = make_reference([(0.0, 20.0), (0.05, 10.0)])
    faults = make_faults([(2, 0.03)], 10)
    params = core.per_copy(base, [ref] * 3 + [12.0], [faults] * 2 + [[], faults])
    assert params.reference[:3] == (ref, ref, ref) and params.faults == (faults, faults, (), faults)
    assert params.schedule.u_r[:, 0].tolist() == [params.schedule.u_r[0, 0]] * 3 + [
        pytest.approx(12.0 / params.plant.dc_gain)
    ]


def test_a_first_level_beyond_the_float_range_is_the_copys_assumption_3_error_in_its_turn():
    """y_r = 1e308 with G(0) = 0.1 needs u_r = inf: the batched bound has none for that copy
    (it refused the whole batch with an unnamed error from ``Plant.equilibrium``), and the
    copy before it, needing u_r = 400, is still the one named."""
    plant = Plant.from_tf([1.0], [1.0, 10.0])
    with pytest.raises(AssumptionError, match=r"^copy 1: Assumption 3 violated.*u_r = 400"):
        bcast_env.vector_env(3, plant=plant, t_final=0.1, reference=bcast_env.PerCopy([1.0, 40.0, 1e308]))
    with pytest.raises(AssumptionError, match=r"^copy 0: Assumption 3 violated.*u_r = inf"):
        core.per_copy(core.make_params(plant=plant, t_final=0.1, reference=1.0), [1e308, 1.0], [[], []])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", AssumptionWarning)
        loose = core.make_params(plant=plant, t_final=0.1, reference=1.0, check_assumptions=False)
        with pytest.raises(ValueError, match=r"^copy 0: its reference and faults can drive \|e\| to inf"):
            core.per_copy(loose, [1e308, 1.0], [[], []])
