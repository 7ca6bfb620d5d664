"""Loop time against horizon for every backend (same as ``mpc-casadi bench horizon``).

    python benchmarks/horizon.py OUT_DIR [--quick]

Writes OUT_DIR/horizon.csv, horizon.md and horizon.png. Install the ``peers`` extra
(do-mpc) to include do-mpc in the same run.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from mpc_casadi.bench.horizon import main

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path)
    parser.add_argument("--quick", action="store_true", help="N in {5, 10}, 40 steps")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    main(args.out, quick=args.quick)
    print(f"wrote {args.out}")
