"""A run's learning curve from its checkpoints: the deterministic return of every checkpoint
on the run's training scenarios, with the shared reward.

Training episodes make a sparse and noisy curve: the copies of the default run end their
episodes together every 160,000 timesteps, and each episode's scenario is drawn at random.
``bcast-train`` therefore saves checkpoints of the network trained on ``N`` timesteps
(``checkpoints/model_<N>_steps.zip``, from the untrained one, ``N = 0``, on, every
``checkpoint_every`` timesteps) and, after training, plays one episode of every training
scenario with each of them and with the final model (actions ``predict(obs,
deterministic=True)``, one torch thread), all checkpoints as copies of one
:class:`~baselines.gains.vec_env.GainActionVecEnv` (``sampling="fixed"``, at most
:data:`MAX_BATCH` at a time and at most its ``MAX_SLOTS`` slots). The return is the
episode's sum of the shared reward (``w_own = 0``, whatever the run trained with), which every
agent of a copy receives, so it is on the scale of the training episodes' returns. The copies
of scenario ``s`` are all seeded ``seed + s`` (``GainActionVecEnv.seed``; with broadcast noise
that generator is the noise stream itself, not ``GainActionEnv.reset(seed)``'s, which draws a
noise seed from it first): every checkpoint sees the same noise. The batched physics gives
each copy the bits it would have alone. Runs written before ``model_0_steps.zip`` existed
have SB3's checkpoints, trained on one rollout less than their names say
(:func:`checkpoint_returns` warns).

``eval_curve.csv`` (:data:`CURVE_NAME`), written atomically into the run directory:

============  ==============================================================================
Column        Meaning
============  ==============================================================================
timesteps     training timesteps (agent decisions of all slots) of the checkpoint
mean_return   the mean over the training scenarios of the episode returns
<scenario>    one column per training scenario: its episode return
============  ==============================================================================
"""

from __future__ import annotations

import csv
import io
import math
import os
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from baselines.files import read_csv_rows, write_atomic
from baselines.gains.models import (
    CONFIG_NAME,
    MAX_TIMESTEPS,
    MODEL_NAME,
    TrainConfig,
    checkpoint_steps,
    load_config,
    network_from_file,
    torch_threads,
)

__all__ = ["CURVE_NAME", "MAX_BATCH", "CheckpointReturns", "checkpoint_returns", "read_curve", "write_curve"]

CURVE_NAME = "eval_curve.csv"
#: Checkpoints played together in one vector env (memory: copies x scenarios x agents slots).
MAX_BATCH = 32
#: The largest ``eval_curve.csv`` :func:`read_curve` reads (a run's has a line per checkpoint).
MAX_CURVE_BYTES = 16 * 2**20


@dataclass(frozen=True)
class CheckpointReturns:
    """Deterministic episode returns: ``returns[i, s]`` of the network at ``timesteps[i]``
    (increasing) on training scenario ``scenarios[s]``."""

    timesteps: np.ndarray  # (K,) int64
    scenarios: tuple[str, ...]
    returns: np.ndarray  # (K, S) float64

    @property
    def mean_return(self) -> np.ndarray:
        """(K,) the mean over the scenarios."""
        return self.returns.mean(axis=1)


def _points(run_dir: str, final_steps: int | None) -> list[tuple[int, str]]:
    """``(timesteps, file)`` of the run's checkpoints, and of ``model.zip`` at
    ``final_steps`` unless a checkpoint has those steps, in order of timesteps."""
    points = {steps: path for steps, path in checkpoint_steps(run_dir) if os.path.isfile(path)}
    model = os.path.join(run_dir, MODEL_NAME)
    if final_steps is not None and final_steps not in points and os.path.isfile(model):
        points[int(final_steps)] = model
    return sorted(points.items())


