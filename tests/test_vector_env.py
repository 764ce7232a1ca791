"""The batched core and the native Gymnasium vector env: the same bits as single envs."""

import warnings

import gymnasium
import numpy as np
import pytest

import bcast_env
from bcast_env import ParameterTypeError, core
from bcast_env.policies import ASC

CFG = dict(
    t_final=0.01,
    reference=10.0,
    obs_noise_std=0.1,
    obs_delay=3e-4,
    faults=[bcast_env.Fault(0, 0.004), bcast_env.Fault(1, 0.006, "stuck", 1.5)],
)


def _singles(n, **cfg):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bcast_env.AssumptionWarning)
        return [gymnasium.make(bcast_env.ENV_ID, **cfg) for _ in range(n)]


def test_make_vec_builds_the_native_vector_env_with_declared_autoreset():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bcast_env.AssumptionWarning)
        v = gymnasium.make_vec(bcast_env.ENV_ID, num_envs=3, vectorization_mode="vector_entry_point", **CFG)
    assert isinstance(v.unwrapped, bcast_env.BroadcastTrackingVectorEnv)
    assert v.metadata["autoreset_mode"] == gymnasium.vector.AutoresetMode.NEXT_STEP
    assert v.unwrapped.autoreset_mode is v.metadata["autoreset_mode"]
    # fixed: an assigned mode changed the stepping but not the metadata Gymnasium's wrappers read
    with pytest.raises(AttributeError, match="autoreset_mode is fixed"):
        v.unwrapped.autoreset_mode = gymnasium.vector.AutoresetMode.SAME_STEP
    assert v.metadata["autoreset_mode"] == gymnasium.vector.AutoresetMode.NEXT_STEP
    assert v.action_space.shape == (3, 10) and v.observation_space.shape == (3, 1)
    assert v.single_action_space == gymnasium.spaces.Box(0.0, 3.0, (10,), np.float32)
    # the default mode for this id is the vector entry point too
    assert isinstance(
        gymnasium.make_vec(bcast_env.ENV_ID, num_envs=2).unwrapped, bcast_env.BroadcastTrackingVectorEnv
    )


def test_copy_i_reproduces_the_single_env_seeded_s_plus_i_bit_for_bit_across_an_autoreset():
    """Noise, delay and faults on; 100 steps (the episode), the autoreset step, then a second
    episode: observations, rewards and truncations equal the single envs' exactly."""
    N = 4
    v = bcast_env.vector_env(N, **CFG)
    singles = _singles(N, **CFG)
    obs, info = v.reset(seed=11)
    s_obs = [s.reset(seed=11 + i)[0] for i, s in enumerate(singles)]
    np.testing.assert_array_equal(obs, np.stack(s_obs))
    rng = np.random.default_rng(0)
    for _ in range(100):
        a = rng.uniform(0, 3, (N, 10)).astype(np.float32)
        obs, r, term, trunc, info = v.step(a)
        for i, s in enumerate(singles):
            so, sr, sterm, strunc, sinfo = s.step(a[i])
            np.testing.assert_array_equal(so, obs[i])
            assert sr == r[i] and sterm == term[i] and strunc == trunc[i]
            np.testing.assert_array_equal(sinfo["u_applied"], info["u_applied"][i])
    assert np.all(trunc) and not np.any(term)
    # next-step autoreset: actions ignored, reset observations, reward 0, not truncated
    obs, r, term, trunc, info = v.step(np.full((N, 10), 7.0))
    assert not np.any(trunc) and np.all(r == 0.0) and np.all(info["t"] == 0.0)
    # the autoreset continues each copy's own generator, as a single env's reset() without seed
    s_obs = [s.reset()[0] for s in singles]
    np.testing.assert_array_equal(obs, np.stack(s_obs))


def test_vector_env_with_asc_policies_equals_rollout_bit_for_bit():
    """N copies of Condition 2 driven by one batched ASC policy give rollout's trajectory."""
    cfg = bcast_env.scenarios.paper_condition_2(t_final=0.3)
    traj = bcast_env.rollout(bcast_env.parallel_env(**cfg), ASC.paper())
    N = 3
    v = bcast_env.vector_env(N, **cfg)
    pol = ASC.paper()
    obs, _ = v.reset(seed=0)
    pol.reset(n_envs=N, dt=v.params.dt)
    y = np.empty((traj.t.size, N))
    for k in range(traj.t.size):
        y[k] = v.core_state.y
        a = pol.act_array(obs[:, 0].astype(np.float64)).astype(np.float32)
        obs, *_ = v.step(a)
    for i in range(N):
        np.testing.assert_array_equal(y[:, i], traj.y)


def test_infos_have_one_schema_at_reset_and_every_step():
    v = bcast_env.vector_env(2, t_final=3e-4)
    _, info0 = v.reset(seed=0)
    keys = set(info0)
    assert {"t", "u_applied", "faulted", "TimeLimit.truncated", "_TimeLimit.truncated"} <= keys
    assert info0["TimeLimit.truncated"].dtype == bool and not info0["TimeLimit.truncated"].any()
    for k in range(4):  # three steps, the last truncates, then the autoreset step
        _, _, _, trunc, info = v.step(np.ones((2, 10), np.float32))
        assert set(info) == keys
        assert info["u_applied"].shape == (2, 10) and info["faulted"].dtype == bool
        assert all(info["_" + k].all() for k in ("t", "y", "u_applied"))
        # True at the last step and at the autoreset that follows it; truncated only at the last
        np.testing.assert_array_equal(info["TimeLimit.truncated"], np.full(2, k >= 2))
        np.testing.assert_array_equal(trunc, np.full(2, k == 2))
    assert np.all(info0["u_commanded"] == 0.0) and not info0["faulted"].any()


