"""Training the gain learner with SB3 PPO (parameter sharing over every agent of every env
copy, on the native batched VecEnv or through SuperSuit), saving, loading, and turning a
model into a :mod:`bcast_env` policy.

:class:`TrainConfig`'s defaults are ``bcast-train``'s default run: 40 env copies x 5
decisions per rollout, minibatches of 1,000, each agent's own cost in its reward at first
(``w_own = 1`` falling to 0 over the first 75,000 of 600,000 timesteps). A ``config.json``
without some of those keys was written before them and loads with :data:`FILE_DEFAULTS`.

A run directory holds ``config.json`` (everything needed to rebuild env and policy),
``model.zip``, ``monitor.csv`` (the training episodes' returns), ``checkpoints/`` (the
untrained network and one every ``checkpoint_every`` timesteps), ``eval_curve.csv`` (their
deterministic returns: :mod:`baselines.gains.curve`), ``summary.json``,
``learning_curve.png`` and, if asked, TensorBoard logs.

Loading a run never unpickles anything. :func:`load_policy` validates ``config.json`` field
by field (:func:`config_from_json`), rebuilds the actor-critic network from it exactly as
:func:`_ppo` builds it for training, and reads only the weights from ``model.zip``: the
``policy.pth`` member (a torch state dict) through ``torch.load(weights_only=True)``, checked
key by key and shape by shape against the rebuilt network. The rest of an SB3 zip (``data``,
whose ``":serialized:"`` entries ``PPO.load`` would hand to ``cloudpickle.loads``, the
optimizer state, ``pytorch_variables.pth``) is never read.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import lzma
import math
import numbers
import os
import re
import threading
import time
import warnings
import zipfile
import zlib
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

import bcast_env
from baselines.files import write_atomic
from baselines.gains.controller import (
    OBS_DIM,
    HeldInputs,
    NetworkPolicy,
    ScheduledGains,
    make_agents,
)
from baselines.gains.env import MAX_WEIGHT, GainActionEnv, check_decision_period, episode_steps
from baselines.gains.structure import GainStructure
from bcast_env.atomic import replaced_atomically
from bcast_env.costs import CostModel

__all__ = [
    "CONFIG_NAME",
    "MODEL_NAME",
    "WEIGHTS_NAME",
    "TrainConfig",
    "checkpoint_paths",
    "checkpoint_steps",
    "torch_threads",
    "clear_run",
    "check_config",
    "config_from_json",
    "load_config",
    "load_network",
    "network_from_file",
    "load_policy",
    "make_vec_env",
    "policy_from_model",
    "random_policy",
    "train",
]

CONFIG_NAME = "config.json"
MODEL_NAME = "model.zip"
#: The member of an SB3 ``model.zip`` that holds the policy's state dict (the only one read).
WEIGHTS_NAME = "policy.pth"
#: What a run may ask the loader to allocate: hidden layers, their width, the size of
#: ``policy.pth`` once decompressed, the size of ``config.json``.
MAX_LAYERS = 8
MAX_WIDTH = 1024
MAX_WEIGHTS_BYTES = 128 * 2**20
#: The largest central directory (the archive's list of members) a model zip may declare:
#: an SB3 zip lists 6 members in some 500 bytes. ``zipfile`` parses the whole list into
#: memory at open, some 600 bytes per member (a 17 MB file of 200,000 empty members took
#: 120 MB and 2 s), so the loader reads the size first and refuses a longer list.
MAX_DIRECTORY_BYTES = 64 * 2**10
MAX_CONFIG_BYTES = 2**20
#: The largest training run (agent-decision samples: days on a 2-core machine). The largest
#: reward weight, ``MAX_WEIGHT``, is the gain envs' (:data:`baselines.gains.env.MAX_WEIGHT`).
MAX_TIMESTEPS = 10**9
#: The largest PPO rollout (``n_envs x agents x n_steps`` samples; SB3's buffers hold several
#: floats per sample) and torch thread count a config may ask for (``bcast-train`` caps its
#: flags at the same rollout).
MAX_ROLLOUT = 10_000_000
MAX_TORCH_THREADS = 1024
#: What a training run writes into its directory (``checkpoints/`` holds
#: ``model_<steps>_steps.zip``, in SB3's format and names); a new run removes a previous
#: run's files first.
RUN_FILES = (CONFIG_NAME, MODEL_NAME, "monitor.csv", "summary.json", "eval_curve.csv", "learning_curve.png")
CHECKPOINT_DIR = "checkpoints"
#: Keys ``config.json`` must have: they define the network and how it acts. The other
#: :class:`TrainConfig` fields only matter for training and default when absent.
POLICY_KEYS = ("action", "switching", "scenarios", "decision_period", "e_scale", "net_arch")
#: The value a ``config.json`` without the key was trained with: the fields' defaults before
#: the batched, per-agent-reward default (a run written before a field existed, or before its
#: default changed, loads as what it ran). Every other missing key takes TrainConfig's default.
FILE_DEFAULTS: dict[str, Any] = {
    "n_envs": 1,
    "n_steps": 200,
    "batch_size": 500,
    "w_own": 0.0,
    "w_own_until": None,
}


@dataclass
class TrainConfig:
    """Everything a training run depends on (saved as ``config.json``)."""

    action: str = "gains"  # "gains" (stable by construction) or "inputs" (unstructured)
    switching: str = "asc"
    # 2 s episodes: the steady states, where the division of roles pays, dominate the return
    scenarios: Sequence[str] = ("long_condition_1", "long_condition_2")
    decision_period: int = 50  # 5 ms at dt = 1e-4 s: 400 decisions per episode
    w_track: float = 1.0
    w_cost: float = 0.5
    w_switch: float = 0.05
    e_scale: float = 10.0  # output units, > 0
    env_overrides: dict = field(default_factory=dict)
    total_timesteps: int = 600_000
    seed: int = 0
    # "native": baselines.gains.vec_env.GainActionVecEnv (batched, scenario drawn per episode
    # and copy); "supersuit": SuperSuit's per-agent vector env over GainActionEnv. With the same
    # seed and n_envs = 1 both give the same training run, bit for bit.
    vec_env: str = "native"
    # 40 copies (each contributes n_agents samples) x 5 decisions: 2,000 samples per rollout,
    # the physics of the copies batched in one core step (docs/training.md has the seed study)
    n_envs: int = 40
    n_steps: int = 5
    batch_size: int = 1000
    n_epochs: int = 10
    learning_rate: float = 1e-3
    gamma: float = 0.9  # the gains act within a few decisions; a short horizon learns faster
    ent_coef: float = 0.0
    net_arch: Sequence[int] = (64, 64)
    log_std_init: float = -0.5  # initial exploration std exp(-0.5) = 0.61 on [-1, 1] actions
    checkpoint_every: int = 50_000  # timesteps
    torch_threads: int = 1  # small networks: one thread is fastest and leaves a core to the env
    # phase limit phi_limit_i = error_limit * L_i (anti-windup, as ASC.paper_limited); None: none
    error_limit: float | None = None
    # weight in [0, 1] of each agent's own cost and switches in its reward (env.agent_rewards);
    # with w_own_until it falls linearly to 0 over the run's first w_own_until timesteps (None:
    # constant). Each agent first learns what its own cost asks, then the team's reward refines
    # it; with w_own = 0 the reward is the shared one throughout and w_own_until is dropped.
    w_own: float = 1.0
    w_own_until: int | None = 75_000

    def env_kwargs(self) -> dict[str, Any]:
        return {
            "scenarios": tuple(self.scenarios),
            "decision_period": self.decision_period,
            "switching": self.switching,
            "action": self.action,
            "w_track": self.w_track,
            "w_cost": self.w_cost,
            "w_switch": self.w_switch,
            "e_scale": self.e_scale,
            "env_overrides": dict(self.env_overrides),
            "error_limit": self.error_limit,
            "w_own": self.w_own,
        }

    def own_decisions(self, n_agents: int, n_envs: int | None = None) -> int | None:
        """``w_own_until`` (timesteps: samples of all slots) as the decisions of one env copy
        over which ``w_own`` falls to 0, rounded up; None without a schedule. ``n_envs``
        (default ``self.n_envs``) is the number of copies that step their ``n_agents`` slots
        together, as in :func:`make_vec_env`; a ``GainActionVecEnv(sampling="fixed")`` has
        ``n_copies x len(scenarios)`` copies. None too with ``w_own = 0`` (no weight to
        schedule)."""
        if self.w_own_until is None or self.w_own == 0:
            return None
        return -(-self.w_own_until // ((n_envs or self.n_envs) * n_agents))

    def n_agents(self) -> int:
        """The number of agents of the training scenarios (with ``env_overrides``);
        ``ValueError`` if they differ."""
        return _scenario_agents(self, "TrainConfig")

    def to_json(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["scenarios"], d["net_arch"] = list(self.scenarios), list(self.net_arch)
        return d


class _Bad(Exception):
    """A field's value is not allowed; the argument says what is."""


