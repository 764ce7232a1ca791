"""Test configuration: the Agg backend, Hypothesis's profiles, and the ``requires_*`` markers.

Hypothesis runs the ``deterministic`` profile unless told otherwise: the same examples on every
run and no example database, so a run of the suite (CI's included) cannot turn red on examples
it has never met before. ``pytest --hypothesis-profile=explore`` draws fresh random examples
(and keeps failures in ``.hypothesis/``) for a search beyond them.

A test (or a module, with ``pytestmark``) marked ``requires_sb3`` etc. is skipped with the
reason "needs the `rl` extra (stable_baselines3)" when the package does not import; the
markers are registered in pyproject.toml (pytest runs with ``--strict-markers``). Optional
packages are imported inside tests and fixtures, never at module level, so every test module
is collected on a core install (numpy, scipy, gymnasium, pettingzoo).
"""

from __future__ import annotations

import importlib
import os

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")

try:
    from hypothesis import settings as _hypothesis_settings
except ImportError:  # the test extra brings it; without it the fuzz modules fail to import
    pass
else:
    _hypothesis_settings.register_profile("deterministic", derandomize=True, database=None)
    _hypothesis_settings.register_profile("explore", derandomize=False)
    _hypothesis_settings.load_profile("deterministic")

#: marker -> (modules it needs, where they come from)
REQUIREMENTS: dict[str, tuple[tuple[str, ...], str]] = {
    "requires_matplotlib": (("matplotlib",), "the `plot` extra"),
    "requires_tqdm": (("tqdm",), "the `bench` extra"),
    "requires_sb3": (("stable_baselines3",), "the `rl` extra"),
    "requires_supersuit": (("supersuit",), "the `rl` extra"),
    "requires_torch": (("torch",), "the `rl` extra"),
    "requires_rllib": (("ray.rllib",), "the `rllib` extra"),
    "requires_sympy": (
        ("sympy", "mpmath"),
        "sympy and mpmath (installed with torch, e.g. by the `rl` extra)",
    ),
    "requires_torchrl": (("torchrl", "tensordict"), "torchrl and tensordict"),
    "requires_control": (("control",), "python-control (the `test` extra)"),
}

_missing_cache: dict[str, str | None] = {}


def _missing(module: str) -> str | None:
    """None when ``module`` imports, else the ImportError's message (cached)."""
    if module not in _missing_cache:
        try:
            importlib.import_module(module)
            _missing_cache[module] = None
        except ImportError as exc:
            _missing_cache[module] = str(exc)
    return _missing_cache[module]


def pytest_configure(config: pytest.Config) -> None:
    registered = {line.split(":", 1)[0].strip() for line in config.getini("markers")}
    unregistered = sorted(set(REQUIREMENTS) - registered)
    if unregistered:
        raise pytest.UsageError(f"markers {unregistered} are used by conftest.py but not registered")


@pytest.hookimpl(tryfirst=True)  # before fixtures (some import the optional package) are set up
def pytest_runtest_setup(item: pytest.Item) -> None:
    for mark in item.iter_markers():
        need = REQUIREMENTS.get(mark.name)
        if need is None:
            continue
        modules, source = need
        for module in modules:
            if _missing(module) is not None:
                pytest.skip(f"needs {source} ({module} is not installed)")


@pytest.fixture
def full_disk(monkeypatch: pytest.MonkeyPatch):
    """``full_disk(names)``: from then on ``os.replace`` inside ``bcast_env.atomic`` fails with
    ENOSPC for the files named ``names`` (base names), as on a full disk."""
    import errno

    from bcast_env import atomic

    real = os.replace

    def fill(names) -> None:
        def replace(src, dst):
            if os.path.basename(dst) in names:
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
            real(src, dst)

        monkeypatch.setattr(atomic.os, "replace", replace)

    return fill


@pytest.fixture
def load_example():
    """``load_example(name)``: the module of ``examples/<name>.py``, executed anew (under the
    name ``_example_<name>``, in ``sys.modules`` only while it executes: the scripts'
    dataclasses look their module up there)."""
    import importlib.util
    import pathlib
    import sys

    def load(name: str):
        path = pathlib.Path(__file__).resolve().parents[1] / "examples" / f"{name}.py"
        spec = importlib.util.spec_from_file_location(f"_example_{name}", path)
        mod = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = mod
        try:
            spec.loader.exec_module(mod)
        finally:
            sys.modules.pop(spec.name, None)
        return mod

    return load
