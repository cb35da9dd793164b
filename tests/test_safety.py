"""The force shield: a sound force bound, and a limit no policy crosses."""

import json

import numpy as np
import pytest

from flexdisassembly import load_policy
from flexdisassembly.evaluation import evaluate_policy
from flexdisassembly.physics.force import interaction_force, preferred_direction
from flexdisassembly.safety import ForceShield, force_bound
from flexdisassembly.task import TaskConfig


def test_force_bound_is_never_below_the_true_force():
    rng = np.random.default_rng(0)
    n, a = 200_000, 5.0
    k = 10 ** rng.uniform(0, 3.5, n)
    p = preferred_direction(np.radians(rng.uniform(-90, 90, n)), np.radians(rng.uniform(-20, 20, n)))
    e = rng.normal(0, 0.2, (n, 3))
    e_next = e + rng.uniform(-0.05, 0.05, (n, 3)) * rng.choice([0.0, 1.0, 10.0], (n, 1))
    f, f_next = interaction_force(e, p, k, a), interaction_force(e_next, p, k, a)
    k_hat = k * rng.uniform(1.0, 3.0, n)  # any upper bound on k
    bound = force_bound(e, f, e_next, k_hat, a)
    assert np.all(bound >= f_next * (1 - 1e-9)), (f_next - bound).max()
    # radial moves are bounded tightly in front of the element
    front = np.einsum("ij,ij->i", e, p) > 0.1 * np.linalg.norm(e, axis=1)
    out = e[front] * 1.3
    np.testing.assert_allclose(force_bound(e[front], f[front], out, k[front], a), interaction_force(out, p[front], k[front], a),
                               rtol=1e-9)


def _max_force(policy, scenario, episodes=100):
    m, ro = evaluate_policy(policy, scenario, episodes)
    return m, float(ro.force.max())


def test_shield_600_keeps_deg45_under_600_n_and_ideal_still_succeeds_on_k1500_phi60():
    cfg = TaskConfig()
    _, unshielded = _max_force(load_policy("deg45"), "k=1500,phi=60")
    assert unshielded > 800  # the bad path really is dangerous
    _, shielded = _max_force(ForceShield(load_policy("deg45"), 600, cfg), "k=1500,phi=60")
    assert shielded <= 600
    m, f = _max_force(ForceShield(load_policy("ideal"), 600, cfg), "k=1500,phi=60")
    assert m["success_rate"] == 1.0 and f <= 600


@pytest.mark.parametrize("scenario", ["k=1500,phi=-85", "k=1200,phi=-45", "UU", "k=600,phi=90"])
def test_random_moves_never_cross_the_limit(scenario, random_policy):
    """A random policy wanders in every direction, the constrained zone included."""
    _, f = _max_force(ForceShield(random_policy, 150, TaskConfig()), scenario, 200)
    _, f_raw = _max_force(random_policy, scenario, 200)
    assert f <= 150 < f_raw


def test_shield_backs_off_when_over_the_limit():
    class Outward:
        def reset(self, n):
            pass

        def __call__(self, obs, info=None):
            return np.tile([1.0, 0.0, 0.0], (len(obs), 1)).astype(np.float32)

    shield = ForceShield(Outward(), 600, TaskConfig())
    shield.reset(2)
    obs = np.array([[0.3, 0.0, 0.0, 700.0, 0.3], [0.3, 0.0, 0.0, 300.0, 0.3]], np.float32)
    a = shield(obs, None)
    assert a[0, 0] < 0 and shield.backoffs.tolist() == [1, 0]  # over: back toward G
    assert 0 < a[1, 0] <= 1  # under: outward, maybe shortened


def test_shield_on_the_cli(tmp_path):
    from flexdisassembly.cli.main import main

    out = tmp_path / "m.json"
    assert main(["baseline", "deg45", "--scenario", "k=1500,phi=60", "--episodes", "20", "--shield", "600",
                 "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["shield"] == 600 and data["scenarios"]["k=1500,phi=60"]["max_force"] <= 600
    with pytest.raises(SystemExit):
        main(["baseline", "deg45", "--shield", "0"])


def test_evaluate_shields_a_trained_run_without_touching_its_cache(tmp_path):
    from policy_files import fake_jax_run, random_policy_arrays

    from flexdisassembly.cli.main import main

    run = fake_jax_run(tmp_path / "run", random_policy_arrays(seed=4))
    out = tmp_path / "e.json"
    assert main(["evaluate", str(run), "--test", "k=1500,phi=-85", "--episodes", "20", "--shield", "100",
                 "--json", str(out)]) == 0
    m = json.loads(out.read_text())["runs"][str(run)]["k=1500,phi=-85"]
    assert m["shield_limit"] == 100 and m["max_force"] <= 100
    assert not (run / "eval").exists()  # shielded results are not cached as the plain run's


def test_render_and_disassemble_take_the_shield():
    from flexdisassembly.cli.main import build_parser

    parser = build_parser()
    assert parser.parse_args(["render", "ideal", "--out", "x.gif", "--shield", "600"]).shield == 600
    assert parser.parse_args(["disassemble", "--local-planner", "ideal", "--shield", "250"]).shield == 250


def test_evaluate_run_shield_is_the_shielded_policy_uncached(tmp_path):
    """``evaluate_run(shield=)``: the run's policy behind the shield with the simulator's
    margin, scored as evaluate_policy scores it by hand; nothing cached; no rollout kept."""
    from policy_files import fake_jax_run, random_policy_arrays

    from flexdisassembly.agents import load_run_policy
    from flexdisassembly.evaluation.runs import evaluate_run
    from flexdisassembly.safety.margin import for_simulator

    run = fake_jax_run(tmp_path / "run", random_policy_arrays(seed=4))
    m = evaluate_run(run, "k=1500,phi=-85", 6, shield=100.0, sim="analytic")
    cfg = TaskConfig(reward="adaptive")
    shielded = ForceShield(load_run_policy(run), 100.0, cfg, margin=for_simulator("analytic", cfg))
    by_hand, ro = evaluate_policy(shielded, "k=1500,phi=-85", 6, config=cfg)
    assert m["max_force"] == float(ro.force.max()) <= 100 and m["shield_limit"] == 100.0
    assert m["success_rate"] == by_hand["success_rate"] and m["mean_reward"] == by_hand["mean_reward"]
    plain = evaluate_run(run, "k=1500,phi=-85", 6)
    assert "max_force" not in plain and len(list((run / "eval").glob("*.json"))) == 1  # only the plain run is cached
    with pytest.raises(ValueError, match="^keep_rollout: a shielded evaluation"):
        evaluate_run(run, "k=1500,phi=-85", 6, shield=100.0, keep_rollout=True)
