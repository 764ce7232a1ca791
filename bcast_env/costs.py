"""Running costs of the agents and the cheapest possible split of the demand (the oracle).

The paper's motive is efficiency: stop the inefficient sources when demand is low. An agent
``i`` costs, per second,

    c_i(u) = fixed_i * [u > U_n^i]  +  per_unit_i * u

(a fixed running cost while active plus a cost per unit of input; units: cost / s). The
default :meth:`CostModel.paper_tendencies` makes agent 1 (``agent_0``) the cheapest and agent
``m`` the dearest, matching the tendencies the paper gives its gains (16): low-index agents
prone to stay active, high-index agents prone to stop.

The oracle solves, for a steady demand ``u_r`` and the agents' input ranges after faults, the
unit-commitment problem

    min  sum_i fixed_i z_i + per_unit_i u_i
    s.t. sum_i u_i = u_r,   u_i = U_n^i + v_i,   0 <= v_i <= (U_p^i - U_n^i) z_i,   z_i in {0, 1}

exactly, with :func:`scipy.optimize.milp`. Faulted agents enter with their applied range:
``zero`` fixes ``u_i = 0`` at no cost, ``stuck`` fixes ``u_i`` at its value (and pays for it),
``scale`` by ``a`` maps the range to ``a [U_n, U_p]``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.optimize
from scipy.sparse import csr_array

from bcast_env import paper
from bcast_env.assumptions import capacity_tol
from bcast_env.faults import Fault, applied_ranges, make_faults
from bcast_env.metrics import active_inputs, trajectory_bounds, window_inputs
from bcast_env.trajectory import Trajectory
from bcast_env.validation import (
    MAX_POLICY_FLOATS,
    ParameterTypeError,
    check_bool,
    check_count,
    check_real,
    check_seconds,
    per_agent,
    per_agent_bounds,
    real_array,
)

__all__ = ["CostModel", "OracleSplit", "oracle_split", "running_cost"]


@dataclass(frozen=True, init=False)
class CostModel:
    """Per-agent cost rates: ``fixed`` (cost/s while active) and ``per_unit`` (cost/s per unit
    of input), both arrays of shape (m,) with entries >= 0; each a scalar (every agent's) or
    one per agent, ``m`` being ``n_agents`` or else the size of the one given per agent.
    ``m`` must be an integer in ``[1, MAX_POLICY_FLOATS]`` (1e8, the policies' limit), else
    ``ValueError`` (:class:`~bcast_env.validation.ParameterTypeError` for a float or bool)."""

    fixed: np.ndarray
    per_unit: np.ndarray

    def __init__(self, fixed: Any, per_unit: Any, n_agents: int | None = None) -> None:
        if n_agents is None:  # from the one given per agent: a scalar is every agent's
            shapes = [
                np.shape(real_array(k, v, finite=False))
                for k, v in (("fixed", fixed), ("per_unit", per_unit))
            ]
            given = {shape for shape in shapes if shape != ()}
            if len(given) > 1:
                raise ValueError(
                    "fixed and per_unit must each be a scalar or one per agent, the same agents: "
                    f"got shapes {shapes[0]} and {shapes[1]}"
                )
            n_agents = math.prod(given.pop()) if given else 1
            if n_agents == 0:
                empty = "fixed" if shapes[0] != () else "per_unit"
                raise ValueError(
                    f"{empty} must be a scalar or one value per agent (at least one), got shape (0,)"
                )
        m = check_count("n_agents", n_agents, maximum=MAX_POLICY_FLOATS)
        object.__setattr__(self, "fixed", per_agent("fixed", fixed, m, nonnegative=True))
        object.__setattr__(self, "per_unit", per_agent("per_unit", per_unit, m, nonnegative=True))

    @property
    def n_agents(self) -> int:
        return self.fixed.size

    @classmethod
    def paper_tendencies(cls, n_agents: int = 10) -> CostModel:
        """Agent 1 cheapest: ``fixed_i = 1 + s_i / 9`` and ``per_unit_i = 1 + 0.1 s_i`` with the
        paper's spread ``s_i = i - 1`` for 10 agents (see :func:`bcast_env.paper.spread`, which
        checks ``n_agents``: an integer in ``[1, MAX_POLICY_FLOATS]``)."""
        s = paper.spread(n_agents)
        return cls(fixed=1.0 + s / 9.0, per_unit=1.0 + 0.1 * s)

    def agent_rates(
        self, u: np.ndarray, u_min: np.ndarray, u_max: np.ndarray, *, active: np.ndarray | None = None
    ) -> np.ndarray:
        """Each agent's cost rate (cost/s) at applied inputs ``u`` (..., m) under bounds
        ``u_min``/``u_max`` (m,): ``c_i(u_i)``, its fixed cost while active (above ``U_n`` by
        more than :func:`bcast_env.metrics.role_tol`) plus ``per_unit_i u_i``. ``active``, if
        given, is that test already made (``active_inputs(u, u_min, u_max)``)."""
        if active is None:
            active = active_inputs(u, u_min, u_max)
        return active * self.fixed + u * self.per_unit

    def rate(self, u: np.ndarray, u_min: np.ndarray, u_max: np.ndarray) -> np.ndarray:
        """Cost rate (cost/s) of applied inputs ``u`` (..., m): ``sum_i c_i(u_i)``."""
        return self.agent_rates(u, u_min, u_max).sum(axis=-1)


@dataclass(frozen=True)
class OracleSplit:
    """The cheapest split: ``cost`` (cost/s), ``u`` (m,), ``active`` (m,) bool; ``feasible``
    is False (and ``cost`` nan) when no split reaches ``u_r`` within the ranges.
    ``optimal`` is True when the MILP was solved to optimality; otherwise (a node or time
    limit, large ``m``) ``cost`` is the best split found and ``lower_bound`` the solver's
    proven bound, or, when the limit came before any split was found, ``cost`` and ``u`` are
    nan, ``feasible`` says whether ``u_r`` lies within the summed ranges (then a split
    exists) and ``lower_bound`` is the solver's bound if it reports one (else nan)."""

    cost: float
    u: np.ndarray
    active: np.ndarray
    feasible: bool
    optimal: bool = True
    lower_bound: float = float("nan")


#: The largest ``node_limit`` :func:`oracle_split` takes (HiGHS reads it as a C int).
NODE_LIMIT_MAX = 2**31 - 1


def _is_plus_inf(value: Any) -> bool:
    """Whether ``value`` is a real number equal to ``+inf`` (a float, numpy scalar or 0-d
    array; not a bool or string)."""
    if isinstance(value, (bool, np.bool_, str, bytes)):
        return False
    try:
        return bool(np.ndim(value) == 0 and np.isreal(value) and float(value) == np.inf)
    except (TypeError, ValueError):
        return False


def oracle_split(
    u_r: float,
    u_min: Any,
    u_max: Any,
    model: CostModel,
    faults: Sequence[Fault] = (),
    t: float = np.inf,
    time_limit: float | None = None,
    time_sharing: bool = False,
    node_limit: int | None = 100,
) -> OracleSplit:
    """Cheapest split of ``u_r`` among the agents under their bounds and the faults in
    effect at time ``t`` (s): the exact unit-commitment MILP of the module docstring.

    Solved with HiGHS through :func:`scipy.optimize.milp` to a relative gap of 1e-9, or until
    ``node_limit`` branch-and-bound nodes (default 100; ``None`` for no limit) or
    ``time_limit`` seconds of wall-clock time (default ``None`` or ``inf``: no limit) are
    spent (``node_limit`` at most :data:`NODE_LIMIT_MAX`). For
    hundreds of agents with nearly equal costs a limit can be hit, and the result says so
    (``optimal`` False, ``lower_bound`` the proven bound). The node limit keeps the answer
    the same on every machine and under any load; a time limit does not (the bound it
    proves depends on how far the search got). The benchmark's 1,000-agent scenario stops at
    the node limit: about 5 s of search for a proven gap under 0.1 %.

    With ``time_sharing=True`` the commitments ``z_i`` relax to duty fractions in ``[0, 1]``
    (the LP relaxation): the cheapest *time-average* cost when agents may switch on and off,
    paying ``fixed_i`` only for the fraction of time they are on. An ON/OFF switching
    controller can beat the static split and at best reach this bound; ``active`` then marks
    agents with a nonzero duty.

    The arguments are checked as the env checks its own: ``u_min``/``u_max`` a scalar or one
    per agent of ``model`` with ``U_n <= U_p``, ``u_r`` a finite real, ``t`` a real time or
    ``inf``, ``faults`` what the env's ``faults`` keyword takes (agents below ``m``),
    ``time_sharing`` a bool; else ``ValueError`` (``ParameterTypeError`` for a wrong type).
    """
    options: dict[str, float] = {"mip_rel_gap": 1e-9}
    if time_limit is not None and not _is_plus_inf(time_limit):  # inf: no limit, as None
        options["time_limit"] = check_seconds("time_limit", time_limit)
    if node_limit is not None:  # HiGHS takes a C int
        options["node_limit"] = check_count("node_limit", node_limit, maximum=NODE_LIMIT_MAX)
    time_sharing = check_bool("time_sharing", time_sharing)  # a truthy "no" ran the LP relaxation
    if not isinstance(model, CostModel):
        raise ParameterTypeError(f"model must be a CostModel, got {type(model).__name__}")
    m = model.n_agents
    u_r = check_real("u_r", u_r, what="a finite real number (input units)")
    u_min, u_max = per_agent_bounds(u_min, u_max, m)
    t = check_real("t", t, finite=False, what="a real time in s (inf: every fault in effect)")  # not nan
    faults = make_faults(faults, m)  # as the env takes them; agents checked against m
    off, lo, hi, pinned = applied_ranges(u_min, u_max, faults, t)
    # variables x = [v_0..v_{m-1}, z_0..z_{m-1}], u_i = off_i + v_i
    span = hi - off
    c = np.concatenate([model.per_unit, model.fixed])
    const = float(model.per_unit @ off)
    A_sum = np.concatenate([np.ones(m), np.zeros(m)])[None, :]
    rows = np.hstack([np.eye(m), -np.diag(span)])  # v_i - span_i z_i <= 0
    A = csr_array(np.vstack([A_sum, rows]))
    lb_con = np.concatenate([[u_r - off.sum()], np.full(m, -np.inf)])
    ub_con = np.concatenate([[u_r - off.sum()], np.zeros(m)])
    z_lo = np.zeros(m)
    z_hi = np.ones(m)
    # a stuck agent pays the fixed cost if its stuck value is above U_n; a zeroed one never
    stuck_on = pinned & active_inputs(off, u_min, u_max)
    z_lo[stuck_on] = 1.0
    z_hi[pinned & ~stuck_on] = 0.0
    bounds = scipy.optimize.Bounds(
        np.concatenate([np.zeros(m), z_lo]),
        np.concatenate([np.where(pinned, 0.0, span), z_hi]),
    )
    integrality = np.concatenate([np.zeros(m), np.zeros(m) if time_sharing else np.ones(m)])
    res = scipy.optimize.milp(
        c,
        constraints=scipy.optimize.LinearConstraint(A, lb_con, ub_con),
        integrality=integrality,
        bounds=bounds,
        options=options,
    )
    if res.x is None:  # infeasible (status 2), or a limit before the first split (status 1)
        if res.status not in (1, 2):
            raise RuntimeError(f"oracle_split: HiGHS failed (status {res.status}): {res.message}")
        # a split exists iff u_r - sum off lies in [0, sum of the free spans] (any such v
        # with z_i = 1 wherever v_i > 0 is one)
        reach = float(np.where(pinned, 0.0, span).sum())
        tol = capacity_tol(u_min, u_max)  # the env's Assumption-3 tolerance
        exists = res.status == 1 and -tol <= u_r - float(off.sum()) <= reach + tol
        bound = getattr(res, "mip_dual_bound", None)
        return OracleSplit(
            cost=float("nan"),
            u=np.full(m, np.nan),
            active=np.zeros(m, bool),
            feasible=bool(exists),
            optimal=res.status == 2,
            lower_bound=float(bound + const) if exists and bound is not None else float("nan"),
        )
    v, z = res.x[:m], (res.x[m:] if time_sharing else np.round(res.x[m:]))
    u = off + v
    bound = getattr(res, "mip_dual_bound", None)
    return OracleSplit(
        cost=float(res.fun + const),
        u=u,
        active=z > (1e-9 if time_sharing else 0.5),
        feasible=True,
        optimal=res.status == 0,
        lower_bound=float(bound + const) if bound is not None else float(res.fun + const),
    )


def running_cost(traj: Trajectory, model: CostModel, window: slice | None = None) -> float:
    """Time-average cost rate (cost/s) of the applied inputs over ``window`` (default all);
    ``ValueError`` for a window of no samples."""
    if model.n_agents != traj.n_agents:
        raise ValueError(f"cost model has {model.n_agents} agents but the trajectory has {traj.n_agents}")
    u = window_inputs(traj, window)
    return float(model.rate(u, *trajectory_bounds(traj)).mean())
