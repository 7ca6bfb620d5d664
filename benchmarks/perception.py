"""One perception pass: scan + segmentation + tracking + constraints (docs/perception.md).

Run from the repository root: ``python -m benchmarks.perception --out DIR`` (or
``mpc-casadi bench perception --out DIR``, the same code). Target: median < 2 ms for 1000
beams and 10 pedestrians.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from mpc_casadi.bench.perception import main

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, help="output folder (default: a new temp folder)")
    parser.add_argument("--quick", action="store_true", help="few steps (smoke test)")
    args = parser.parse_args()
    out = args.out or Path(tempfile.mkdtemp(prefix="bench-perception-"))
    out.mkdir(parents=True, exist_ok=True)
    main(out, quick=args.quick)
    print(f"written to {out}")
