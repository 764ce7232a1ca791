"""Domain randomisation in the vector env: per-copy references and faults (``PerCopy``
samplers) against one shared config, env-steps/s side by side.

    python examples/domain_randomisation.py [--n-envs 4096] [--steps 1000]

Prints the best of three timings of each case (they alternate, so both see the same load) and
the time to draw and check every copy's config at a reset.
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

import bcast_env
from baselines.cli import integer_arg
from bcast_env import Fault, PerCopy


def levels(rng: np.random.Generator) -> list[tuple[float, float]]:
    """Two reference levels in [5, 25], the second from a random time in [0.05, 0.3] s."""
    return [(0.0, float(rng.uniform(5, 25))), (float(rng.uniform(0.05, 0.3)), float(rng.uniform(5, 25)))]


def faults(rng: np.random.Generator) -> list[Fault]:
    """A zero and a scale-by-0.5 fault on random agents at random times in [0, 0.4] s."""
    return [
        Fault(int(rng.integers(10)), float(rng.uniform(0, 0.4)), "zero"),
        Fault(int(rng.integers(10)), float(rng.uniform(0, 0.4)), "scale", 0.5),
    ]


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=" ".join(__doc__.split("\n\n")[0].split()))
    ap.add_argument("--n-envs", type=integer_arg(1, 65536), default=4096, help="copies, in [1, 65536]")
    ap.add_argument("--steps", type=integer_arg(1, 4000), default=1000, help="steps per timing, in [1, 4000]")
    args = ap.parse_args(argv)
    n = args.n_envs
    cases = {
        "one shared config": dict(reference=10.0, faults=[Fault(0, 0.1)]),
        "per-copy references and faults": dict(reference=PerCopy(levels), faults=PerCopy(faults)),
    }
    envs = {name: bcast_env.vector_env(n, t_final=0.4, **cfg) for name, cfg in cases.items()}
    action = np.ones((n, 10), np.float32)
    rate: dict[str, float] = {k: 0.0 for k in envs}
    reset_s: dict[str, float] = {k: np.inf for k in envs}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bcast_env.AssumptionWarning)  # a draw may exceed capacity
        for rep in range(3):
            for name, env in envs.items():
                t0 = time.perf_counter()
                env.reset(seed=rep)
                reset_s[name] = min(reset_s[name], time.perf_counter() - t0)
                t0 = time.perf_counter()
                for _ in range(args.steps):
                    env.step(action)
                rate[name] = max(rate[name], args.steps * n / (time.perf_counter() - t0))
    print(f"N = {n} copies, m = 10, {args.steps} steps per timing")
    print(f"{'case':<32} {'env-steps/s':>14} {'reset s':>9}")
    for name in envs:
        print(f"{name:<32} {rate[name]:>14,.0f} {reset_s[name]:>9.3f}")
    shared, per = rate["one shared config"], rate["per-copy references and faults"]
    print(f"ratio per-copy / shared: {per / shared:.2f}")


if __name__ == "__main__":
    main()
