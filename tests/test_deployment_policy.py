"""flexdisassembly.load_policy: one act()/reset() interface for every kind of policy."""

import subprocess
import sys
import textwrap

import numpy as np
import pytest
from policy_files import fake_jax_run, random_policy_arrays, write_npz

import flexdisassembly
from flexdisassembly.evaluation import evaluate_policy


def test_scripted_controllers_by_name_act_on_one_observation_and_a_batch():
    ff = flexdisassembly.load_policy("force_feedback")
    obs = np.array([0.001, 0.002, 0.0, 1.0, 0.0022], np.float32)
    ff.reset()
    a = ff.act(obs)
    assert a.shape == (3,) and np.all(np.abs(a) <= 1)
    ff.reset(4)
    assert ff.act(np.repeat(obs[None], 4, 0)).shape == (4, 3)
    with pytest.raises(ValueError, match="reset for 4"):
        ff.act(obs)  # a single observation after reset(4)


def test_privileged_controller_needs_the_direction_and_steers_by_it():
    with pytest.raises(KeyError, match="phi_deg"):
        flexdisassembly.load_policy("ideal").act(np.zeros(5, np.float32))
    a = flexdisassembly.load_policy("ideal", phi_deg=90.0).act(np.zeros(5, np.float32))
    np.testing.assert_allclose(a, [0.0, 1.0, 0.0], atol=1e-6)  # straight along +y
    with pytest.raises(ValueError, match="phi_deg"):
        flexdisassembly.load_policy("force_feedback", phi_deg=10.0)


def test_policy_is_a_batched_policy_for_evaluation():
    m, _ = evaluate_policy(flexdisassembly.load_policy("ideal"), "S", 8)
    assert m["success_rate"] == 1.0


def test_jax_run_folder_and_npz_file_give_the_same_actions(tmp_path):
    arrays = random_policy_arrays(seed=1)
    run = fake_jax_run(tmp_path / "run", arrays)
    obs = np.random.default_rng(0).uniform(-0.2, 0.3, (32, 5)).astype(np.float32)
    a_run = flexdisassembly.load_policy(run).act(obs)
    a_npz = flexdisassembly.load_policy(write_npz(tmp_path / "p.npz", arrays)).act(obs)
    np.testing.assert_array_equal(a_run, a_npz)
    assert a_run.shape == (32, 3) and np.abs(a_run).max() <= 1


def test_bad_policy_names_are_refused_by_name(tmp_path):
    with pytest.raises(FileNotFoundError, match="neither a run folder"):
        flexdisassembly.load_policy(tmp_path / "missing")
    with pytest.raises(ValueError, match=r"shape \(5,\)"):
        flexdisassembly.load_policy("force_feedback").act(np.zeros(4))


def test_loading_and_evaluating_a_jax_run_imports_neither_jax_nor_torch(tmp_path):
    run = fake_jax_run(tmp_path / "run", random_policy_arrays(seed=2))
    code = textwrap.dedent(f"""
        import sys
        import flexdisassembly
        from flexdisassembly.agents import load_run_policy
        from flexdisassembly.evaluation import evaluate_policy
        from flexdisassembly.evaluation.runs import evaluate_run
        p = flexdisassembly.load_policy({str(run)!r})
        m, _ = evaluate_policy(load_run_policy({str(run)!r}), "S", 4)
        evaluate_run({str(run)!r}, "S", 4)
        from flexdisassembly.cli.main import main
        assert main(["evaluate", {str(run)!r}, "--test", "O", "--episodes", "4"]) == 0
        bad = sorted(m for m in ("jax", "jaxlib", "torch", "optax", "stable_baselines3") if m in sys.modules)
        print("IMPORTED", bad)
        sys.exit(1 if bad else 0)
    """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "IMPORTED []" in out.stdout


# -- the one numpy player and the one resolver ---------------------------------------------------
def test_one_numpy_player_plays_every_policy_file_and_sb3_rounding_is_a_flag(tmp_path):
    """JAX run, SB3 run and a plain .npz are all played by agents.policy_file.NumpyPolicy; an
    SB3 run's differs only by rounding the network input through float32, as SB3's torch does."""
    from flexdisassembly.agents import load_run_policy
    from flexdisassembly.agents.policy_file import NumpyPolicy

    arrays = random_policy_arrays(seed=5)
    jax_run = fake_jax_run(tmp_path / "jax", arrays)
    sb3_run = fake_jax_run(tmp_path / "sb3", arrays)
    (sb3_run / "run.yaml").write_text((sb3_run / "run.yaml").read_text().replace("backend: jax", "backend: sb3"))
    plain = flexdisassembly.load_policy(write_npz(tmp_path / "p.npz", arrays)).batched
    players = [load_run_policy(jax_run), load_run_policy(sb3_run), plain]
    assert all(type(p) is NumpyPolicy for p in players)
    assert [p.sb3_rounding for p in players] == [False, True, False] and players[1].name == "ppo:sb3"

    obs = np.random.default_rng(1).uniform(-0.2, 0.3, (64, 5)) * [1, 1, 1, 400, 1]
    x32 = ((obs.astype(np.float32).astype(np.float64) - arrays["obs_mean"]) / np.sqrt(arrays["obs_var"] + 1e-8))
    x64 = (obs - arrays["obs_mean"]) / np.sqrt(arrays["obs_var"] + 1e-8)
    for p, x in ((players[0], x64), (players[1], x32.astype(np.float32).astype(np.float64))):
        np.testing.assert_array_equal(p.network_input(obs), np.clip(x, -10, 10))
    assert np.abs(players[1].network_input(obs) - players[0].network_input(obs)).max() > 0  # the flag does something


def test_the_resolver_names_the_field_and_labels_runs_by_folder(tmp_path):
    from flexdisassembly.deployment.policy import load_policy, run_label

    run = fake_jax_run(tmp_path / "my-run", random_policy_arrays(seed=2))
    p = load_policy(str(run))
    assert p.kind == "agent" and p.name == "my-run" and run_label(p, str(run)) == "my-run"
    assert run_label(load_policy("ideal"), "ideal") == "ideal"
    with pytest.raises(FileNotFoundError, match=r"^--local-planner: 'nowhere' is neither a run folder"):
        load_policy("nowhere", field="--local-planner")
