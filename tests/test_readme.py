"""Every Python block in the README runs as written, each on its own (a reader copies one)."""

import contextlib
import importlib.util
import io
import pathlib
import re

import pytest

README = pathlib.Path(__file__).resolve().parents[1] / "README.md"
BLOCKS = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)


@pytest.mark.requires_supersuit
def test_readme_python_blocks_run():
    """Each block in a fresh namespace: a block that used a name from an earlier one (the
    hand-written loop, the plant example, the vector env) raised NameError when run alone."""
    assert len(BLOCKS) >= 4
    spaces = []
    for i, block in enumerate(BLOCKS):
        namespace: dict = {}
        exec(compile(block, f"README python block {i}", "exec"), namespace)
        spaces.append(namespace)
    traj = next(ns["traj"] for ns in spaces if "Fault" in ns)  # the block that imports Fault
    assert traj.u.shape == (10000, 20)  # the fault example's trajectory
    assert abs(traj.e[-1000:]).mean() < 0.3  # measured 0.12 with the faults


# docs/clients.md has its own test, one block per client (tests/test_docs_clients.py)
DOCS = sorted(p for p in (README.parent / "docs").glob("*.md") if p.name != "clients.md")


@pytest.mark.parametrize("page", [p for p in DOCS if "```python" in p.read_text()], ids=lambda p: p.name)
def test_docs_python_blocks_run(page):
    """Every Python block of a docs page runs as written, in order, in one namespace per page
    (skipped, with the module named, where a block imports a package that is not installed)."""
    blocks = re.findall(r"```python\n(.*?)```", page.read_text(), flags=re.S)
    imported = re.findall(r"^\s*(?:from|import)\s+([A-Za-z_]\w*)", "\n".join(blocks), flags=re.M)
    missing = sorted({name for name in imported if importlib.util.find_spec(name) is None})
    if missing:
        pytest.skip(f"{page.name} needs {', '.join(missing)} (not installed)")
    namespace: dict = {}
    for i, block in enumerate(blocks):
        out = io.StringIO()
        with contextlib.redirect_stdout(out):
            exec(compile(block, f"{page.name} python block {i}", "exec"), namespace)
        printed = out.getvalue().splitlines()
        for line in stated_outputs(block):
            assert line in printed, f"{page.name} python block {i} states {line!r}, printed {printed}"


def stated_outputs(block: str) -> list[str]:
    """The outputs a block states: the comment lines ``# ...`` right below a ``print(...)``
    line (one or more in a row), without the ``# `` (each a printed line, exactly)."""
    out: list[str] = []
    after_print = False
    for line in block.splitlines():
        if after_print and line.startswith("# "):
            out.append(line[2:])
            continue
        after_print = line.lstrip().startswith("print(")
    return out


def test_stated_outputs_are_read():
    block = "print(1)\n# 1\nx = 2  # not output\nprint(x)\n# 2\n# 3\n\n# a remark\n"
    assert stated_outputs(block) == ["1", "2", "3"]
