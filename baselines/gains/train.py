"""``bcast-train``: train the gain learner (or the unstructured baseline) with SB3 PPO.

Examples::

    bcast-train --out runs/gains                       # the default run (gains, ASC)
    bcast-train --action inputs --out runs/inputs      # unstructured: agents output u directly
    bcast-train --timesteps 20000 --seed 3 --tensorboard runs/tb --out /tmp/quick

The run directory gets ``config.json``, ``model.zip``, ``monitor.csv``, ``summary.json``,
``checkpoints/``, ``eval_curve.csv`` (the checkpoints' deterministic returns,
:mod:`baselines.gains.curve`) and ``learning_curve.png``. ``bcast-train --evaluate DIR`` (repeatable)
evaluates saved runs on the held-out scenarios (or those of ``--eval-scenario``) against the
paper's controllers and writes ``evaluation.json`` / ``evaluation.md`` / ``learning_curve.png``
to ``--out`` (default ``runs/eval``; a folder that holds a run is refused).

Every argument is checked before anything runs or is written: a bad one ends in a usage
error (exit code 2) naming the flag, the value and what is allowed. A new run in a directory
that holds an earlier one first removes the earlier run's files; Ctrl-C ends with one line
on stderr and exit code 130, leaving no ``model.zip``; a write that fails (a full disk)
ends likewise in one line, ``could not write the results``, and exit code 1. Runs given to
``--evaluate`` are loaded (config checked, weights checked against it, nothing unpickled)
before the evaluation starts.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
from collections.abc import Sequence
from typing import NamedTuple

import bcast_env
from baselines.cli import finite_arg, flags_given, integer_arg, probe_writable, write_failed
from baselines.gains.env import check_decision_period
from baselines.gains.models import (
    CHECKPOINT_DIR,
    CONFIG_NAME,
    MAX_ROLLOUT,
    MAX_TIMESTEPS,
    MAX_WEIGHT,
    MODEL_NAME,
    RUN_FILES,
    TrainConfig,
    check_config,
    checkpoint_paths,
    episode_steps,
    train,
)

__all__ = ["main"]

SEED_MAX = 2**32 - 1  # numpy's global seeding, which SB3's set_random_seed uses
#: Destinations of the flags that only shape a training run (``--seed`` and ``--out`` also
#: serve ``--evaluate``).
_TRAINING_FLAGS = frozenset(
    {
        "action",
        "switching",
        "timesteps",
        "decision_period",
        "w_track",
        "w_cost",
        "w_switch",
        "scenario",
        "tensorboard",
        "vec_env",
        "n_envs",
        "n_steps",
        "batch_size",
        "error_limit",
        "w_own",
        "w_own_until",
    }
)


_weight = finite_arg(strict=False, hi=MAX_WEIGHT)
_positive = finite_arg(strict=True)


class _OwnUntil(NamedTuple):
    """``--w-own-until`` as given: ``value`` None for ``none`` (a constant ``--w-own``)."""

    value: int | None


_own_until_int = integer_arg(1, MAX_TIMESTEPS)


def _own_until(text: str) -> _OwnUntil:
    if text.strip().lower() == "none":
        return _OwnUntil(None)
    try:
        return _OwnUntil(_own_until_int(text))
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(
            f"must be an integer in [1, {MAX_TIMESTEPS}] or 'none', got {text!r}"
        ) from None


def _scenario(text: str) -> str:
    if text not in bcast_env.scenarios.SCENARIOS:
        raise argparse.ArgumentTypeError(
            f"unknown scenario {text!r}; allowed: {', '.join(bcast_env.scenarios.SCENARIOS)}"
        )
    return text


def _check_out(p: argparse.ArgumentParser, out: str, training: bool) -> None:
    """``--out`` must be a writable directory or creatable as one; for a training run, its
    run files must be files (or absent) and ``checkpoints`` a directory (or absent)."""
    if not out:
        p.error("--out must name a directory, got ''")
    if os.path.islink(out) and not os.path.exists(out):
        p.error(f"--out {out!r} is a broken symbolic link; give a directory (existing or new)")
    if os.path.exists(out) and not os.path.isdir(out):
        p.error(f"--out {out!r} is an existing file; give a directory (existing or new)")
    probe = os.path.abspath(out)
    while not os.path.exists(probe):
        probe = os.path.dirname(probe)
    if not os.path.isdir(probe):
        p.error(f"--out {out!r} cannot be created: {probe!r} is a file, not a directory")
    if not os.access(probe, os.W_OK | os.X_OK):
        p.error(
            f"--out {out!r} is not writable ({probe!r} does not allow writing); give a writable directory"
        )
    if not training:
        from baselines.gains.evaluate import EVALUATION_FILES

        for name in EVALUATION_FILES:
            path = os.path.join(out, name)
            if os.path.lexists(path) and not os.path.isfile(path):
                p.error(f"--out {out!r}: {path!r} exists and is not a file (--evaluate writes {name} there)")
    if training:
        for name in RUN_FILES:
            path = os.path.join(out, name)
            if os.path.lexists(path) and not os.path.isfile(path):
                p.error(f"--out {out!r}: {path!r} exists and is not a file (a run writes {name} there)")
        ckpt = os.path.join(out, CHECKPOINT_DIR)
        if os.path.islink(ckpt):
            p.error(f"--out {out!r}: {ckpt!r} is a symbolic link; a run's checkpoints need a directory")
        bad = [c for c in checkpoint_paths(out) if not os.path.isfile(c)]
        if bad:
            p.error(f"--out {out!r}: {bad[0]!r} is not a file (a run replaces its checkpoints)")
        if os.path.lexists(ckpt) and not os.path.isdir(ckpt):
            p.error(f"--out {out!r}: {ckpt!r} exists and is not a directory (a run's checkpoints go there)")


def _probe_out(p: argparse.ArgumentParser, out: str, flag: str = "--out") -> None:
    """Create the directory ``out`` (given by ``flag``) and write and remove a file in it,
    after every other check: what ``os.access`` cannot tell (read-only mounts, ``/proc``,
    running as root) is a usage error too, before any work."""
    first_new = None  # the outermost directory this probe creates, removed again on failure
    probe = os.path.abspath(out)
    while not os.path.lexists(probe):
        first_new, probe = probe, os.path.dirname(probe)
    try:
        os.makedirs(out, exist_ok=True)
        probe_writable(out, ".bcast-train-probe-")
    except OSError as exc:
        if first_new is not None:
            shutil.rmtree(first_new, ignore_errors=True)
        p.error(f"{flag} {out!r} cannot be written: {exc.strerror or exc}")


def _check_not_a_run(p: argparse.ArgumentParser, out: str) -> None:
    """``--evaluate``'s ``--out`` must not hold a run (evaluated or not, through any symbolic
    link): the evaluation would replace the run's ``learning_curve.png``."""
    held = [n for n in (CONFIG_NAME, MODEL_NAME) if os.path.isfile(os.path.join(out, n))]
    if held:
        p.error(
            f"--out {out!r} holds a bcast-train run ({' and '.join(held)}): --evaluate would "
            "replace its learning_curve.png; give another directory (default runs/eval)"
        )


