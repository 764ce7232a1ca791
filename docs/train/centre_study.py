"""Row 5 study: does the centre of the gain map decide which way the shared policy learns?

Every seed's untrained policy acts near ``a = 0`` (SB3 initialises the action layer with gain
0.01), and :class:`~baselines.gains.GainStructure` maps ``a = 0`` to
``k_upper_on = sqrt(L_i k_max)``, which falls with the agent's index: the correlation of its log
with the index is -0.95 for every seed, the direction of the runs that keep the expensive
agents on. This study centres the map on gains common to all agents (``a = 0`` gives every
agent ``k_lower = sqrt(k_min min L)`` and ``k_upper_on = k_upper_off = sqrt(max L k_max)``;
``a = -1`` and ``a = 1`` keep the structure's ends, piecewise log-linear in between, so (A.6)
holds with ``L_i`` for every action), so that no direction is favoured at the start.

``python docs/train/centre_study.py SEED OUT_DIR`` trains the default config with 10 copies x
20 decisions on the centred map, evaluates the run on the held-out scenarios and prints the
record stored in docs/train/seed_study.json.
"""

import dataclasses
import json
import sys

import numpy as np

import baselines.gains.models as models
from baselines.gains.controller import gain_observation
from baselines.gains.evaluate import held_out_summary
from baselines.gains.structure import GainStructure
from bcast_env.costs import CostModel


def centred_gains(self: GainStructure, action):
    """``GainStructure.gains`` with ``a = 0`` at gains common to every agent (module doc)."""
    a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
    L = self.l_ref
    c_lo = np.sqrt(self.k_min * L.min())  # <= every L_i
    c_hi = np.sqrt(L.max() * self.k_max)  # >= every L_i

    def piece(x, lo, c, hi):  # -1 -> lo, 0 -> c, 1 -> hi, log-linear on each half
        return np.exp(np.log(c) + np.where(x < 0, np.log(c) - np.log(lo), np.log(hi) - np.log(c)) * x)

    k_lower = piece(-a[..., 0], self.k_min, c_lo, L)  # as the structure: a = -1 -> L, a = 1 -> k_min
    k_on = piece(a[..., 1], L, c_hi, self.k_max)
    k_off = piece(a[..., 2], L, c_hi, self.k_max)
    return np.clip(k_lower, self.k_min, L), np.clip(k_on, L, self.k_max), np.clip(k_off, L, self.k_max)


def corr_index_log_k_upper_on(out: str) -> float:
    """Correlation over the 10 agents of the learned ``log k_upper_on`` with the agent's index
    (cost rises with it), for the observation ``e = -0.1`` (scaled -0.01), ``phi = 0.01``."""
    m = 10
    policy = models.load_policy(out, m)
    obs = gain_observation(np.full((1, m), -0.1), np.full((1, m), 0.01), CostModel.paper_tendencies(m), 10.0)
    action = policy.actor(obs[0])
    k_on = GainStructure.paper(m).gains(np.asarray(action)[None])[1][0]
    return float(np.corrcoef(np.arange(m), np.log(k_on))[0, 1])


def main(seed: int, out: str) -> dict:
    GainStructure.gains = centred_gains  # training and the loaded policy both map through it
    # the previous default (one copy, the shared reward) with 10 copies, as the study ran
    cfg = dataclasses.replace(
        models.TrainConfig(), **{**models.FILE_DEFAULTS, "n_envs": 10, "n_steps": 20}, seed=seed
    )
    models.train(cfg, out, progress=False)
    return {
        "config": {"n_envs": 10, "n_steps": 20, "gain_map": "centred"},
        "seed": seed,
        **held_out_summary(out),
        "corr_index_log_k_upper_on": round(corr_index_log_k_upper_on(out), 2),
    }


if __name__ == "__main__":
    print(json.dumps(main(int(sys.argv[1]), sys.argv[2])))