def checkpoint_returns(
    run_dir: str, final_steps: int | None = None, seed: int = 0, progress: bool = False
) -> CheckpointReturns:
    """Play one episode of every training scenario of the run in ``run_dir`` with each of its
    checkpoints (and ``model.zip`` as the network at ``final_steps`` timesteps, if given and
    not a checkpoint's); see the module docstring. Networks are read as
    :func:`~baselines.gains.models.load_network` reads them (``ValueError`` naming a file
    that is not an SB3 zip of the run's network; nothing unpickled)."""
    from tqdm.auto import tqdm

    from baselines.gains.vec_env import MAX_SLOTS

    cfg = load_config(run_dir)
    points = _points(run_dir, final_steps)
    if points and points[0][0] != 0:
        warnings.warn(
            f"{run_dir}: no checkpoints/model_0_steps.zip: a run written before it, whose "
            "checkpoints (SB3's) were trained on one rollout less than their names say",
            UserWarning,
            stacklevel=2,
        )
    returns = np.empty((len(points), len(cfg.scenarios)))
    per_net = len(cfg.scenarios) * cfg.n_agents()  # slots of one network's copies
    size = max(1, min(MAX_BATCH, MAX_SLOTS // per_net))
    batches = [points[i : i + size] for i in range(0, len(points), size)]
    with tqdm(total=len(points), desc="learning curve", unit="checkpoint", disable=not progress) as bar:
        start = 0
        for batch in batches:
            nets = [network_from_file(file, cfg) for _, file in batch]
            returns[start : start + len(batch)] = _episode_returns(cfg, nets, seed)
            start += len(batch)
            bar.update(len(batch))
    steps = np.array([s for s, _ in points], dtype=np.int64)
    return CheckpointReturns(steps, tuple(cfg.scenarios), returns)


def _episode_returns(cfg: TrainConfig, nets: Sequence, seed: int) -> np.ndarray:
    """(K, S): the return of one episode of each scenario for each of the K networks, the
    K x S copies (copy ``s K + k``: scenario ``s``, network ``k``) in one vector env."""
    from baselines.gains.vec_env import GainActionVecEnv

    k, n_scen = len(nets), len(cfg.scenarios)
    env = GainActionVecEnv(n_copies=k, sampling="fixed", **{**cfg.env_kwargs(), "w_own": 0.0})
    env.seed([seed + s for s in range(n_scen) for _ in range(k)])
    obs = np.asarray(env.reset())
    m, dim = env.n_agents, env.action_dim
    total = np.zeros((n_scen, k, m))
    running = np.ones((n_scen, k, m), dtype=bool)
    with torch_threads(1):
        while running.any():
            per_net = obs.reshape(n_scen, k, m, -1)
            actions = np.empty((n_scen, k, m, dim), dtype=np.float32)
            for i, net in enumerate(nets):
                act = net.predict(per_net[:, i].reshape(n_scen * m, -1), deterministic=True)[0]
                actions[:, i] = np.asarray(act).reshape(n_scen, m, dim)
            step_obs, rewards, dones, _ = env.step(actions.reshape(env.num_envs, dim))
            obs = np.asarray(step_obs)
            total += np.where(running, rewards.reshape(n_scen, k, m), 0.0)
            running &= ~dones.reshape(n_scen, k, m)
    env.close()
    # the shared reward: every agent of a copy has the same return
    return total.mean(axis=2).T


def write_curve(run_dir: str, curve: CheckpointReturns) -> str:
    """Write ``curve`` to ``run_dir``'s ``eval_curve.csv`` atomically; return its path."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["timesteps", "mean_return", *curve.scenarios])
    for steps, mean, row in zip(curve.timesteps, curve.mean_return, curve.returns, strict=True):
        w.writerow([int(steps), repr(float(mean)), *(repr(float(x)) for x in row)])
    path = os.path.join(run_dir, CURVE_NAME)
    write_atomic(path, buf.getvalue())
    return path


def read_curve(run_dir: str, scenarios: Sequence[str] | None = None) -> CheckpointReturns | None:
    """The curve in ``run_dir``'s ``eval_curve.csv``, or None without one (runs written
    before it). ``ValueError`` names the file and line of anything malformed: a file over
    :data:`MAX_CURVE_BYTES` or not UTF-8 CSV, a header that is not
    ``timesteps,mean_return,<scenarios>`` (names distinct, not empty), a row of the wrong
    length, timesteps that are not increasing decimal integers in ``[0, MAX_TIMESTEPS]``, a
    return that is not a finite number, or a mean that is not its row's. With
    ``scenarios`` (the run's ``TrainConfig.scenarios``), a curve of other scenarios is a
    ``ValueError`` too: a curve of another run."""
    file = os.path.join(run_dir, CURVE_NAME)
    if not os.path.isfile(file):
        return None
    rows = read_csv_rows(file, MAX_CURVE_BYTES, "a learning curve")
    if not rows or rows[0][:2] != ["timesteps", "mean_return"] or len(rows[0]) < 3:
        got = rows[0][:4] if rows else []
        raise ValueError(f"{file}, line 1: expected 'timesteps,mean_return,<scenarios>', got {got!r}")
    names = tuple(rows[0][2:])
    if "" in names or len(set(names)) < len(names):
        raise ValueError(f"{file}, line 1: scenario names must be distinct and not empty, got {names[:8]!r}")
    if scenarios is not None and names != tuple(scenarios):
        raise ValueError(
            f"{file} has scenarios {list(names)}, the run's {CONFIG_NAME} {list(scenarios)} "
            "(a curve of another run?)"
        )
    steps: list[int] = []
    returns: list[list[float]] = []
    for line, row in enumerate(rows[1:], start=2):
        try:
            if len(row) != len(rows[0]) or not (row[0].isascii() and row[0].isdigit()):
                raise ValueError
            s, mean, values = int(row[0]), float(row[1]), [float(x) for x in row[2:]]
        except ValueError:
            raise ValueError(
                f"{file}, line {line}: expected an integer and {len(rows[0]) - 1} numbers, got {row[:4]!r}"
            ) from None
        if not all(math.isfinite(x) for x in (mean, *values)):
            raise ValueError(f"{file}, line {line}: returns must be finite, got {row[:4]!r}")
        if s > MAX_TIMESTEPS or (steps and s <= steps[-1]):
            raise ValueError(
                f"{file}, line {line}: timesteps must increase, from >= 0 to <= {MAX_TIMESTEPS}, got {s}"
            )
        if not math.isclose(mean, sum(values) / len(values), rel_tol=1e-9, abs_tol=1e-9):
            raise ValueError(f"{file}, line {line}: mean_return {mean} is not the mean of {values[:4]}")
        steps.append(s)
        returns.append(values)
    return CheckpointReturns(
        np.array(steps, dtype=np.int64),
        names,
        np.array(returns, dtype=np.float64).reshape(-1, len(names)),
    )
