"""Every Python block of docs/clients.md runs as written, each in a fresh namespace.

A block's first line names the extra it needs (``# pip install -e ".[rl]"``); the block is
skipped when that extra's packages are missing (the main CI run has ``rl``; the torchrl and
rllib blocks run in CI's torchrl and RLlib steps)."""

import importlib.util
import pathlib
import re

import pytest

DOC = pathlib.Path(__file__).resolve().parents[1] / "docs" / "clients.md"
BLOCKS = re.findall(r"```python\n(.*?)```", DOC.read_text(), flags=re.S)
NEEDS = {
    "": [],
    "torchrl": ["torchrl"],
    "rl": ["stable_baselines3", "supersuit"],
    "rllib": ["ray.rllib"],
}


def _extra(block: str) -> str:
    m = re.match(r'# pip install -e (?:\.|"\.\[(\w+)\]")\n', block)
    assert m, f"a docs/clients.md block must start with its install line, got {block.splitlines()[0]!r}"
    return m.group(1) or ""


def _installed(module: str) -> bool:
    try:
        return importlib.util.find_spec(module) is not None
    except ModuleNotFoundError:  # the parent package is missing
        return False


def test_every_client_has_a_block():
    extras = ["", "", "rl", "rl", "rl", "rl", "rllib", "rllib", "torchrl", "torchrl"]
    assert sorted(_extra(b) for b in BLOCKS) == extras


@pytest.mark.filterwarnings("ignore:PettingZoo in TorchRL is tested using version")
@pytest.mark.parametrize(
    "index", range(len(BLOCKS)), ids=[f"{_extra(b) or 'core'}-{i}" for i, b in enumerate(BLOCKS)]
)
def test_block_runs(index):
    block = BLOCKS[index]
    missing = [m for m in NEEDS[_extra(block)] if not _installed(m)]
    if missing:
        pytest.skip(f"needs {', '.join(missing)} (the {_extra(block)} extra)")
    if _extra(block) == "rllib":
        import os

        os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
        import ray

        ray.init(num_cpus=2, include_dashboard=False, object_store_memory=200 * 1024**2)
    try:
        exec(compile(block, f"docs/clients.md python block {index}", "exec"), {})
    finally:
        if _extra(block) == "rllib":
            ray.shutdown()
