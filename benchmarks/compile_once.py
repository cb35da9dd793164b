"""Compilations of the main job, this checkout against another, cold cache each, in one run.

Runs ``flexdis reproduce all --quick`` alternately with this checkout's code and with a
baseline checkout's (``--baseline PATH``: its ``src`` goes first on ``PYTHONPATH``), each
into a fresh folder with a fresh compilation cache (``JAX_COMPILATION_CACHE_DIR``) and
JAX's compile log on. Prints, per run: wall clock, the load average before it, and per
algorithm the groups whose training programs were compiled, loaded from the persistent
cache or reused in-process, with the seconds the trainer logged; then whether the
tables of the two checkouts are byte-identical.

    python benchmarks/compile_once.py --baseline ../main [--pairs 2] [--keep DIR]

``parse(log)`` reads the same figures from a saved log (stderr of a ``reproduce`` run).
"""

from __future__ import annotations

import argparse
import filecmp
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TABLES = ("table2.csv", "table2.md", "fig2.csv", "fig2.md", "forces.md", "curves.md")
_GROUP = re.compile(r"^(sac|ddpg|ppo) \S+: \d+ seeds, (compiled|program reused from this process) in ([0-9.]+) s", re.M)
_XLA = re.compile(r"Finished XLA compilation of jit\((chunk_fn|init_fn|<lambda>)\) in ([0-9.]+) sec")


def parse(log: str) -> dict[str, dict[str, float]]:
    """Per algorithm: ``groups``, ``compiled`` (trainer compiled; the persistent cache may
    have served XLA's part), ``reused`` (in-process), ``compile_s`` (the trainer's
    seconds, summed); and under ``"xla"`` the XLA compilations of training programs
    (``count``, ``seconds``), whichever algorithm they belong to."""
    out: dict[str, dict[str, float]] = {}
    for algo, how, secs in _GROUP.findall(log):
        row = out.setdefault(algo, {"groups": 0, "compiled": 0, "reused": 0, "compile_s": 0.0})
        row["groups"] += 1
        row["reused" if how.startswith("program reused") else "compiled"] += 1
        row["compile_s"] += float(secs)
    xla = [float(s) for _, s in _XLA.findall(log)]
    out["xla"] = {"count": len(xla), "seconds": sum(xla)}
    return out


def run(src: Path, out: Path, cache: Path) -> tuple[float, str, str]:
    env = dict(os.environ, PYTHONPATH=str(src), JAX_COMPILATION_CACHE_DIR=str(cache), JAX_LOG_COMPILES="1")
    load = " ".join(Path("/proc/loadavg").read_text().split()[:3]) if Path("/proc/loadavg").exists() else "?"
    t = time.perf_counter()
    proc = subprocess.run(["flexdis", "reproduce", "all", "--quick", "--out", str(out)], env=env,
                          capture_output=True, text=True)
    wall = time.perf_counter() - t
    if proc.returncode:
        sys.exit(f"reproduce failed ({proc.returncode}):\n{proc.stderr[-3000:]}")
    return wall, load, proc.stdout + proc.stderr


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", type=Path, required=True, help="another checkout of the project (its src is used)")
    ap.add_argument("--pairs", type=int, default=1)
    ap.add_argument("--keep", type=Path, help="keep output folders and caches here")
    args = ap.parse_args()
    root = args.keep or Path(tempfile.mkdtemp(prefix="flexdis-compile-once-"))
    here = Path(__file__).resolve().parents[1] / "src"
    sources = {"baseline": (args.baseline / "src").resolve(), "this": here}
    for i in range(args.pairs):
        walls = {}
        for name, src in sources.items():
            wall, load, log = run(src, root / f"{name}{i}", root / f"cache-{name}{i}")
            walls[name] = wall
            print(f"{name} (pair {i + 1}): {wall:.1f} s wall clock, load average before {load}", flush=True)
            for algo, row in parse(log).items():
                print(f"  {algo}: {row}")
        print(f"pair {i + 1}: this / baseline = {walls['this'] / walls['baseline']:.2f}x", flush=True)
    for t in TABLES:
        same = filecmp.cmp(root / "baseline0" / t, root / "this0" / t, shallow=False)
        print(f"{t}: {'identical' if same else 'DIFFERENT'}")


if __name__ == "__main__":
    main()
