"""Train every seed of one (algorithm, scenario, configuration) in ONE compiled program.

:func:`train_seeds` builds the agent for the shared configuration (any
:class:`~.interface.JaxAgent`, from its typed config), ``jax.vmap``-s its
``init`` and its training iteration over the seeds, and runs the iterations in chunks
of one logging interval each: a chunk is a ``jax.lax.scan`` over iterations inside one
``jax.jit``-compiled, vmapped function (compiled once; the iteration index is shared by
all seeds, so warm-up switches are real branches, not masks).

Compile once: what differs between the groups of an experiment (the training scenario's
ranges, the reward variant and ``k_ref``: :class:`~flexdisassembly.envs.jax_env.EnvParams`;
the seeds) is an *argument* of the compiled programs, not a constant of them, so every
group whose algorithm, agent config, budget, seed count and remaining task settings agree
runs the same two executables (one pair per algorithm in ``flexdis reproduce``), compiled
with the cheap XLA options of :data:`CPU_COMPILER_OPTIONS`. This process keeps them
(:func:`program_stats` counts compilations and reuses); other processes load them from JAX's persistent compilation cache
(:mod:`.compile_cache`), whose key is the program text, now identical across those groups. Between chunks the
trainer logs the learning curve and, every ``checkpoint_every_s`` seconds, saves each
seed's full training state into its run folder so an interrupted run resumes from the
last checkpoint (``jax_checkpoint.npz``, removed when the run finishes).

Populations: an agent's ``DATA_KEYS`` hyperparameters (PPO's learning rate, gamma,
gae_lambda, clip_range, ent_coef, vf_coef, max_grad_norm; SAC's learning rate, gamma, tau;
DDPG's and its action noise) are data of its training state too, so runs that differ
only in them and the seed train in one program (``flexdis tune
--backend jax``); ``on_chunk`` lets the caller look at every run's policy between chunks
and stop the group (pruning).

Each seed's run folder follows the contract of :mod:`flexdisassembly.agents.run_folder`:
``run.yaml``, ``policy.npz``, ``curve.csv`` and, last and atomically, ``result.json``
(the schema both backends write).
"""

from __future__ import annotations

import dataclasses
import io
import json
import math
import time
from collections import Counter
from contextlib import ExitStack
from pathlib import Path
from typing import Any, Callable

import jax
import jax.numpy as jnp
import numpy as np

from flexdisassembly.agents.curve import write_rows as _write_curve
from flexdisassembly.agents.jax_backend.common import metrics_clear, stats_clear
from flexdisassembly.agents.jax_backend.compile_cache import enable_compilation_cache, last_compile_s, record_compile_s
from flexdisassembly.agents.jax_backend.ddpg import DDPG
from flexdisassembly.agents.jax_backend.feature_env import wrap_env
from flexdisassembly.agents.jax_backend.interface import JaxAgent
from flexdisassembly.agents.jax_backend.ppo import PPO
from flexdisassembly.agents.jax_backend.sac import SAC
from flexdisassembly.agents.jax_backend.tb_log import ScalarLogs
from flexdisassembly.agents.run_config import RunConfig
from flexdisassembly.agents.run_folder import (
    CURVE_COLUMNS,
    CURVE_FILE,
    JAX_CHECKPOINT_FILE,
    POLICY_FILE,
    RUN_FILE,
    check_same_run,
    is_finished,
    make_result,
    read_result,
    write_result,
)
from flexdisassembly.envs.jax_env import JaxExtractionEnv
from flexdisassembly.io import atomic_write_bytes
from flexdisassembly.progress import Progress
from flexdisassembly.rewards import DEFAULT_K_REF
from flexdisassembly.runlock import folder_lock

#: The agents, each implementing :class:`~.interface.JaxAgent` and built from its ``Config``.
AGENTS = {"sac": SAC, "ddpg": DDPG, "ppo": PPO}
CHECKPOINT_FILE = JAX_CHECKPOINT_FILE
DEFAULT_CHECKPOINT_EVERY_S = 600.0
#: How the saved actor turns an observation into an action (read by the policy adapter).
POLICY_KIND = {
    "sac": ("relu", "tanh"),  # tanh of the Gaussian mean
    "ddpg": ("relu", "tanh"),
    "ppo": ("tanh", "clip"),  # Gaussian mean clipped to the action box
}


