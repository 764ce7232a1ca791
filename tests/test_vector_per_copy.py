"""Per-copy references and faults in the vector env (domain randomisation): every copy is
the single env built with its own reference and faults, bit for bit."""

import sys
import warnings

import gymnasium
import numpy as np
import pytest

import bcast_env
from bcast_env import Fault, ParameterTypeError, PerCopy, Plant, PlantGenerated

SHARED = dict(t_final=0.01, obs_noise_std=0.1, obs_delay=3e-4)
REFS = [[(0.0, 28.0), (0.005, 10.0)], 10.0, PlantGenerated([(0.0, 20.0), (0.003, 8.0)])]
FAULTS = [[Fault(0, 0.004)], [], [Fault(1, 0.002, "stuck", 1.5), Fault(1, 0.006, "scale", 0.5)]]


def _run(v, singles, seed, steps, rng):
    """Step the vector env and the singles with the same actions; compare every output."""
    obs, _ = v.reset(seed=seed)
    np.testing.assert_array_equal(obs, np.stack([s.reset(seed=seed + i)[0] for i, s in enumerate(singles)]))
    for _ in range(steps):
        a = rng.uniform(0, 3, (len(singles), 10)).astype(np.float32)
        obs, r, term, trunc, info = v.step(a)
        for i, s in enumerate(singles):
            so, sr, _, strunc, sinfo = s.step(a[i])
            np.testing.assert_array_equal(obs[i], so)
            assert r[i] == sr and trunc[i] == strunc
            np.testing.assert_array_equal(info["u_applied"][i], sinfo["u_applied"])
            assert info["u_r"][i] == sinfo["u_r"] and info["y_ref"][i] == sinfo["y_ref"]
    return trunc


def _singles(refs, faults, **cfg):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bcast_env.AssumptionWarning)
        return [
            gymnasium.make(bcast_env.ENV_ID, reference=r, faults=f, **cfg)
            for r, f in zip(refs, faults, strict=True)
        ]


def test_per_copy_values_reproduce_single_envs_bit_for_bit():
    """Level switches at different times, a generated reference, overriding faults, noise and
    delay: 100 steps (the episode) and the autoreset."""
    with pytest.warns(bcast_env.AssumptionWarning, match=r"can apply only \[0, 27\] in sum"):  # copy 0
        v = bcast_env.vector_env(3, reference=PerCopy(REFS), faults=PerCopy(FAULTS), **SHARED)
    singles = _singles(REFS, FAULTS, **SHARED)
    trunc = _run(v, singles, 5, 100, np.random.default_rng(0))
    assert trunc.all()
    # the references really differ: copy 0 switched to 10, copy 2 is heading for 8
    assert v.core_state.u_r.tolist() == pytest.approx([10.0, 10.0, 8.0])
    obs, r, _, trunc, info = v.step(np.zeros((3, 10), np.float32))  # next-step autoreset
    assert not trunc.any() and np.all(r == 0) and info["u_r"].tolist() == pytest.approx([28.0, 10.0, 20.0])


def test_a_shared_value_and_a_per_copy_one_mix():
    faults = [[Fault(2, 0.001)], [Fault(3, 0.005, "stuck", 3.0)]]
    v = bcast_env.vector_env(2, reference=10.0, faults=PerCopy(faults), **SHARED)
    _run(v, _singles([10.0, 10.0], faults, **SHARED), 0, 60, np.random.default_rng(1))


def test_samplers_draw_per_copy_and_per_episode_reproducibly():
    def levels(rng):
        return [(0.0, float(rng.uniform(5, 26))), (0.004, float(rng.uniform(5, 26)))]  # < 27: no warning

    def faults(rng):
        return [Fault(int(rng.integers(10)), float(rng.uniform(0, 0.01)), "zero")]

    def make():
        return bcast_env.vector_env(4, reference=PerCopy(levels), faults=PerCopy(faults), **SHARED)

    v = make()
    v.reset(seed=3)
    ep1 = v.params.reference
    assert len({r.pieces for r in ep1}) == 4  # every copy drew its own levels
    # copy i is the single env built with what it drew, seeded 3 + i
    singles = _singles(list(ep1), list(v.params.faults), **SHARED)
    v2 = bcast_env.vector_env(
        4, reference=PerCopy(list(ep1)), faults=PerCopy(list(v.params.faults)), **SHARED
    )
    _run(v2, singles, 3, 100, np.random.default_rng(2))
    # the same seed draws the same values; the next episode draws new ones
    w = make()
    w.reset(seed=3)
    assert w.params.reference == ep1 and w.params.faults == v.params.faults
    for _ in range(101):
        w.step(np.zeros((4, 10), np.float32))  # 100 steps, then the autoreset step
    assert w.params.reference != ep1


