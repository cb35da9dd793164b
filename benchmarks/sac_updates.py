"""SAC's gradient updates against the FLOP bound of this core, in one run.

The paper-size protocol's SAC groups are bound by the arithmetic of their gradient
updates (50 seeds x 37,500 updates of batch 256 per group). This script measures, on
one XLA thread:

* ``flops/update``: XLA's own count (``cost_analysis``) for one vmapped update of all
  seeds, divided by the seeds: the shipped SAC config (Table 1), the shipped networks;
* ``update rate``: updates/s of a compiled ``lax.scan`` over ``--iters`` updates of
  ``--seeds`` seeds, replay sampling and observation normalisation included, as the
  trainer runs them (no env steps);
* the **FLOP bound** of those updates: the same FLOPs at the rate this core reaches on
  the update's largest matrix product alone (a ``(seeds, batch, hidden) x (seeds,
  hidden, hidden)`` batched product in a scan), and, for context, on a large square
  product (the core's practical peak).

Prints the ratio ``update time / bound time`` (1.0 = every FLOP at the matrix-product
rate). ``--profile`` also traces one timed call with JAX's profiler and prints where
the update's time goes (matrix products, fused elementwise kernels, the loops of the
threefry random-number generator, copies). Run it on an otherwise idle core
(``taskset -c 1``), nothing else training:

    taskset -c 1 python benchmarks/sac_updates.py [--seeds 10] [--iters 300] [--profile] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

os.environ.setdefault("XLA_FLAGS", "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1")


def _timed(fn, *args, repeats: int = 3) -> float:
    """Best wall-clock seconds of ``fn(*args)`` (after one warm-up call)."""
    import jax

    jax.block_until_ready(fn(*args))
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*args))
        best = min(best, time.perf_counter() - t0)
    return best


def _matmul_rate(batch: int, m: int, k: int, n: int, iters: int) -> float:
    """GFLOP/s of ``iters`` chained ``(batch, m, k) x (batch, k, n)`` products."""
    import jax
    import jax.numpy as jnp

    a = jax.random.normal(jax.random.PRNGKey(0), (batch, m, k), jnp.float32)
    w = jax.random.normal(jax.random.PRNGKey(1), (batch, k, n), jnp.float32) / k**0.5

    @jax.jit
    def run(a, w):
        def body(x, _):
            y = jnp.einsum("bmk,bkn->bmn", x, w)
            return y[..., :k] if n >= k else jnp.pad(y, ((0, 0), (0, 0), (0, k - n))), None

        return jax.lax.scan(body, a, None, length=iters)[0]

    s = _timed(run, a, w)
    return 2.0 * batch * m * k * n * iters / s / 1e9


def _profile(run, *args) -> dict[str, float]:
    """Share of the traced kernel time per kind of XLA:CPU operation, one call of ``run``."""
    import collections
    import glob
    import gzip
    import tempfile

    import jax

    with tempfile.TemporaryDirectory() as tmp:
        with jax.profiler.trace(tmp, create_perfetto_trace=True):
            jax.block_until_ready(run(*args))
        with gzip.open(glob.glob(f"{tmp}/**/perfetto_trace.json.gz", recursive=True)[0]) as f:
            trace = json.load(f)
    events = trace["traceEvents"] if isinstance(trace, dict) else trace
    kinds: collections.Counter = collections.Counter()
    for e in events:
        name = e.get("name", "")
        if e.get("ph") != "X" or name.startswith(("ThunkExecutor", "$", "Pjit", "Common", "end:")) or name[:1].isupper():
            continue
        kind = ("matrix products" if name.startswith("dot") else "fused elementwise" if "fusion" in name
                else "loops (threefry RNG)" if name.startswith("while") else "copies" if name.startswith("copy") else "other")
        kinds[kind] += e.get("dur", 0)
    total = sum(kinds.values()) or 1
    return {k: v / total for k, v in kinds.most_common()}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=None, help="seeds per call (default: the trainer's, 10)")
    ap.add_argument("--iters", type=int, default=300, help="updates per timed call (default 300)")
    ap.add_argument("--profile", action="store_true", help="also print where the update's time goes")
    ap.add_argument("--json", help="also write the figures to this JSON file")
    args = ap.parse_args(argv)
    if args.seeds is None:
        from flexdisassembly.agents.jax_backend.trainer import SEEDS_PER_CALL

        args.seeds = SEEDS_PER_CALL["sac"]
    if args.seeds < 1 or args.iters < 1:
        ap.error("--seeds and --iters: must be >= 1")

    import jax
    import jax.numpy as jnp

    from flexdisassembly.agents.jax_backend.replay import replay_add
    from flexdisassembly.agents.jax_backend.trainer import compiler_options, make_agent
    from flexdisassembly.agents.run_config import RunConfig

    rc = RunConfig(algo="sac", scenario="OO", steps=300_000, seed=0, backend="jax")
    agent = make_agent(rc)
    n, bs = args.seeds, agent.batch_size
    seeds = jnp.arange(n, dtype=jnp.uint32)
    ep = agent.env.params
    state = jax.jit(jax.vmap(lambda s: agent.init(jax.random.PRNGKey(s), ep)))(seeds)
    # a replay buffer with 10,000 random transitions per seed (what is sampled does not change the FLOPs)
    fill = 10_000 // agent.n_envs
    key = jax.random.PRNGKey(7)
    od, ad = agent.env.obs_dim, agent.env.action_dim

    def filled(s, k):
        def add(r, i):
            ks = jax.random.split(jax.random.fold_in(k, i), 3)
            o = jax.random.normal(ks[0], (agent.n_envs, od))
            a = jax.random.uniform(ks[1], (agent.n_envs, ad), minval=-1, maxval=1)
            return replay_add(r, i, o, a, jax.random.normal(ks[2], (agent.n_envs,)), o, jnp.zeros(agent.n_envs, bool)), None

        return s._replace(replay=jax.lax.scan(add, s.replay, jnp.arange(fill))[0])

    state = jax.jit(jax.vmap(filled))(state, jax.random.split(key, n))
    t_last = jnp.asarray(fill - 1, jnp.int32)

    def updates(s, k):
        def body(learner, kk):
            return agent.replay_update(learner, s.replay, s.rms, t_last, kk)[0], None

        return jax.lax.scan(body, s.learner, jax.random.split(k, args.iters))[0]

    keys = jax.random.split(jax.random.PRNGKey(11), n)
    t0 = time.perf_counter()
    run = jax.jit(jax.vmap(updates)).lower(state, keys).compile(compiler_options("chunk"))
    compile_s = time.perf_counter() - t0
    secs = _timed(run, state, keys)
    updates_per_s = n * args.iters / secs

    single = jax.jit(jax.vmap(lambda s, k: agent.replay_update(s.learner, s.replay, s.rms, t_last, k)[0])).lower(state, keys).compile()
    cost = single.cost_analysis()
    cost = cost[0] if isinstance(cost, list) else cost
    flops = float(cost["flops"]) / n
    achieved = flops * updates_per_s / 1e9

    h = max(agent.net_arch)
    shape_rate = _matmul_rate(n, bs, h, h, 2000)
    peak_rate = _matmul_rate(1, 1024, 1024, 1024, 20)
    out = {
        "seeds": n, "batch_size": bs, "net_arch": agent.net_arch, "iters": args.iters,
        "flops_per_update": flops, "updates_per_s": updates_per_s, "achieved_gflops": achieved,
        "matmul_shape": [n, bs, h, h], "matmul_shape_gflops": shape_rate, "square_1024_gflops": peak_rate,
        "ratio_to_shape_bound": shape_rate / achieved, "ratio_to_square_peak": peak_rate / achieved,
        "compile_s": compile_s, "load_avg": os.getloadavg()[0],
        "paper_group_minutes": 50 * 37_500 / updates_per_s / 60,
    }
    print(f"SAC update ({n} seeds, batch {bs}, {agent.net_arch}): {flops / 1e6:.1f} MFLOP per update and seed (XLA count)")
    print(f"  measured: {updates_per_s:,.0f} updates/s = {achieved:.1f} GFLOP/s (compiled in {compile_s:.1f} s)")
    print(f"  bound, the update's largest product {out['matmul_shape']}: {shape_rate:.1f} GFLOP/s "
          f"-> updates at {out['ratio_to_shape_bound']:.2f}x the bound")
    print(f"  context, a 1024^3 product: {peak_rate:.1f} GFLOP/s ({out['ratio_to_square_peak']:.2f}x)")
    print(f"  a paper-size SAC group (50 seeds x 37,500 updates) at this rate: {out['paper_group_minutes']:.1f} min "
          f"of updates; load average {out['load_avg']:.2f}")
    if args.profile:
        out["profile"] = _profile(run, state, keys)
        print("  where the time goes (traced kernels): " + ", ".join(f"{k} {100 * v:.0f} %" for k, v in out["profile"].items()))
    if args.json:
        from flexdisassembly.io import atomic_write_text

        atomic_write_text(args.json, json.dumps(out, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