#: Compiled (init, chunk) programs of this process, by :func:`program_key`.
_PROGRAMS: dict[str, tuple[Any, Any]] = {}
_STATS: dict[str, Counter] = {"compiled": Counter(), "reused": Counter()}


#: XLA:CPU compiler options of the two programs (measured in docs/benchmarks.md, "Compile
#: once", XLA options). The initialisation runs once, so it is compiled without LLVM's
#: optimisation passes (level 0); the training chunk at level 1 compiles faster than XLA's
#: default level 2 and trains as fast (the matrix products are library calls either way).
#: Other backends get XLA's defaults.
CPU_COMPILER_OPTIONS = {
    "init": {"xla_backend_optimization_level": 0},
    "chunk": {"xla_backend_optimization_level": 1},
}


#: Seeds per call of the compiled programs, per algorithm (measured in docs/benchmarks.md,
#: "Compile once", seed calls): SAC and DDPG train 50 seeds faster as 5 calls of 10, whose
#: ``(seeds, 256, 64)`` activations of the batch-256 updates stay in the core's cache; PPO,
#: whose minibatches are 64, is fastest with all seeds in one call.
SEEDS_PER_CALL = {"sac": 10, "ddpg": 10, "ppo": 64}


def seed_groups(n: int, per_call: int) -> tuple[int, list[list[int]]]:
    """``(size, groups)``: seed indices ``0..n-1`` in as few calls of at most ``per_call``
    as possible, all of one ``size`` (one compiled program); the last group is padded
    with copies of its last index (trained again, never saved)."""
    if n < 1 or per_call < 1:
        raise ValueError(f"seed_groups: n and per_call must be >= 1, got {n} and {per_call}")
    calls = -(-n // per_call)
    size = -(-n // calls)
    idx = list(range(n)) + [n - 1] * (calls * size - n)
    return size, [idx[i * size:(i + 1) * size] for i in range(calls)]


def _merge(states: list[Any], n: int) -> Any:
    """The groups' states as one state of the ``n`` seeds, in order (padding dropped)."""
    if len(states) == 1 and jax.tree_util.tree_leaves(states[0])[0].shape[0] == n:
        return states[0]
    return jax.tree_util.tree_map(lambda *xs: jnp.concatenate(xs)[:n], *states)


def _split(state: Any, groups: list[list[int]]) -> list[Any]:
    """Inverse of :func:`_merge`: each group's state (padding copied from its seed)."""
    return [jax.tree_util.tree_map(lambda x: x[jnp.asarray(g)], state) for g in groups]


def compiler_options(program: str) -> dict[str, Any] | None:
    """XLA options for ``program`` (``init`` or ``chunk``) on this process's backend."""
    return dict(CPU_COMPILER_OPTIONS[program]) if jax.default_backend() == "cpu" else None


def data_keys(algo: str) -> tuple[str, ...]:
    """The hyperparameters of ``algo`` that are data of its programs (``DATA_KEYS``): runs that
    differ only in them (and the seed) train in one program, as a population."""
    return tuple(getattr(AGENTS[algo], "DATA_KEYS", ()))


def structure(rc: RunConfig) -> dict[str, Any]:
    """``rc``'s hyperparameters without its :func:`data_keys`: what its program is built from."""
    return {k: v for k, v in rc.hyperparameters.items() if k not in data_keys(rc.algo)}


def program_key(rc: RunConfig, n_seeds: int, iters_per_chunk: int) -> str:
    """What the compiled programs of ``rc`` depend on: everything but the seeds, the
    training scenario and the reward variant / ``k_ref`` (which are their arguments), and
    the numeric hyperparameters of :func:`data_keys` (data of the state)."""
    task = dataclasses.replace(rc.task, reward="adaptive", k_ref=DEFAULT_K_REF)
    static = {"algo": rc.algo, "steps": rc.steps, "hyperparameters": structure(rc),
              "task": dataclasses.asdict(task), "seeds": n_seeds, "iters_per_chunk": iters_per_chunk,
              "compiler_options": {p: compiler_options(p) for p in CPU_COMPILER_OPTIONS}}
    return json.dumps(static, sort_keys=True, default=repr)


def program_stats() -> dict[str, dict[str, int]]:
    """Per algorithm, how many training programs this process compiled (``compiled``) and
    how many groups reused one already compiled (``reused``)."""
    return {k: dict(v) for k, v in _STATS.items()}


def clear_programs() -> None:
    """Forget this process's compiled programs and counts (tests; frees memory)."""
    _PROGRAMS.clear()
    for c in _STATS.values():
        c.clear()


def _programs(agent: JaxAgent, rc0: RunConfig, n: int, iters_per_chunk: int, seeds, hp, env_params):
    """The group's compiled ``init(seeds, hp, env_params)`` and ``chunk(state, t0, env_params)``:
    this process's if it compiled them for an equal :func:`program_key`, else compiled now
    (the persistent cache may serve XLA's part). Returns ``(init, chunk, reused)``."""
    key = program_key(rc0, n, iters_per_chunk)
    if key in _PROGRAMS:
        _STATS["reused"][rc0.algo] += 1
        return (*_PROGRAMS[key], True)
    total_iters = agent.total_iters

    def init_fn(seeds, hp, env_params):
        if not hp:  # an agent without data hyperparameters
            return jax.vmap(lambda s: agent.init(jax.random.PRNGKey(s), env_params))(seeds)
        return jax.vmap(lambda s, h: agent.init(jax.random.PRNGKey(s), env_params, h))(seeds, hp)

    def chunk_fn(state, t0, env_params):
        state = state._replace(stats=stats_clear(state.stats), metrics=metrics_clear(state.metrics))

        def body(s, i):
            t = t0 + i
            s = jax.lax.cond(t < total_iters, lambda s: agent.iteration(s, t, env_params), lambda s: s, s)
            return s, None

        state, _ = jax.lax.scan(body, state, jnp.arange(iters_per_chunk, dtype=jnp.int32))
        return state

    init = jax.jit(init_fn).lower(seeds, hp, env_params).compile(compiler_options("init"))
    chunk = (
        jax.jit(jax.vmap(chunk_fn, in_axes=(0, None, None)), donate_argnums=0)
        .lower(init(seeds, hp, env_params), jnp.asarray(0, jnp.int32), env_params)
        .compile(compiler_options("chunk"))
    )
    _PROGRAMS[key] = (init, chunk)
    _STATS["compiled"][rc0.algo] += 1
    return init, chunk, False


def default_log_every(steps: int) -> int:
    """Learning-curve interval (env steps per seed): the SB3 backend's rule."""
    return max(1_000, min(10_000, steps // 50))


def make_agent(rc: RunConfig) -> JaxAgent:
    """The agent of ``rc``: its typed config (:mod:`.configs`), on the env seen through its features."""
    env = wrap_env(JaxExtractionEnv(rc.scenario, rc.task), rc.hyperparameters)
    cls = AGENTS[rc.algo]
    return cls(cls.Config.from_hyperparameters(rc.hyperparameters), env, rc.steps)


def member_hp(run_configs: list[RunConfig], groups: list[list[int]]) -> list[dict[str, Any]]:
    """Per call group, the members' data hyperparameters stacked (``{}``: the agent has none)."""
    cls = AGENTS[run_configs[0].algo]
    if not data_keys(run_configs[0].algo):
        return [{} for _ in groups]
    each = [cls.hp_data(cls.Config.from_hyperparameters(rc.hyperparameters)) for rc in run_configs]
    return [{k: jnp.asarray(np.stack([each[i][k] for i in g])) for k in each[0]} for g in groups]


def _check_group(run_configs: list[RunConfig], run_dirs: list[Path]) -> None:
    if not run_configs:
        raise ValueError("train_seeds: no run configs given")
    if len(run_configs) != len(run_dirs):
        raise ValueError(f"train_seeds: {len(run_configs)} configs but {len(run_dirs)} run folders")
    def shared(rc):  # what the group shares: all but the seed and the data hyperparameters
        d = rc.to_dict()
        d.pop("seed")
        d["hyperparameters"] = structure(rc)
        return d

    base = shared(run_configs[0])
    for rc in run_configs:
        if rc.backend != "jax":
            raise ValueError(f"backend: train_seeds trains backend 'jax' runs, got {rc.backend!r}")
        if shared(rc) != base:
            raise ValueError("train_seeds: the run configs must be identical except for the seed and the hyperparameters "
                             f"{', '.join(data_keys(rc.algo)) or '(none for this algorithm)'}")
    seeds = [rc.seed for rc in run_configs]
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"train_seeds: seeds must be distinct, got {seeds}")
    if len({str(Path(d).resolve()) for d in run_dirs}) != len(run_dirs):
        raise ValueError("train_seeds: run folders must be distinct")


def _save_checkpoint(run_dirs, state, chunk_done: int, curves, cfgs) -> None:
    leaves = jax.tree_util.tree_leaves(jax.device_get(state))
    for i, d in enumerate(run_dirs):
        buf = io.BytesIO()
        np.savez(
            buf,
            chunk_done=np.asarray(chunk_done),
            seed=np.asarray(cfgs[i].seed),
            curve=np.asarray(curves[i], dtype=np.float64).reshape(-1, len(CURVE_COLUMNS)),
            **{f"leaf{j}": np.asarray(leaf[i]) for j, leaf in enumerate(leaves)},
        )
        atomic_write_bytes(Path(d) / CHECKPOINT_FILE, buf.getvalue())


def checkpoint_chunk(run_dir: str | Path) -> int | None:
    """The chunk a run folder's checkpoint was saved after (None: no checkpoint, or unreadable)."""
    try:
        with np.load(Path(run_dir) / CHECKPOINT_FILE) as f:
            return int(f["chunk_done"])
    except (OSError, KeyError, ValueError):
        return None


def _load_checkpoint(run_dirs, state, cfgs):
    """``(state, chunk_done, curves)`` if every seed has a checkpoint of the same chunk."""
    paths = [Path(d) / CHECKPOINT_FILE for d in run_dirs]
    if not all(p.is_file() for p in paths):
        return None
    for d, rc in zip(run_dirs, cfgs):
        if not (Path(d) / RUN_FILE).is_file() or not RunConfig.load(d).same_run(rc):
            return None
    files = [np.load(p) for p in paths]
    chunks = {int(f["chunk_done"]) for f in files}
    if len(chunks) != 1 or any(int(f["seed"]) != rc.seed for f, rc in zip(files, cfgs)):
        return None
    leaves, treedef = jax.tree_util.tree_flatten(state)
    if any(sum(1 for k in f.files if k.startswith("leaf")) != len(leaves) for f in files):
        return None  # a state of another layout (an older version): start afresh
    restored = []
    for j, leaf in enumerate(leaves):
        stacked = np.stack([f[f"leaf{j}"] for f in files])
        if stacked.shape != leaf.shape:
            return None
        restored.append(jnp.asarray(stacked, dtype=leaf.dtype))
    curves = [[tuple(row) for row in f["curve"]] for f in files]
    return jax.tree_util.tree_unflatten(treedef, restored), chunks.pop(), curves


def policy_kind(algo: str, normalize: bool, features: dict[str, Any] | None = None) -> dict[str, np.ndarray]:
    """The kind keys of ``policy.npz``. ``features``: the agent config's features spec,
    stored as JSON ("" for the paper observation)."""
    activation, squash = POLICY_KIND[algo]
    spec = json.dumps(features, sort_keys=True) if features and features.get("type", "paper") != "paper" else ""
    return {"algo": np.asarray(algo), "activation": np.asarray(activation), "squash": np.asarray(squash),
            "normalize_observations": np.asarray(normalize), "features": np.asarray(spec)}


def _policies(agent: JaxAgent, rc0: RunConfig, state: Any) -> list[dict[str, np.ndarray]]:
    """Every run's ``policy.npz`` arrays, kind keys included (what :func:`save_policy` writes)."""
    arrays = jax.device_get(jax.vmap(agent.policy)(state))
    n = next(iter(arrays.values())).shape[0]
    kind = policy_kind(rc0.algo, agent.normalize_obs, rc0.hyperparameters.get("features"))
    return [{**kind, **{k: np.asarray(v[i]) for k, v in arrays.items()}} for i in range(n)]


def save_policy(path: Path, algo: str, arrays: dict[str, np.ndarray], normalize: bool,
                features: dict[str, Any] | None = None) -> None:
    """Write ``policy.npz``: the agent's ``arrays`` and :func:`policy_kind`'s keys."""
    buf = io.BytesIO()
    np.savez(buf, **policy_kind(algo, normalize, features), **{k: np.asarray(v) for k, v in arrays.items()})
    atomic_write_bytes(path, buf.getvalue())


def train_seeds(
    run_configs: list[RunConfig],
    run_dirs: list[str | Path],
    *,
    log_every: int | None = None,
    checkpoint_every_s: float = DEFAULT_CHECKPOINT_EVERY_S,
    progress: bool | Callable[[str], None] | None = None,
    checkpoint_every: int | None = None,
    on_chunk: Callable[[int, list[dict[str, np.ndarray]]], bool] | None = None,
) -> list[dict[str, Any] | None]:
    """Train all ``run_configs`` (identical except ``seed`` and the :func:`data_keys`
    hyperparameters) in one jit+vmap program.

    Writes each seed's run folder (``run.yaml``, ``policy.npz``, ``curve.csv``,
    ``result.json``) and returns the results, in order. Finished runs (``result.json``
    present) are not retrained: their results are returned as they are, and the others
    are trained together. ``log_every``: env steps per seed between learning-curve rows
    (default: the SB3 backend's interval). ``progress``: None, the bar reports (nested in a
    job's progress when run as one, :func:`flexdisassembly.progress.nested`); False silences it
    (a tuning trial); a callable gets a line per chunk instead of the bar (a hook for tests).
    ``checkpoint_every``: env steps per seed between checkpoints (the SB3 backend's
    meaning, checked at the end of each chunk); None: every ``checkpoint_every_s`` seconds.
    One writer per run folder (:mod:`flexdisassembly.runlock`).
    ``on_chunk(step, policies)``: called after each chunk but the last with the step per run
    and each run's current ``policy.npz`` arrays (kind keys included), in order;
    returning False stops the group there: every result is None and nothing more is saved than
    that chunk's checkpoint (when one was due, so every chunk with ``checkpoint_every=1``), from
    which the caller may go on with any subset of the runs as a smaller group (tuning compaction:
    the survivors of a pruning, :mod:`flexdisassembly.tuning.population`).
    """
    run_dirs = [Path(d) for d in run_dirs]
    _check_group(run_configs, run_dirs)
    with ExitStack() as locks:
        for d in run_dirs:
            locks.enter_context(folder_lock(d))
        return _train_seeds_locked(run_configs, run_dirs, log_every, checkpoint_every_s, progress, checkpoint_every,
                                   on_chunk)


def _train_seeds_locked(run_configs, run_dirs, log_every, checkpoint_every_s, progress, checkpoint_every, on_chunk):
    for rc, d in zip(run_configs, run_dirs):
        check_same_run(d, rc)
    todo = [i for i, d in enumerate(run_dirs) if not is_finished(d)]
    results: list[Any] = [None if i in todo else read_result(d) for i, d in enumerate(run_dirs)]
    if todo:
        trained = _train_group([run_configs[i] for i in todo], [run_dirs[i] for i in todo], log_every,
                               checkpoint_every_s, progress, checkpoint_every, on_chunk)
        for i, r in zip(todo, trained):
            results[i] = r
    return results


@dataclasses.dataclass
class _Group:
    """A group being trained: its agent, compiled chunk, per-call states and progress so far."""

    run_configs: list[RunConfig]
    run_dirs: list[Path]
    agent: Any
    iters_per_chunk: int
    n_chunks: int
    groups: list[list[int]]
    size: int
    states: list[Any]
    compiled: Any
    env_params: Any
    bar: Progress
    t_start: float
    compile_s: float
    chunk_done: int = 0
    curves: list[list[tuple]] = dataclasses.field(default_factory=list)

    @property
    def n(self) -> int:
        return len(self.run_configs)

    def steps_at(self, chunks: int) -> int:
        """Env steps per run after ``chunks`` chunks."""
        return min(chunks * self.iters_per_chunk, self.agent.total_iters) * self.agent.steps_per_iter


def _train_group(run_configs, run_dirs, log_every, checkpoint_every_s, progress, checkpoint_every=None,
                 on_chunk=None) -> list[dict[str, Any] | None]:
    """Compile (or reuse) and start the group, train its chunks, write its run folders."""
    g = _start_group(run_configs, run_dirs, log_every, progress)
    t_train = time.perf_counter()
    steps_this_session = _run_chunks(g, t_train, checkpoint_every_s, checkpoint_every, progress, on_chunk)
    if steps_this_session is None:  # stopped by on_chunk: nothing saved
        return [None] * g.n
    return _finish_group(g, t_train, steps_this_session)


def _start_group(run_configs, run_dirs, log_every, progress) -> _Group:
    """The group's agent and compiled programs, its initial (or resumed) states, and its bar."""
    cache = enable_compilation_cache()
    rc0 = run_configs[0]
    agent = make_agent(rc0)
    n = len(run_configs)
    log_every = log_every or default_log_every(rc0.steps)
    iters_per_chunk = max(1, round(log_every / agent.steps_per_iter))
    n_chunks = math.ceil(agent.total_iters / iters_per_chunk)

    t_start = time.perf_counter()
    size, groups = seed_groups(n, SEEDS_PER_CALL.get(rc0.algo, n))
    all_seeds = [rc.seed for rc in run_configs]
    group_seeds = [jnp.asarray([all_seeds[i] for i in g], jnp.uint32) for g in groups]
    group_hp = member_hp(run_configs, groups)
    env_params = agent.env.params  # the scenario and reward variant: arguments, not constants
    bar = _progress_bar(rc0, n, agent.total_steps, progress)
    compile_key = f"{rc0.algo}-{size}seeds-{iters_per_chunk}iters"
    estimate = last_compile_s(compile_key)
    bar.note(f"compiling the training program for {size} seed{'s' if size > 1 else ''}"
             + (f", about {estimate:.0f} s as last time" if estimate is not None else ", no earlier compile to time it by")
             + ("" if cache else " (compilation cache off)"))
    init, compiled, reused = _programs(agent, rc0, size, iters_per_chunk, group_seeds[0], group_hp[0], env_params)
    states = [init(gs, gh, env_params) for gs, gh in zip(group_seeds, group_hp)]
    compile_s = time.perf_counter() - t_start
    if not reused:
        record_compile_s(compile_key, compile_s)

    g = _Group(run_configs, run_dirs, agent, iters_per_chunk, n_chunks, groups, size, states, compiled, env_params, bar,
               t_start, compile_s, curves=[[] for _ in range(n)])
    resumed = _load_checkpoint(run_dirs, _merge(states, n), run_configs)
    if resumed is not None:
        merged, g.chunk_done, g.curves = resumed
        g.states = _split(merged, groups)
        bar.note(f"resumed from checkpoint after {g.steps_at(g.chunk_done)} steps per seed")
    for rc, d in zip(run_configs, run_dirs):
        d.mkdir(parents=True, exist_ok=True)
        rc.save(d)

    bar.note(("program reused from this process" if reused else "compiled") + f" in {compile_s:.1f} s")
    bar.done = g.chunk_done * iters_per_chunk * agent.steps_per_iter
    bar.restart_clock()
    bar.note(None)
    return g


def _run_chunks(g: _Group, t_train, checkpoint_every_s, checkpoint_every, progress, on_chunk) -> int | None:
    """Train the remaining chunks, logging and checkpointing between them; the env steps per
    run trained in this session, or None when ``on_chunk`` stopped the group."""
    agent, rc0, n = g.agent, g.run_configs[0], g.n
    steps_this_session = 0
    tb = ScalarLogs(g.run_dirs)
    last_ckpt = time.perf_counter()
    start_step = g.chunk_done * g.iters_per_chunk * agent.steps_per_iter
    next_ckpt_step = (start_step + checkpoint_every) if checkpoint_every else None
    for c in range(g.chunk_done, g.n_chunks):
        t0 = c * g.iters_per_chunk
        g.states = [g.compiled(s, jnp.asarray(t0, jnp.int32), g.env_params) for s in g.states]
        st, losses = jax.device_get(_merge([(s.stats, s.metrics) for s in g.states], n))
        step = g.steps_at(c + 1)
        steps_this_session += step - t0 * agent.steps_per_iter
        _add_curve_rows(g.curves, step, st)
        elapsed = time.perf_counter() - t_train
        if next_ckpt_step is not None:
            due = step >= next_ckpt_step
        else:
            due = checkpoint_every_s is not None and time.perf_counter() - last_ckpt >= checkpoint_every_s
        if due and c + 1 < g.n_chunks:
            _save_checkpoint(g.run_dirs, _merge(g.states, n), c + 1, g.curves, g.run_configs)
            last_ckpt = time.perf_counter()
            if next_ckpt_step is not None:
                next_ckpt_step = step + checkpoint_every
        srs = [row[-1][3] for row in g.curves if math.isfinite(row[-1][3])]
        g.bar.update(step, training_success=sum(srs) / len(srs) if srs else None)
        tb.add(step, st, steps_this_session / max(elapsed, 1e-9), losses)
        if callable(progress):
            progress(f"{rc0.algo} {rc0.scenario.canonical()} step {step}/{agent.total_steps} per seed, "
                     f"{n * steps_this_session / max(elapsed, 1e-9):,.0f} env steps/s (aggregate)")
        last = c + 1 == g.n_chunks
        if on_chunk is not None and not last and not on_chunk(step, _policies(agent, rc0, _merge(g.states, n))):
            g.bar.close()
            tb.close()
            return None
    jax.block_until_ready(g.states)
    g.bar.close()
    tb.close()
    return steps_this_session


def _add_curve_rows(curves: list[list[tuple]], step: int, st: Any) -> None:
    """Each run's learning-curve row of a chunk: ``(step, episodes, mean reward, success rate)``."""
    for i, rows in enumerate(curves):
        eps = float(st.episodes[i])
        mr = float(st.mean_reward_sum[i]) / eps if eps else float("nan")
        sr = float(st.success_sum[i]) / eps if eps else float("nan")
        rows.append((step, eps, mr, sr))


def _finish_group(g: _Group, t_train: float, steps_this_session: int) -> list[dict[str, Any]]:
    """Write every run's ``policy.npz``, ``curve.csv`` and, last, ``result.json``; drop the checkpoints."""
    agent = g.agent
    state = _merge(g.states, g.n)
    train_s = time.perf_counter() - t_train
    wall_s = time.perf_counter() - g.t_start
    arrays = jax.device_get(jax.vmap(agent.policy)(state))
    results = []
    for i, (rc, d) in enumerate(zip(g.run_configs, g.run_dirs)):
        save_policy(d / POLICY_FILE, rc.algo, {k: v[i] for k, v in arrays.items()}, agent.normalize_obs,
                    rc.hyperparameters.get("features"))
        _write_curve(d / CURVE_FILE, g.curves[i])
        last = g.curves[i][-1] if g.curves[i] else (0, 0, float("nan"), float("nan"))
        result = make_result(
            rc,
            steps=agent.total_steps,
            wall_s=wall_s,
            steps_per_s=steps_this_session / wall_s,  # = total_steps / wall_s unless resumed
            train_s=train_s,
            compile_s=g.compile_s,
            seeds_in_program=g.size,
            aggregate_steps_per_s=g.n * steps_this_session / max(train_s, 1e-9),
            resumed_from=g.chunk_done * g.iters_per_chunk * agent.steps_per_iter,  # 0: started afresh (null)
            final_training_success_rate=last[3],
            final_training_mean_reward=last[2],
        )
        write_result(d, result)
        ck = d / CHECKPOINT_FILE
        if ck.exists():
            ck.unlink()
        results.append(result)
    return results


def _progress_bar(rc0: RunConfig, n: int, total_steps: int, progress: Any) -> Progress:
    """The run's reporter: with several seeds it counts steps per seed and shows the
    aggregate rate (env steps of all seeds per second), labelled so."""
    label = f"train {rc0.algo} {rc0.scenario.canonical()}" + (f" ({n} seeds)" if n > 1 else "")
    enabled = progress is None or progress is True
    if n == 1:
        return Progress(label, total_steps, enabled=enabled)
    return Progress(label, total_steps, unit="steps per seed", rate_scale=n,
                    rate_label=f"env steps/s (aggregate, {n} seeds)", bar_rate_label="agg steps/s", enabled=enabled)