def test_step_after_close_says_so_and_reset_starts_again():
    v = bcast_env.vector_env(2, t_final=1e-3)
    v.reset(seed=0)
    v.close()
    assert v.closed
    with pytest.raises(RuntimeError, match=r"step\(\) called after close\(\); call reset\(\)"):
        v.step(np.zeros((2, 10), np.float32))
    obs, _ = v.reset(seed=0)
    assert obs.shape == (2, 1) and not v.closed
    v.step(np.zeros((2, 10), np.float32))
    v.close()  # closes again (gymnasium's close() returns early while closed is True)
    assert v.closed
    with pytest.raises(RuntimeError, match="after close"):
        v.step(np.zeros((2, 10), np.float32))


def test_vector_env_rejects_bad_actions_and_warns_on_clipping():
    v = bcast_env.vector_env(2, t_final=1e-3)
    with pytest.raises(RuntimeError, match="before reset"):
        v.step(np.zeros((2, 10)))
    v.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(2, 10\)"):
        v.step(np.zeros((10,)))
    with pytest.raises(ValueError, match="finite"):
        v.step(np.full((2, 10), np.nan))
    with pytest.warns(bcast_env.ActionBoundsWarning, match="copy 1, agent_3"):
        a = np.ones((2, 10))
        a[1, 3] = 5.0
        _, _, _, _, info = v.step(a)
    assert info["u_applied"][1, 3] == 3.0
    with pytest.raises(ValueError, match="num_envs"):
        bcast_env.vector_env(0)
    with pytest.raises(ValueError, match="render_mode"):
        bcast_env.vector_env(2, render_mode="rgb_array")


def test_core_step_is_the_same_for_every_batch_size():
    """The elementwise arithmetic gives copy 0 of a batch of 7 the bits of a batch of 1."""
    p = core.make_params(**bcast_env.scenarios.paper_condition_1(t_final=0.02))
    rng = np.random.default_rng(1)
    s1, s7 = core.reset(p, 1), core.reset(p, 7)
    for _ in range(p.n_steps):
        u = rng.uniform(0, 3, (7, 10))
        r1, r7 = core.step(p, s1, u[:1]), core.step(p, s7, u)
        s1, s7 = r1.state, r7.state
        np.testing.assert_array_equal(r1.state.x[0], r7.state.x[0])
        np.testing.assert_array_equal(r1.e[0], r7.e[0])
    assert r7.done
    with pytest.raises(RuntimeError, match="episode ended"):
        core.step(p, s7, u)


def test_gymnasium_vector_wrappers_run_on_it():
    """Clients: Gymnasium's vector RecordEpisodeStatistics counts the episode return."""
    from gymnasium.wrappers.vector import RecordEpisodeStatistics

    v = RecordEpisodeStatistics(bcast_env.vector_env(2, t_final=5e-4))
    v.reset(seed=0)
    for _ in range(5):
        _, r, _, trunc, info = v.step(np.ones((2, 10), np.float32))
    assert np.all(trunc) and "episode" in info
    np.testing.assert_array_equal(info["episode"]["l"], [5, 5])