def _is_int(v: Any) -> bool:
    """An integer, numpy's included (as every seed of the env takes), never a bool."""
    return isinstance(v, numbers.Integral) and not isinstance(v, (bool, np.bool_))


def _integer(lo: int, hi: int | None = None):
    allowed = f"an integer >= {lo}" if hi is None else f"an integer in [{lo}, {hi}]"

    def check(v: Any) -> int:
        if not _is_int(v) or v < lo or (hi is not None and v > hi):
            raise _Bad(allowed)
        return int(v)

    return check


def _number(lo: float | None = None, hi: float | None = None, lo_open: bool = False):
    if lo is None:
        allowed = "a finite number"
    elif hi is None:
        allowed = f"a finite number {'>' if lo_open else '>='} {lo}"
    else:
        allowed = f"a number in [{lo}, {hi}]"

    def check(v: Any) -> float:
        if not isinstance(v, numbers.Real) or isinstance(v, (bool, np.bool_)):
            raise _Bad(allowed)
        try:
            x = float(v)
        except OverflowError:  # an int beyond float64
            raise _Bad(allowed) from None
        if not math.isfinite(x):
            raise _Bad(allowed)
        if lo is not None and (x < lo or (lo_open and x == lo)):
            raise _Bad(allowed)
        if hi is not None and x > hi:
            raise _Bad(allowed)
        return x

    return check


def _optional(check: Any):
    """``check`` that also lets None through."""

    def optional(v: Any) -> Any:
        try:
            return None if v is None else check(v)
        except _Bad as bad:
            raise _Bad(f"null (None) or {bad}") from None

    return optional


def _choice(*options: str):
    def check(v: Any) -> str:
        if not isinstance(v, str) or v not in options:
            raise _Bad("one of " + ", ".join(repr(o) for o in options))
        return v

    return check


def _scenarios(v: Any) -> tuple[str, ...]:
    names = sorted(bcast_env.scenarios.SCENARIOS)
    allowed = f"a non-empty list of scenario names from {names}"
    if isinstance(v, str) or not isinstance(v, (list, tuple)) or not v or len(v) > 64:
        raise _Bad(allowed)
    bad = [s for s in v if not isinstance(s, str) or s not in bcast_env.scenarios.SCENARIOS]
    if bad:
        raise _Bad(f"{allowed} (unknown: {bad[:5]})")
    return tuple(v)


