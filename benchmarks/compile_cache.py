"""Cold vs warm JAX compilation cache: the same reproduction twice, in one run.

Runs ``flexdis reproduce TARGET --quick`` into two fresh folders with one fresh cache
folder (``FLEXDIS_CACHE_DIR``): the first run compiles every program and fills the cache,
the second loads them. Prints both wall clocks, their ratio, the per-group compile
times the trainer logged, and whether the two tables are byte-identical.

    python benchmarks/compile_cache.py [--target all] [--keep DIR]
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def run(target: str, out: Path, env: dict[str, str]) -> tuple[float, list[float], str]:
    t = time.perf_counter()
    proc = subprocess.run(["flexdis", "reproduce", target, "--quick", "--out", str(out)], env=env,
                          capture_output=True, text=True)
    wall = time.perf_counter() - t
    if proc.returncode:
        sys.exit(f"reproduce failed ({proc.returncode}):\n{proc.stderr[-3000:]}")
    log = proc.stdout + proc.stderr
    compiles = [float(x) for x in re.findall(r"compiled in ([0-9.]+) s", log)]
    return wall, compiles, log


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--target", default="all", choices=["table2", "fig2", "forces", "curves", "all"])
    ap.add_argument("--keep", type=Path, help="keep the two output folders and the cache here")
    args = ap.parse_args()
    root = args.keep or Path(tempfile.mkdtemp(prefix="flexdis-cache-bench-"))
    root.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ, FLEXDIS_CACHE_DIR=str(root / "cache"))
    env.pop("JAX_COMPILATION_CACHE_DIR", None)
    cold, c_cold, _ = run(args.target, root / "cold", env)
    warm, c_warm, _ = run(args.target, root / "warm", env)
    same = (root / "cold" / "table2.md").read_bytes() == (root / "warm" / "table2.md").read_bytes() \
        if (root / "cold" / "table2.md").exists() else None
    print(f"reproduce {args.target} --quick, load average {os.getloadavg()[0]:.1f}")
    print(f"  cold cache: {cold:7.1f} s wall, compile per group {', '.join(f'{c:.1f}' for c in c_cold)} s")
    print(f"  warm cache: {warm:7.1f} s wall, compile per group {', '.join(f'{c:.1f}' for c in c_warm)} s")
    print(f"  warm / cold = {warm / cold:.2f}; table2 identical: {same}")


if __name__ == "__main__":
    main()
