"""Training with Stable-Baselines3: SAC, DDPG and PPO on the analytic env.

* Observations are normalised by ``VecNormalize`` (running mean/variance, rewards
  untouched: they are already in [-1, 1]); its statistics are saved beside the model
  (``vecnormalize.npz``) and applied, frozen, at evaluation.
* Evaluation reads only ``policy.npz`` (:mod:`flexdisassembly.agents.sb3_export`: the
  actor as arrays, no pickle); ``model.zip`` stays for continuing training in SB3.
* Checkpoints every ``checkpoint_every`` steps (model, normaliser, replay buffer, the
  curve so far) in ``RUN_DIR/checkpoint``; rerunning the same run resumes from the
  last one, if its pickles carry this user's signature (:mod:`flexdisassembly.signing`)
  or ``trust_checkpoint`` is given. One writer per run folder (:mod:`flexdisassembly.runlock`). The episodes in flight at the interruption restart, so a resumed run is
  not bit-identical to an uninterrupted one.
* ``curve.csv`` (see :mod:`flexdisassembly.agents.curve`), TensorBoard logs in
  ``RUN_DIR/tb``, ``monitor.csv`` files per env.
"""

from __future__ import annotations

import io
import shutil
import time
from pathlib import Path
from typing import Any

import numpy as np

from flexdisassembly.agents.curve import Curve
from flexdisassembly.observation.features import FeatureWrapper, make_features
from flexdisassembly.agents.run_config import RunConfig
from flexdisassembly.agents.run_folder import (
    CHECKPOINT_DIR,
    CHECKPOINT_STATE_FILE,
    MODEL_FILE,
    MONITOR_DIR,
    NORMALIZER_FILE,
    POLICY_FILE,
    REPLAY_FILE,
    TB_DIR,
    check_same_run,
    is_finished,
    make_result,
    read_result,
    write_result,
)
from flexdisassembly.agents.sb3_export import (
    export_model,
    load_normalizer,
    load_sb3_policy,
    policy_bytes,
    save_normalizer,
)
from flexdisassembly.envs import ENV_ID
from flexdisassembly.io import atomic_write_bytes, atomic_write_json
from flexdisassembly.progress import sb3_callback
from flexdisassembly.runlock import folder_lock
from flexdisassembly.signing import UntrustedFileError, read_trusted, sign
from flexdisassembly.validation import load_json

#: The files of a checkpoint that hold pickles (loaded only when signed or trusted).
PICKLED = [MODEL_FILE, REPLAY_FILE]

#: Agent-config keys this module turns into SB3 arguments itself; every other accepted key
#: (:func:`flexdisassembly.agents.hyperparams.accepted_keys` for ``sb3``) is an SB3
#: constructor argument of the same name.
HANDLED_KEYS = {"learning_rate", "learning_rate_schedule", "gamma", "net_arch", "n_envs", "normalize_observations",
                "features", "action_noise_std"}


class LinearSchedule:
    """SB3 learning-rate schedule ``lr0 * progress_remaining``, floored at 0 (SB3's last
    rollout can overshoot the budget and make the progress slightly negative)."""

    def __init__(self, initial: float):
        self.initial = float(initial)

    def __call__(self, progress_remaining: float) -> float:
        return self.initial * max(progress_remaining, 0.0)


#: Seeds of training envs: far below the evaluation seeds (1,000,000 and up).
TRAIN_SEED_STRIDE = 1_000


def _algo_class(algo: str):
    from stable_baselines3 import DDPG, PPO, SAC

    return {"sac": SAC, "ddpg": DDPG, "ppo": PPO}[algo]