def test_core_step_column_paths_give_copy_0_the_bits_of_a_single_env():
    """From core._COLUMNS_FROM copies on, the ZOH step and the sum of the inputs run over
    columns (and the observations are a broadcast view): copy 0 keeps the bits of N = 1, with
    per-agent bounds, a fault and both reference levels."""
    for m in (3, 10, 20):
        cfg = bcast_env.scenarios.paper_condition_1(
            n_agents=m, t_final=0.21, dt=1e-3, reference=[(0.0, 2.8 * m), (0.2, 1.0 * m)]
        )
        cfg["faults"] = [bcast_env.Fault(1, 0.01, "stuck", 2.5)]
        cfg["u_max"] = np.linspace(3.0, 4.0, m)
        p = core.make_params(**cfg)
        N = max(core._COLUMNS_FROM, core._VIEW_FROM // m + 1)
        rng = np.random.default_rng(m)
        s1, sN = core.reset(p, 1), core.reset(p, N)
        for _ in range(p.n_steps):
            u = rng.uniform(0.0, 3.0, (N, m))
            u[:, 0] = -0.0  # signed zeros take part in the sum
            r1, rN = core.step(p, s1, u[:1]), core.step(p, sN, u)
            s1, sN = r1.state, rN.state
            np.testing.assert_array_equal(s1.x[0], sN.x[0])
            assert s1.e[0] == sN.e[0] and s1.y[0] == sN.y[0]
        assert sN.piece.tolist() == [1] and not sN.obs.flags.writeable and not s1.obs.flags.writeable
        np.testing.assert_array_equal(sN.obs, np.repeat(sN.e[:, None], m, axis=1))


def test_row_sums_are_numpys_sum_bit_for_bit():
    """The column-wise sum equals u.sum(axis=-1) exactly (signed zeros too) for m = 1..128."""
    rng = np.random.default_rng(7)
    for m in range(1, 129):
        u = rng.standard_normal((core._COLUMNS_FROM + 3, m)) * 10.0 ** rng.uniform(-6, 6, (1, m))
        u[0] = -0.0
        u[1, ::2] = -0.0
        got, want = core._row_sums(u), u.sum(axis=-1)
        np.testing.assert_array_equal(got, want)
        np.testing.assert_array_equal(np.signbit(got), np.signbit(want))
        assert core._PAIRWISE_OK[m], m  # the column path was used, not the fallback


def test_row_sums_fall_back_to_numpys_sum_where_the_column_path_would_differ(monkeypatch):
    """A numpy whose summation order the column path does not reproduce (recorded as
    core._PAIRWISE_OK[m] = False) gets u.sum(axis=-1) itself: every agent's input counted."""
    m = 10
    monkeypatch.setitem(core._PAIRWISE_OK, m, False)
    u = np.arange(1.0, 1.0 + core._COLUMNS_FROM * m).reshape(core._COLUMNS_FROM, m)
    # row i holds 10 i + 1 .. 10 i + 10: its sum is 100 i + 55, exact in float64
    np.testing.assert_array_equal(core._row_sums(u), 100.0 * np.arange(core._COLUMNS_FROM) + 55.0)


def _vec(mode, n, **cfg):
    kwargs = {"vector_kwargs": {"context": "spawn"}} if mode == "async" else {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bcast_env.AssumptionWarning)
        return gymnasium.make_vec(bcast_env.ENV_ID, num_envs=n, vectorization_mode=mode, **kwargs, **cfg)


def test_make_vec_sync_and_async_give_the_native_observations_bit_for_bit():
    """The same seeds and actions through Gymnasium's SyncVectorEnv and AsyncVectorEnv (of
    single envs) and through the native vector env: the same observations, rewards and
    truncations, bit for bit, across the next-step autoreset (all three use it). Noise, delay
    and faults on; the async workers are spawned (no fork of a process that may hold threads)."""
    N, steps = 3, 51  # 50 steps of the episode, then the autoreset step
    cfg = dict(CFG, t_final=0.005)
    envs = {mode: _vec(mode, N, **cfg) for mode in ("vector_entry_point", "sync", "async")}
    try:
        assert isinstance(envs["vector_entry_point"].unwrapped, bcast_env.BroadcastTrackingVectorEnv)
        assert isinstance(envs["sync"].unwrapped, gymnasium.vector.SyncVectorEnv)
        assert isinstance(envs["async"].unwrapped, gymnasium.vector.AsyncVectorEnv)
        out = {}
        for mode, v in envs.items():
            assert v.metadata["autoreset_mode"] == gymnasium.vector.AutoresetMode.NEXT_STEP
            rng = np.random.default_rng(3)
            obs, _ = v.reset(seed=21)
            rows = [(obs, None, None, None)]
            for _ in range(steps):
                a = rng.uniform(0.0, 3.0, (N, 10)).astype(np.float32)
                obs, r, term, trunc, _ = v.step(a)
                rows.append((obs, r, term, trunc))
            out[mode] = rows
        native = out["vector_entry_point"]
        for mode in ("sync", "async"):
            for k, (got, want) in enumerate(zip(out[mode], native, strict=True)):
                assert got[0].dtype == want[0].dtype == np.float32 and got[0].shape == (N, 1)
                np.testing.assert_array_equal(got[0], want[0], err_msg=f"{mode}, step {k}")
                for g, w in zip(got[1:], want[1:], strict=True):
                    if w is not None:
                        np.testing.assert_array_equal(g, w, err_msg=f"{mode}, step {k}")
        assert np.all(native[50][3]) and not np.any(native[51][3])  # truncation, then the reset
    finally:
        for v in envs.values():
            v.close()


def _assert_infos_equal(got, want, where, skip=()):
    assert set(got) == set(want), where
    for key, w in want.items():
        g = got[key]
        if key in skip:
            continue
        if isinstance(w, dict):
            _assert_infos_equal(g, w, f"{where}, {key}", skip)
        elif w.dtype == object:  # final_obs: one array per copy
            for gi, wi in zip(g, w, strict=True):
                np.testing.assert_array_equal(gi, wi, err_msg=f"{where}, {key}")
        else:
            np.testing.assert_array_equal(g, w, err_msg=f"{where}, {key}")
            assert g.dtype == w.dtype, f"{where}, {key}"


@pytest.mark.parametrize("mode", list(gymnasium.vector.AutoresetMode))
def test_every_autoreset_mode_and_max_episode_steps_match_gymnasiums_sync_vector_env(mode):
    """make_vec with max_episode_steps=K (< t_final's steps) and each autoreset mode: the native
    env gives SyncVectorEnv's observations, rewards, truncations and infos (final_obs and
    final_info included) bit for bit over two episodes; DISABLED needs reset() in between
    (with an all-True reset_mask, as TorchRL passes it) and refuses to step before it.
    ``TimeLimit.truncated`` differs by design: Gymnasium's TimeLimit wrapper truncates the
    single envs without setting it, the native env sets it whenever it truncates."""
    N, K = 2, 7
    cfg = dict(CFG, max_episode_steps=K)
    native = _vec("vector_entry_point", N, autoreset_mode=mode, **cfg)
    sync = gymnasium.make_vec(
        bcast_env.ENV_ID, num_envs=N, vectorization_mode="sync", vector_kwargs={"autoreset_mode": mode}, **cfg
    )
    assert native.metadata["autoreset_mode"] == native.unwrapped.autoreset_mode == mode
    assert native.unwrapped.episode_steps == K
    rng = np.random.default_rng(5)
    for v in (native, sync):
        v.reset(seed=3)
    n_steps = 2 * K if mode == gymnasium.vector.AutoresetMode.DISABLED else 2 * K + 1
    truncs = []
    for k in range(n_steps):
        a = rng.uniform(0.0, 3.0, (N, 10)).astype(np.float32)
        out = [v.step(a) for v in (native, sync)]
        for i in range(4):
            np.testing.assert_array_equal(out[0][i], out[1][i], err_msg=f"{mode}, step {k}, item {i}")
        _assert_infos_equal(out[0][4], out[1][4], f"{mode}, step {k}", skip=("TimeLimit.truncated",))
        step_info = out[0][4].get("final_info", out[0][4])
        # True at the truncating step; also at NEXT_STEP's autoreset step (its reset infos)
        autoreset_step = mode == gymnasium.vector.AutoresetMode.NEXT_STEP and k == K
        np.testing.assert_array_equal(step_info["TimeLimit.truncated"], out[0][3] | autoreset_step)
        truncs.append(bool(out[0][3].all()))
        if k == K - 1:
            final = out[0][4]
        if mode == gymnasium.vector.AutoresetMode.DISABLED and k == K - 1:
            with pytest.raises(RuntimeError, match="call reset"):
                native.step(a)
            mask = np.ones(N, dtype=bool)
            r = [v.reset(options={"reset_mask": mask}) for v in (native, sync)]
            np.testing.assert_array_equal(r[0][0], r[1][0])
            _assert_infos_equal(r[0][1], r[1][1], f"{mode}, reset", skip=("TimeLimit.truncated",))
            assert np.all(r[0][1]["TimeLimit.truncated"])  # this reset follows the last step
    assert truncs[K - 1] and sum(truncs) == 2  # every K steps (plus the autoreset step)
    if mode == gymnasium.vector.AutoresetMode.SAME_STEP:
        assert final["final_obs"].shape == (N,) and final["final_obs"][0].shape == (1,)
        assert np.all(final["final_info"]["TimeLimit.truncated"]) and np.all(final["t"] == 0.0)
    native.close()
    sync.close()


def test_the_three_autoreset_modes_give_the_same_trajectories_with_per_copy_samplers():
    """Reference and faults drawn per copy at every reset, noise on: NEXT_STEP, SAME_STEP and
    DISABLED (reset by hand) visit the same observations over three episodes."""

    def reference(rng):
        return [(0.0, float(rng.uniform(5, 20))), (0.002, float(rng.uniform(5, 20)))]

    def faults(rng):
        return [bcast_env.Fault(int(rng.integers(10)), 0.001, "stuck", float(rng.uniform(0, 3)))]

    cfg = dict(
        t_final=0.004,
        obs_noise_std=0.1,
        reference=bcast_env.PerCopy(reference),
        faults=bcast_env.PerCopy(faults),
    )
    seqs = {}
    for mode in gymnasium.vector.AutoresetMode:
        v = bcast_env.vector_env(3, autoreset_mode=mode, **cfg)
        obs, _ = v.reset(seed=11)
        seq = [obs]
        for _ in range(3):  # three episodes of 40 steps
            for _ in range(40):
                obs, _, _, trunc, info = v.step(np.full((3, 10), 1.0, np.float32))
                seq.append(info["final_obs"] if "final_obs" in info else obs)
            if mode == gymnasium.vector.AutoresetMode.NEXT_STEP:
                obs, *_ = v.step(np.zeros((3, 10), np.float32))  # the autoreset step
            elif mode == gymnasium.vector.AutoresetMode.DISABLED:
                obs, _ = v.reset()
            else:
                obs = np.stack(obs)  # SAME_STEP returned the reset observations already
            seq.append(obs)
        seqs[mode] = np.stack([np.stack(list(o)).reshape(3, 1) for o in seq])
    ref = seqs[gymnasium.vector.AutoresetMode.NEXT_STEP]
    assert ref.shape == (124, 3, 1) and len(np.unique(ref[40])) == 3  # copies differ
    for mode, seq in seqs.items():
        np.testing.assert_array_equal(seq, ref, err_msg=str(mode))


def test_max_episode_steps_at_t_final_gives_sync_infos_exactly():
    """When max_episode_steps equals t_final's steps the TimeLimit and the env end together,
    so even TimeLimit.truncated matches SyncVectorEnv's."""
    cfg = dict(CFG, t_final=0.001, max_episode_steps=10)
    native, sync = _vec("vector_entry_point", 2, **cfg), _vec("sync", 2, **cfg)
    for v in (native, sync):
        v.reset(seed=1)
    for k in range(12):
        a = np.full((2, 10), 1.5, np.float32)
        out = [v.step(a) for v in (native, sync)]
        _assert_infos_equal(out[0][4], out[1][4], f"step {k}")
        np.testing.assert_array_equal(out[0][3], out[1][3])
    native.close()
    sync.close()


@pytest.mark.filterwarnings("ignore:.*precision lowered by casting to float32")  # RescaleAction's Box
@pytest.mark.parametrize("mode", list(gymnasium.vector.AutoresetMode))
def test_gymnasiums_vector_wrapper_stacks_give_the_numbers_they_give_on_sync_vector_env(mode):
    """A stack of Gymnasium's vector wrappers (episode statistics, observation and reward
    normalisation, rescaled and clipped actions; NormalizeObservation only in NEXT_STEP, the
    one mode it takes) on the native env and on SyncVectorEnv of the single view: the same
    observations, rewards, truncations and infos, bit for bit (tolerance 0), across two
    episode ends, episode returns and lengths included (not their wall times)."""
    from gymnasium.wrappers import vector as vw

    N, cfg = 2, dict(CFG, t_final=2e-3)  # 20 steps per episode
    disabled = mode == gymnasium.vector.AutoresetMode.DISABLED

    def stack(v):
        v = vw.RecordEpisodeStatistics(v)
        if mode == gymnasium.vector.AutoresetMode.NEXT_STEP:
            v = vw.NormalizeObservation(v)
        return vw.ClipAction(vw.RescaleAction(vw.NormalizeReward(v), -1.0, 1.0))

    native = stack(_vec("vector_entry_point", N, autoreset_mode=mode, **cfg))
    sync = stack(_vec("sync", N, vector_kwargs={"autoreset_mode": mode}, **cfg))
    rng = np.random.default_rng(2)
    resets = [v.reset(seed=4) for v in (native, sync)]
    np.testing.assert_array_equal(resets[0][0], resets[1][0])
    episodes = 0
    for k in range(45):
        a = rng.uniform(-1.2, 1.2, (N, 10)).astype(np.float32)  # some beyond the rescaled bounds
        out = [v.step(a) for v in (native, sync)]
        for i in range(4):
            np.testing.assert_array_equal(out[0][i], out[1][i], err_msg=f"{mode}, step {k}, item {i}")
        infos = [{key: val for key, val in o[4].items() if key not in ("episode", "_episode")} for o in out]
        _assert_infos_equal(infos[0], infos[1], f"{mode}, step {k}")
        if "episode" in out[1][4]:
            episodes += 1
            got, want = (o[4]["episode"] for o in out)
            np.testing.assert_array_equal(got["r"], want["r"])
            np.testing.assert_array_equal(got["l"], want["l"])
        if disabled and out[0][3].all():
            resets = [v.reset() for v in (native, sync)]
            np.testing.assert_array_equal(resets[0][0], resets[1][0])
    assert episodes == 2


def test_vector_env_checks_reset_mask_max_episode_steps_and_autoreset_mode():
    v = bcast_env.vector_env(3, t_final=0.002)
    v.reset(seed=0)
    obs, _ = v.reset(options={"reset_mask": np.ones(3, dtype=bool)})  # all copies: accepted
    assert obs.shape == (3, 1)
    with pytest.raises(ValueError, match="all True.*lockstep"):
        v.reset(options={"reset_mask": np.array([True, False, True])})
    with pytest.raises(ValueError, match="bool array of shape"):
        v.reset(options={"reset_mask": np.ones(2, dtype=bool)})
    with pytest.raises(ValueError, match="max_episode_steps"):
        bcast_env.vector_env(2, max_episode_steps=0)
    with pytest.raises(TypeError, match="max_episode_steps"):
        bcast_env.vector_env(2, max_episode_steps=2.5)
    with pytest.raises(ValueError, match="autoreset_mode must be one of"):
        bcast_env.vector_env(2, autoreset_mode="sometimes")
    with pytest.raises(ParameterTypeError, match="autoreset_mode must be one of.*got 1 \\(int\\)"):
        bcast_env.vector_env(2, autoreset_mode=1)
    assert bcast_env.vector_env(2, t_final=0.002, max_episode_steps=-1).episode_steps == 20  # no limit
    assert (
        bcast_env.vector_env(2, autoreset_mode="SameStep").autoreset_mode
        == gymnasium.vector.AutoresetMode.SAME_STEP
    )
    # a SAME_STEP reset that fails (here the sampler) leaves the episode ended: step() refuses
    draws = []

    def failing(rng):
        draws.append(1)
        if len(draws) > 3:  # the construction's draw and the first reset's 2 pass
            raise RuntimeError("sampler failed")
        return 10.0

    same = bcast_env.vector_env(
        2, t_final=0.0002, autoreset_mode="SameStep", reference=bcast_env.PerCopy(failing)
    )
    same.reset(seed=0)
    same.step(np.ones((2, 10), np.float32))
    with pytest.raises(RuntimeError, match="sampler failed"):
        same.step(np.ones((2, 10), np.float32))  # the last step: its reset draws again
    with pytest.raises(RuntimeError, match=r"after a reset\(\) that raised; call reset\(\)"):
        same.step(np.ones((2, 10), np.float32))
    long = bcast_env.vector_env(2, t_final=0.002, max_episode_steps=10**9)  # t_final comes first
    assert long.episode_steps == 20


def test_gymnasium_check_env_passes_on_the_single_view():
    """Gymnasium's env checker on the central view, its warnings turned into errors. Render
    check skipped: rendering needs matplotlib, which a core install does not have."""
    from gymnasium.utils.env_checker import check_env

    env = gymnasium.make(bcast_env.ENV_ID, t_final=0.01)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        # advice on the spaces, not defects: the paper's bounds [0, 3] are not the recommended
        # [-1, 1], and the observed error e is unbounded by definition
        warnings.filterwarnings("ignore", message=".*symmetric and normalized space")
        warnings.filterwarnings("ignore", message=".*observation space (minimum|maximum) value is -?infinity")
        check_env(env.unwrapped, skip_render_check=True)
    env.close()


def test_an_error_beyond_float32_raises_at_the_step_that_makes_it():
    """core.step checks every e it pushes (finite float32); reset checks e(0)."""
    plant = bcast_env.Plant([[100.0]], [1.0], [1.0], 0.0)  # unstable: x grows e-fold per 10 ms
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bcast_env.AssumptionWarning)
        p = core.make_params(
            plant, n_agents=2, dt=1e-2, t_final=1.0, reference=1.0, x0=[3e38], check_assumptions=False
        )
        with pytest.raises(FloatingPointError, match="not a finite float32"):
            core.reset(
                core.make_params(
                    plant, n_agents=2, dt=1e-2, reference=1.0, x0=[1e39], check_assumptions=False
                )
            )
    s = core.reset(p, 40)  # a finite float32 at t = 0: e(0) = -3e38
    assert np.all(np.abs(s.obs) <= core.FLOAT32_MAX)
    with pytest.raises(FloatingPointError, match="not a finite float32"):
        core.step(p, s, np.zeros((40, 2)))