def _check_runs(p: argparse.ArgumentParser, runs: Sequence[str]) -> None:
    """Every ``--evaluate`` directory is a run whose policy loads."""
    from baselines.gains.curve import read_curve
    from baselines.gains.evaluate import read_monitor
    from baselines.gains.models import load_config, load_policy

    for run in runs:
        if not os.path.isdir(run):
            p.error(f"--evaluate {run!r} is not a directory; give a bcast-train run directory")
        missing = [n for n in (CONFIG_NAME, MODEL_NAME) if not os.path.isfile(os.path.join(run, n))]
        if missing:
            p.error(f"--evaluate {run!r} is not a bcast-train run (no {' or '.join(missing)})")
        if not os.path.isfile(os.path.join(run, "monitor.csv")):
            p.error(f"--evaluate {run!r} has no monitor.csv (needed for the learning curve)")
        try:
            load_policy(run)
            cfg = load_config(run)
            read_monitor(run)
            read_curve(run, scenarios=cfg.scenarios)
        except (OSError, ValueError) as exc:
            p.error(f"--evaluate {run!r} cannot be loaded: {exc}")


def _inside(path: object, directory: str) -> bool:
    """Whether the file ``path`` (an ``OSError``'s ``filename``, maybe ``None``) lies in
    ``directory``."""
    if not isinstance(path, (str, bytes, os.PathLike)):
        return False
    path, directory = os.path.abspath(os.fsdecode(path)), os.path.abspath(directory)
    return os.path.commonpath([path, directory]) == directory


