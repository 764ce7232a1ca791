"""The throughput benchmark (``bcast-bench --throughput``; the code is baselines/throughput.py).

python examples/throughput.py                   # the table, bench-out/throughput.json/.md; 1 min
python examples/throughput.py --out docs/bench  # the files in docs/bench instead
python examples/throughput.py --train-row       # row 5 too, minutes
"""

from __future__ import annotations

import sys

from baselines.bench import main

if __name__ == "__main__":
    raise SystemExit(main(["--throughput", *sys.argv[1:]]))