def _sync_and_native(n=2, **cfg):
    sync = gymnasium.make_vec(bcast_env.ENV_ID, num_envs=n, vectorization_mode="sync", **cfg)
    native = gymnasium.make_vec(bcast_env.ENV_ID, num_envs=n, vectorization_mode="vector_entry_point", **cfg)
    return sync, native


def test_np_random_seed_and_np_random_are_per_copy_as_sync_vector_env():
    sync, native = _sync_and_native(t_final=0.01)
    for seed in (5, [3, 11], [7, None]):
        sync.reset(seed=seed)
        native.reset(seed=seed)
        assert native.np_random_seed == sync.np_random_seed
    assert native.np_random_seed == (7, 11)  # copy 1 given None keeps the seed of its last reset
    assert isinstance(native.np_random, tuple) and len(native.np_random) == 2
    assert native.np_random[1] is native.unwrapped.np_random_list[1]
    # seeds of copies given None before any seed: random ints from fresh entropy, one per copy
    fresh = bcast_env.vector_env(3, t_final=0.01)
    fresh.reset()
    assert len(fresh.np_random_seed) == 3 and all(isinstance(s, int) and s >= 0 for s in fresh.np_random_seed)
    assert len(set(fresh.np_random_seed)) == 3


def test_seeds_as_a_range_or_an_integer_array_as_sync_vector_env():
    """SyncVectorEnv takes any sequence of seeds; so does the native env: a range and a 1-D
    integer array give the observations and seeds of the same list."""
    sync, native = _sync_and_native(t_final=0.01, obs_noise_std=0.1)
    for seed in (range(4, 6), np.arange(4, 6), [4, 5]):
        obs_sync, _ = sync.reset(seed=seed)
        obs, _ = native.reset(seed=seed)
        np.testing.assert_array_equal(obs, obs_sync)
        assert native.np_random_seed == sync.np_random_seed == (4, 5)
    with pytest.raises(ValueError, match="seed must be an int, None or 2 seeds, got 3"):
        native.reset(seed=np.arange(3))
    with pytest.raises(ParameterTypeError, match=r"seed\[0\]"):
        native.reset(seed=np.array([0.5, 1.5]))


