"""``bcast-train``: train the gain learner (or the unstructured baseline) with SB3 PPO.

Examples::

    bcast-train --out runs/gains                       # the default run (gains, ASC)
    bcast-train --action inputs --out runs/inputs      # unstructured: agents output u directly
    bcast-train --timesteps 20000 --seed 3 --tensorboard runs/tb --out /tmp/quick

The run directory gets ``config.json``, ``model.zip``, ``monitor.csv``, ``summary.json``,
``checkpoints/`` and ``learning_curve.png``. ``bcast-train --evaluate DIR`` (repeatable)
evaluates saved runs on the held-out scenarios against the paper's controllers and writes
``evaluation.json`` / ``evaluation.md`` / ``learning_curve.png`` to ``--out``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from typing import Sequence

from baselines.gains.models import TrainConfig, train

__all__ = ["main"]


def main(argv: Sequence[str] | None = None) -> int:
    d = TrainConfig()
    p = argparse.ArgumentParser(prog="bcast-train", description=__doc__.split("\n")[0])
    p.add_argument("--out", default="runs/gains", help="run directory (default runs/gains)")
    p.add_argument("--action", choices=["gains", "inputs"], default=d.action)
    p.add_argument("--switching", choices=["asc", "assc"], default=d.switching)
    p.add_argument("--timesteps", type=int, default=d.total_timesteps,
                   help=f"agent-decision samples (default {d.total_timesteps})")
    p.add_argument("--seed", type=int, default=d.seed)
    p.add_argument("--decision-period", type=int, default=d.decision_period,
                   help="physics steps a decision is held")
    p.add_argument("--w-track", type=float, default=d.w_track)
    p.add_argument("--w-cost", type=float, default=d.w_cost)
    p.add_argument("--w-switch", type=float, default=d.w_switch)
    p.add_argument("--scenario", action="append", help="training scenario (repeatable)")
    p.add_argument("--tensorboard", default=None, help="TensorBoard log dir (needs tensorboard)")
    p.add_argument("--evaluate", action="append", metavar="RUN_DIR",
                   help="evaluate saved runs instead of training (repeatable)")
    p.add_argument("--no-progress", action="store_true")
    args = p.parse_args(argv)

    if args.evaluate:
        from baselines.gains.evaluate import evaluate_runs

        tables = evaluate_runs(args.evaluate, args.out, seed=args.seed,
                               progress=not args.no_progress)
        print(tables)
        return 0
    if args.timesteps < 1:
        p.error(f"--timesteps must be >= 1, got {args.timesteps}")
    if args.tensorboard:
        import importlib.util

        if importlib.util.find_spec("tensorboard") is None:
            p.error("--tensorboard needs the tensorboard package: pip install tensorboard")
    cfg = TrainConfig(
        action=args.action, switching=args.switching, total_timesteps=args.timesteps,
        seed=args.seed, decision_period=args.decision_period, w_track=args.w_track,
        w_cost=args.w_cost, w_switch=args.w_switch,
        scenarios=tuple(args.scenario) if args.scenario else d.scenarios,
    )
    summary = train(cfg, args.out, progress=not args.no_progress, tensorboard=args.tensorboard)
    from baselines.gains.evaluate import plot_learning_curves
    from bcast_env.plotting import save_figure

    save_figure(plot_learning_curves([args.out]), os.path.join(args.out, "learning_curve.png"))
    print(json.dumps(summary, indent=1))
    print(f"wrote {args.out}/model.zip, config.json, learning_curve.png")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