def test_sampler_draws_leave_the_noise_stream_of_each_copy_unchanged():
    """The samplers have generators of their own: copy i's noise equals a single env's."""
    v = bcast_env.vector_env(2, reference=PerCopy(lambda rng: float(rng.uniform(5, 20))), **SHARED)
    obs, _ = v.reset(seed=9)
    drawn = [r.pieces[0][1] for r in v.params.reference]
    singles = _singles(drawn, [None, None], **SHARED)
    s_obs = np.stack([s.reset(seed=9 + i)[0] for i, s in enumerate(singles)])
    np.testing.assert_array_equal(obs, s_obs)


def test_make_vec_passes_per_copy_values_to_the_vector_entry_point():
    v = gymnasium.make_vec(
        bcast_env.ENV_ID,
        num_envs=3,
        vectorization_mode="vector_entry_point",
        reference=PerCopy([5.0, 10.0, 15.0]),
    )
    _, info = v.reset(seed=0)
    np.testing.assert_allclose(info["y_ref"], [5.0, 10.0, 15.0], rtol=1e-12)


def test_per_copy_errors_name_the_copy_and_the_keyword():
    with pytest.raises(bcast_env.AssumptionError, match=r"copy 2: Assumption 3") as info:
        bcast_env.vector_env(3, reference=PerCopy([10.0, 20.0, 35.0]), **SHARED)
    assert info.value.assumption == 3  # the number survives the copy's name
    with pytest.raises(bcast_env.AssumptionError, match=r"^copy 0: Assumption 3") as info:
        bcast_env.vector_env(2, reference=PerCopy([35.0, 10.0]), **SHARED)
    assert info.value.assumption == 3
    non_spr = Plant.from_tf([1.0], [1.0, 2.0, 1.0])
    with pytest.raises(bcast_env.AssumptionError, match=r"^Assumption 1") as info:  # the plant's: no copy
        bcast_env.vector_env(2, plant=non_spr, reference=PerCopy([5.0, 10.0]), **SHARED)
    assert info.value.assumption == 1
    with pytest.raises(ValueError, match="2 values given for 3 copies"):
        bcast_env.vector_env(3, reference=PerCopy([10.0, 20.0]), **SHARED)
    with pytest.raises(ValueError, match="copy 1: .*not signals"):
        bcast_env.vector_env(2, reference=PerCopy([10.0, bcast_env.Signal(lambda t: 5.0)]), **SHARED)
    with pytest.raises(ValueError, match="copy 0: faults: agent index 12"):
        bcast_env.vector_env(1, faults=PerCopy([[Fault(12, 0.0)]]), **SHARED)
    with pytest.raises(ValueError, match="dt: only reference and faults can be given per copy"):
        bcast_env.vector_env(2, dt=PerCopy([1e-4, 1e-3]))
    with pytest.raises(ValueError, match="PerCopy values are for the vector env only"):
        bcast_env.parallel_env(reference=PerCopy([10.0]))
    with pytest.raises(ValueError, match="PerCopy takes a sequence"):
        PerCopy(3.0)
    with pytest.raises(ValueError, match="must not be empty"):
        PerCopy([])