def test_a_copy_seeded_none_continues_its_stream_as_in_sync_vector_env():
    """reset(seed=[s, None]): copy 1 goes on with its generator, so its noise is the sync env's."""
    cfg = dict(t_final=0.005, obs_noise_std=0.5, reference=10.0)
    sync, native = _sync_and_native(**cfg)
    for env in (sync, native):
        env.reset(seed=20)
        for _ in range(7):
            env.step(np.ones((2, 10), np.float32))
    o_sync, _ = sync.reset(seed=[4, None])
    o_native, _ = native.reset(seed=[4, None])
    np.testing.assert_array_equal(o_native, o_sync)
    for _ in range(5):
        np.testing.assert_array_equal(
            native.step(np.ones((2, 10), np.float32))[0], sync.step(np.ones((2, 10), np.float32))[0]
        )


def test_get_attr_set_attr_and_call_answer_per_copy():
    sync, native = _sync_and_native(t_final=0.01)
    native.reset(seed=1)
    sync.reset(seed=1)
    v = native.unwrapped
    assert native.get_attr("n_steps") == sync.get_attr("n_steps") == (100, 100)
    assert native.get_attr("np_random_seed") == sync.get_attr("np_random_seed") == (1, 2)
    assert native.get_attr("action_space") == sync.get_attr("action_space")
    assert native.get_attr("observation_space") == sync.get_attr("observation_space")
    assert native.call("render_mode") == sync.call("render_mode") == (None, None)
    # a method of the vector env is called once and its answer repeated per copy
    calls = []
    v.probe = lambda *a, **k: calls.append((a, k)) or len(calls)
    assert native.call("probe", 1, x=2) == (1, 1) and calls == [((1,), {"x": 2})]
    with pytest.raises(AttributeError):
        native.get_attr("no_such_attribute")
    native.set_attr("tag", "a")
    native.set_attr("tag", ["b", "b"])
    assert native.get_attr("tag") == ("b", "b")
    with pytest.raises(ValueError, match=r"set_attr\('tag'\): the 2 copies share one env"):
        native.set_attr("tag", ["a", "b"])
    with pytest.raises(ValueError, match=r"num_envs = 2 values, got 3"):
        native.set_attr("tag", [1, 1, 1])
    with pytest.raises(AttributeError, match=r"np_random_seed cannot be set \(seed the copies"):
        native.set_attr("np_random_seed", 3)
    for name, value in (("action_space", v.single_action_space), ("num_envs", 5), ("autoreset_mode", "x")):
        with pytest.raises(AttributeError, match=f"{name} is fixed when the vector env is built"):
            native.set_attr(name, value)
    with pytest.raises(AttributeError, match="_state is fixed"):
        native.set_attr("_state", None)
    assert native.unwrapped.num_envs == 2 and native.unwrapped.autoreset_mode.name == "NEXT_STEP"
    with pytest.raises(ParameterTypeError, match=r"value 1 must be a numpy.random.Generator, got int"):
        native.set_attr("np_random", [np.random.default_rng(0), 3])
    gens = [np.random.default_rng(0), np.random.default_rng(1)]
    native.set_attr("np_random", gens)
    sync.set_attr("np_random", gens)
    assert native.np_random_seed == sync.np_random_seed == (-1, -1)
    assert native.np_random[0] is gens[0] and native.np_random[1] is gens[1]
    # every config name reads as SyncVectorEnv's copies answer it (half raised AttributeError)
    from bcast_env.env.tracking import CONFIG_ATTRS

    for name in CONFIG_ATTRS:
        got, want = native.get_attr(name), sync.get_attr(name)
        assert len(got) == 2 and all(
            np.array_equal(a, b) if isinstance(b, np.ndarray) else a == b
            for a, b in zip(got, want, strict=True)
        ), name
    # reset, step, close and render act on every copy at once here, not on one sub-env each
    for name in ("reset", "step", "close", "render"):
        with pytest.raises(ValueError, match=rf"call\('{name}'\): {name} acts on every copy at once"):
            native.call(name)
    assert native.step(np.ones((2, 10), np.float32))[0].shape == (2, 1)  # not closed, not reset