def _check_extra(p: argparse.ArgumentParser, supersuit: bool) -> None:
    """torch and stable-baselines3 (and SuperSuit for ``--vec-env supersuit``), the ``rl``
    extra, are installed: without them a run had created ``--out`` and ended in a
    ``ModuleNotFoundError`` traceback."""
    import importlib.util

    needed = ["torch", "stable_baselines3"] + (["supersuit"] if supersuit else [])
    missing = [name for name in needed if importlib.util.find_spec(name) is None]
    if missing:
        names = "torch, stable-baselines3 and supersuit" if supersuit else "torch and stable-baselines3"
        p.error(
            f"this command needs {names} (the rl extra: pip install -e '.[rl]'); "
            f"not installed: {', '.join(missing)}"
        )


def _run_state(out: str) -> str:
    """What a run directory holds after training stopped early (Ctrl-C, a failed write)."""
    if os.path.isfile(os.path.join(out, MODEL_NAME)):
        return f"{out}/{MODEL_NAME} is the run's, or an earlier run's if it was stopped early"
    return f"{out} holds an incomplete run (no {MODEL_NAME})"


def main(argv: Sequence[str] | None = None) -> int:
    d = TrainConfig()
    p = argparse.ArgumentParser(prog="bcast-train", description=__doc__.split("\n")[0].replace("``", ""))
    p.add_argument(
        "--out",
        default=None,
        help="run directory (default runs/gains); with --evaluate, where the tables go (default runs/eval)",
    )
    p.add_argument(
        "--action",
        choices=["gains", "inputs"],
        default=d.action,
        help="what the agents learn: their gains (the paper's switching law) or their inputs "
        f"directly (default {d.action})",
    )
    p.add_argument(
        "--switching",
        choices=["asc", "assc"],
        default=d.switching,
        help=f"with --action gains: the switching law the gains drive (default {d.switching})",
    )
    p.add_argument(
        "--timesteps",
        type=integer_arg(1, MAX_TIMESTEPS),
        default=d.total_timesteps,
        help=f"agent-decision samples, in [1, {MAX_TIMESTEPS:,}] (default {d.total_timesteps}); "
        "rounded up to whole rollouts of n_envs x agents x n_steps samples (2,000 by default)",
    )
    p.add_argument(
        "--seed",
        type=integer_arg(0, SEED_MAX),
        default=d.seed,
        help=f"integer in [0, {SEED_MAX}] (default {d.seed})",
    )
    p.add_argument(
        "--decision-period",
        type=integer_arg(1),
        default=d.decision_period,
        help=f"physics steps a decision is held, >= 1 and at most an episode (default {d.decision_period})",
    )
    p.add_argument("--w-track", type=_weight, default=d.w_track, help=f"in [0, {MAX_WEIGHT:g}]")
    p.add_argument("--w-cost", type=_weight, default=d.w_cost, help=f"in [0, {MAX_WEIGHT:g}]")
    p.add_argument("--w-switch", type=_weight, default=d.w_switch, help=f"in [0, {MAX_WEIGHT:g}]")
    p.add_argument(
        "--w-own",
        type=finite_arg(strict=False, hi=1.0),
        default=d.w_own,
        help=f"weight in [0, 1] of each agent's own cost and switches in its reward (default {d.w_own:g}; "
        "0: the shared team reward throughout; docs/training.md)",
    )
    p.add_argument(
        "--w-own-until",
        type=_own_until,
        default=None,
        help=f"--w-own falls linearly to 0 over the first W_OWN_UNTIL timesteps, an integer in "
        f"[1, {MAX_TIMESTEPS:,}] or 'none' for a constant weight (default {d.w_own_until} with "
        "--w-own > 0)",
    )
    p.add_argument(
        "--scenario",
        action="append",
        type=_scenario,
        help="training scenario (repeatable; a name of bcast_env.scenarios.SCENARIOS)",
    )
    p.add_argument("--tensorboard", default=None, help="TensorBoard log dir (needs tensorboard)")
    p.add_argument(
        "--evaluate",
        action="append",
        metavar="RUN_DIR",
        help="evaluate saved runs instead of training (repeatable)",
    )
    p.add_argument(
        "--eval-scenario",
        action="append",
        type=_scenario,
        metavar="SCENARIO",
        help="with --evaluate: evaluate on these scenarios (repeatable; default the held-out set)",
    )
    p.add_argument(
        "--vec-env",
        choices=["native", "supersuit"],
        default=d.vec_env,
        help="native: the batched SB3 VecEnv (default); supersuit: SuperSuit's "
        "per-agent vector env; the same run for --n-envs 1",
    )
    p.add_argument(
        "--n-envs",
        type=integer_arg(1, 4096),
        default=d.n_envs,
        help=f"env copies, integer in [1, 4096] (default {d.n_envs}), stepped as one batch; "
        "with --n-steps, sets the samples per PPO rollout. What the copies and the own-cost "
        "reward do to learning: docs/training.md's seed study",
    )
    p.add_argument(
        "--n-steps",
        type=integer_arg(1, 100_000),
        default=d.n_steps,
        help=f"decisions per slot and rollout, integer in [1, 100000] (default {d.n_steps})",
    )
    p.add_argument(
        "--batch-size",
        type=integer_arg(2, 10_000_000),
        default=d.batch_size,
        help=f"PPO minibatch, samples, integer in [2, 10000000] and at most a rollout of n_envs x "
        f"agents x n_steps samples (default {d.batch_size}: two per rollout of the default copies and steps)",
    )
    p.add_argument(
        "--error-limit",
        type=_positive,
        default=None,
        help="phase limit phi_limit_i = ERROR_LIMIT * L_i of the agents (anti-windup, as "
        "ASC.paper_limited; output units x s, finite, > 0; default: none, as in the paper)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = p.parse_args(argv)
    _check_extra(p, supersuit=args.vec_env == "supersuit" and not args.evaluate)
    if args.out is None:
        args.out = "runs/eval" if args.evaluate else "runs/gains"

    _check_out(p, args.out, training=not args.evaluate)
    if args.evaluate:
        # an evaluated run uses its own config.json: a training flag would be ignored silently
        training = flags_given(p, argv, _TRAINING_FLAGS)
        if training:
            p.error(
                f"{', '.join(training)} only appl{'ies' if len(training) == 1 else 'y'} to training, "
                "not with --evaluate (a run keeps its config)"
            )
        _check_runs(p, args.evaluate)
        _check_not_a_run(p, args.out)
        _probe_out(p, args.out)
        from baselines.files import ResultsNotWritten
        from baselines.gains.evaluate import EVAL_SCENARIOS, evaluate_runs

        try:
            tables = evaluate_runs(
                args.evaluate,
                args.out,
                seed=args.seed,
                scenarios=tuple(args.eval_scenario or EVAL_SCENARIOS),
                progress=not args.no_progress,
            )
        except ResultsNotWritten as exc:  # a full disk, a permission lost during the evaluation
            return write_failed("bcast-train", args.out, exc)
        print(tables)
        return 0
    if args.eval_scenario:
        p.error("--eval-scenario only applies with --evaluate")
    if args.w_own_until is not None and args.w_own_until.value is not None and args.w_own == 0:
        p.error("--w-own-until schedules --w-own: give --w-own > 0 with it")
    own_until = d.w_own_until if args.w_own_until is None else args.w_own_until.value
    if args.error_limit is not None and args.action != "gains":
        p.error("--error-limit applies to --action gains (the inputs baseline's agents have no phase)")
    scenarios = tuple(args.scenario) if args.scenario else tuple(d.scenarios)
    agents = {s: bcast_env.scenarios.SCENARIOS[s]()["n_agents"] for s in scenarios}
    if len(set(agents.values())) > 1:
        p.error(f"--scenario: the training scenarios must have the same number of agents, got {agents}")
    m = next(iter(agents.values()))
    copies = args.n_envs
    if copies * m * args.n_steps > MAX_ROLLOUT:
        p.error(
            f"--n-envs {args.n_envs} x --n-steps {args.n_steps}: a rollout of "
            f"{copies * m * args.n_steps} samples is too large (at most {MAX_ROLLOUT:,})"
        )
    lengths = episode_steps(scenarios)
    if args.vec_env == "native" and len(set(lengths.values())) > 1:
        p.error(
            "--scenario: the native VecEnv (--vec-env native) steps the training scenarios in "
            f"lockstep and needs episodes of one length, got physics steps {lengths}; give "
            "scenarios of one length, or --vec-env supersuit"
        )
    try:
        check_decision_period(args.decision_period, lengths)  # the gain envs' own check
    except ValueError as exc:
        p.error(str(exc).replace("decision_period", "--decision-period", 1))
    if args.tensorboard:
        import importlib.util

        if importlib.util.find_spec("tensorboard") is None:
            p.error("--tensorboard needs the tensorboard package: pip install tensorboard")
        if os.path.exists(args.tensorboard) and not os.path.isdir(args.tensorboard):
            p.error(f"--tensorboard {args.tensorboard!r} is an existing file; give a directory")
    try:
        cfg = check_config(
            TrainConfig(
                action=args.action,
                switching=args.switching,
                total_timesteps=args.timesteps,
                seed=args.seed,
                decision_period=args.decision_period,
                w_track=args.w_track,
                w_cost=args.w_cost,
                w_switch=args.w_switch,
                scenarios=scenarios,
                vec_env=args.vec_env,
                n_envs=args.n_envs,
                n_steps=args.n_steps,
                batch_size=args.batch_size,
                error_limit=args.error_limit,
                w_own=args.w_own,
                w_own_until=own_until,
            ),
            where="bcast-train",
        )
    except ValueError as exc:
        # the flags are checked above; left: --error-limit inside ASSC's ramp, a rollout below --batch-size
        msg = str(exc).removeprefix("bcast-train: ")
        p.error(
            msg.replace("error_limit = ", "--error-limit ", 1).replace("batch_size = ", "--batch-size ", 1)
        )
    _probe_out(p, args.out)
    if args.tensorboard:
        _probe_out(p, args.tensorboard, "--tensorboard")
    try:
        summary = train(cfg, args.out, progress=not args.no_progress, tensorboard=args.tensorboard)
        from baselines.gains.evaluate import plot_learning_curves
        from bcast_env.plotting import save_figure

        save_figure(plot_learning_curves([args.out]), os.path.join(args.out, "learning_curve.png"))
    except KeyboardInterrupt:
        print(f"bcast-train: interrupted; {_run_state(args.out)}", file=sys.stderr)
        return 130
    except OSError as exc:  # a full disk, a permission lost during training
        if args.tensorboard and _inside(exc.filename, args.tensorboard):
            return write_failed(
                "bcast-train", args.tensorboard, exc, _run_state(args.out), "the TensorBoard log"
            )
        return write_failed("bcast-train", args.out, exc, _run_state(args.out))
    print(json.dumps(summary, indent=1))
    print(f"wrote {args.out}/model.zip, config.json, learning_curve.png")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
