"""Minimal usage: 10 ASC agents track Condition 1 of the paper from the broadcast error only."""

import bcast_env

env = bcast_env.parallel_env(**bcast_env.scenarios.paper_condition_1())
traj = bcast_env.rollout(env, bcast_env.policies.ASC.paper(), seed=0)

u_mean = traj.u[traj.t >= traj.t[-1] - 0.05].mean(axis=0)  # mean input over the last 0.05 s
print(f"final output y = {traj.y[-1]:.3f} (reference y_r = {traj.y_ref[-1]:g})")
for label, sel in [
    ("on (U_p)", u_mean >= 2.7),
    ("off (U_n)", u_mean <= 0.3),
    ("switching", (u_mean > 0.3) & (u_mean < 2.7)),
]:
    print(f"agents {label}: {(sel.nonzero()[0] + 1).tolist()}")