def test_stack_copies_steps_each_copy_as_its_own_params_bit_for_bit():
    """``core.stack_copies`` of checked single-copy params (different references and faults,
    shared noise and delay): every output of every copy equals its own single-copy run."""
    from bcast_env import core

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bcast_env.AssumptionWarning)
        singles = [
            core.make_params(reference=r, faults=f, **SHARED) for r, f in zip(REFS, FAULTS, strict=True)
        ]
    batch = core.stack_copies(singles)
    assert [batch.copy_faults(i) for i in range(3)] == [s.faults for s in singles]
    rng = np.random.default_rng(2)
    rngs = [np.random.default_rng(10 + i) for i in range(3)]
    single_rngs = [[np.random.default_rng(10 + i)] for i in range(3)]
    state = core.reset(batch, 3, rngs)
    states = [core.reset(s, 1, r) for s, r in zip(singles, single_rngs, strict=True)]
    for _ in range(batch.n_steps):
        u = rng.uniform(0, 3, (3, 10))
        res = core.step(batch, state, u, rngs)
        state = res.state
        for i, s in enumerate(singles):
            one = core.step(s, states[i], u[i : i + 1], single_rngs[i])
            states[i] = one.state
            np.testing.assert_array_equal(res.u_applied[i], one.u_applied[0])
            np.testing.assert_array_equal(res.state.obs[i], one.state.obs[0])
            assert res.e[i] == one.e[0] and res.state.u_r[i] == one.state.u_r[0]
    assert res.done and state.u_r.tolist() == pytest.approx([10.0, 10.0, 8.0])


@pytest.mark.parametrize(
    "other, field",
    [
        (dict(t_final=0.02), "t_final"),
        (dict(u_max=4.0), "u_max"),
        (dict(obs_noise_std=0.2), "channel"),
        (dict(plant=bcast_env.Plant.from_tf([50.0], [1.0, 50.0])), "plant"),
    ],
)
def test_stack_copies_refuses_params_that_differ_beyond_reference_and_faults(other, field):
    from bcast_env import core

    a = core.make_params(**SHARED)
    b = core.make_params(**{**SHARED, **other})
    with pytest.raises(ValueError, match=rf"copy 1 differs from copy 0 in '{field}'"):
        core.stack_copies([a, b])


def test_stack_copies_refuses_signals_batches_and_non_params():
    from bcast_env import core

    a = core.make_params(**SHARED)
    with pytest.warns(bcast_env.AssumptionWarning, match="Assumption 2"):
        sig = core.make_params(reference=bcast_env.Signal(lambda t: 10.0 + 0 * t), **SHARED)
    with pytest.raises(ValueError, match="copy 1's reference is a signal"):
        core.stack_copies([a, sig])
    with pytest.raises(ValueError, match="copy 0 already holds one reference per copy"):
        core.stack_copies([core.stack_copies([a, a])])
    with pytest.raises(TypeError, match="copy 1 must be EnvParams, got dict"):
        core.stack_copies([a, dict(SHARED)])
    with pytest.raises(ValueError, match="at least one"):
        core.stack_copies([])


def test_a_piece_mapped_onto_step_0_switches_at_step_1_in_every_view():
    """A second piece that maps onto step 0 starts at step 1 in the single env; the per-copy
    schedule does the same (it used to leave such a piece out and stay at the first level)."""
    refs = [[(0.0, 28.0), (1e-15, 5.0), (0.005, 15.0)], 12.0]
    faults = [[], []]
    v = bcast_env.vector_env(2, reference=PerCopy(refs), faults=PerCopy(faults), **SHARED)
    singles = _singles(refs, faults, **SHARED)
    _run(v, singles, 3, 100, np.random.default_rng(2))
    v.reset(seed=0)
    _, _, _, _, info = v.step(np.zeros((2, 10), np.float32))
    assert info["u_r"].tolist() == [5.0, 12.0]


def test_per_copy_params_of_one_copy_stay_per_copy():
    """One copy's own schedule is not a shared one: it is not stacked again and is not
    stepped with more copies (its faults are one copy's too)."""
    from bcast_env import core

    one = core.per_copy(core.make_params(t_final=0.01), [10.0], [[(0, 0.0)]])
    assert one.schedule.per_copy and one.schedule.n_rows == 1
    with pytest.raises(ValueError, match="this schedule has 1 copies, not n = 3"):
        core.reset(one, 3)
    with pytest.raises(ValueError, match="copy 0 already holds one reference per copy"):
        core.stack_copies([one, core.make_params(t_final=0.01, reference=20.0)])
    s = core.reset(one, 1)
    assert s.piece.tolist() == [0] and not s.piece.flags.writeable  # states share it


