"""The requires_* markers (tests/conftest.py): a module needing a missing package is collected
and its tests skip with the reason, naming where the package comes from."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_a_missing_package_skips_its_tests_with_the_reason():
    # matplotlib and sympy made unimportable in a fresh interpreter, then pytest on two modules
    # that need them (one marks the module, one imports sympy in a fixture)
    code = (
        "import sys\n"
        "sys.modules['matplotlib'] = None\n"
        "sys.modules['sympy'] = None\n"
        "import pytest\n"
        "sys.exit(pytest.main(['-q', '-rs', '-p', 'no:cacheprovider', '--strict-markers',\n"
        "                      'tests/test_plotting.py', 'tests/test_spr_oracle.py']))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr
    summary = out.stdout.strip().splitlines()[-1]
    m = re.fullmatch(r"=* ?(\d+) skipped(?:, \d+ deselected)? in [\d.]+s(?: \([\d:]+\))? ?=*", summary)
    assert m and int(m.group(1)) >= 20, summary  # every test skipped, none failed or errored
    assert "needs the `plot` extra (matplotlib is not installed)" in out.stdout
    assert (
        "needs sympy and mpmath (installed with torch, e.g. by the `rl` extra) (sympy is not installed)"
        in (out.stdout)
    )
