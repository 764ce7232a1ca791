"""The one step function of the plant, batched over leading axes.

Every consumer (the env, the reference generator, vectorised rollouts) advances a plant with
these functions; nothing else implements the dynamics. Arrays follow the batch convention
``x`` of shape ``(..., n)`` and ``u`` of shape ``(...)``: the single env is the ``N = 1`` case.
"""

from __future__ import annotations

import numpy as np

from bcast_env.plant import Discretization, Plant

__all__ = ["zoh_step", "output", "output_integral", "grid_step"]


def grid_step(t: float, dt: float) -> int:
    """The first step index ``k`` with ``k dt >= t`` (a time in s on the step grid ``dt``).

    Switches, faults and episode ends given in seconds take effect there; the 1e-9 slack
    keeps times that are multiples of ``dt`` up to rounding on their own step.
    """
    return int(np.ceil(t / dt - 1e-9))


def zoh_step(disc: Discretization, x: np.ndarray, u: np.ndarray | float) -> np.ndarray:
    """Advance ``x`` (..., n) by one step ``disc.dt`` with ``u`` (...) held (zero-order hold).

    ``x_{k+1} = Ad x_k + Bd u_k`` is the exact solution of eq. (1) for piecewise-constant input.
    """
    u_arr = np.asarray(u, dtype=np.float64)
    return x @ disc.Ad.T + u_arr[..., None] * disc.Bd


def output(plant: Plant, x: np.ndarray, u: np.ndarray | float) -> np.ndarray:
    """Output ``y = c x + d u`` of eq. (1) for state ``x`` (..., n) and input ``u`` (...)."""
    return x @ plant.c + plant.d * np.asarray(u, dtype=np.float64)


def output_integral(disc: Discretization, x: np.ndarray, u: np.ndarray | float) -> np.ndarray:
    """Exact ``int_{t_k}^{t_k + dt} y dt`` (output units x s) from state ``x_k`` with ``u`` held."""
    return x @ disc.Iy_x + disc.Iy_u * np.asarray(u, dtype=np.float64)