def test_a_copy_seeded_none_continues_its_sampler_stream():
    """reset(seed=[s, None]) redraws copy 0 from seed s and copy 1 from where its stream was."""
    from bcast_env.randomization import sampler_rng

    v = bcast_env.vector_env(2, reference=PerCopy(lambda rng: float(rng.uniform(5, 20))), **SHARED)
    v.reset(seed=3)
    first = [r.pieces[0][1] for r in v.params.reference]
    v.reset(seed=[3, None])
    second = [r.pieces[0][1] for r in v.params.reference]
    rng = sampler_rng(4)
    expected_1 = [float(rng.uniform(5, 20)), float(rng.uniform(5, 20))]
    assert first == [float(sampler_rng(3).uniform(5, 20)), expected_1[0]]
    assert second == [first[0], expected_1[1]]
    assert v.np_random_seed == (3, 4)


def test_generators_set_before_the_first_reset_leave_each_copy_its_own_draws():
    """set_attr("np_random", ...) before any reset, then reset(): the copies' samplers draw
    from fresh generators of their own (as a first reset() gives), not all from the
    construction's seed-0 stream (every copy the same value, the same in every run)."""
    draws = []
    for _ in range(2):
        v = bcast_env.vector_env(4, reference=PerCopy(lambda rng: float(rng.uniform(5, 20))), **SHARED)
        v.set_attr("np_random", [np.random.default_rng(i) for i in range(4)])
        v.reset()
        draws.append([r.pieces[0][1] for r in v.params.reference])
        assert v.np_random_seed == (-1,) * 4
    assert len(set(draws[0])) == 4 and draws[0] != draws[1]


def test_sampler_errors_name_the_copy_at_construction_and_at_reset():
    """A sampler's value is checked as the list form's: at construction its draw for seed 0
    (copy 0 of reset(seed=0)), at every reset each copy's draw, the error naming the copy."""
    nan_level = r"Levels: piece 0 level must be a finite real number, got nan"
    with pytest.raises(ValueError, match=r"^copy 0 \(drawn with seed 0\): " + nan_level):
        bcast_env.vector_env(3, reference=PerCopy(lambda rng: [(0.0, np.nan)]), **SHARED)
    with pytest.raises(ValueError, match=r"^copy 0: " + nan_level):
        bcast_env.vector_env(3, reference=PerCopy([[(0.0, np.nan)], 5.0, 5.0]), **SHARED)
    with pytest.raises(ParameterTypeError, match=r"^copy 0 \(drawn with seed 0\): Levels: piece 0 level"):
        bcast_env.vector_env(2, reference=PerCopy(lambda rng: [(0.0, "5")]), **SHARED)
    with pytest.raises(bcast_env.AssumptionError, match=r"^copy 0 \(drawn with seed 0\): Assumption 3"):
        bcast_env.vector_env(2, reference=PerCopy(lambda rng: 40.0), **SHARED)
    calls = []

    def sampler(rng):  # valid at construction, NaN for the second copy at reset
        calls.append(None)
        return [(0.0, np.nan if len(calls) == 3 else 10.0)]

    v = bcast_env.vector_env(3, reference=PerCopy(sampler), **SHARED)
    assert len(calls) == 1  # every copy's construction draw is the one for seed 0: drawn once
    assert len({id(r) for r in v.params.reference}) == 1
    with pytest.raises(ValueError, match=r"^copy 1: " + nan_level):
        v.reset(seed=0)