def test_per_copy_references_and_faults_read_per_copy_and_infos_do_not_alias():
    from bcast_env import PerCopy

    refs, faults = [5.0, 10.0, 15.0], [[], [(0, 0.1)], []]
    v = bcast_env.vector_env(3, t_final=0.01, reference=PerCopy(refs), faults=PerCopy(faults))
    singles = [
        bcast_env.parallel_env(t_final=0.01, reference=r, faults=f) for r, f in zip(refs, faults, strict=True)
    ]
    assert v.get_attr("reference") == tuple(s.reference for s in singles)
    assert v.get_attr("faults") == tuple(s.faults for s in singles)
    v.reset(seed=0)
    info = v.step(np.ones((3, 10)))[4]
    # no fault acts yet: one array for both, read-only, so an edit in place fails loudly
    for key in ("u_applied", "u_commanded"):
        with pytest.raises(ValueError, match="read-only"):
            info[key][0, 0] = -1.0
    assert info["u_commanded"][0, 0] == 1.0 and info["u_applied"][0, 0] == 1.0
    assert len(v.get_attr("close")) == 3 and v.get_attr("close")[0] == v.close  # not called
    v.close()
    with pytest.raises(RuntimeError, match=r"state\(\) called after close\(\)"):
        v.state()
    central = gymnasium.make(bcast_env.ENV_ID)
    info = central.reset(seed=0)[1]
    assert not np.shares_memory(info["u_applied"], info["u_commanded"])


