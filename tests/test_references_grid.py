"""Reference pieces on the step grid: a piece replaced by a later one on the same step warns."""

import warnings

import numpy as np
import pytest

import bcast_env
from bcast_env import PerCopy
from bcast_env.dynamics import TimeGridWarning
from bcast_env.references import Levels, PlantGenerated, dropped_pieces

CFG = dict(dt=1e-2, t_final=0.3)


def _run(env, steps=20):
    env.reset(seed=0)
    out = []
    for _ in range(steps):
        _, _, _, _, info = env.step(np.full((1, 10), 1.5))
        out.append((float(info["y_ref"][0]), float(info["y"][0])))
    return out


def test_a_piece_on_the_step_of_a_later_one_warns_naming_both_and_the_step():
    with pytest.warns(
        TimeGridWarning,
        match=r"^Levels: 1 reference piece never runs: a later piece starts on the same step of "
        r"dt = 0\.01 s .*: the piece from t = 0\.101 s \(y_r = 20\) is replaced at step 11 "
        r"\(t = 0\.11 s\) by the piece from t = 0\.104 s \(y_r = 8\)$",
    ):
        bcast_env.parallel_env(reference=[(0, 5), (0.101, 20), (0.104, 8)], **CFG)


def test_the_dropped_piece_never_runs_the_env_is_the_one_without_it():
    with pytest.warns(TimeGridWarning):
        dropped = bcast_env.vector_env(1, reference=[(0, 5), (0.101, 20), (0.104, 8)], **CFG)
    without = bcast_env.vector_env(1, reference=[(0, 5), (0.104, 8)], **CFG)
    a, b = _run(dropped), _run(without)
    assert a == b  # bit for bit
    # 20 never appears: y_ref is 5 up to step 10 and 8 from step 11
    assert [r for r, _ in a[9:12]] == pytest.approx([5.0, 8.0, 8.0], rel=1e-12)


@pytest.mark.parametrize(
    ("times", "expected"),
    [
        ([0, 0.101, 0.104], [(1, 2, 11)]),
        ([0, 0.101, 0.102, 0.104, 0.2], [(1, 3, 11), (2, 3, 11)]),  # the last on the step wins
        ([0, 1e-12, 2e-12], [(1, 2, 1)]),  # both map to step 0: effect from step 1
        ([0, 1e-12, 0.01], [(1, 2, 1)]),
        ([0, 1e-12, 0.02], []),  # the piece at step 0 runs at step 1
        ([0, 0.291, 0.295, 0.31, 0.32], [(1, 2, 30)]),  # on the last step; those after t_final never run
        ([0, 0.301, 0.302], []),
        ([0, 0.1, 0.2], []),
        ([0.0], []),
    ],
)
def test_dropped_pieces(times, expected):
    assert dropped_pieces(times, 1e-2, 0.3) == expected


@pytest.mark.parametrize(
    "reference",
    [
        [(0, 28), (0.2, 10)],
        [(0, 5), (1e-12, 20), (0.02, 8)],
        [(0, 5), (0.301, 20), (0.302, 8)],  # after t_final: never runs, no warning
    ],
)
def test_references_without_a_dropped_piece_do_not_warn(reference):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        bcast_env.parallel_env(reference=reference, **CFG)


def test_times_within_the_slack_of_one_step_share_it():
    """0.1 + 1e-12 s is step 10 up to grid_step's 1e-9-step slack, as 0.1 s is: 20 is dropped."""
    assert dropped_pieces([0, 0.1, 0.1 + 1e-12], 1e-2, 0.3) == [(1, 2, 10)]
    with pytest.warns(TimeGridWarning, match=r"from t = 0\.1 s \(y_r = 20\) is replaced at step 10"):
        bcast_env.parallel_env(reference=[(0, 5), (0.1, 20), (0.1 + 1e-12, 8)], **CFG)


def test_plant_generated_u_r_levels_and_per_copy_samplers_warn_too():
    plant = bcast_env.Plant.paper()
    with pytest.warns(TimeGridWarning, match=r"^PlantGenerated: .*\(u_r = 2\) is replaced at step 11"):
        PlantGenerated([(0, 1), (0.101, 2), (0.104, 1.5)], kind="u_r").compile(plant, 1e-2, 0.3)
    with pytest.warns(TimeGridWarning, match=r"^Levels: 2 reference pieces never run"):
        Levels([(0, 1), (0.101, 2), (0.102, 3), (0.104, 1.5)]).compile(plant, 1e-2)  # no t_final
    with pytest.warns(TimeGridWarning, match=r"y_r = 20\) is replaced at step 11"):
        bcast_env.vector_env(2, reference=PerCopy(lambda rng: [(0, 5), (0.101, 20), (0.104, 8)]), **CFG)


def test_the_active_piece_of_many_pieces_is_searched_and_is_the_counted_one(monkeypatch):
    """From ``SEARCH_PIECES`` pieces a row on, the active piece is found by one binary search
    over every row's start steps: at every step (before, on and after each start, pieces
    replaced on one step, rows padded past their last piece) it is the last piece started,
    as counting them gives; a single env of 300 levels and a vector env of per-copy
    references of 100 levels run the same bits as with the count."""
    from bcast_env import references
    from bcast_env.references import ReferenceSchedule

    rng = np.random.default_rng(2)
    pad = np.iinfo(np.int64).max
    for _ in range(50):
        C, P = int(rng.integers(1, 5)), int(rng.integers(references.SEARCH_PIECES, 150))
        starts = np.sort(rng.integers(0, int(rng.choice([8, 500])), (C, P)), axis=1)
        starts[:, 0] = 0
        starts[0, int(rng.integers(1, P)) :] = pad
        sched = ReferenceSchedule(starts, rng.random((C, P)), np.ones(C, bool), per_copy=True)
        assert sched._search is not None
        for k in [*range(sched._search.limit + 2), 2**40]:
            want = (starts <= k).sum(axis=1) - 1 if k > 0 else np.zeros(C, np.int64)
            got = sched.piece_at(k)
            assert got.dtype == want.dtype and got.tolist() == want.tolist(), k

    times = np.r_[0.0, np.sort(rng.choice(np.arange(1, 400), 299, replace=False)) * 1e-3]
    levels = [(float(t), float(rng.uniform(5, 25))) for t in times]

    def copy_levels(rng):
        return [(0.0, 10.0)] + [
            (float(t), float(rng.uniform(5, 25))) for t in np.sort(rng.uniform(0, 0.4, 99))
        ]

    def runs():
        single = bcast_env.parallel_env(reference=levels, dt=1e-3, t_final=0.4)
        single.reset(seed=0)
        ys = [single.step_array(np.full(10, 1.5))[0].tolist() + [single.y_ref, single.y] for _ in range(400)]
        venv = bcast_env.vector_env(8, reference=PerCopy(copy_levels), dt=1e-3, t_final=0.4)
        venv.reset(seed=0)
        for _ in range(400):
            _, _, _, _, info = venv.step(np.full((8, 10), 1.5))
            ys.append(info["y_ref"].tolist() + info["y"].tolist())
        return ys

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TimeGridWarning)
        searched = runs()
        monkeypatch.setattr(references, "SEARCH_PIECES", 10**9)  # counted
        assert runs() == searched
