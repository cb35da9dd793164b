"""Start-up cost of the CLI and the package: one source tree against another, in one run.

    python benchmarks/cli_startup.py SRC_A SRC_B [--runs 15]

SRC_A and SRC_B are ``src`` folders (e.g. this checkout's and one from
``git archive <commit> src | tar -x -C DIR``). For each case, a fresh interpreter with
``PYTHONPATH=SRC`` runs it; A and B alternate, so machine load hits both alike. Prints
the median and minimum wall time per case and B's median over A's, then, per tree, how
many modules each case leaves in ``sys.modules`` (and how many of them are the
package's) and which heavy optional packages
(none expected: each command imports them when it runs).

Cases: ``import flexdisassembly``; ``import flexdisassembly.physics.force``; ``flexdis --help`` (builds every command's parser);
``flexdis pretrained`` (the same, then lists the shipped agents).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time

HEAVY = ("jax", "torch", "mujoco", "matplotlib", "stable_baselines3", "optuna", "ray", "rclpy", "onnx", "onnxruntime")
CASES = {
    "import flexdisassembly": "import flexdisassembly",
    "import ...physics.force": "import flexdisassembly.physics.force",
    "flexdis --help": "from flexdisassembly.cli.main import main\ntry:\n    main(['--help'])\nexcept SystemExit:\n    pass",
    "flexdis pretrained": "from flexdisassembly.cli.main import main\nmain(['pretrained'])",
}
REPORT = ("\nimport sys\nprint(len(sys.modules), len([m for m in sys.modules if m.split('.')[0] == 'flexdisassembly']), "
          "' '.join(sorted(m for m in %r if m in sys.modules)), file=sys.stderr)")


def _run(code: str, src: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": src}
    return subprocess.run([sys.executable, "-c", code], env=env, check=True, stdout=subprocess.DEVNULL,
                          stderr=subprocess.PIPE, text=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("src_a")
    ap.add_argument("src_b")
    ap.add_argument("--runs", type=int, default=15)
    args = ap.parse_args()
    if args.runs < 1:
        ap.error(f"--runs: {args.runs} is out of range; allowed: >= 1")
    srcs = {"A": args.src_a, "B": args.src_b}
    times: dict[tuple[str, str], list[float]] = {(c, s): [] for c in CASES for s in srcs}
    for _ in range(args.runs):
        for case, code in CASES.items():
            for s, src in srcs.items():
                t = time.perf_counter()
                _run(code, src)
                times[(case, s)].append(time.perf_counter() - t)
    print(f"A = {args.src_a}\nB = {args.src_b}\n{args.runs} runs each, wall time of a fresh interpreter")
    for case in CASES:
        med = {s: statistics.median(times[(case, s)]) for s in srcs}
        cells = "  ".join(f"{s}: median {med[s] * 1000:4.0f} ms (min {min(times[(case, s)]) * 1000:4.0f})" for s in srcs)
        print(f"{case:24s} {cells}  B/A {med['B'] / med['A']:.2f}")
    for case, code in CASES.items():
        for s, src in srcs.items():
            n, own, *heavy = _run(code + REPORT % (HEAVY,), src).stderr.strip().splitlines()[-1].split(" ")
            print(f"{case:24s} {s}: {n} modules ({own} of the package), heavy: {' '.join(heavy).strip() or 'none'}")


if __name__ == "__main__":
    main()