def _net_arch(v: Any) -> tuple[int, ...]:
    allowed = f"a list of at most {MAX_LAYERS} hidden-layer widths, integers in [1, {MAX_WIDTH}]"
    if (
        isinstance(v, str)
        or not isinstance(v, (list, tuple))
        or len(v) > MAX_LAYERS
        or not all(_is_int(w) and 1 <= w <= MAX_WIDTH for w in v)
    ):
        raise _Bad(allowed)
    return tuple(int(w) for w in v)


def _overrides(v: Any) -> dict:
    if not isinstance(v, dict) or not all(isinstance(k, str) for k in v):
        raise _Bad("an object of scenario keyword arguments (string keys)")
    return dict(v)


#: How every :class:`TrainConfig` field is checked (and normalised).
_CHECKS: dict[str, Any] = {
    "action": _choice("gains", "inputs"),
    "switching": _choice("asc", "assc"),
    "scenarios": _scenarios,
    "decision_period": _integer(1),
    "w_track": _number(0.0, MAX_WEIGHT),
    "w_cost": _number(0.0, MAX_WEIGHT),
    "w_switch": _number(0.0, MAX_WEIGHT),
    "e_scale": _number(0.0, lo_open=True),
    "env_overrides": _overrides,
    "total_timesteps": _integer(1, MAX_TIMESTEPS),
    "seed": _integer(0, 2**32 - 1),  # what numpy's global seeding (SB3 set_random_seed) takes
    "vec_env": _choice("native", "supersuit"),
    "n_envs": _integer(1, 4096),
    "n_steps": _integer(1),
    "batch_size": _integer(2),  # SB3 PPO normalises advantages over a minibatch: at least 2
    "n_epochs": _integer(1),
    "learning_rate": _number(0.0, lo_open=True),
    "gamma": _number(0.0, 1.0),
    "ent_coef": _number(0.0),
    "net_arch": _net_arch,
    "log_std_init": _number(),
    "checkpoint_every": _integer(1),
    "torch_threads": _integer(1, MAX_TORCH_THREADS),
    "error_limit": _optional(_number(0.0, lo_open=True)),
    "w_own": _number(0.0, 1.0),
    "w_own_until": _optional(_integer(1, MAX_TIMESTEPS)),
}
assert set(_CHECKS) == {f.name for f in dataclasses.fields(TrainConfig)}


def _scenario_agents(cfg: TrainConfig, where: str) -> int:
    """The (common) number of agents of ``cfg.scenarios`` with ``cfg.env_overrides``."""
    import inspect

    env_keys = set(inspect.signature(bcast_env.BroadcastTrackingEnv.__init__).parameters) - {
        "self",
        "render_mode",
    }
    counts = {}
    for name in cfg.scenarios:
        fn = bcast_env.scenarios.SCENARIOS[name]
        own = {
            k
            for k, v in inspect.signature(fn).parameters.items()
            if v.kind not in (v.VAR_KEYWORD, v.VAR_POSITIONAL)
        }
        bad = sorted(set(cfg.env_overrides) - env_keys - own)
        if bad:
            raise ValueError(
                f"{where}: env_overrides {bad} are not accepted by scenario "
                f"{name!r}; allowed: {sorted(env_keys | own)}"
            )
        try:
            n = bcast_env.scenarios.SCENARIOS[name](**cfg.env_overrides)["n_agents"]
        except (TypeError, ValueError, KeyError) as exc:
            raise ValueError(
                f"{where}: env_overrides {cfg.env_overrides!r} are not accepted by scenario {name!r}: {exc}"
            ) from None
        if not _is_int(n):  # int() had read 2.5 as 2 agents, True as 1 and "3" as 3; the env refuses them
            raise ValueError(
                f"{where}: n_agents of scenario {name!r} (env_overrides {cfg.env_overrides!r:.80}) must be "
                f"an integer (int or numpy integer; not bool, float or str), got {n!r:.40}"
            )
        counts[name] = int(n)
    if len(set(counts.values())) > 1:
        raise ValueError(f"{where}: scenarios must all have the same number of agents, got {counts}")
    m = next(iter(counts.values()))
    if not 1 <= m <= bcast_env.core.MAX_AGENTS:
        raise ValueError(f"{where}: n_agents must be in [1, {bcast_env.core.MAX_AGENTS:,}], got {m}")
    return m


def _check_decision_period(cfg: TrainConfig, where: str) -> None:
    """A decision is held at most one episode of the shortest training scenario."""
    try:
        steps = episode_steps(cfg.scenarios, cfg.env_overrides)
    except ValueError as exc:
        raise ValueError(f"{where}: env_overrides {cfg.env_overrides!r}: {exc}") from None
    try:
        check_decision_period(cfg.decision_period, steps)  # the gain envs' own check
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from None


def _checked_fields(data: dict[str, Any], where: str) -> dict[str, Any]:
    unknown = sorted(str(k) for k in data if k not in _CHECKS)
    if unknown:
        raise ValueError(f"{where}: unknown key(s) {unknown}; allowed: {sorted(_CHECKS)}")
    out = {}
    for key, value in data.items():
        try:
            out[key] = _CHECKS[key](value)
        except _Bad as bad:
            raise ValueError(f"{where}: {key} must be {bad}, got {value!r:.80}") from None
    return out


