"""The record of one episode: what metrics, costs, theory checks and plots read.

A :class:`Trajectory` holds arrays on the step grid and the few env settings the metrics need
(bounds, faults), so that nothing downstream imports an env. :func:`bcast_env.rollout` and
:func:`bcast_env.rollout_batch` make them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from bcast_env.faults import Fault
from bcast_env.validation import ParameterTypeError, check_seconds

__all__ = ["Trajectory"]


@dataclass(frozen=True)
class Trajectory:
    """One episode sampled on the step grid; sample ``k`` is at ``t_k = k dt``.

    ``t``, ``y`` (``y_p``), ``y_ref`` (``y_r``), ``e`` have length ``T`` (the number of steps);
    ``u`` (T, m) holds the inputs actually applied over ``[t_k, t_k + dt)`` (after faults),
    ``u_commanded`` (T, m) the agents' commands, ``phi`` (T, m) the policy's phases at ``t_k``
    (None for a policy without phases). ``u_r`` (T,) is the reference input of the active level
    (for a :class:`~bcast_env.Signal`, ``y_r(0) / G(0)`` throughout: a signal is one piece).
    ``u_min``/``u_max`` (m,) are the agents' bounds and ``faults`` the env's faults, so that
    metrics need nothing but the trajectory. ``reference_jumps`` says how the reference state
    moved at a level switch: True for :class:`~bcast_env.Levels` (a jump to the new
    equilibrium), False for :class:`~bcast_env.PlantGenerated` (the plant's own response),
    None when unknown or for a :class:`~bcast_env.Signal`; the theory checks read it.
    """

    t: np.ndarray
    y: np.ndarray
    y_ref: np.ndarray
    e: np.ndarray
    u: np.ndarray
    u_commanded: np.ndarray
    phi: np.ndarray | None
    u_r: np.ndarray
    dt: float
    u_min: np.ndarray = field(default_factory=lambda: np.zeros(0))
    u_max: np.ndarray = field(default_factory=lambda: np.zeros(0))
    faults: tuple[Fault, ...] = ()
    reference_jumps: bool | None = None

    def __post_init__(self) -> None:
        """Shapes checked (at least one sample, one agent; ``dt`` a finite time > 0 s) and
        every array but ``phi`` finite, so that a hand-built trajectory fails here, naming the
        field, not inside a metric (or with a metric's answer that a NaN made up)."""
        check_seconds("Trajectory.dt", self.dt)
        names = ("t", "y", "y_ref", "e", "u_r", "u", "u_commanded", "u_min", "u_max")
        for name in (*names, "phi") if self.phi is not None else names:
            value = getattr(self, name)
            if not isinstance(value, np.ndarray) or value.dtype.kind not in "iuf":
                got = f"dtype {value.dtype}" if isinstance(value, np.ndarray) else type(value).__name__
                raise ParameterTypeError(f"Trajectory.{name} must be a real numpy array, got {got}")
        if self.t.ndim != 1 or self.t.shape[0] == 0:
            raise ValueError(
                f"Trajectory.t must have shape (T,) with T >= 1 samples, got shape {self.t.shape}"
            )
        T = self.t.shape[0]
        if self.u.ndim != 2 or self.u.shape[0] != T or self.u.shape[1] == 0:
            raise ValueError(
                f"Trajectory.u must have shape ({T}, m) with m >= 1 agents, got shape {self.u.shape}"
            )
        m = self.u.shape[1]
        shapes = {"y": (T,), "y_ref": (T,), "e": (T,), "u_r": (T,), "u_commanded": (T, m)}
        if self.phi is not None:
            shapes["phi"] = (T, m)
        for name, want in shapes.items():
            got = np.shape(getattr(self, name))
            if got != want:
                raise ValueError(
                    f"Trajectory.{name} must have shape {want} (T = {T}, m = {m}), got shape {got}"
                )
        for name in ("u_min", "u_max"):  # (0,): not given (the metrics that need bounds say so)
            got = getattr(self, name).shape
            if got not in ((m,), (0,)):
                raise ValueError(f"Trajectory.{name} must have shape ({m},) (one per agent), got shape {got}")
        # a NaN compares False: settling_time and recovery_time read it as inside the band
        # (settled, recovered) and the roles as "modulating"; the envs' records are finite
        for name in names:
            value = getattr(self, name)
            bad = ~np.isfinite(value)
            if bad.any():
                where = tuple(int(i) for i in np.argwhere(bad)[0])
                raise ValueError(
                    f"Trajectory.{name} must be finite, got {value[where]} at index "
                    f"{where[0] if len(where) == 1 else where} (the metrics would read it as a value)"
                )

    @property
    def n_agents(self) -> int:
        return self.u.shape[1]

    @property
    def t_final(self) -> float:
        return len(self.t) * self.dt
