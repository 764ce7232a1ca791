"""Row 5 study: do desynchronised env copies learn the roles more often?

``python docs/train/stagger_study.py SEED OUT_DIR`` trains the default config with 10 copies x
20 decisions on SuperSuit's route, where every copy's first episode is cut at a uniform
random decision in [1, 400] (as random initial episode lengths do elsewhere), so that the
copies' rollouts cover different parts of the episode instead of the same 100 ms window. It
then evaluates the run on the held-out scenarios and prints the record stored in
docs/train/seed_study.json.
"""

import dataclasses
import json
import sys

import numpy as np

import baselines.gains.models as models
from baselines.gains.env import GainActionEnv
from baselines.gains.evaluate import held_out_summary

EPISODE = 400  # decisions of a default training episode (2 s / 5 ms)


class StaggeredStart(GainActionEnv):
    """:class:`GainActionEnv` whose first episode after a seeded reset is truncated early."""

    _cut: int | None = None

    def reset(self, seed=None, options=None):
        if seed is not None and self._cut is None:
            self._cut = int(np.random.default_rng([seed, 7]).integers(1, EPISODE + 1))
            self._n = 0
        return super().reset(seed=seed, options=options)

    def step(self, actions):
        obs, rew, term, trunc, info = super().step(actions)
        if self._cut is not None and self._cut > 0:
            self._n += 1
            if self._n == self._cut and self.agents:
                self.agents, self._ended = [], True
                trunc = dict.fromkeys(trunc, True)
                for a in info:
                    info[a]["TimeLimit.truncated"] = True
                self._cut = -1
            elif any(trunc.values()):
                self._cut = -1
        return obs, rew, term, trunc, info


def main(seed: int, out: str) -> dict:
    models.GainActionEnv = StaggeredStart  # the SuperSuit route builds its copies from it
    # the previous default (one copy, the shared reward) with 10 copies, as the study ran
    cfg = dataclasses.replace(
        models.TrainConfig(),
        **{**models.FILE_DEFAULTS, "n_envs": 10, "n_steps": 20},
        seed=seed,
        vec_env="supersuit",
    )
    models.train(cfg, out, progress=False)
    return {"seed": seed, **held_out_summary(out)}


if __name__ == "__main__":
    print(json.dumps(main(int(sys.argv[1]), sys.argv[2])))