@pytest.mark.skipif(sys.version_info < (3, 11), reason="exception notes need Python 3.11")
def test_a_sampler_error_keeps_its_type_and_notes_the_copy():
    """A sampler that raises at a reset: its own exception, with a note naming the copy."""
    calls: list[int] | None = None  # None while the env is built

    def sampler(rng):
        if calls is not None:
            calls.append(1)
            if len(calls) == 2:  # copy 1 of the reset's draw
                raise KeyError("no level")
        return [(0.0, 10.0)]

    venv = bcast_env.vector_env(2, t_final=0.01, reference=bcast_env.PerCopy(sampler))
    calls = []
    with pytest.raises(KeyError, match="no level") as info:
        venv.reset(seed=0)
    assert "PerCopy: raised by the reference sampler's draw for copy 1" in info.value.__notes__

    def broken(rng):
        raise KeyError("no level")

    with pytest.raises(KeyError, match="no level") as info:  # at construction: the seed-0 draw
        bcast_env.vector_env(2, t_final=0.01, faults=bcast_env.PerCopy(broken))
    assert info.value.__notes__ == [
        "PerCopy: raised by the faults sampler's draw for copy 0 (drawn with seed 0)"
    ]


def _collide(rng):
    t = float(rng.uniform(0.001, 0.004))
    return [Fault(0, t), Fault(0, t + 1e-6, "stuck", 0.1)]


def test_a_samplers_warnings_show_once_per_vector_env():
    """Each draw's warning names the values drawn, so the warnings filter lets every one
    through: a fault sampler whose two faults fall on one step warned for every copy at every
    reset (169 warnings over 8 copies and 20 resets). Each kind now shows once per vector
    env, at the user's line; fixed per-copy values warn as they are given."""
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        env = bcast_env.vector_env(8, faults=PerCopy(_collide), t_final=0.01)
        env.reset(seed=0)
        for _ in range(20):
            env.reset()
    grid = [w for w in rec if issubclass(w.category, bcast_env.TimeGridWarning)]
    assert len(grid) == 1 and grid[0].filename == __file__
    assert str(grid[0].message).startswith(
        "copies 0, 1, 2, 3, 4 and 3 more (drawn with seed 0): faults: 1 fault never acts"
    )
    assert "later draws of this vector env do not repeat this warning" in str(grid[0].message)
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        bcast_env.vector_env(
            2, faults=PerCopy([_collide(np.random.default_rng(i)) for i in range(2)]), t_final=0.01
        )
    assert len([w for w in rec if issubclass(w.category, bcast_env.TimeGridWarning)]) == 2  # one per copy


def test_per_copy_warnings_name_their_copies_once_per_message():
    """A warning of one copy's value names that copy, as its error would (the fault lists of
    copies 17 and 20 leave u_r = 20 unreachable); one value given for every copy warns once,
    naming them (not 512 identical warnings that name none)."""
    faults = [[]] * 32
    faults[17] = [Fault(a, 0.0, "zero") for a in range(5)]
    faults[20] = list(faults[17])
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        bcast_env.vector_env(32, reference=20.0, faults=PerCopy(faults), t_final=0.01)
    assert [str(w.message)[:43] for w in rec] == ["copies 17, 20: Assumption 3 under faults: f"]
    faults[20] = faults[20][:4]  # capacity 18 < 20: another message, its own copy
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        bcast_env.vector_env(32, reference=20.0, faults=PerCopy(faults), t_final=0.01)
    assert sorted(str(w.message)[:8] for w in rec) == ["copy 17:", "copy 20:"]
    ref = [(0.0, 10.0), (1e-5, 12.0), (2e-5, 14.0)]  # the second never runs on the grid of 1e-4 s
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        bcast_env.vector_env(512, reference=PerCopy([ref] * 512), t_final=0.01)
    assert [str(w.message)[:48] for w in rec] == ["copies 0, 1, 2, 3, 4 and 507 more: Levels: 1 ref"]