def _model_kwargs(rc: RunConfig) -> dict[str, Any]:
    """SB3's constructor arguments, from the run's typed agent config (checked once, by
    :class:`RunConfig`): the keys it holds that are SB3 arguments of the same name, as the
    config's typed values, plus the ones this module builds (:data:`HANDLED_KEYS`)."""
    cfg = rc.hyperparameters
    kwargs: dict[str, Any] = {k: _sb3_value(getattr(cfg, k)) for k in cfg if k not in HANDLED_KEYS}
    kwargs["learning_rate"] = cfg.learning_rate
    if cfg.learning_rate_schedule == "linear":
        kwargs["learning_rate"] = LinearSchedule(cfg.learning_rate)
    kwargs["gamma"] = cfg.gamma
    kwargs["policy_kwargs"] = {"net_arch": list(cfg.net_arch)}
    if "log_std_init" in kwargs:
        kwargs["policy_kwargs"]["log_std_init"] = kwargs.pop("log_std_init")
    if rc.algo == "ddpg":
        from stable_baselines3.common.noise import NormalActionNoise

        kwargs["action_noise"] = NormalActionNoise(np.zeros(3), cfg.action_noise_std * np.ones(3))
    return kwargs


def _sb3_value(value: Any) -> Any:
    """A config value as SB3 takes it (``train_freq`` ``[n, unit]`` as a tuple)."""
    return tuple(value) if isinstance(value, list) else value


def make_training_env(rc: RunConfig, run_dir: Path | None = None, resuming: bool = False):
    """``n_envs`` monitored single envs in a DummyVecEnv, wrapped by VecNormalize."""
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    cfg = rc.hyperparameters
    env_kwargs = {"scenario": rc.scenario, **rc.task.overrides()}
    monitor_dir = str(run_dir / MONITOR_DIR) if run_dir is not None else None
    spec, horizon = cfg.features, rc.task.horizon
    make_features(spec, horizon)  # the task's geometry, before starting processes

    def wrap(env):
        features = make_features(spec, horizon)
        return env if features is None else FeatureWrapper(env, features)

    venv = make_vec_env(
        ENV_ID,
        n_envs=cfg.n_envs,
        seed=rc.seed * TRAIN_SEED_STRIDE,
        env_kwargs=env_kwargs,
        monitor_dir=monitor_dir,
        monitor_kwargs={"info_keywords": ("is_success",), "override_existing": not resuming},
        wrapper_class=wrap,
    )
    return VecNormalize(venv, norm_obs=cfg.normalize_observations, norm_reward=False, gamma=cfg.gamma)


def _curve_callback(curve: Curve, run_dir: Path, rc: RunConfig, checkpoint_every: int, state: dict[str, Any]):
    from stable_baselines3.common.callbacks import BaseCallback

    class CurveAndCheckpoint(BaseCallback):
        def _on_step(self) -> bool:
            for info in self.locals.get("infos", []):
                ep = info.get("episode")
                if ep is not None:
                    curve.add_episode(ep["r"] / max(ep["l"], 1), bool(info.get("is_success", False)))
            step = self.model.num_timesteps
            if curve.tick(step):
                self.logger.record("rollout/success_rate_curve", curve.rows[-1]["success_rate"])
            if step >= state["next_checkpoint"]:
                save_checkpoint(self.model, run_dir, rc, curve)
                state["next_checkpoint"] = step + checkpoint_every
            return True

    return CurveAndCheckpoint()


def save_checkpoint(model, run_dir: Path, rc: RunConfig, curve: Curve) -> Path:
    """Write a complete checkpoint folder, then swap it in (never a partial one)."""
    final = run_dir / CHECKPOINT_DIR
    tmp = run_dir / (CHECKPOINT_DIR + ".tmp")
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir(parents=True)
    model.save(tmp / MODEL_FILE)
    save_normalizer(model.get_vec_normalize_env(), tmp / NORMALIZER_FILE)
    if hasattr(model, "replay_buffer") and model.replay_buffer is not None:
        model.save_replay_buffer(tmp / REPLAY_FILE)
    sign(tmp, PICKLED)
    curve.until(model.num_timesteps).save(tmp)
    atomic_write_json(tmp / CHECKPOINT_STATE_FILE, {"num_timesteps": int(model.num_timesteps), "run": rc.to_dict()})
    old = run_dir / (CHECKPOINT_DIR + ".old")
    if final.exists():
        if old.exists():
            shutil.rmtree(old)
        final.rename(old)
    tmp.rename(final)
    if old.exists():
        shutil.rmtree(old)
    curve.until(model.num_timesteps).save(run_dir)
    return final


