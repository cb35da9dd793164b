"""What the training losses (TensorBoard's ``train/*``) cost: one training chunk timed with
the metrics accumulated (the trainer's program) and with them dropped (the same program whose
output keeps the input's metrics, so XLA removes their computation), alternately, in one run.

    python benchmarks/tune_metrics_cost.py --algo ppo --seeds 8 --iters 4 --repeats 5

Prints the fastest time per chunk of each (the least disturbed on a shared machine), the median, and the ratios (with / without).
"""

from __future__ import annotations

import argparse
import statistics
import time

import jax
import jax.numpy as jnp

from flexdisassembly.agents.jax_backend.trainer import compiler_options, make_agent
from flexdisassembly.agents.run_config import RunConfig


def chunk_program(agent, iters: int, keep_metrics: bool, state, env_params, t0: int):
    def chunk(s):
        def body(c, i):
            return agent.iteration(c, t0 + i, env_params), None

        out, _ = jax.lax.scan(body, s, jnp.arange(iters, dtype=jnp.int32))
        return out if keep_metrics else out._replace(metrics=s.metrics)

    return jax.jit(jax.vmap(chunk)).lower(state).compile(compiler_options("chunk"))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--algo", default="ppo", choices=("ppo", "sac", "ddpg"))
    ap.add_argument("--seeds", type=int, default=8)
    ap.add_argument("--iters", type=int, default=4, help="iterations per chunk")
    ap.add_argument("--repeats", type=int, default=5)
    a = ap.parse_args()
    rc = RunConfig(algo=a.algo, scenario="OO", steps=10**6, seed=0, backend="jax")
    agent = make_agent(rc)
    params = agent.env.params
    state = jax.jit(jax.vmap(lambda k: agent.init(k, params)))(jax.random.split(jax.random.PRNGKey(0), a.seeds))
    t0 = getattr(agent, "train_from", 0)  # SAC/DDPG: past learning_starts, so every iteration updates
    progs = {m: chunk_program(agent, a.iters, m, state, params, t0) for m in (True, False)}
    times = {True: [], False: []}
    for _ in range(a.repeats):
        for m, prog in progs.items():
            t0 = time.perf_counter()
            jax.block_until_ready(prog(state))
            times[m].append(time.perf_counter() - t0)
    for name, f in (("fastest", min), ("median", statistics.median)):
        w, wo = f(times[True]), f(times[False])
        print(f"{a.algo}: {a.seeds} seeds x {a.iters} iterations per chunk, {a.repeats} repeats, {name}: "
              f"with metrics {w * 1e3:.1f} ms, without {wo * 1e3:.1f} ms, ratio {w / wo:.3f}")


if __name__ == "__main__":
    main()