def test_state_is_each_copys_single_env_state_and_call_state_answers_as_sync_vector_env():
    from bcast_env import PerCopy

    cfg = dict(t_final=0.01, obs_noise_std=0.1, obs_delay=3e-4, faults=[bcast_env.Fault(0, 0.002)])
    native = bcast_env.vector_env(3, reference=PerCopy([5.0, 10.0, 15.0]), **cfg)
    with pytest.raises(RuntimeError, match=r"state\(\) called before reset\(\)"):
        native.state()
    native.reset(seed=7)
    singles = [gymnasium.make(bcast_env.ENV_ID, reference=r, **cfg).unwrapped for r in (5.0, 10.0, 15.0)]
    for i, env in enumerate(singles):
        env.reset(seed=7 + i)
    rng = np.random.default_rng(0)
    for _ in range(30):
        u = rng.uniform(0.0, 3.0, size=(3, 10)).astype(np.float32)
        native.step(u)
        for i, env in enumerate(singles):
            env.step(u[i])
    state = native.state()
    assert state.shape == (3, 4) and state.dtype == np.float64
    for i, env in enumerate(singles):
        np.testing.assert_array_equal(state[i], env.state())  # bit for bit
    per_copy = native.call("state")
    assert isinstance(per_copy, tuple) and len(per_copy) == 3
    np.testing.assert_array_equal(np.stack(per_copy), state)
    state[0, 0] = 99.0  # a copy: the env's state is not changed through it
    assert native.state()[0, 0] != 99.0
    with pytest.raises(AttributeError, match="state is fixed"):
        native.set_attr("state", None)


def test_generators_set_before_the_first_reset_are_kept_as_sync_vector_envs_are():
    """set_attr("np_random", gens) before any reset: reset() without a seed keeps them (the
    copies' noise draws from the given generators), as SyncVectorEnv's copies do."""
    sync, native = _sync_and_native(t_final=0.01, obs_noise_std=0.1)
    draws = []
    for venv in (native, sync):
        gens = [np.random.default_rng(10), np.random.default_rng(11)]
        venv.set_attr("np_random", gens)
        obs, _ = venv.reset()
        assert venv.unwrapped.np_random[0] is gens[0] or venv.get_attr("np_random")[0] is gens[0]
        draws.append(obs)
    np.testing.assert_array_equal(draws[0], draws[1])


def test_the_vector_env_has_the_shared_config_of_the_single_env_for_a_scripted_policy():
    from bcast_env.policies import ASC

    config = {"dt": 2e-4, "t_final": 0.05, "n_agents": 4, "u_max": [1.0, 2.0, 3.0, 4.0], "reference": 3.0}
    venv = bcast_env.vector_env(3, **config)
    single = bcast_env.parallel_env(**config)
    for name in ("dt", "t_final", "n_agents"):
        assert getattr(venv, name) == getattr(single, name)
        assert venv.get_attr(name) == (getattr(single, name),) * 3
        with pytest.raises(AttributeError, match=name):
            setattr(venv, name, 1)
    np.testing.assert_array_equal(venv.u_max, [1.0, 2.0, 3.0, 4.0])
    np.testing.assert_array_equal(venv.u_min, np.zeros(4))
    assert venv.plant.dc_gain == single.plant.dc_gain == 1.0  # the paper's plant (12)
    sync, _ = _sync_and_native(n=3, **config)
    assert sync.get_attr("dt") == venv.get_attr("dt") == (2e-4,) * 3  # as Gymnasium's SyncVectorEnv
    # the loop the attributes are for: ASC on every copy, as rollout runs it on one
    policy = ASC.paper(n_agents=venv.n_agents, u_min=venv.u_min, u_max=venv.u_max)
    obs, _ = venv.reset(seed=0)
    policy.reset(n_envs=venv.num_envs, dt=venv.dt)
    for _ in range(venv.n_steps - 1):
        obs, _, _, _, info = venv.step(policy.act_array(obs))
    traj = bcast_env.rollout(single, ASC.paper(n_agents=4, u_min=0.0, u_max=[1.0, 2.0, 3.0, 4.0]), seed=None)
    np.testing.assert_allclose(info["y"], traj.y[-1], rtol=0, atol=1e-12)