def checkpoint_pickles(ckpt: Path, trust: bool) -> dict[str, bytes]:
    """The checkpoint's pickles as verified bytes (:func:`flexdisassembly.signing.read_trusted`):
    SB3 gets these bytes, never a path it could resolve to another file (``model.zip.zip``)."""
    blobs = read_trusted(ckpt, PICKLED, trust)
    if MODEL_FILE not in blobs:
        raise FileNotFoundError(f"checkpoint: {str(ckpt / MODEL_FILE)!r} does not exist; the checkpoint is incomplete "
                                f"(delete {str(ckpt)!r} to train afresh)")
    return blobs


def _checkpoint_steps(state: Any, ckpt: Path) -> int:
    """The env steps a checkpoint's ``state.json`` says it holds (an integer >= 0; SB3 may
    have overshot the budget by a rollout)."""
    steps = state.get("num_timesteps") if isinstance(state, dict) else None
    if isinstance(steps, bool) or not isinstance(steps, int) or steps < 0:
        raise ValueError(f"checkpoint: {str(ckpt / CHECKPOINT_STATE_FILE)!r}: num_timesteps must be an integer >= 0 "
                         "(delete the checkpoint to train afresh)")
    return steps


def train(
    rc: RunConfig,
    run_dir: str | Path,
    *,
    checkpoint_every: int = 50_000,
    log_every: int | None = None,
    progress: bool | None = None,
    torch_threads: int = 1,
    callback: Any = None,
    trust_checkpoint: bool = False,
) -> dict[str, Any]:
    """Train (or resume, or skip if finished) the run ``rc`` in ``run_dir``.

    Returns the contents of ``result.json``. Refuses a folder that holds a different
    run, finished or not, and a folder another process is writing.
    ``trust_checkpoint``: resume from a checkpoint whose pickles this user did not sign.
    """
    if rc.backend != "sb3":
        raise ValueError(f"backend: sb3_backend.train trains backend 'sb3' runs, got {rc.backend!r}")
    with folder_lock(run_dir):
        return _train_locked(rc, Path(run_dir), checkpoint_every, log_every, progress, torch_threads, callback,
                             trust_checkpoint)


