"""Faults and bad inputs (issue 14): each case asserts the exact outcome, a one-line error
naming the field, or the state that survives. Tiny budgets, fixed seeds, bounded waits."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from flexdisassembly.agents import RunConfig, load_run_policy
from flexdisassembly.cli.main import main as cli
from flexdisassembly.validation import NonFiniteActionError

SRC = str(Path(__file__).resolve().parents[1] / "src")
ENV = {**os.environ, "PYTHONPATH": SRC, "PYTHONUNBUFFERED": "1"}


def error_line(capsys) -> str:
    """The command's stderr must be ONE line (no traceback); return it."""
    err = capsys.readouterr().err.strip().splitlines()
    assert err, "nothing on stderr"
    assert "Traceback" not in "\n".join(err)
    return err[-1]


def run_cli(argv, capsys) -> tuple[int, str]:
    try:
        rc = cli(argv)
    except SystemExit as exc:  # argparse errors
        rc = exc.code
    return rc, error_line(capsys)


def fake_run(folder: Path, algo: str = "ppo", seed: int = 0, weights: str = "zero", backend: str = "sb3") -> Path:
    """A finished run folder with a hand-made policy.npz (zero actor: never moves)."""
    rc = RunConfig(algo=algo, scenario="SS", steps=64, seed=seed, backend=backend)
    folder.mkdir(parents=True, exist_ok=True)
    rc.save(folder)
    rng = np.random.default_rng(seed)
    w0 = np.zeros((5, 4)) if weights == "zero" else rng.normal(size=(5, 4))
    np.savez(folder / "policy.npz", algo=np.asarray(algo), activation=np.asarray("tanh"), squash=np.asarray("clip"),
             normalize_observations=np.asarray(False), obs_mean=np.zeros(5), obs_var=np.ones(5),
             features=np.asarray(""), **{"actor/0/w": w0, "actor/0/b": np.zeros(4),
                                         "actor/1/w": np.zeros((4, 3)) if weights == "zero" else rng.normal(size=(4, 3)),
                                         "actor/1/b": np.zeros(3)})
    (folder / "result.json").write_text(json.dumps({"steps": 64, "wall_s": 1.0, "steps_per_s": 64.0}))
    return folder


# -- 1. bad inputs: one line naming the field --------------------------------------------------
@pytest.fixture
def files(tmp_path):
    (tmp_path / "bad.yaml").write_text("k: [1, 2\nphi: 0\n")
    (tmp_path / "afile").write_text("x")
    return tmp_path


def test_malformed_scenario_yaml(files, capsys):
    rc, line = run_cli(["baseline", "--scenario", str(files / "bad.yaml"), "--episodes", "2"], capsys)
    assert rc == 2 and line.endswith(f"scenario: '{files / 'bad.yaml'}' is not valid YAML "
                                     "(line 2, column 4: expected ',' or ']', but got ':')")


def test_malformed_agent_config_yaml(files, capsys):
    rc, line = run_cli(["train", "--algo", "ppo", "--config", str(files / "bad.yaml"), "--out", str(files / "r")], capsys)
    assert rc == 2 and line.startswith(f"flexdis train: error: --config: '{files / 'bad.yaml'}' is not valid YAML (line 2")


def test_malformed_run_yaml(files, capsys):
    run = fake_run(files / "run")
    (run / "run.yaml").write_text("algo: ppo\nsteps: [\n")
    rc, line = run_cli(["evaluate", str(run), "--episodes", "2"], capsys)
    assert rc == 2 and line.startswith(f"flexdis evaluate: error: run config: '{run / 'run.yaml'}' is not valid YAML")


def test_malformed_door_yaml(files, capsys):
    pytest.importorskip("mujoco")
    rc, line = run_cli(["disassemble", "--door", str(files / "bad.yaml"), "--local-planner", "ideal"], capsys)
    assert rc == 2 and line.startswith(f"flexdis disassemble: error: door config: '{files / 'bad.yaml'}' is not valid YAML")