@pytest.mark.parametrize(
    "n_copies, delay_steps, m, noise",
    [(1, 5000, 3, 0.05), (64, 70, 3, 0.05), (8, 600, 3, 0.05), (8, 600, 300, 0.0)],
)
def test_a_long_delay_runs_on_a_tape_with_the_bits_of_a_buffer_copied_each_step(
    n_copies, delay_steps, m, noise, monkeypatch
):
    """Delay buffers from ``_TAPE_FROM`` floats on are windows of one append-only tape (one
    column written a step, a new tape when it is full): the observations are those of a
    buffer copied at every step, bit for bit, over several tapes, with noise; a state
    stepped twice (a branch) gives each branch its own buffer, earlier states' buffers keep
    their values, and a pickled state continues exactly (with noise, and without: 2,400
    inputs receive a view of the tape's column)."""
    import pickle

    dt = 1e-4
    params = core.make_params(
        n_agents=m,
        reference=[(0.0, 5.0), (0.3, 2.0)],
        dt=dt,
        t_final=0.8,
        obs_delay=delay_steps * dt,
        obs_noise_std=noise,
    )
    steps = delay_steps + 2 * (core._tape_spare(delay_steps + 1) + 1) + 40  # past two tapes
    u = np.full((n_copies, m), 1.0)

    def run(start, n):
        rngs = [np.random.default_rng(i) for i in range(n_copies)]
        state, seen = start or core.reset(params, n_copies, rngs), []
        for _ in range(n):
            state = core.step(params, state, u, rngs).state
            seen.append(state.obs.copy())
        return state, np.array(seen)

    _, taped = run(None, steps)
    with monkeypatch.context() as mp:
        mp.setattr(core, "_TAPE_FROM", 10**12)  # a buffer copied each step
        _, copied = run(None, steps)
    assert n_copies * (delay_steps + 1) >= core._TAPE_FROM
    np.testing.assert_array_equal(taped, copied)

    rngs = [np.random.default_rng(0) for _ in range(n_copies)]
    mid = core.reset(params, n_copies, rngs)
    for _ in range(delay_steps + 30):
        mid = core.step(params, mid, u, rngs).state
    before = mid.buffer.copy()
    assert mid.tape is not None and not mid.buffer.flags.writeable
    a = core.step(params, mid, u, rngs).state
    b = core.step(params, mid, 2.0 * u, rngs).state  # the same state again: a branch
    c = core.step(params, a, u, rngs).state
    np.testing.assert_array_equal(mid.buffer, before)
    np.testing.assert_array_equal(a.buffer[:, :-1], before[:, 1:])
    np.testing.assert_array_equal(b.buffer[:, :-1], before[:, 1:])
    assert not np.array_equal(a.buffer[:, -1], b.buffer[:, -1])
    np.testing.assert_array_equal(c.buffer[:, :-2], before[:, 2:])
    again = pickle.loads(pickle.dumps(mid))
    np.testing.assert_array_equal(core.step(params, again, u, rngs).state.buffer, a.buffer)


@pytest.mark.parametrize("delay_steps", [1, 2, 7, 40, 1000])
def test_a_tape_holds_at_most_a_quarter_more_than_its_delay_buffer(delay_steps):
    """A tape is at most ``1.25 (delay + 1) + 1`` columns, for short delays too: with a delay
    of one step over many copies a floor of spare columns held 33 times the buffer (and every
    branch starts a tape of its own); the observations stay those of a buffer copied each
    step over several tapes."""
    dt = 1e-3
    params = core.make_params(n_agents=10, dt=dt, t_final=3.0, obs_delay=delay_steps * dt)
    n_copies = -(-core._TAPE_FROM // (delay_steps + 1))
    u = np.full((n_copies, 10), 0.5)
    state = core.reset(params, n_copies)
    width = delay_steps + 1
    for _ in range(2 * width + 3):
        prev = state
        state = core.step(params, prev, u).state
        assert state.tape is not None
        held = state.buffer.base
        assert held.shape[0] == n_copies and held.shape[1] <= 1.25 * width + 1
        np.testing.assert_array_equal(state.buffer[:, :-1], prev.buffer[:, 1:])
    branch = core.step(params, prev, 2.0 * u).state  # a state stepped again: a new tape
    assert branch.buffer.base is not state.buffer.base and branch.buffer.base.shape[1] <= 1.25 * width + 1


def test_a_state_made_of_some_copies_of_a_taped_state_steps_as_a_buffer_copied_each_step(monkeypatch):
    """A state built from rows of a state on a tape (``dataclasses.replace``, which carries
    the tape's window along) steps as with a buffer copied each step: fewer copies raised a
    broadcast ``ValueError``, the copies in another order received each other's errors."""
    import dataclasses

    dt = 1e-3
    params = core.make_params(n_agents=10, dt=dt, t_final=0.5, obs_delay=40 * dt, obs_noise_std=0.0)
    n = 4 * core._TAPE_FROM // 41
    u = np.linspace(0.0, 1.0, n)[:, None] * np.ones((1, 10))
    state = core.reset(params, n)
    for _ in range(45):
        state = core.step(params, state, u).state
    assert state.tape is not None and state.tape.start + 41 < state.tape.tape.data.shape[1]  # room left

    def rows(s, idx):
        return dataclasses.replace(
            s, piece=s.piece[idx], x=s.x[idx], y=s.y[idx], y_ref=s.y_ref[idx], u_r=s.u_r[idx],
            buffer=s.buffer[idx], obs=s.obs[idx],
        )  # fmt: skip

    for idx in (slice(0, n // 2), slice(None, None, -1), slice(1, None)):
        got = core.step(params, rows(state, idx), u[idx]).state
        with monkeypatch.context() as mp:
            mp.setattr(core, "_TAPE_FROM", 10**12)  # a buffer copied each step
            want = core.step(params, rows(state, idx), u[idx]).state
        np.testing.assert_array_equal(got.buffer, want.buffer)
        np.testing.assert_array_equal(got.obs, want.obs)
    np.testing.assert_array_equal(core.step(params, state, u).state.buffer[:, :-1], state.buffer[:, 1:])