def test_the_once_per_env_rule_keeps_kinds_apart_respects_filters_and_leaves_the_warnings_state():
    """A dropped reference piece and a shadowed fault are both TimeGridWarnings, but two kinds:
    both show. Under "error" every draw raises (a warning that raised was not shown, so it is
    not marked). Resets do not reset Python's record of warnings already shown (a
    catch_warnings block would, and the user's own once-per-line warnings would repeat)."""
    dropped = PerCopy(lambda rng: [(0, 5), (0.0041, 20), (0.0042, 8)])  # dt = 1e-3: one step
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        env = bcast_env.vector_env(2, faults=PerCopy(_collide), reference=dropped, dt=1e-3, t_final=0.01)
        env.reset(seed=0)
    kinds = sorted(  # after the copies they name: "copies 0, 1: Levels: ..."
        str(w.message).split(": ")[1].split(":")[0]
        for w in rec
        if issubclass(w.category, bcast_env.TimeGridWarning)
    )
    assert kinds == ["Levels", "faults"]
    collide = {"on": False}
    later = bcast_env.vector_env(
        2, faults=PerCopy(lambda rng: _collide(rng) if collide["on"] else []), reference=10.0, t_final=0.01
    )
    collide["on"] = True
    with warnings.catch_warnings():
        warnings.simplefilter("error", bcast_env.TimeGridWarning)
        for seed in (1, 2):  # each reset raises: the first one's warning was never shown
            with pytest.raises(bcast_env.TimeGridWarning, match="faults: 1 fault never acts"):
                later.reset(seed=seed)
    with warnings.catch_warnings(record=True):
        warnings.simplefilter("always")
        env = bcast_env.vector_env(2, faults=PerCopy(_collide), t_final=0.01)

    def mine():
        warnings.warn("user's own warning", UserWarning, stacklevel=1)  # one line: shown once

    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("default")
        for _ in range(3):
            env.reset()
            mine()
        shown = [w for w in rec if str(w.message) == "user's own warning"]
    assert len(shown) == 1


def test_a_per_copy_wrong_type_stays_a_parameter_type_error_whichever_copy():
    """core.per_copy re-raised every ValueError as a plain one naming the copy, so a wrong
    type in copy 1 lost ParameterTypeError that copy 0 kept (and the single env has)."""
    bad = [(0.0, "28")]
    for refs, copy in (([bad, 10.0], 0), ([10.0, bad], 1)):
        with pytest.raises(ParameterTypeError, match=f"copy {copy}: Levels: piece 0 level"):
            bcast_env.vector_env(2, reference=PerCopy(refs), **SHARED)
    with pytest.raises(ParameterTypeError, match="copy 1: Fault: t_start"):
        bcast_env.vector_env(2, faults=PerCopy([[], [(0, "0.1")]]), **SHARED)
    seed0 = r"copy 0 \(drawn with seed 0\): faults must be None or a list"
    with pytest.raises(ParameterTypeError, match=seed0):
        bcast_env.vector_env(2, faults=PerCopy(lambda rng: "zero"), **SHARED)


def test_a_reset_whose_draw_fails_leaves_no_half_reset_episode():
    """A sampler that raises at reset(seed=100) mid-episode: the seeds and noise generators
    were replaced but the old episode went on stepping with them. Now step() refuses until a
    reset succeeds, and reset(seed=100) again gives what a first reset(seed=100) gives."""
    calls = {"n": 0, "fail": False}

    def sampler(rng):
        calls["n"] += 1
        if calls["fail"]:
            raise RuntimeError("sampler failed")
        return float(rng.uniform(5, 20))

    env = bcast_env.vector_env(3, reference=PerCopy(sampler), **SHARED)  # with noise
    env.reset(seed=0)
    for _ in range(5):
        env.step(np.full((3, 10), 1.0, np.float32))
    calls["fail"] = True
    with pytest.raises(RuntimeError, match="sampler failed"):
        env.reset(seed=100)
    with pytest.raises(RuntimeError, match=r"after a reset\(\) that raised; call reset\(\)"):
        env.step(np.full((3, 10), 1.0, np.float32))
    calls["fail"] = False
    obs, _ = env.reset(seed=100)
    fresh = bcast_env.vector_env(3, reference=PerCopy(sampler), **SHARED)
    np.testing.assert_array_equal(obs, fresh.reset(seed=100)[0])


def test_a_bad_seed_is_refused_before_anything_changes():
    """reset(seed=-1) mid-episode raises and the episode goes on (the seed is checked before
    the reset's try block; only a failure after it ends the episode)."""
    env = bcast_env.vector_env(2, reference=PerCopy(lambda rng: float(rng.uniform(5, 20))), **SHARED)
    env.reset(seed=0)
    env.step(np.full((2, 10), 1.0, np.float32))
    with pytest.raises(ValueError, match="seed"):
        env.reset(seed=-1)
    obs, *_ = env.step(np.full((2, 10), 1.0, np.float32))
    assert env.core_state.k == 2 and obs.shape == (2, 1)