def _train_locked(rc, run_dir, checkpoint_every, log_every, progress, torch_threads, callback, trust_checkpoint):
    import torch

    check_same_run(run_dir, rc)
    if is_finished(run_dir):
        return read_result(run_dir)
    rc.save(run_dir)
    torch.set_num_threads(torch_threads)
    cls = _algo_class(rc.algo)
    ckpt = run_dir / CHECKPOINT_DIR
    venv = make_training_env(rc, run_dir, resuming=(ckpt / CHECKPOINT_STATE_FILE).is_file())
    log_every = log_every or max(1_000, min(10_000, rc.steps // 50))
    started = time.perf_counter()
    if (ckpt / CHECKPOINT_STATE_FILE).is_file():
        blobs = checkpoint_pickles(ckpt, trust_checkpoint)
        state_file = load_json(ckpt / CHECKPOINT_STATE_FILE, "checkpoint")
        venv = load_normalizer(ckpt / NORMALIZER_FILE, venv.venv)
        model = cls.load(io.BytesIO(blobs[MODEL_FILE]), env=venv, device="cpu", tensorboard_log=str(run_dir / TB_DIR))
        if REPLAY_FILE in blobs:
            model.load_replay_buffer(io.BytesIO(blobs[REPLAY_FILE]))
        curve = Curve(log_every, Curve.load_rows(ckpt))
        done_steps = _checkpoint_steps(state_file, ckpt)
        resumed_from = done_steps
    else:
        model = cls("MlpPolicy", venv, seed=rc.seed, device="cpu", tensorboard_log=str(run_dir / TB_DIR), **_model_kwargs(rc))
        curve = Curve(log_every)
        done_steps = 0
        resumed_from = None
    state = {"next_checkpoint": done_steps + checkpoint_every}
    callbacks = [_curve_callback(curve, run_dir, rc, checkpoint_every, state)]
    if callback is not None:
        callbacks.append(callback)
    if progress is not False:  # a bar on a terminal, status lines in a log (flexdisassembly.progress)

        callbacks.append(sb3_callback(f"train {rc.algo} {rc.scenario.canonical()}", rc.steps, done_steps, curve))
    remaining = rc.steps - done_steps
    if remaining > 0:
        model.learn(
            total_timesteps=remaining,
            callback=callbacks,
            reset_num_timesteps=resumed_from is None,
            progress_bar=False,
            tb_log_name="run",
        )
    wall = time.perf_counter() - started
    curve.tick(model.num_timesteps, force=True)
    model.save(run_dir / MODEL_FILE)
    sign(run_dir, [MODEL_FILE])
    export_model(model, rc.algo, run_dir, rc.hyperparameters.features)
    curve.save(run_dir)
    rate = (model.num_timesteps - done_steps) / wall if wall > 0 else float("nan")
    last = curve.rows[-1] if curve.rows else {}
    result = make_result(
        rc,
        steps=int(model.num_timesteps),
        wall_s=wall,
        steps_per_s=rate,
        train_s=wall,  # nothing is compiled: all of it is training
        compile_s=None,
        seeds_in_program=1,
        aggregate_steps_per_s=rate,
        resumed_from=resumed_from,
        final_training_success_rate=last.get("success_rate"),
        final_training_mean_reward=last.get("mean_reward"),
    )
    write_result(run_dir, result)
    if ckpt.exists():
        shutil.rmtree(ckpt)
    venv.close()
    return result


def export_sb3_policy(run_dir: str | Path, trust: bool = False) -> Path:
    """Write ``policy.npz`` for a finished SB3 run folder written by this toolkit.

    Reads ``model.zip`` and the normaliser, so it UNPICKLES: only a ``model.zip`` this
    user's training signed (or any, with ``trust``), handed to SB3 as the verified bytes;
    a pickled ``vecnormalize.pkl`` of an old run only with ``trust``.
    """
    run_dir = Path(run_dir)
    rc = RunConfig.load(run_dir)
    blobs = read_trusted(run_dir, [MODEL_FILE], trust, what="run folder")
    if MODEL_FILE not in blobs:
        raise FileNotFoundError(f"run folder: {str(run_dir / MODEL_FILE)!r} does not exist")
    venv = make_training_env(rc)
    try:
        if (run_dir / NORMALIZER_FILE).is_file():
            vn = load_normalizer(run_dir / NORMALIZER_FILE, venv.venv, training=False)
        elif trust:
            from stable_baselines3.common.vec_env import VecNormalize  # lazy: SB3 (extra `rl`)

            vn = VecNormalize.load(str(run_dir / "vecnormalize.pkl"), venv.venv)
        else:
            raise UntrustedFileError(f"run folder: {str(run_dir)!r} has no {NORMALIZER_FILE}; its vecnormalize.pkl is a "
                                     "pickle, read only with trust=True")
        model = _algo_class(rc.algo).load(io.BytesIO(blobs[MODEL_FILE]), env=vn, device="cpu")
        save_normalizer(vn, run_dir / NORMALIZER_FILE)
        return atomic_write_bytes(run_dir / POLICY_FILE,
                                  policy_bytes(model, rc.algo, vn, rc.hyperparameters.features))
    finally:
        venv.close()


def SB3Policy(run_dir: str | Path):
    """The evaluation policy of a finished SB3 run: ``policy.npz`` played with numpy (no
    torch, no pickle; :func:`flexdisassembly.agents.sb3_export.load_sb3_policy`)."""
    return load_sb3_policy(run_dir)
