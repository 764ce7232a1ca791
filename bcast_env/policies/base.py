"""The policy protocol: array-in / array-out controllers with their own phase state.

A broadcast policy sees only the tracking error ``e`` (Specification 1 of the paper): never the
plant's state. Policies hold their integrator state ``phi`` with a leading batch axis, shape
``(N, m)`` for ``N`` environments and ``m`` agents; the single env is ``N = 1``.
"""

from __future__ import annotations

import math
import operator
from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from bcast_env.agents import agent_name
from bcast_env.validation import (
    MAX_POLICY_FLOATS,
    check_count,
    check_seconds,
    check_seed,
    real_array,
    restore_read_only,
)

__all__ = ["BroadcastPolicy", "MAX_POLICY_FLOATS"]

# MAX_POLICY_FLOATS (bcast_env.validation): most phases (n_envs x n_agents) one policy may
# hold, 1e8 floats (800 MB); defined there so that bcast_env.paper can use it too.

#: Per-agent parameters are laid out in the phases' shape (:meth:`BroadcastPolicy._laid_out`)
#: for fewer than this many agents, and for at most this many phases (8 MB per table; ASC
#: holds five tables, ASSC seven, Integral one).
_TABLE_AGENTS = 256
_TABLE_FLOATS = 1 << 20


def _real(name: str, value: Any) -> np.ndarray:
    """A float64 array as it is (not copied), anything else checked by :func:`real_array`."""
    if type(value) is np.ndarray and value.dtype == np.float64:  # not a subclass (matrix, masked)
        return value
    return real_array(name, value, finite=False)


def times_dt(dt: float, *gains: np.ndarray) -> tuple[np.ndarray, ...]:
    """``dt k`` for each gain ``k`` (a :meth:`BroadcastPolicy._laid_out` builder): forward
    Euler steps ``phi + (dt K_i) e`` (8), (10), (11). ``ValueError`` when a product
    overflows float64 (``inf``, which times ``e = 0`` would make the phase NaN) or a gain is
    not finite."""
    # Finite gains times dt <= 1 s cannot overflow, but the gains are not always finite here:
    # one assigned by hand (a writable array, read at every step, or a list) has not been
    # checked by set_gains, and a NaN or inf gain would make the phase NaN all the same.
    with np.errstate(over="ignore"):
        out = tuple(dt * np.asarray(k, dtype=np.float64) for k in gains)
    for k, g in zip(out, gains, strict=True):
        if not np.isfinite(k).all():
            big = float(np.asarray(g, dtype=np.float64)[~np.isfinite(k)].ravel()[0])
            if not math.isfinite(big):
                raise ValueError(
                    f"a gain is {big!r}, must be finite (assigned by hand? the constructor and "
                    "set_gains check them): the Euler step dt K e of the phase would be inf or NaN"
                )
            raise ValueError(
                f"dt = {dt!r} s times a gain {big!r} overflows float64 (the Euler step dt K e "
                "of the phase would be inf, or NaN for e = 0); use a smaller dt or smaller gains"
            )
    return out


def _fixed(source: Any) -> bool:
    """Whether ``source`` cannot change in place: a number, or a read-only array none of whose
    bases is writable (a read-only view of a writable array changes with it)."""
    if source is None or isinstance(source, (int, float, complex, np.number, np.bool_)):
        return True
    if not isinstance(source, np.ndarray):
        return False  # a list or another container that can change in place
    a: Any = source
    while isinstance(a, np.ndarray):
        if a.flags.writeable:
            return False
        a = a.base
    return a is None or isinstance(a, bytes)  # bytes: a pickle's buffer (protocol 5), immutable


def as_given(*arrays: np.ndarray) -> tuple[np.ndarray, ...]:
    """The arrays themselves (a :meth:`BroadcastPolicy._laid_out` builder)."""
    return arrays