def test_per_copy_values_may_be_a_numpy_array():
    """``PerCopy(np.array([...]))``: entry ``i`` along the first axis is copy ``i``'s value,
    as for a list (refused before: "PerCopy takes a sequence ..., got ndarray")."""
    levels = np.array([10.0, 12.5, 20.0])
    v = bcast_env.vector_env(3, reference=PerCopy(levels), t_final=0.01)
    w = bcast_env.vector_env(3, reference=PerCopy(levels.tolist()), t_final=0.01)
    _, info = v.reset(seed=0)
    _, winfo = w.reset(seed=0)
    np.testing.assert_allclose(info["y_ref"], levels, rtol=1e-15)  # DC gain 1: y_r = the level
    np.testing.assert_array_equal(info["y_ref"], winfo["y_ref"])
    np.testing.assert_array_equal(info["u_r"], winfo["u_r"])
    with pytest.raises(ValueError, match="3 values given for 4 copies"):
        bcast_env.vector_env(4, reference=PerCopy(levels), t_final=0.01)
    with pytest.raises(ValueError, match="must not be empty"):
        PerCopy(np.array([]))


@pytest.mark.parametrize("n", [3, 5])
@pytest.mark.parametrize("key, value", [("reference", 10.0), ("faults", [])])
def test_a_per_copy_list_of_the_wrong_length_names_its_keyword(key, value, n):
    """Fewer values than copies, and more: both refused."""
    with pytest.raises(ValueError, match=rf"^{key}: PerCopy: {n} values given for 4 copies"):
        bcast_env.vector_env(4, t_final=0.01, **{key: PerCopy([value] * n)})


def test_a_copys_sampler_generator_is_its_seed_spawned_with_key_1():
    """After reset(seed=s) copy i's sampler draws from SeedSequence(s + i, spawn_key=(1,)), as
    randomization's module docstring says: apart from the noise, reproducible from the seed."""
    drawn = []

    def level(rng):
        drawn.append(float(rng.uniform(5.0, 26.0)))
        return drawn[-1]

    v = bcast_env.vector_env(3, reference=PerCopy(level), t_final=0.01)
    drawn.clear()  # the draw checked at construction
    _, info = v.reset(seed=7)
    want = [
        np.random.default_rng(np.random.SeedSequence(7 + i, spawn_key=(1,))).uniform(5.0, 26.0)
        for i in range(3)
    ]
    assert drawn == want
    np.testing.assert_allclose(info["y_ref"], want, rtol=1e-12)  # DC gain 1: y_r(0) is the level


def test_per_copy_faults_with_a_shared_signal_reference_say_so():
    """Not "copy 0: per-copy references must be levels": no reference was given per copy."""
    with pytest.raises(ValueError, match=r"^faults: PerCopy faults need a reference of levels"):
        bcast_env.vector_env(2, reference=lambda t: 10.0 + t, faults=PerCopy([[], []]), t_final=0.01)


def test_a_faults_samplers_construction_draw_is_named_as_drawn_with_seed_0():
    """As the reference sampler's: the construction checks the draw for seed 0 (every copy's),
    and its errors and warnings say so rather than naming copies of an episode."""
    with pytest.raises(ValueError, match=r"^copy 0 \(drawn with seed 0\): faults: agent index 12"):
        bcast_env.vector_env(3, faults=PerCopy(lambda rng: [(12, 0.001)]), t_final=0.01)
    zero_all = PerCopy(lambda rng: [Fault(a, 0.0, "zero") for a in range(10)])
    seed0 = r"^copies 0, 1, 2 \(drawn with seed 0\): Assumption 3"
    with pytest.warns(bcast_env.AssumptionWarning, match=seed0):
        env = bcast_env.vector_env(3, reference=20.0, faults=zero_all, t_final=0.01)
    env.reset(seed=5)  # the kind was shown once: the episode's draw does not repeat it