@pytest.mark.parametrize("damage", ["truncated", "empty"])
def test_truncated_policy_npz(files, capsys, damage):
    run = fake_run(files / "run")
    data = (run / "policy.npz").read_bytes()
    (run / "policy.npz").write_bytes(data[: len(data) // 3] if damage == "truncated" else b"")
    rc, line = run_cli(["evaluate", str(run), "--episodes", "2"], capsys)
    assert rc == 2 and line.startswith(f"flexdis evaluate: error: policy.npz: '{run / 'policy.npz'}' is not a readable npz file")


def _sb3_checkpoint(files, *, with_run: bool, model: bytes):
    """A PPO run folder (512 steps) with a hand-made SB3 checkpoint after 256 steps."""
    out = files / "run"
    rc_ = RunConfig(algo="ppo", scenario="SS", steps=512, seed=0)
    out.mkdir()
    rc_.save(out)
    ck = out / "checkpoint"
    ck.mkdir()
    state = {"num_timesteps": 256, **({"run": rc_.to_dict()} if with_run else {})}
    (ck / "state.json").write_text(json.dumps(state))
    (ck / "model.zip").write_bytes(model)
    return out, ck


def test_truncated_vecnormalize_on_resume(files, capsys):
    pytest.importorskip("stable_baselines3")
    from flexdisassembly.signing import sign

    out, ck = _sb3_checkpoint(files, with_run=True, model=b"PK")
    (ck / "vecnormalize.npz").write_bytes(b"PK\x03\x04trunc")
    sign(ck, ["model.zip", "replay_buffer.pkl"])
    rc, line = run_cli(["train", "--algo", "ppo", "--backend", "sb3", "--steps", "512", "--out", str(out)], capsys)
    assert rc == 2 and line.startswith(f"flexdis train: error: vecnormalize.npz: '{ck / 'vecnormalize.npz'}' "
                                       "is not a readable npz file")


def test_unsigned_checkpoint_is_not_unpickled(files, capsys):
    """A checkpoint this user did not write (no valid signature) is refused before loading."""
    pytest.importorskip("stable_baselines3")
    out, ck = _sb3_checkpoint(files, with_run=False, model=b"crafted")
    rc, line = run_cli(["train", "--algo", "ppo", "--backend", "sb3", "--steps", "512", "--out", str(out)], capsys)
    assert rc == 2 and "not signed by this user's flexdisassembly" in line and "--trust-checkpoint" in line


def test_negative_seed_on_baseline(capsys):
    rc, line = run_cli(["baseline", "--seed", "-3"], capsys)
    assert rc == 2 and line.endswith("argument --seed: --seed: -3 is out of range; allowed: [0, 1,073,741,824]")


@pytest.mark.parametrize("url, expected", [
    ("notaurl", "--storage: 'notaurl' is not an SQLAlchemy URL"),
    ("nosuchdb://u@h/x", "--storage: cannot open 'nosuchdb://u@h/x' (NoSuchModuleError: Can't load plugin"),
    ("postgresql://u@127.0.0.1:1/x", "--storage: "),  # no driver, or no server on port 1: one line either way
])
def test_bad_storage_url(files, capsys, url, expected):
    pytest.importorskip("optuna")
    pytest.importorskip("sqlalchemy")
    rc, line = run_cli(["tune", "--algo", "ppo", "--scenario", "SS", "--trials", "1", "--steps", "64",
                        "--out", str(files / "t"), "--storage", url], capsys)
    assert rc == 2 and line.startswith(f"flexdis tune: error: {expected}")


def test_sqlite_storage_in_a_missing_folder_is_not_created(files, capsys):
    pytest.importorskip("optuna")
    missing = files / "nonexistent_dir" / "deeper"
    rc, line = run_cli(["tune", "--algo", "ppo", "--scenario", "SS", "--trials", "1", "--steps", "64",
                        "--storage", f"sqlite:///{missing}/s.db"], capsys)
    assert rc == 2 and line == (f"flexdis tune: error: --storage: folder '{missing}' of the SQLite file does not exist; "
                                "create it first (a mistyped path would otherwise make new folders)")
    assert not (files / "nonexistent_dir").exists()


@pytest.mark.parametrize("cmd, expected", [
    (["train", "--algo", "ppo", "--steps", "64", "--out"], "flexdis train: error: run folder: '{f}' is a file, not a folder"),
    (["reproduce", "table2", "--steps", "64", "--out"], "flexdis reproduce: error: --out: '{f}' is a file, not a folder"),
    (["evaluate"], "flexdis evaluate: error: runs: '{f}' is a file; give run folders (or folders holding them) or an exported .onnx file"),
])
def test_out_naming_a_file(files, capsys, cmd, expected):
    rc, line = run_cli(cmd + [str(files / "afile")], capsys)
    assert rc == 2 and line == expected.format(f=files / "afile")
    assert (files / "afile").read_text() == "x"


@pytest.mark.parametrize("text, expected", [
    ("k=-5", "k: -5 is out of range; allowed: k in (0, 1500] (N/m)"),
    ("k=1e300,phi=0", "k: 1e+300 is out of range; allowed: k in (0, 1500] (N/m)"),
    ("phi=banana", "phi: 'banana' is not understood"),
])
def test_scenario_values_are_named_before_missing_keys(capsys, text, expected):
    rc, line = run_cli(["baseline", "--scenario", text], capsys)
    assert rc == 2 and expected in line


@pytest.mark.parametrize("setting, expected", [
    ("learning_rate=banana", "hyperparameters: learning_rate must be a number, got 'banana'"),
    ("gamma=2", "hyperparameters: gamma must be in (0, 1], got 2"),
    ("gamma=0", "hyperparameters: gamma must be in (0, 1], got 0"),
    ("batch_size=0", "hyperparameters: batch_size must be an integer >= 2, got 0"),
    ("n_steps=-1", "hyperparameters: n_steps must be an integer >= 1, got -1"),
    ("net_arch=[64, 0]", "hyperparameters: net_arch must be a list of integers >= 1, got [64, 0]"),
    ("learning_rate=[", "--set learning_rate: is not valid YAML"),
])
def test_hyperparameters_are_checked_naming_the_key(files, capsys, setting, expected):
    rc, line = run_cli(["train", "--algo", "ppo", "--steps", "64", "--set", setting, "--out", str(files / "r")], capsys)
    assert rc == 2 and line.startswith(f"flexdis train: error: {expected}")
    assert not (files / "r").exists()


def test_off_policy_batch_size_zero_is_refused():
    with pytest.raises(ValueError, match=r"^hyperparameters: batch_size must be an integer >= 1, got 0$"):
        RunConfig(algo="sac", hyperparameters={"batch_size": 0})
    with pytest.raises(ValueError, match=r"^hyperparameters: tau must be in \(0, 1\], got 1.5$"):
        RunConfig(algo="ddpg", hyperparameters={"tau": 1.5})


# -- 2. non-finite actions -------------------------------------------------------------------
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_action_is_refused_by_the_analytic_envs(bad):
    from flexdisassembly.envs import FlexibleExtractionEnv
    from flexdisassembly.envs.vector import FlexibleExtractionVectorEnv

    env = FlexibleExtractionEnv("UU")
    obs, _ = env.reset(seed=0)
    with pytest.raises(NonFiniteActionError, match="^action: NaN or infinite components are refused"):
        env.step(np.array([0.5, bad, 0.0]))
    obs2, *_ = env.step(np.zeros(3))  # the state was not touched
    assert np.isfinite(obs2).all() and env.observation_space.contains(obs2)
    venv = FlexibleExtractionVectorEnv(4, "UU")
    venv.reset(seed=0)
    a = np.zeros((4, 3))
    a[2, 1] = bad
    with pytest.raises(NonFiniteActionError):
        venv.step(a)
    obs3, *_ = venv.step(np.zeros((4, 3)))
    assert np.isfinite(obs3).all()


def test_non_finite_action_is_refused_by_the_mujoco_env():
    pytest.importorskip("mujoco")
    from flexdisassembly.envs.mujoco_env import FlexibleExtractionMujocoEnv

    env = FlexibleExtractionMujocoEnv("UU")
    env.reset(seed=0)
    q0 = env.controller.joint_positions.copy()
    with pytest.raises(NonFiniteActionError):
        env.step(np.array([np.nan, 0.0, 0.0]))
    np.testing.assert_array_equal(env.controller.joint_positions, q0)
    obs, *_ = env.step(np.array([1.0, 0.0, 0.0]))
    assert np.isfinite(obs).all() and obs[0] > 0.03
    env.close()


def test_jax_env_treats_non_finite_components_as_no_move():
    pytest.importorskip("jax")
    import jax.numpy as jnp

    from flexdisassembly.envs.jax_env import JaxExtractionEnv

    env = JaxExtractionEnv("UU")
    _, s = env.reset_to(1000.0, 60.0, jnp.zeros(3))
    o_nan = env.step(s, jnp.array([np.nan, 0.5, np.inf]))[0]
    o_ref = env.step(s, jnp.array([0.0, 0.5, 0.0]))[0]
    np.testing.assert_array_equal(np.asarray(o_nan), np.asarray(o_ref))


# -- 3. limits before a move, damage scored honestly ---------------------------------------------
def test_force_limit_holds_within_one_tick_and_damage_does_not_pay():
    from flexdisassembly.baselines import make_controller
    from flexdisassembly.evaluation import evaluate_policy
    from flexdisassembly.task import LIMIT_TICKS, TaskConfig

    free, limited = TaskConfig(), TaskConfig(force_limit=150.0)
    m_free, _ = evaluate_policy(make_controller("deg45", free), "UU", 40, config=free)
    m_lim, ro = evaluate_policy(make_controller("deg45", limited), "UU", 40, config=limited)
    # one tick moves at most max_step * sqrt(3) / LIMIT_TICKS; F grows at most 2 k per metre there
    tick_growth = 2 * 1000.0 * 0.05 * math.sqrt(3) / LIMIT_TICKS
    # the tick that would cross the limit is not taken (was 181-187 N: the whole step; then one tick over)
    assert 150.0 - tick_growth < m_lim["max_peak_force"] <= 150.0
    assert m_lim["success_rate"] == 0.0
    assert m_lim["mean_reward"] <= m_free["mean_reward"]  # was -0.80 -> +0.29: damage paid
    assert (ro.length < limited.horizon).all()  # every episode did end on damage


def test_limited_moves_agree_across_single_vector_and_jax_envs():
    from flexdisassembly.envs import FlexibleExtractionEnv
    from flexdisassembly.envs.vector import FlexibleExtractionVectorEnv

    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (12, 3))
    actions[:, 0] = 1.0
    single = FlexibleExtractionEnv("UU", force_limit=120.0)
    obs0, _ = single.reset(seed=0)
    vec = FlexibleExtractionVectorEnv(1, "UU", force_limit=120.0)
    vobs, _ = vec.reset(seed=0)
    np.testing.assert_array_equal(vobs[0], obs0)  # same element and start
    for a in actions:
        vobs, _, vterm, *_ = vec.step(a[None])
        if vterm[0]:
            break
    single.reset(seed=0, options={"offset": [0.0, 0.0, 0.0]})
    traj_s = []
    for a in actions:
        obs, _, term, _, info = single.step(a)
        traj_s.append(obs)
        if term:
            break
    assert term and info["damaged"] and 120.0 - 2 * 1000 * 0.05 * math.sqrt(3) / 10 < info["force"] <= 120.0
    assert bool(vterm[0])
    jax = pytest.importorskip("jax")
    import jax.numpy as jnp

    from flexdisassembly.envs.jax_env import JaxExtractionEnv

    jenv = JaxExtractionEnv("UU", force_limit=120.0)
    _, s = jenv.reset_to(1000.0, 60.0, jnp.zeros(3))
    for i, a in enumerate(actions[: len(traj_s)]):
        o, s, _, jterm, _, _ = jenv.step(s, jnp.asarray(a, jnp.float32))
        np.testing.assert_allclose(np.asarray(o), traj_s[i], rtol=2e-4, atol=2e-4)
    assert bool(jterm)
    del jax


def test_mujoco_env_stops_the_move_at_the_force_limit():
    pytest.importorskip("mujoco")
    from flexdisassembly.baselines import make_controller
    from flexdisassembly.envs.mujoco_env import FlexibleExtractionMujocoEnv
    from flexdisassembly.task import TaskConfig

    cfg = TaskConfig(force_limit=150.0)
    env = FlexibleExtractionMujocoEnv("UU", force_limit=150.0)
    ends = []
    for ep in range(3):
        ctl = make_controller("deg45", cfg)
        obs, info = env.reset(seed=ep)
        ctl.reset(1)
        for _ in range(cfg.horizon):
            obs, _, term, trunc, info = env.step(ctl(obs[None], {"phi_deg": np.array([info["phi_deg"]])})[0])
            if term or trunc:
                break
        ends.append((term, info["force"]))
    env.close()
    # predicted every 20 ms tick, the arm halts before the limit (was 167-185 N checked after the 0.2 s
    # step, then 153-167 N checked at each tick)
    assert all(term and 100.0 < f <= 150.0 for term, f in ends), ends


def test_door_force_limit_is_checked_every_tick():
    pytest.importorskip("mujoco")
    from flexdisassembly.planning.disassembly import disassemble
    from flexdisassembly.planning.door_files import load_door

    door = load_door("small").replace(process={"force_limit": 60.0})
    result, cell = disassemble(door, "ideal", "analytic")
    cell.close()
    peaks = [p.peak_force for p in result.points]
    assert all(p.status == "skipped" for p in result.points)
    assert all(60.0 < f <= 66.0 for f in peaks), peaks  # was 63-76 N, checked per 0.2 s step


# -- 4. joint limits on every scenario ----------------------------------------------------------
@pytest.mark.parametrize("scenario", ["SS", "OO", "UU"])
def test_joint_limits_hold_under_random_and_adversarial_actions(scenario):
    pytest.importorskip("mujoco")
    from flexdisassembly.envs.mujoco_env import FlexibleExtractionMujocoEnv

    env = FlexibleExtractionMujocoEnv(scenario)
    lo, hi = env._joint_range[:, 0], env._joint_range[:, 1]
    rng = np.random.default_rng(7)
    worst = -np.inf
    for mode in ("random", "adversarial"):
        env.reset(seed=3)
        for i in range(300):
            a = rng.uniform(-1, 1, 3) if mode == "random" else np.sign(rng.uniform(-1, 1, 3))  # full-scale corners
            _, _, term, trunc, info = env.step(a.astype(np.float32))
            q = info["joint_pos"]
            worst = max(worst, float(np.max(np.maximum(lo - q, q - hi))))
            if term or trunc:
                env.reset(seed=4 + i)
    env.close()
    # rigid end stops: at most 2 deg past a limit when the element out-pulls the joint torques
    # (UU: about 1.5 deg; MuJoCo's soft default let joint 6 reach 140 deg against 120)
    assert worst <= math.radians(2.0), math.degrees(worst)


# -- 5. fuzzing every env -------------------------------------------------------------------
def _fuzz_actions(rng, n):
    kinds = rng.integers(0, 4, n)
    a = rng.uniform(-1, 1, (n, 3))
    a[kinds == 1] *= 1e6  # far outside the box: clipped
    a[kinds == 2] = np.sign(a[kinds == 2])
    a[kinds == 3] *= 1e-12
    return a


@pytest.mark.parametrize("scenario", ["SS", "UU", "k=1500,phi=-90", "k=0.001,phi=90"])
def test_fuzz_analytic_and_vector_envs(scenario):
    from flexdisassembly.envs import FlexibleExtractionEnv
    from flexdisassembly.envs.vector import FlexibleExtractionVectorEnv

    rng = np.random.default_rng(11)
    env = FlexibleExtractionEnv(scenario, force_limit=5000.0)
    env.reset(seed=1)
    for a in _fuzz_actions(rng, 400):
        obs, r, term, trunc, _ = env.step(a)
        assert env.observation_space.contains(obs) and -1.0 <= r <= 1.0
        if term or trunc:
            env.reset()
    venv = FlexibleExtractionVectorEnv(16, scenario, force_noise_std=2.0)
    venv.reset(seed=2)
    for _ in range(200):
        obs, r, *_ = venv.step(_fuzz_actions(rng, 16))
        assert np.isfinite(obs).all() and np.all(np.abs(r) <= 1.0)
        assert np.all(np.linalg.norm(obs[:, :3], axis=1) <= venv.config.workspace_radius + 1e-6)


def test_fuzz_jax_env():
    pytest.importorskip("jax")
    import jax
    import jax.numpy as jnp

    from flexdisassembly.envs.jax_env import JaxExtractionEnv

    env = JaxExtractionEnv("UU", force_limit=5000.0)
    step = jax.jit(jax.vmap(env.step_autoreset))
    keys = jax.random.split(jax.random.PRNGKey(0), 64)
    _, state = jax.vmap(env.reset)(keys)
    rng = np.random.default_rng(5)
    for t in range(100):
        keys = jax.random.split(jax.random.PRNGKey(t + 1), 64)
        obs, state, r, *_ = step(keys, state, jnp.asarray(_fuzz_actions(rng, 64), jnp.float32))
        assert bool(jnp.isfinite(obs).all()) and float(jnp.abs(r).max()) <= 1.0


def test_fuzz_mujoco_env():
    pytest.importorskip("mujoco")
    from flexdisassembly.envs.mujoco_env import FlexibleExtractionMujocoEnv

    env = FlexibleExtractionMujocoEnv("UO")
    env.reset(seed=0)
    rng = np.random.default_rng(9)
    for a in _fuzz_actions(rng, 120):
        obs, r, term, trunc, _ = env.step(a.astype(np.float32))
        assert np.isfinite(obs).all() and -1.0 <= r <= 1.0
        if term or trunc:
            env.reset()
    env.close()


# -- 6. the evaluation cache --------------------------------------------------------------------
def test_cache_is_keyed_by_the_policy_and_checked_after_it_loads(tmp_path):
    from flexdisassembly.evaluation.runs import cache_path, evaluate_run

    run = fake_run(tmp_path / "run", weights="random")
    first = evaluate_run(run, "SS", 4)
    path = cache_path(run, "SS", 4)
    assert path.is_file() and json.loads(path.read_text())["settings"]["policy_sha256"]
    # a retrained policy (other weights) is evaluated afresh, under another key
    fake_run(tmp_path / "run", seed=5, weights="random")
    (run / "run.yaml").write_text((tmp_path / "run" / "run.yaml").read_text())
    assert cache_path(run, "SS", 4) != path
    # no policy file: an error, never the cached success
    (run / "policy.npz").unlink()
    with pytest.raises(Exception, match="policy.npz"):
        evaluate_run(run, "SS", 4)
    assert first["episodes"] == 4


def test_a_hand_edited_cache_entry_is_not_trusted(tmp_path):
    from flexdisassembly.evaluation.runs import cache_path, evaluate_run

    run = fake_run(tmp_path / "run", weights="random")
    true = evaluate_run(run, "SS", 4)
    path = cache_path(run, "SS", 4)
    entry = json.loads(path.read_text())
    entry["metrics"]["success_rate"] = 0.987
    entry["settings"]["episodes"] = 100  # a copied entry of other settings
    path.write_text(json.dumps(entry))
    assert evaluate_run(run, "SS", 4)["success_rate"] == true["success_rate"]


def test_nan_metrics_round_trip_through_the_cache(tmp_path, capsys):
    from flexdisassembly.evaluation.runs import evaluate_run

    run = fake_run(tmp_path / "run")  # zero actor: never extracts
    a = evaluate_run(run, "SS", 3)
    b = evaluate_run(run, "SS", 3)  # from the cache
    assert math.isnan(a["steps_to_extraction"]) and math.isnan(b["steps_to_extraction"])
    np.testing.assert_equal(a, b)
    for _ in range(2):  # was: `error: steps_to_extraction` on the second evaluate
        assert cli(["evaluate", str(run), "--episodes", "3"]) == 0
    capsys.readouterr()


def test_evaluate_counts_runs_of_one_seed_once(tmp_path, capsys):
    import shutil

    a = fake_run(tmp_path / "runs" / "a", seed=3, weights="random")
    shutil.copytree(a, tmp_path / "runs" / "b")
    fake_run(tmp_path / "runs" / "c", seed=4, weights="random")
    out = tmp_path / "e.json"
    assert cli(["evaluate", str(tmp_path / "runs"), str(a), "--episodes", "3", "--json", str(out)]) == 0
    summary = json.loads(out.read_text())["summary"]
    (agg,) = summary.values()
    assert agg["seeds"] == 2  # seeds 3 and 4, not three runs
    capsys.readouterr()


# -- 7. run folders: identity and one writer -----------------------------------------------------
def test_sb3_train_into_a_finished_folder_of_another_run_is_refused(tmp_path, capsys):
    run = fake_run(tmp_path / "run", algo="ppo")
    before = (run / "result.json").read_text()
    rc, line = run_cli(["train", "--algo", "sac", "--steps", "64", "--out", str(run)], capsys)
    assert rc == 2 and line == (f"flexdis train: error: run folder: '{run}' holds a different run (see its run.yaml); "
                                "use another --out or delete it")
    assert (run / "result.json").read_text() == before


HOLD = ("import sys, time; from flexdisassembly.runlock import folder_lock\n"
        "with folder_lock(sys.argv[1]):\n    print('held', flush=True); time.sleep(60)\n")


def _hold_lock(folder: Path) -> subprocess.Popen:
    p = subprocess.Popen([sys.executable, "-c", HOLD, str(folder)], env=ENV, stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "held"
    return p


def test_a_second_writer_is_refused_and_a_killed_ones_lock_is_recovered(tmp_path, capsys):
    from flexdisassembly.runlock import FolderBusyError, folder_lock

    folder = tmp_path / "run"
    holder = _hold_lock(folder)
    try:
        rc, line = run_cli(["train", "--algo", "ppo", "--steps", "64", "--out", str(folder)], capsys)
        assert rc == 2 and line.startswith(f"flexdis train: error: run folder: '{folder}' is being written by pid {holder.pid}")
        with pytest.raises(FolderBusyError), folder_lock(folder):
            pass
    finally:
        holder.kill()  # kill -9: no chance to release
        holder.wait(10)
    with folder_lock(folder):  # the OS dropped the lock with its holder
        assert (folder / ".flexdis.lock.owner").is_file()


def test_reproduce_out_folder_has_one_writer(tmp_path, capsys):
    out = tmp_path / "out"
    holder = _hold_lock(out)
    try:
        rc, line = run_cli(["reproduce", "table2", "--steps", "64", "--out", str(out)], capsys)
        assert rc == 2 and line.startswith(f"flexdis reproduce: error: --out: '{out}' is being written by pid {holder.pid}")
    finally:
        holder.kill()
        holder.wait(10)


# -- 8. kill -9 --------------------------------------------------------------------------------
def _children(pid: int) -> list[int]:
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _wait_for(cond, timeout: float, what: str) -> None:
    deadline = time.time() + timeout
    while time.time() < deadline:
        if cond():
            return
        time.sleep(0.1)
    raise AssertionError(f"timed out after {timeout:.0f} s waiting for {what}")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_kill_9_of_reproduce_leaves_no_orphan_workers(tmp_path):
    pytest.importorskip("stable_baselines3")
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "flexdisassembly.cli.main", "reproduce", "table2", "--algos", "ppo", "--seeds", "1",
           "--steps", "2048", "--episodes", "3", "--workers", "2", "--backend", "sb3", "--out", str(out)]
    proc = subprocess.Popen(cmd, env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        _wait_for(lambda: len([c for c in _children(proc.pid) if _alive(c)]) >= 2, 120, "two pool workers")
        _wait_for(lambda: any(out.glob("runs/*/*/seed_*/run.yaml")), 120, "a worker to start a run")
        workers = [c for c in _children(proc.pid) if _alive(c)]
    finally:
        proc.kill()  # kill -9 of the parent only, as a crashed or OOM-killed command
        proc.wait(10)
    _wait_for(lambda: not any(_alive(w) for w in workers), 15, f"workers {workers} to die with their parent")
    # nothing lost: the rerun finishes every run (locks of the killed workers were released)
    done = subprocess.run(cmd, env=ENV, capture_output=True, text=True, timeout=400)
    assert done.returncode == 0, done.stderr[-2000:]
    assert len(list(out.glob("runs/ppo-sb3/*/seed_*/result.json"))) == 2  # SS and OO, one seed each


def test_sigterm_of_reproduce_stops_its_pool(tmp_path):
    pytest.importorskip("stable_baselines3")
    import signal

    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "flexdisassembly.cli.main", "reproduce", "table2", "--algos", "ppo", "--seeds", "2",
           "--steps", "100000", "--episodes", "3", "--workers", "2", "--backend", "sb3", "--out", str(out)]
    proc = subprocess.Popen(cmd, env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        _wait_for(lambda: any(out.glob("runs/*/*/seed_*/run.yaml")), 120, "a worker to start a run")
        workers = [c for c in _children(proc.pid) if _alive(c)]
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(30) == 128 + signal.SIGTERM
    finally:
        if proc.poll() is None:
            proc.kill()
    # The pool's workers are joined before the parent exits; the multiprocessing helpers
    # among its children (resource tracker) quit on their own once its pipe closes, which
    # takes a moment on a loaded machine. An orphaned worker would go on training for minutes.
    deadline = time.monotonic() + 10.0
    while any(_alive(w) for w in workers) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not any(_alive(w) for w in workers), [w for w in workers if _alive(w)]


def _tune_workers(tmp_path, proc_stderr=subprocess.DEVNULL):
    """``flexdis tune --workers 2`` on the JAX backend, long enough to be interrupted; returns
    the process and its two live worker processes once both have started a trial."""
    pytest.importorskip("jax")
    pytest.importorskip("optuna")
    out = tmp_path / "tune"
    cmd = [sys.executable, "-m", "flexdisassembly.cli.main", "tune", "--algo", "ppo", "--scenario", "SS", "--trials", "4",
           "--steps", "400000", "--workers", "2", "--population", "1", "--backend", "jax", "--out", str(out)]
    proc = subprocess.Popen(cmd, env=ENV, stdout=subprocess.DEVNULL, stderr=proc_stderr, text=True)
    try:
        _wait_for(lambda: len([c for c in _children(proc.pid) if _alive(c)]) >= 2, 120, "two tuning workers")
        _wait_for(lambda: len(list(out.rglob("run.yaml"))) >= 1, 180, "a worker to start a trial")
    except BaseException:
        proc.kill()
        raise
    return proc, [c for c in _children(proc.pid) if _alive(c)]


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_kill_9_of_tune_leaves_no_orphan_workers(tmp_path):
    proc, workers = _tune_workers(tmp_path)
    proc.kill()  # kill -9 of the parent only
    proc.wait(10)
    _wait_for(lambda: not any(_alive(w) for w in workers), 15, f"tuning workers {workers} to die with their parent")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_sigterm_of_tune_stops_its_workers(tmp_path):
    import signal

    proc, workers = _tune_workers(tmp_path)
    try:
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(30) == 128 + signal.SIGTERM
    finally:
        if proc.poll() is None:
            proc.kill()
    _wait_for(lambda: not any(_alive(w) for w in workers), 10, f"tuning workers {workers} to stop")


def _train_kill_resume(tmp_path, backend: str, steps: int, every: int, marker: str) -> dict:
    out = tmp_path / backend
    cmd = [sys.executable, "-m", "flexdisassembly.cli.main", "train", "--algo", "ppo", "--backend", backend,
           "--steps", str(steps), "--checkpoint-every", str(every), "--out", str(out)]
    if backend == "sb3":
        cmd += ["--set", "n_envs=2", "--set", "n_steps=128"]
    proc = subprocess.Popen(cmd, env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        _wait_for(lambda: (out / marker).exists() or proc.poll() is not None, 240, f"a checkpoint ({marker})")
        assert proc.poll() is None, "finished before the kill: raise --steps"
    finally:
        proc.kill()
        proc.wait(10)
    assert not (out / "result.json").exists()
    done = subprocess.run(cmd, env=ENV, capture_output=True, text=True, timeout=400)
    assert done.returncode == 0, done.stderr[-2000:]
    return json.loads((out / "result.json").read_text())


def test_kill_9_of_sb3_train_resumes_from_its_checkpoint(tmp_path):
    pytest.importorskip("stable_baselines3")
    result = _train_kill_resume(tmp_path, "sb3", 8_192, 1_024, "checkpoint/state.json")
    assert result["resumed_from"] >= 1_024 and result["steps"] >= 8_192
    assert not (tmp_path / "sb3" / "checkpoint").exists()
    assert load_run_policy(tmp_path / "sb3")(np.zeros((1, 5), np.float32)).shape == (1, 3)


@pytest.mark.slow  # two JAX compilations, about a minute on a loaded 2-core machine
def test_kill_9_of_jax_train_resumes_from_its_checkpoint(tmp_path):
    pytest.importorskip("jax")
    result = _train_kill_resume(tmp_path, "jax", 60_000, 4_096, "jax_checkpoint.npz")
    assert result["resumed_from"] >= 4_096 and result["steps"] >= 60_000  # the key SB3 writes too
    assert not (tmp_path / "jax" / "jax_checkpoint.npz").exists()
    assert yaml.safe_load((tmp_path / "jax" / "run.yaml").read_text())["backend"] == "jax"