class BroadcastPolicy(ABC):
    """Base class: ``reset(n_envs, dt)``, ``act_array(e) -> u`` and ``act(obs_dict) -> action_dict``.

    Parameters
    ----------
    n_agents : int
        Number of agents ``m``.
    dt : float, optional
        Step (s) of the env the policy acts in, used to integrate ``phi`` (forward Euler). If
        None it must be given to :meth:`reset`; :func:`bcast_env.rollout` passes the env's.
    """

    #: Whether :meth:`act_array` and :meth:`advance` check what ``_advance`` returns (shape
    #: ``(N, m)``, real, finite): True for a subclass whose ``_advance`` is defined outside
    #: this project (set by ``__init_subclass__``); the package's own are not checked per step.
    _check_advanced: bool = False

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        owner = next((k for k in cls.__mro__ if "_advance" in k.__dict__), cls)
        cls._check_advanced = not owner.__module__.startswith(("bcast_env.", "baselines."))

    def __init__(self, n_agents: int, dt: float | None = None) -> None:
        self.n_agents = check_count("n_agents", n_agents, maximum=MAX_POLICY_FLOATS)
        self.dt = dt
        self._phi: np.ndarray | None = None
        self._tables: dict[str, tuple[tuple[int, int], tuple[Any, ...], tuple[np.ndarray, ...]]] = {}

    def __getattr__(self, name: str) -> Any:
        # only for a name not found: a subclass whose __init__ skipped the base class's
        if name in ("n_agents", "_dt", "_phi", "_tables") and "_tables" not in vars(self):
            raise AttributeError(
                f"{type(self).__name__} has no {name}: its __init__ must call "
                "super().__init__(n_agents, dt) (BroadcastPolicy's), which sets the number of "
                "agents, the step and the phases"
            )
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    @staticmethod
    def _check_dt(dt: Any) -> float:
        return check_seconds("dt", dt)

    @property
    def dt(self) -> float | None:
        """The step (s) the phases are integrated over; None until given. Checked when set
        (a finite time > 0): a negative step would integrate the phases backwards."""
        return self._dt

    @dt.setter
    def dt(self, value: Any) -> None:
        self._dt = None if value is None else self._check_dt(value)

    # ----------------------------------------------------------------- copies
    def __getstate__(self) -> dict[str, Any]:
        """Pickling and ``copy.deepcopy``: the state without the built tables (rebuilt from the
        copy's own parameters) and with the names of the read-only parameter arrays."""
        state = self.__dict__.copy()
        state["_tables"] = {}
        state["_read_only"] = tuple(
            k for k, v in self.__dict__.items() if isinstance(v, np.ndarray) and not v.flags.writeable
        )
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        """The copy's parameter arrays read-only as the original's (numpy's copies are
        writable), so that writing into a copy's gains raises as in the original."""
        state = dict(state)
        for name in ("dt", "phi_limit"):  # an older pickle's, before they were checked properties
            if name in state and isinstance(getattr(type(self), name, None), property):
                state["_" + name] = state.pop(name)
        read_only = state.pop("_read_only", ())
        state["_tables"] = {}  # rebuilt from this copy's own parameters (an older pickle's too)
        restore_read_only(self, state, read_only)

    # ----------------------------------------------------------------- state
    @property
    def phi(self) -> np.ndarray | None:
        """Phase / integrator state, shape ``(N, m)``, or None before :meth:`reset`."""
        return None if self._phi is None else self._phi.copy()

    def initial_phi(self) -> np.ndarray:
        """Initial phase of each agent, shape ``(m,)``. Default 0 (the paper's ``phi_i(0) = 0``)."""
        return np.zeros(self.n_agents)

    def reset(self, n_envs: int = 1, dt: float | None = None, seed: int | None = None) -> None:
        """Start a new episode for ``n_envs`` environments (and set ``dt`` if given).

        ``seed`` seeds the policy's own generator ``np_random`` (used by stochastic policies;
        deterministic ones ignore it). ``None`` draws fresh entropy.
        """
        n_envs = check_count("n_envs", n_envs, maximum=max(1, MAX_POLICY_FLOATS // self.n_agents))
        seed = check_seed("seed", seed)
        dt = None if dt is None else self._check_dt(dt)
        self._check_n_envs(n_envs, "n_envs = {n}")
        if dt is not None:
            self.dt = dt
        self.np_random = np.random.default_rng(seed)
        self._tables.clear()
        self._phi = np.tile(self._initial_phi_checked(), (n_envs, 1))

    def _initial_phi_checked(self) -> np.ndarray:
        """:meth:`initial_phi` checked: finite, shape ``(n_agents,)`` (a subclass's override
        returning a scalar or another length would give phases of the wrong width)."""
        name = f"{type(self).__name__}.initial_phi()"
        phi0 = real_array(name, self.initial_phi(), finite=False)
        if phi0.shape != (self.n_agents,):
            raise ValueError(
                f"{name} must return one phase per agent, shape ({self.n_agents},), got shape {phi0.shape}"
            )
        if not np.isfinite(phi0).all():
            raise ValueError(f"{name} must be finite, got {phi0[~np.isfinite(phi0)][:10].tolist()}")
        return phi0

    def _check_n_envs(self, n_envs: int, where: str) -> None:
        """Raise ``ValueError`` if the policy's parameters cannot act on ``n_envs`` copies;
        ``where`` says where the number comes from, a template with ``{n}`` for the message.
        Default: any number can."""
        return None

    def _laid_out(
        self,
        slot: str,
        shape: tuple[int, int],
        sources: tuple[Any, ...],
        build: Callable[..., tuple[np.ndarray, ...]],
    ) -> tuple[np.ndarray, ...]:
        """``build(*sources)`` (per-agent ``(m,)`` or per-copy ``(N, m)`` arrays derived from
        ``sources``, e.g. ``dt`` times each gain) as float64 arrays, built once per phase shape
        (N, m) and sources and reused every step; for many copies of few agents laid out as
        read-only contiguous arrays of that shape.

        Why: an ``(m,)`` operand broadcast over ``N`` rows makes numpy run one inner loop of
        ``m`` elements per row, so with few agents and many copies every ``where`` and product
        pays ``N`` loop starts; on contiguous tables it runs one loop over ``N m`` elements. The
        tables hold the numbers of the broadcast, so the results keep their bits. Only for one
        copy, from :data:`_TABLE_AGENTS` agents on (rows long enough) or above
        :data:`_TABLE_FLOATS` phases (memory) the derived arrays are kept as built.

        What is built is kept with its sources and reused while every source is the same
        object (``is``). Sources that can change in place are never kept (:func:`_fixed`): a
        writable array (say one assigned to ``u_max`` by hand), a read-only view of one, or a
        list is read every step, as before. The policies' own parameter arrays are read-only
        (replaced by ``set_gains``, never changed in place), in a copy or unpickled policy too
        (:meth:`__setstate__`). ``reset`` and copying drop what is kept.
        """
        hit = self._tables.get(slot)
        if hit is not None and hit[0] == shape and all(map(operator.is_, hit[1], sources)):
            return hit[2]
        built = tuple(np.asarray(a, np.float64) for a in build(*sources))
        if not all(map(_fixed, sources)):
            return built
        n, m = shape
        if n > 1 and m < _TABLE_AGENTS and n * m <= _TABLE_FLOATS:
            built = tuple(np.ascontiguousarray(np.broadcast_to(a, shape)) for a in built)
        for t in built:
            t.setflags(write=False)
        self._tables[slot] = (shape, sources, built)
        return built

    # ----------------------------------------------------------------- acting
    def _require_dt(self) -> None:
        if self.dt is None:
            raise RuntimeError(
                f"{type(self).__name__}: dt is not set; pass dt to the constructor or to reset()"
            )

    @staticmethod
    def _shape_e(e_arr: np.ndarray, n_envs: int, m: int) -> np.ndarray:
        """``e_arr`` as ``(N, 1)`` or ``(N, m)``; a scalar is one copy, ``(N,)`` one error per copy."""
        if e_arr.ndim == 0:
            e_arr = e_arr.reshape(1)
        if e_arr.shape == (n_envs,):
            e_arr = e_arr[:, None]
        elif e_arr.shape != (n_envs, m) and e_arr.shape != (n_envs, 1):
            raise ValueError(f"e must have shape ({n_envs},) or ({n_envs}, {m}), got {e_arr.shape}")
        if not np.isfinite(e_arr).all():
            bad = np.argwhere(~np.isfinite(e_arr))[:5]
            shown = ", ".join(f"e[{', '.join(map(str, ix))}] = {float(e_arr[tuple(ix)])!r}" for ix in bad)
            raise ValueError(f"e must be finite, got {shown} (of shape {e_arr.shape})")
        return e_arr

    def _broadcast_e(self, e: Any) -> np.ndarray:
        """``e`` checked and shaped ``(N, 1)`` (one error per copy, the broadcast) or ``(N, m)``
        (one per agent), either of which broadcasts against the phases ``(N, m)``."""
        if self._phi is None:
            raise RuntimeError(f"{type(self).__name__}: call reset() before act()")
        self._require_dt()
        n_envs, m = self._phi.shape
        return self._shape_e(_real("e", e), n_envs, m)

    def act_array(self, e: Any) -> np.ndarray:
        """Inputs ``u`` (N, m) at this step from the broadcast error ``e`` (N,) or (N, m).

        The phase first advances with the error just received, then the input is read from
        the new phase (forward Euler over ``dt``)::

            phi_{k+1} = phi_k + dt K(phi_k, e_k) e_k,     u_k = sigma(phi_{k+1})

        so ``u_k``, held over ``[t_k, t_k + dt)``, already responds to ``e(t_k)``. The
        continuous-time law ``u = sigma(phi)``, ``dphi/dt = K e`` has no delay between ``e`` and
        ``u``; reading ``u_k = sigma(phi_k)`` before the update would add one sample of loop
        delay on top of the zero-order hold, which (measured on the paper's Condition 2 at
        ``dt = 1e-4`` s) makes agents that should lock on at ``U_p`` drift off at a rate
        proportional to ``dt``. Every policy with a phase uses this one ordering.
        """
        e_b = self._broadcast_e(e)
        assert self._phi is not None  # set by reset(), checked above
        nxt = self._advance(self._phi, e_b)
        self._phi = self._advanced(nxt, self._phi) if self._check_advanced else nxt
        return self._output(self._phi)

    def _advanced(self, nxt: Any, phi: np.ndarray) -> np.ndarray:
        """A subclass's ``_advance(phi, e)`` result checked: a real array of the phases' shape
        ``(N, m)``, finite (a NaN phase would read as an input silently). ``ValueError`` (or
        :class:`~bcast_env.validation.ParameterTypeError`) naming the hook otherwise."""
        name = f"{type(self).__name__}._advance"
        arr = real_array(f"{name} (the new phases)", nxt, finite=False)
        if arr.shape != phi.shape:
            raise ValueError(
                f"{name} must return the phases in their shape {phi.shape} (copies, agents), "
                f"got shape {arr.shape}"
            )
        if not np.isfinite(arr).all():
            i, j = np.argwhere(~np.isfinite(arr))[0]
            raise ValueError(
                f"{name} returned a phase that is not finite: copy {i}, agent {j} has "
                f"phi = {float(arr[i, j])!r} (from phi = {float(phi[i, j])!r})"
            )
        return arr

    def act(self, obs: Mapping[str, Any]) -> dict[str, np.ndarray]:
        """PettingZoo adapter: ``{"agent_i": obs}`` -> ``{"agent_i": float32 array (1,)}`` (N = 1)."""
        if self._phi is None:
            raise RuntimeError(f"{type(self).__name__}: call reset() before act()")
        e = np.empty((1, self.n_agents))
        missing = []
        for i in range(self.n_agents):
            o = obs.get(agent_name(i))
            if o is None:
                missing.append(agent_name(i))
                continue
            arr = real_array(
                f"{type(self).__name__}.act: the observation of {agent_name(i)}", o, finite=False
            )
            if arr.size != 1:
                raise ValueError(
                    f"{type(self).__name__}.act: the observation of {agent_name(i)} "
                    f"must hold one value (e), got shape {arr.shape}"
                )
            e[0, i] = arr.reshape(-1)[0]
        if missing:
            raise KeyError(f"{type(self).__name__}.act: observations missing for {missing}")
        u = self.act_array(e)[0].astype(np.float32)
        return {agent_name(i): u[i : i + 1] for i in range(self.n_agents)}

    def _check_phi(self, phi: Any) -> np.ndarray:
        """``phi`` checked: real, finite, shape ``(N, m)`` with ``m = n_agents``."""
        arr = _real("phi", phi)
        if arr.ndim != 2 or arr.shape[1] != self.n_agents:
            raise ValueError(
                f"phi must have shape (N, {self.n_agents}) (N copies, one phase per agent), "
                f"got shape {arr.shape}"
            )
        if not np.isfinite(arr).all():
            raise ValueError(f"phi must be finite, got {arr[~np.isfinite(arr)][:10].tolist()}")
        return arr

    def output(self, phi: np.ndarray) -> np.ndarray:
        """The inputs ``sigma(phi)`` (N, m) for phases ``phi`` (N, m): no state is changed.

        Raises ``ValueError`` unless ``phi`` is finite with shape ``(N, n_agents)``."""
        return self._output(self._check_phi(phi))

    def advance(self, phi: np.ndarray, e: np.ndarray) -> np.ndarray:
        """The phases (N, m) after one step ``dt`` (s) from phases ``phi`` (N, m) with errors
        ``e`` (output units): ``(N,)`` or ``(N, 1)`` one per copy (the broadcast), or ``(N, m)``
        one per agent, as :meth:`act_array` takes them. The phases are not changed (a
        :class:`~bcast_env.policies.GainSignWarning` is still issued once per policy).

        Raises ``ValueError`` for a non-finite or misshapen ``phi`` or ``e`` (or parameters
        that do not fit ``N`` copies), ``RuntimeError`` if ``dt`` is not set."""
        self._require_dt()
        arr = self._check_phi(phi)
        n_envs = arr.shape[0]
        self._check_n_envs(n_envs, "phi has {n} rows (copies)")
        nxt = self._advance(arr, self._shape_e(_real("e", e), n_envs, self.n_agents))
        return self._advanced(nxt, arr) if self._check_advanced else nxt

    @abstractmethod
    def _output(self, phi: np.ndarray) -> np.ndarray:
        """Inputs from phases, shape (N, m)."""

    @abstractmethod
    def _advance(self, phi: np.ndarray, e: np.ndarray) -> np.ndarray:
        """Phases after one step ``dt`` with error ``e`` (N, m)."""
