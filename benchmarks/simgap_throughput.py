"""Robust (perturbed) against plain env throughput: the JAX env's compiled, vmapped loop
and the native vector env, on the task of ``ppo_robust`` (or ``ppo_robust_motion``:
``--task motion``, the robot's identified sensor) and on the clean task.

    python benchmarks/simgap_throughput.py [--envs 4096] [--repeats 5] [--task robust|motion] [--json FILE]

Clean and robust runs alternate ``--repeats`` times in one process (the median of each
is kept), so a shared machine's load moves both alike; the ratio is the figure to read.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

ROBUST = {"force_noise_std": [0.0, 2.0], "force_bias_std": [0.0, 1.0], "force_lag": [0.0, 0.5],
          "friction_force": [0.0, 2.0]}
#: ppo_robust_motion's task (the identified robot sensor, with its motion term).
MOTION = {"force_noise_std": [0.0, 2.0], "force_bias_std": [0.0, 1.0], "force_lag": [0.0, 0.1],
          "force_motion_gain": [-60.0, -20.0], "tracking_gain": [0.98, 1.0]}
STEPS = 200


def jax_runner(task: dict, n: int):
    import jax
    import jax.numpy as jnp

    from flexdisassembly.envs.jax_env import JaxExtractionEnv

    env = JaxExtractionEnv("k=10:1500,phi=-90:90", **task)

    @jax.jit
    def run(key):
        keys = jax.random.split(key, n)
        _, state = jax.vmap(env.reset)(keys)

        def body(carry, i):
            state, key = carry
            key, k_a, k_r = jax.random.split(key, 3)
            actions = jax.random.uniform(k_a, (n, 3), jnp.float32, -1.0, 1.0)
            _, state, reward, *_ = jax.vmap(env.step_autoreset)(jax.random.split(k_r, n), state, actions)
            return (state, key), reward.sum()

        (_, _), rewards = jax.lax.scan(body, (state, key), jnp.arange(STEPS))
        return rewards.sum()

    run(jax.random.PRNGKey(0)).block_until_ready()  # compile
    return lambda: run(jax.random.PRNGKey(1)).block_until_ready()


def numpy_runner(task: dict, n: int):
    import numpy as np

    from flexdisassembly.envs.vector import FlexibleExtractionVectorEnv

    env = FlexibleExtractionVectorEnv(n, "k=10:1500,phi=-90:90", **task)
    env.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-1, 1, (8, n, 3))

    def run():
        for i in range(STEPS):
            env.step(actions[i % 8])
    return run


def timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--envs", type=int, default=4096)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--task", choices=("robust", "motion"), default="robust")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    task = ROBUST if args.task == "robust" else MOTION
    out = {"envs": args.envs, "steps": STEPS, "robust_task": task}
    for name, make in (("jax", jax_runner), ("numpy_vector", numpy_runner)):
        clean, robust = make({}, args.envs), make(task, args.envs)
        times = {"clean": [], "robust": []}
        for _ in range(args.repeats):
            times["clean"].append(timed(clean))
            times["robust"].append(timed(robust))
        rate = {k: args.envs * STEPS / statistics.median(v) for k, v in times.items()}
        out[name] = {"clean_steps_per_s": rate["clean"], "robust_steps_per_s": rate["robust"],
                     "robust_over_clean": rate["robust"] / rate["clean"]}
        print(f"{name}: clean {rate['clean']:,.0f} env-steps/s, robust {rate['robust']:,.0f} env-steps/s, "
              f"robust / clean {rate['robust'] / rate['clean']:.2f}")
    if args.json:
        from flexdisassembly.io import atomic_write_json

        atomic_write_json(args.json, out)


if __name__ == "__main__":
    main()