def config_from_json(data: Any, where: str = CONFIG_NAME) -> TrainConfig:
    """A :class:`TrainConfig` from the parsed ``config.json`` ``data``, checked strictly:
    an object with known keys only (:data:`POLICY_KEYS` required, the others default: to
    :data:`FILE_DEFAULTS` where a field's default changed, else to TrainConfig's), each value
    of its field's type and range. ``ValueError`` names ``where``, the key and the value
    otherwise."""
    if not isinstance(data, dict):
        raise ValueError(
            f"{where}: must be a JSON object of TrainConfig fields, got "  # noqa: TRY004
            f"{type(data).__name__}"
        )
    missing = [k for k in POLICY_KEYS if k not in data]
    if missing:
        raise ValueError(f"{where}: missing key(s) {missing} (required: {list(POLICY_KEYS)})")
    if data.get("w_own_until") is not None and "w_own" not in data:
        raise ValueError(
            f"{where}: w_own_until = {data['w_own_until']!r} without w_own (a file without w_own "
            "was trained on the shared reward): give w_own"
        )
    return _config(_own_schedule({**FILE_DEFAULTS, **_checked_fields(data, where)}), where)


def check_config(cfg: TrainConfig, where: str = "TrainConfig") -> TrainConfig:
    """``cfg`` with every field checked as in :func:`config_from_json` (normalised copy)."""
    fields = {f.name: getattr(cfg, f.name) for f in dataclasses.fields(TrainConfig)}
    return _config(_own_schedule(_checked_fields(fields, where)), where)


def _config(fields: dict[str, Any], where: str) -> TrainConfig:
    """The config of checked ``fields``, with the checks that need several fields."""
    cfg = TrainConfig(**fields)
    m = _scenario_agents(cfg, where)
    _check_phase_limit(cfg, m, where)
    _check_decision_period(cfg, where)
    _check_rollout(cfg, m, where)
    return cfg


def _check_rollout(cfg: TrainConfig, m: int, where: str) -> None:
    """A rollout (``n_envs x m x n_steps`` samples) of at most :data:`MAX_ROLLOUT` samples
    (SB3 allocates its buffers for it), and a PPO minibatch of at most one rollout: SB3 would
    otherwise warn and train on one minibatch of the whole rollout."""
    rollout = cfg.n_envs * m * cfg.n_steps
    if rollout > MAX_ROLLOUT:
        raise ValueError(
            f"{where}: a rollout of {rollout} samples (n_envs {cfg.n_envs} x {m} agents x n_steps "
            f"{cfg.n_steps}) is too large (at most MAX_ROLLOUT = {MAX_ROLLOUT:,})"
        )
    if cfg.batch_size > rollout:
        raise ValueError(
            f"{where}: batch_size = {cfg.batch_size} is larger than a rollout of {rollout} samples "
            f"(n_envs {cfg.n_envs} x {m} agents x n_steps {cfg.n_steps}); give batch_size <= {rollout}"
        )


def _own_schedule(fields: dict[str, Any]) -> dict[str, Any]:
    """Every field of a config, with ``w_own_until`` dropped (None) when ``w_own`` is 0: a
    weight falling from 0 to 0 is the shared reward throughout, so ``TrainConfig(w_own=0.0)``
    needs no second field and its ``config.json`` shows no schedule."""
    if fields["w_own"] == 0:
        return {**fields, "w_own_until": None}
    return fields


def _check_phase_limit(cfg: TrainConfig, m: int, where: str) -> None:
    """``error_limit`` needs agents with phases (``action="gains"``) and, for ASSC, limits
    beyond the ramp: checked by building the agents once."""
    if cfg.error_limit is None:
        return
    try:
        make_agents(GainStructure.paper(m), cfg.action, cfg.switching, 0.0, 3.0, cfg.error_limit)
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from None


