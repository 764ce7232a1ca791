"""Per-copy configuration values for the vector env (domain randomisation).

>>> import bcast_env, numpy as np
>>> from bcast_env.randomization import PerCopy
>>> levels = PerCopy([10.0, 20.0, 28.0])                      # one constant y_r per copy
>>> venv = bcast_env.vector_env(3, reference=levels, t_final=0.01)
>>> draw = PerCopy(lambda rng: [(0.0, rng.uniform(5, 28)), (0.2, rng.uniform(5, 28))])
>>> venv = bcast_env.vector_env(8, reference=draw, t_final=0.4)  # new levels every episode

==================  =========================================================================
keywords            ``reference`` and ``faults`` of :func:`bcast_env.vector_env` (and of
                    ``gymnasium.make_vec(..., vectorization_mode="vector_entry_point")``)
values              ``PerCopy(sequence)``: entry ``i`` is copy ``i``'s value, fixed for every
                    episode; the sequence (or a numpy array, along its first axis) has one
                    entry per copy
sampler             ``PerCopy(fn)``: ``fn(rng)`` returns one copy's value; it is called for
                    every copy at every reset with a generator of that copy's own, seeded
                    from the copy's seed (``seed + i``) apart from its noise generator, so the
                    observation noise of copy ``i`` is the single env's
what a value is     for ``reference``: anything the single env's ``reference=`` accepts except
                    an arbitrary signal (a number, ``(t_start, y_r)`` pairs, ``Levels``,
                    ``PlantGenerated``); for ``faults``: anything ``faults=`` accepts
checks              every copy's value as the single env checks it (Assumptions 2 and 3); an
                    ``AssumptionError`` or ``ValueError`` names the copy (a sampler is also
                    checked at construction with its draw for seed 0: ``copy 0 (drawn with
                    seed 0): ...``)
equivalence         copy ``i`` follows exactly the single env built with its reference and
                    faults and seeded ``seed + i`` (tested bit for bit)
==================  =========================================================================
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

__all__ = ["PerCopy", "PER_COPY_KEYS"]

#: The config keywords that may be given per copy.
PER_COPY_KEYS = ("reference", "faults")


class PerCopy:
    """A value given per copy of a vector env: a sequence (one entry per copy) or a sampler
    ``fn(rng) -> value`` drawn for every copy at every reset (see the module docstring)."""

    def __init__(
        self, values_or_sampler: Sequence[Any] | np.ndarray | Callable[[np.random.Generator], Any]
    ) -> None:
        if callable(values_or_sampler):
            self.sampler: Callable[[np.random.Generator], Any] | None = values_or_sampler
            self.values: tuple[Any, ...] | None = None
        elif isinstance(values_or_sampler, np.ndarray) and values_or_sampler.ndim >= 1:
            # an array: entry i (along the first axis) is copy i's value, e.g. one level each
            self.sampler = None
            self.values = tuple(values_or_sampler)
            if not self.values:
                raise ValueError("PerCopy: the array of per-copy values must not be empty")
        elif isinstance(values_or_sampler, (str, bytes)) or not isinstance(values_or_sampler, Sequence):
            raise ValueError(
                "PerCopy takes a sequence (one value per copy) or a sampler fn(rng) -> value, "
                f"got {type(values_or_sampler).__name__}"
            )
        else:
            self.sampler = None
            self.values = tuple(values_or_sampler)
            if not self.values:
                raise ValueError("PerCopy: the sequence of per-copy values must not be empty")

    def draw(self, rngs: Sequence[np.random.Generator], name: str = "", copy0: str = "copy 0") -> list[Any]:
        """One value per copy: the given ones, or one sampler call per copy with its generator;
        ``name`` (the keyword, e.g. ``"faults"``) is named in a sampler's error, and copy 0 as
        ``copy0`` (the vector env's construction: ``"copy 0 (drawn with seed 0)"``)."""
        if self.values is not None:
            if len(self.values) != len(rngs):
                what = f"{name}: " if name else ""
                raise ValueError(f"{what}PerCopy: {len(self.values)} values given for {len(rngs)} copies")
            return list(self.values)
        assert self.sampler is not None
        out = []
        for i, rng in enumerate(rngs):
            try:
                out.append(self.sampler(rng))
            except Exception as exc:  # the sampler's own error, its type kept, the copy noted
                if hasattr(exc, "add_note"):  # Python >= 3.11
                    what = f"the {name} sampler's" if name else "the sampler's"
                    exc.add_note(f"PerCopy: raised by {what} draw for {copy0 if i == 0 else f'copy {i}'}")
                raise
        return out

    def __repr__(self) -> str:
        what = f"{len(self.values)} values" if self.values is not None else f"sampler {self.sampler!r}"
        return f"PerCopy({what})"


def sampler_rng(seed: int | None) -> np.random.Generator:
    """The generator a copy's samplers draw from after its ``reset(seed=seed)``: independent
    of its noise generator (``SeedSequence(seed, spawn_key=(1,))``; fresh entropy for None)."""
    if seed is None:
        return np.random.default_rng()
    return np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(1,)))
