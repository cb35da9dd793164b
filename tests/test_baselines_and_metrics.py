"""Scripted controllers and the evaluation metrics measured on them."""

import math

import numpy as np
import pytest

from flexdisassembly.baselines import make_controller, toward
from flexdisassembly.evaluation import evaluate_policy, rollout, summarize
from flexdisassembly.evaluation.metrics import extraction_step, force_to_extraction, success_at_threshold
from flexdisassembly.task import TaskConfig

CFG = TaskConfig()


@pytest.mark.parametrize("scenario", ["SS", "OO", "UO", "OU", "UU", "k=80,phi=-75"])
def test_ideal_succeeds_everywhere_deg45_fails_direction(scenario):
    ideal, _ = evaluate_policy(make_controller("ideal", CFG), scenario, 40, config=CFG)
    deg45, ro = evaluate_policy(make_controller("deg45", CFG), scenario, 40, config=CFG)
    assert ideal["success_rate"] == 1.0
    assert deg45["success_rate"] == 0.0
    # deg45 fails on direction only: position is fine, the angle is 45 deg
    assert np.allclose(ro.final("theta_deg"), 45.0, atol=1.0)
    assert np.all(np.abs(ro.final("distance") - CFG.extraction_distance) < 0.01)
    assert deg45["success_vs_threshold"]["45"] > 0.3 and deg45["success_vs_threshold"]["40"] == 0.0


def test_force_ratios_are_what_the_formulas_say():
    cfg = TaskConfig(start_offset=0.0)
    ideal, _ = evaluate_policy(make_controller("ideal", cfg), "OO", 30, config=cfg)
    deg45, _ = evaluate_policy(make_controller("deg45", cfg), "OO", 30, config=cfg)
    assert ideal["force_ratio_ideal"] == pytest.approx(1.0, abs=1e-6)
    assert ideal["force_ratio_deg45"] == pytest.approx(1 / (1 + math.sin(math.pi / 4)), abs=1e-6)
    assert deg45["force_ratio_ideal"] == pytest.approx(1 + math.sin(math.pi / 4), abs=1e-6)
    assert deg45["force_ratio_deg45"] == pytest.approx(1.0, abs=1e-6)


def test_ideal_path_is_straight_and_reaches_ds():
    ro = rollout(make_controller("ideal", CFG), "k=300,phi=25", 5, config=TaskConfig(start_offset=0.0))
    pos = ro.position[:, 1:8]
    az = np.degrees(np.arctan2(pos[..., 1], pos[..., 0]))
    assert np.allclose(az, 25.0, atol=1e-9)
    assert np.allclose(ro.final("distance"), CFG.extraction_distance)


def test_toward_keeps_direction_and_lands_on_target():
    e = np.zeros((1, 3))
    target = np.array([[0.3, 0.1, 0.0]])
    a = toward(e, target, 0.05)
    assert np.max(np.abs(a)) == pytest.approx(1.0)
    assert a[0, 1] / a[0, 0] == pytest.approx(1 / 3, rel=1e-6)
    near = target - 0.01
    assert np.allclose(near + 0.05 * toward(near, target, 0.05), target, atol=1e-7)


@pytest.mark.parametrize("scenario", ["SS", "OO", "UU"])
def test_force_feedback_finds_the_direction_without_privileged_info(scenario):
    ff = make_controller("force_feedback", CFG)
    assert ff.privileged is False
    m, ro = evaluate_policy(ff, scenario, 30, config=CFG)
    assert m["success_rate"] >= 0.95
    assert m["final_theta_deg"] < 5.0
    assert m["force_ratio_ideal"] < 1.25  # close to the ideal path at equal distance


def test_force_feedback_ignores_info():
    ff = make_controller("force_feedback", CFG)
    a, _ = evaluate_policy(ff, "OO", 10, config=CFG)
    ff2 = make_controller("force_feedback", CFG)

    class Blind:
        def reset(self, n):
            ff2.reset(n)

        def __call__(self, obs, info):
            return ff2(obs, {})

    b, _ = evaluate_policy(Blind(), "OO", 10, config=CFG)
    assert a == b


def test_metrics_definitions_on_a_hand_made_rollout():
    cfg = TaskConfig(horizon=10, start_offset=0.0)

    class Stepper:
        """Moves 0.05 m/step along +x for 6 steps, then stops."""

        def reset(self, n):
            self.t = 0

        def __call__(self, obs, info):
            self.t += 1
            return np.tile([1.0 if self.t <= 6 else 0.0, 0.0, 0.0], (obs.shape[0], 1)).astype(np.float32)

    ro = rollout(Stepper(), "k=100,phi=0", 2, config=cfg)
    # first step inside |d - 1/3| <= 0.1 is d = 0.25 (step 5)
    assert list(extraction_step(ro)) == [5, 5]
    mean_f, peak_f = force_to_extraction(ro)
    expected = 100 * np.array([0.05, 0.10, 0.15, 0.20, 0.25])
    assert mean_f == pytest.approx([expected.mean()] * 2)
    assert peak_f == pytest.approx([25.0, 25.0])
    m = summarize(ro)
    assert m["success_rate"] == 1.0 and m["steps_to_extraction"] == 5.0
    d = np.array([0.05 * min(t, 6) for t in range(1, 11)])
    r = 2 * d / cfg.extraction_distance - (d / cfg.extraction_distance) ** 2
    assert m["mean_reward"] == pytest.approx(r.mean(), rel=1e-6)
    assert all(success_at_threshold(ro, 5))


def test_rollout_refuses_bad_episode_count():
    with pytest.raises(ValueError, match="episodes"):
        rollout(make_controller("ideal", CFG), "S", 0)


def test_unknown_controller():
    with pytest.raises(ValueError, match="controller: unknown name 'best'"):
        make_controller("best", CFG)