def _no_duplicates(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    keys = [k for k, _ in pairs]
    dup = sorted({k for k in keys if keys.count(k) > 1})
    if dup:
        raise ValueError(f"duplicate key(s) {dup}")
    return dict(pairs)


def load_config(path: str) -> TrainConfig:
    """The checked :class:`TrainConfig` of run directory ``path`` (its ``config.json``)."""
    file = os.path.join(path, CONFIG_NAME)
    if not os.path.isfile(file):
        raise FileNotFoundError(f"no {CONFIG_NAME} in {path!r} (a bcast-train run directory)")
    with open(file, "rb") as fh:
        raw = fh.read(MAX_CONFIG_BYTES + 1)
    if len(raw) > MAX_CONFIG_BYTES:
        raise ValueError(f"{file}: larger than {MAX_CONFIG_BYTES} bytes; not a bcast-train config")
    try:
        data = json.loads(raw.decode("utf-8"), object_pairs_hook=_no_duplicates)
    except (UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise ValueError(f"{file}: not valid JSON ({exc})") from None
    return config_from_json(data, file)


_load_config = load_config  # the name evaluate.py has used


def _json_text(obj: Any) -> str:
    return json.dumps(obj, indent=1, allow_nan=False)


def make_vec_env(cfg: TrainConfig, n_envs: int | None = None):
    """The SB3 vector env of the gain-action env, every agent of every env copy one slot of a
    shared policy; returns ``(venv, n_agents)``.

    ``cfg.vec_env == "native"`` (default): :class:`~baselines.gains.vec_env.GainActionVecEnv`,
    ``n_envs`` copies, batched, each drawing its scenario per episode. ``"supersuit"``: SuperSuit's
    ``pettingzoo_env_to_vec_env_v1`` over :class:`GainActionEnv` (a scenario drawn per
    episode), ``n_envs`` copies. Both end episodes with ``TimeLimit.truncated`` and
    ``terminal_observation``, so SB3 bootstraps them instead of treating them as terminal."""
    n = n_envs or cfg.n_envs
    kwargs = {
        **cfg.env_kwargs(),
        "w_own_decisions": cfg.own_decisions(_scenario_agents(cfg, "TrainConfig"), n),
    }
    if cfg.vec_env == "native":
        from baselines.gains.vec_env import GainActionVecEnv

        venv = GainActionVecEnv(n_copies=n, **kwargs)
        venv.seed(cfg.seed)
        venv.reset()  # as the SuperSuit route's seeded reset (SB3 resets again at learn)
        return venv, venv.n_agents
    import supersuit as ss

    par = GainActionEnv(**kwargs)
    vec = ss.pettingzoo_env_to_vec_env_v1(par)
    venv = ss.concat_vec_envs_v1(vec, n, num_cpus=0, base_class="stable_baselines3")
    venv.venv.reset(seed=cfg.seed)  # SuperSuit 3.11's wrapper has no seed(): seed inside
    return venv, par.base.n_agents


def _policy_kwargs(cfg: TrainConfig) -> dict[str, Any]:
    """The network's keywords, shared by training (:func:`_ppo`) and loading."""
    return {"net_arch": list(cfg.net_arch), "log_std_init": cfg.log_std_init}


def _ppo(cfg: TrainConfig, venv, tensorboard: str | None = None):
    import torch
    from stable_baselines3 import PPO

    torch.set_num_threads(cfg.torch_threads)
    return PPO(
        "MlpPolicy",
        venv,
        n_steps=cfg.n_steps,
        batch_size=cfg.batch_size,
        n_epochs=cfg.n_epochs,
        learning_rate=cfg.learning_rate,
        gamma=cfg.gamma,
        ent_coef=cfg.ent_coef,
        policy_kwargs=_policy_kwargs(cfg),
        tensorboard_log=tensorboard,
        verbose=0,
        device="cpu",
    )


def train(
    cfg: TrainConfig,
    out: str,
    progress: bool = True,
    tensorboard: str | None = None,
    curve: bool = True,
) -> dict[str, Any]:
    """Train PPO on the gain-action env; write the run directory ``out``; return a summary
    (wall time, timesteps, throughput in physics steps per second; ``curve_time_s``).

    With ``curve`` (default), the learning curve of the checkpoints
    (:mod:`baselines.gains.curve`) is computed after ``summary.json`` is written and goes to
    ``eval_curve.csv``; ``summary.json`` is then rewritten with its time. If it fails (a
    checkpoint that cannot be read), the run keeps its model and summary and a
    ``UserWarning`` says why."""
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.utils import set_random_seed
    from stable_baselines3.common.vec_env import VecMonitor
    from tqdm.auto import tqdm

    cfg = check_config(cfg)
    warnings.filterwarnings("ignore", message="The `render_mode` attribute is not defined")
    set_random_seed(cfg.seed)
    venv, m = make_vec_env(cfg)  # builds the envs: a config they refuse leaves ``out`` as it was
    os.makedirs(out, exist_ok=True)
    clear_run(out)  # a run stopped early leaves no model.zip to pair with the new config
    write_atomic(os.path.join(out, CONFIG_NAME), _json_text(cfg.to_json()))
    venv = VecMonitor(venv, filename=os.path.join(out, "monitor.csv"))
    model = _ppo(cfg, venv, tensorboard)
    if tensorboard is None:
        # SB3's default logger makes an empty /tmp/SB3-<date> directory on every learn();
        # a logger without outputs writes nothing anywhere
        from stable_baselines3.common.logger import Logger

        model.set_logger(Logger(folder=None, output_formats=[]))

    class Bar(BaseCallback):
        def _on_training_start(self) -> None:
            # PPO trains whole rollouts (n_steps decisions of every slot): what it will train
            rollout = model.n_steps * model.n_envs
            self.total = -(-cfg.total_timesteps // rollout) * rollout
            self.bar = tqdm(total=self.total, desc="bcast-train", unit="step", disable=not progress)

        def _on_step(self) -> bool:  # update() keeps tqdm's rate limit (refresh() redraws every step)
            self.bar.update(min(self.num_timesteps, self.total) - self.bar.n)
            return True

        def _on_training_end(self) -> None:
            self.bar.close()

    class Checkpoints(BaseCallback):
        """``checkpoints/model_<steps>_steps.zip`` (SB3's names): the network trained on
        ``steps`` timesteps, saved when a rollout starts (after the previous update), from
        the untrained network on, at the first rollout start at or after each multiple of
        ``checkpoint_every``.
        (SB3's ``CheckpointCallback`` saves inside a rollout, before its update: its
        ``model_<N>_steps`` has been trained on one rollout less than ``N``.)"""

        def _init_callback(self) -> None:
            self.next_save = 0
            os.makedirs(os.path.join(out, CHECKPOINT_DIR), exist_ok=True)

        def _on_rollout_start(self) -> None:
            steps = self.model.num_timesteps
            if steps >= self.next_save:
                path = os.path.join(out, CHECKPOINT_DIR, f"model_{steps}_steps.zip")
                with replaced_atomically(path, suffix=".zip", keep_mode=False) as tmp:
                    self.model.save(tmp)
                self.next_save = (steps // cfg.checkpoint_every + 1) * cfg.checkpoint_every

        def _on_step(self) -> bool:
            return True

    start = time.perf_counter()
    bar = Bar()
    try:
        model.learn(total_timesteps=cfg.total_timesteps, callback=[bar, Checkpoints()])
    finally:  # also on Ctrl-C: the message after it gets a line of its own
        if hasattr(bar, "bar"):
            bar.bar.close()
    wall = time.perf_counter() - start
    with replaced_atomically(os.path.join(out, MODEL_NAME), suffix=".zip", keep_mode=False) as tmp:
        model.save(tmp)
    venv.close()
    physics_steps = model.num_timesteps / m * cfg.decision_period
    summary: dict[str, Any] = {
        "wall_time_s": wall,
        "timesteps": int(model.num_timesteps),
        "n_agents": m,
        "physics_steps_per_s": physics_steps / wall,
        "decisions_per_s": model.num_timesteps / wall,
    }
    write_atomic(os.path.join(out, "summary.json"), json.dumps(summary, indent=1))
    if curve:
        from baselines.gains.curve import checkpoint_returns, write_curve

        curve_start = time.perf_counter()
        try:
            write_curve(out, checkpoint_returns(out, final_steps=int(model.num_timesteps), progress=progress))
        except (OSError, ValueError) as exc:
            warnings.warn(f"{out}: no learning curve: {exc}", UserWarning, stacklevel=2)
        else:
            summary["curve_time_s"] = time.perf_counter() - curve_start
            write_atomic(os.path.join(out, "summary.json"), json.dumps(summary, indent=1))
    return summary


def checkpoint_paths(out: str) -> list[str]:
    """The checkpoints ``checkpoints/model_<steps>_steps.zip`` of the run directory ``out``
    (none if ``checkpoints`` is a symbolic link: never reach through one)."""
    import glob

    ckpt = os.path.join(out, CHECKPOINT_DIR)
    if os.path.islink(ckpt) or not os.path.isdir(ckpt):
        return []
    return glob.glob(os.path.join(glob.escape(ckpt), "model_*_steps.zip"))


_CHECKPOINT_STEPS = re.compile(r"model_(\d+)_steps\.zip\Z")


def checkpoint_steps(out: str) -> list[tuple[int, str]]:
    """``(timesteps, path)`` of the checkpoints of :func:`checkpoint_paths` whose names give
    their timesteps as a decimal integer (``model_<steps>_steps.zip``), in order of timesteps."""
    found = []
    for path in checkpoint_paths(out):
        match = _CHECKPOINT_STEPS.search(os.path.basename(path))
        if match:
            found.append((int(match.group(1)), path))
    return sorted(found)


def clear_run(out: str) -> None:
    """Remove a previous run's files from the run directory ``out`` (:data:`RUN_FILES` and
    :func:`checkpoint_paths`); other files, and directories, stay."""
    for path in [os.path.join(out, name) for name in RUN_FILES] + checkpoint_paths(out):
        if os.path.isfile(path) or os.path.islink(path):
            os.unlink(path)


_THREADS_LOCK = threading.RLock()


@contextlib.contextmanager
def torch_threads(n: int) -> Iterator[None]:
    """torch's intra-op threads set to ``n`` inside, restored after. The setting is global to
    the process, so one thread at a time holds it (a lock: two actors in two threads would
    otherwise restore each other's counts)."""
    import torch

    with _THREADS_LOCK:
        before = torch.get_num_threads()
        if before != n:
            torch.set_num_threads(n)
        try:
            yield
        finally:
            if before != n:
                torch.set_num_threads(before)


def policy_from_model(
    model: Any, cfg: TrainConfig, n_agents: int | None = None, u_min: Any = 0.0, u_max: Any = 3.0
) -> NetworkPolicy:
    """A :class:`NetworkPolicy` acting with ``model`` (deterministic actions). The network
    runs on one torch thread: its outputs' last bits depend on the thread count, and the
    switching agents amplify them (a run's IAE differed in the third digit between one and two
    threads), so the same policy acts the same on every machine and in every process. Trained
    on scenarios of one step ``dt``, its decisions keep their length in seconds on an env of
    another step (``NetworkPolicy``'s ``decision_dt``)."""
    m = n_agents or GainActionEnv(**cfg.env_kwargs()).base.n_agents
    inner = make_agents(GainStructure.paper(m), cfg.action, cfg.switching, u_min, u_max, cfg.error_limit)

    def actor(obs: np.ndarray) -> np.ndarray:
        with torch_threads(1):
            return model.predict(obs, deterministic=True)[0]

    # trained at one dt: its decisions keep their length in s at another
    dts = {bcast_env.scenarios.SCENARIOS[s](**cfg.env_overrides)["dt"] for s in cfg.scenarios}
    decision_dt = dts.pop() if len(dts) == 1 else None
    return NetworkPolicy(
        actor, inner, CostModel.paper_tendencies(m), cfg.decision_period, cfg.e_scale, decision_dt=decision_dt
    )


def _build_network(cfg: TrainConfig):
    """The untrained actor-critic of ``cfg``: the class, spaces and keywords :func:`_ppo` gives
    SB3 (``MlpPolicy`` on the gain env's observation and action spaces), without an env."""
    import gymnasium
    import torch
    from stable_baselines3 import PPO

    adim = ScheduledGains.action_dim if cfg.action == "gains" else HeldInputs.action_dim
    obs_space = gymnasium.spaces.Box(-np.inf, np.inf, (OBS_DIM,), np.float32)
    act_space = gymnasium.spaces.Box(-1.0, 1.0, (adim,), np.float32)
    with torch.random.fork_rng(devices=[]):  # the initial weights are overwritten: leave the
        net = PPO.policy_aliases["MlpPolicy"](  # caller's torch random state alone
            obs_space, act_space, lambda _: 0.0, use_sde=False, **_policy_kwargs(cfg)
        )
    net.set_training_mode(False)
    return net


def _refusal(exc: BaseException) -> str:
    """What a ``torch.load`` error says was refused (its ``WeightsUnpickler error:`` text, on
    its line or the next), without torch's advice to load with ``weights_only=False``."""
    text = str(exc)
    m = re.search(r"WeightsUnpickler error:\s*(.+?)(?:\.\s|\.$|\n|$)", text, re.S)
    if m:
        return m.group(1).strip()[:300]
    first = (text.strip().splitlines() or [type(exc).__name__])[0]
    return "it holds more than tensors" if "weights_only" in text else first[:300]


#: What reading a zip member raises for a file that is not a plain SB3 zip: an encrypted
#: member (``RuntimeError``), a compression method zipfile lacks (``NotImplementedError``), a
#: corrupt deflate or LZMA stream (``zlib.error``, ``lzma.LZMAError``), a bad CRC or header.
_UNREADABLE = (
    zipfile.BadZipFile,
    OSError,
    EOFError,
    ValueError,
    RuntimeError,
    NotImplementedError,
    zlib.error,
    lzma.LZMAError,
)


def _directory_bytes(file: str) -> int | None:
    """The central directory size (bytes) that the end record of the zip ``file`` declares
    (its last ``PK\\x05\\x06`` within the 64 kB a zip comment may take, as ``zipfile`` finds
    it), or None without one (not a zip: ``zipfile`` says so). A zip64 archive declares
    0xFFFFFFFF there."""
    with open(file, "rb") as fh:
        fh.seek(0, os.SEEK_END)
        size = fh.tell()
        fh.seek(max(0, size - (22 + 2**16)))
        tail = fh.read()
    at = tail.rfind(b"PK\x05\x06")
    if at < 0 or len(tail) - at < 22:
        return None
    return int.from_bytes(tail[at + 12 : at + 16], "little")


def _read_weights(file: str) -> dict[str, Any]:
    """The state dict in ``file``'s ``policy.pth``, read with ``weights_only=True``."""
    import torch

    try:
        listed = _directory_bytes(file)
    except OSError as exc:
        raise ValueError(f"{file}: not a readable zip archive ({exc})") from None
    if listed is not None and listed > MAX_DIRECTORY_BYTES:
        raise ValueError(
            f"{file}: its list of members (central directory) is {listed} bytes, more than "
            f"{MAX_DIRECTORY_BYTES} (an SB3 model zip lists 6 members in about 500): not a model zip"
        )
    try:
        zf = zipfile.ZipFile(file)
    except _UNREADABLE as exc:
        raise ValueError(f"{file}: not a readable zip archive ({exc})") from None
    with zf:
        try:
            info = zf.getinfo(WEIGHTS_NAME)
        except KeyError:
            raise ValueError(
                f"{file}: no {WEIGHTS_NAME} in the archive (an SB3 model.zip has "
                f"one); members: {zf.namelist()[:20]}"
            ) from None
        if info.file_size > MAX_WEIGHTS_BYTES:
            raise ValueError(
                f"{file}: {WEIGHTS_NAME} is {info.file_size} bytes, more than {MAX_WEIGHTS_BYTES}"
            )
        try:
            with zf.open(info) as fh:
                raw = fh.read(MAX_WEIGHTS_BYTES + 1)
        except _UNREADABLE as exc:  # encrypted, an unknown compression, a corrupt stream
            raise ValueError(f"{file}: {WEIGHTS_NAME} cannot be read ({exc})") from None
    if len(raw) > MAX_WEIGHTS_BYTES:
        raise ValueError(f"{file}: {WEIGHTS_NAME} is more than {MAX_WEIGHTS_BYTES} bytes")
    try:
        with warnings.catch_warnings():  # torch's note on a file's pickle protocol: refused anyway
            warnings.filterwarnings("ignore", message="Detected pickle protocol")
            state = torch.load(io.BytesIO(raw), weights_only=True, map_location="cpu")
    except Exception as exc:  # noqa: BLE001 - weights_only refusals and corrupt files alike
        raise ValueError(
            f"{file}: refused to load {WEIGHTS_NAME}: it is not a plain tensor "
            f"state dict (torch.load weights_only=True: {_refusal(exc)})"
        ) from None
    if not isinstance(state, dict):
        raise ValueError(
            f"{file}: {WEIGHTS_NAME} holds a {type(state).__name__}, not a state "  # noqa: TRY004
            f"dict of tensors"
        )
    return state


def _check_weights(file: str, state: dict[str, Any], expected: dict[str, Any]) -> None:
    import torch

    not_tensor = [k for k, v in state.items() if not isinstance(v, torch.Tensor)]
    if not_tensor:
        raise ValueError(
            f"{file}: {WEIGHTS_NAME} entries {sorted(map(str, not_tensor))[:10]} are not tensors"
        )
    missing = sorted(set(expected) - set(state))
    unexpected = sorted(str(k) for k in set(state) - set(expected))
    if missing or unexpected:
        raise ValueError(
            f"{file}: {WEIGHTS_NAME} does not fit the network of {CONFIG_NAME} "
            f"(net_arch, action): missing keys {missing[:10]}, unexpected keys "
            f"{unexpected[:10]}"
        )

    def kind(t: Any) -> str:  # a dense CPU tensor is the only kind the network takes
        extra = [str(t.layout)] if t.layout != torch.strided else []
        extra += ["quantized"] if t.is_quantized else []
        extra += [f"on {t.device.type}"] if t.device.type != "cpu" else []
        return f"{tuple(t.shape)} {t.dtype}" + "".join(f" {x}" for x in extra)

    wrong = [
        f"{k}: {kind(state[k])} (expected {tuple(v.shape)} {v.dtype})"
        for k, v in expected.items()
        if state[k].shape != v.shape
        or state[k].dtype != v.dtype
        or state[k].layout != torch.strided
        or state[k].is_quantized
        or state[k].device.type != "cpu"  # a meta tensor has no values (torch raised at isfinite)
    ]
    if wrong:
        raise ValueError(
            f"{file}: {WEIGHTS_NAME} does not fit the network of {CONFIG_NAME} "
            f"(net_arch, action): " + "; ".join(wrong[:10])
        )
    bad = [k for k, v in state.items() if not bool(torch.isfinite(v).all())]
    if bad:
        raise ValueError(f"{file}: {WEIGHTS_NAME} has non-finite weights in {bad[:10]}")


def load_network(path: str, cfg: TrainConfig | None = None):
    """The trained SB3 actor-critic (``ActorCriticPolicy``, eval mode) of run directory
    ``path``: rebuilt from ``cfg`` (default: the run's checked ``config.json``), weights from
    ``model.zip``'s ``policy.pth`` (``weights_only=True``); nothing is unpickled. Its
    ``predict(obs, deterministic=True)`` is what ``PPO.load(...).predict`` returned."""

    file = os.path.join(path, MODEL_NAME)
    if not os.path.isfile(file):
        raise FileNotFoundError(f"no {MODEL_NAME} in {path!r} (a bcast-train run directory)")
    return network_from_file(file, load_config(path) if cfg is None else cfg)


def network_from_file(file: str, cfg: TrainConfig):
    """The actor-critic of ``cfg`` with the weights of the SB3 zip ``file`` (a run's
    ``model.zip`` or one of its checkpoints), read and checked as :func:`load_network` does
    (nothing unpickled)."""
    import torch

    state = _read_weights(file)
    net = _build_network(cfg)
    _check_weights(file, state, net.state_dict())
    with torch.no_grad():
        net.load_state_dict(state, strict=True)
    _check_acts(file, net)
    return net


#: Observations (scaled e, phi, fixed cost, per-unit cost) a loaded network must act on: at
#: rest, the paper's start (e = 28 scaled by 10) and a fall in demand, with the paper's costs.
_PROBE_OBS = np.array(
    [[0.0, 0.0, 1.0, 1.0], [2.8, 0.0, 1.0, 1.0], [-1.8, 0.5, 2.0, 1.9], [0.1, -0.3, 1.5, 1.45]],
    dtype=np.float32,
)


def _check_acts(file: str, net: Any) -> None:
    """Raise ``ValueError`` naming ``file`` if the network cannot give finite actions for
    :data:`_PROBE_OBS` (weights that are finite but extreme: a ``log_std`` whose exponential is
    0 in float32, outputs that overflow), instead of failing at the first decision of a run."""
    with torch_threads(1):
        try:
            action = np.asarray(net.predict(_PROBE_OBS, deterministic=True)[0], dtype=np.float64)
            dist = net.get_distribution(net.obs_to_tensor(_PROBE_OBS)[0])
            std = dist.distribution.stddev.detach().numpy()
        except (ValueError, RuntimeError) as exc:
            raise ValueError(f"{file}: the network of {WEIGHTS_NAME} cannot act: {exc}"[:600]) from None
    if not (np.isfinite(action).all() and np.isfinite(std).all() and (std > 0).all()):
        raise ValueError(
            f"{file}: the network of {WEIGHTS_NAME} cannot act: its actions or their spread are "
            "not finite and positive on ordinary observations (extreme weights)"
        )


def load_policy(path: str, n_agents: int | None = None, u_min: Any = 0.0, u_max: Any = 3.0) -> NetworkPolicy:
    """The policy saved in run directory ``path`` (``config.json`` + ``model.zip``), as a
    :mod:`bcast_env` policy for :func:`bcast_env.rollout` and ``bcast-bench``.

    Safe on untrusted runs: see :func:`load_network` (no unpickling; ``ValueError`` naming
    the file and what is wrong for a bad config or weights that do not fit it)."""
    if os.path.isfile(path):
        hint = f"; pass its folder {os.path.dirname(path) or '.'!r}"
        raise ValueError(
            f"path must be a bcast-train run directory (holding {CONFIG_NAME} and {MODEL_NAME}), "
            f"got the file {path!r}{hint if os.path.basename(path) in (CONFIG_NAME, MODEL_NAME) else ''}"
        )
    if not os.path.isfile(os.path.join(path, MODEL_NAME)):
        raise FileNotFoundError(f"no {MODEL_NAME} in {path!r} (a bcast-train run directory)")
    cfg = load_config(path)
    net = load_network(path, cfg)
    m = n_agents or _scenario_agents(cfg, os.path.join(path, CONFIG_NAME))
    return policy_from_model(net, cfg, m, u_min, u_max)


def random_policy(
    seed: int = 0, n_agents: int | None = None, u_min: Any = 0.0, u_max: Any = 3.0, **env_config: Any
) -> NetworkPolicy:
    """An untrained PPO network with random weights (seeded) acting through the same
    structure; ``env_config`` are :class:`TrainConfig` fields (``action``, ``switching``,
    ``decision_period``, ``scenarios``, ...)."""
    from stable_baselines3.common.utils import set_random_seed

    known = {f.name for f in dataclasses.fields(TrainConfig)}
    bad = sorted(set(env_config) - known)
    if bad:
        raise ValueError(f"unknown config keys {bad}; allowed: {sorted(known)}")
    cfg = TrainConfig(seed=seed, **env_config)
    set_random_seed(seed)
    venv, m = make_vec_env(cfg)
    with torch_threads(cfg.torch_threads):  # _ppo sets the global count; keep the caller's
        model = _ppo(cfg, venv)
    venv.close()
    return policy_from_model(model, cfg, n_agents or m, u_min, u_max)
