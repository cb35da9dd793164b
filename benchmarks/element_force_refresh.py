"""What refreshing the element's force inside an IK tick costs the MuJoCo robot env.

    python benchmarks/element_force_refresh.py [--rounds 5] [--steps 300]

``SimulatedArm`` holds the element's force for a 20 ms tick unless a joint is above
``FOLLOW_TORQUE_RATIO`` (0.9) of its torque limit, when it refreshes the force every
physics step (docs/robot.md, "Which elements the arm can extract"). This times three
settings of that threshold in one process, alternating in ``rounds``: never refresh
(2.0, the behaviour before), near saturation (0.9, now) and always (-1). Random actions
in [-1, 1] on the O scenario, 50-step episodes; control steps per CPU second
(``time.process_time``), medians over rounds and their ratio to "never".
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--steps", type=int, default=300)
    args = ap.parse_args()

    import flexdisassembly.robot.runtime as runtime
    from flexdisassembly.envs.mujoco_env import FlexibleExtractionMujocoEnv

    env = FlexibleExtractionMujocoEnv("O")

    def rate() -> float:
        rng = np.random.default_rng(0)
        env.reset(seed=1)
        t = time.process_time()
        for i in range(args.steps):
            _, _, term, trunc, _ = env.step(rng.uniform(-1, 1, 3))
            if term or trunc:
                env.reset(seed=i)
        return args.steps / (time.process_time() - t)

    settings = {"never (before)": 2.0, "near saturation (now)": runtime.FOLLOW_TORQUE_RATIO, "always": -1.0}
    rates: dict[str, list[float]] = {name: [] for name in settings}
    try:
        for _ in range(args.rounds):
            for name, threshold in settings.items():
                runtime.FOLLOW_TORQUE_RATIO = threshold
                rates[name].append(rate())
    finally:
        runtime.FOLLOW_TORQUE_RATIO = settings["near saturation (now)"]
    base = float(np.median(rates["never (before)"]))
    for name, values in rates.items():
        print(f"{name:22s} {np.median(values):6.0f} control steps per CPU second, ratio {np.median(values) / base:.2f}")


if __name__ == "__main__":
    main()
