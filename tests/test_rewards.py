"""Pins the reward formulas of docs/task.md (base, adaptive, fixed, R_min strategies)."""

import numpy as np
import pytest

from flexdisassembly.rewards import (
    EXTRACTION_DISTANCE,
    R_MIN_STRATEGIES,
    RewardSpec,
    alpha,
    base_reward,
    normalized_reward,
    reward_max,
    reward_min,
)

D = np.linspace(0.0, 0.5, 50_001)
KS = [10.0, 50.0, 200.0, 450.0, 1000.0]


def test_alpha_reading():
    # alpha = 2 beta k^2 d_s = k^2 / 1.5 with d_s = 1/3
    for k in KS:
        assert alpha(k) == pytest.approx(k**2 / 1.5)


@pytest.mark.parametrize("k", KS)
def test_base_reward_peaks_at_extraction_distance(k):
    r = base_reward(D, k * D, alpha(k))
    assert D[r.argmax()] == pytest.approx(EXTRACTION_DISTANCE, abs=1e-4)
    assert r.max() == pytest.approx(reward_max(k), rel=1e-8)


@pytest.mark.parametrize("strategy", R_MIN_STRATEGIES)
def test_adaptive_reward_peaks_at_ds_and_is_identical_across_k(strategy):
    spec = RewardSpec(r_min=strategy)
    curves = [spec(D, k * D, spec.coefficients(np.asarray(k))) for k in KS]
    for c in curves:
        assert D[c.argmax()] == pytest.approx(EXTRACTION_DISTANCE, abs=1e-4)
        assert c.max() == pytest.approx(1.0)
    if strategy == "workspace":
        # its R_min holds the constraint constant a (not proportional to k^2), so the
        # curves differ across k: one more reason it is not the default
        assert np.abs(curves[0] - curves[-1]).max() > 0.05
    else:
        for c in curves:
            np.testing.assert_allclose(c, curves[0], atol=1e-12)


@pytest.mark.parametrize("strategy", R_MIN_STRATEGIES)
def test_normalised_reward_is_bounded(strategy):
    rng = np.random.default_rng(0)
    d = rng.uniform(0, 0.5, 10_000)
    f = rng.uniform(0, 2_000, 10_000)
    k = rng.uniform(1, 2000, 10_000)
    for mode in ("adaptive", "fixed"):
        spec = RewardSpec(mode=mode, r_min=strategy)
        r = spec(d, f, spec.coefficients(k))
        assert np.all(np.abs(r) <= 1.0)


def test_symmetric_strategy_is_r_over_rmax():
    spec = RewardSpec(r_min="symmetric")
    k = np.array([200.0, 500.0])
    d, f = np.array([0.1, 0.2]), np.array([30.0, 150.0])
    expected = np.clip(base_reward(d, f, alpha(k)) / reward_max(k), -1, 1)
    np.testing.assert_allclose(spec(d, f, spec.coefficients(k)), expected)
    # 0 at the grasp point, 1 at the peak
    assert spec(0.0, 0.0, spec.coefficients(200.0)) == 0.0
    assert spec(EXTRACTION_DISTANCE, 200.0 * EXTRACTION_DISTANCE, spec.coefficients(200.0)) == pytest.approx(1.0)


def test_zero_strategy_maps_grasp_point_to_minus_one():
    spec = RewardSpec(r_min="zero")
    assert spec(0.0, 0.0, spec.coefficients(200.0)) == -1.0


def test_workspace_strategy_is_the_worst_reachable_reward():
    k, a, r = 300.0, 5.0, 0.5
    rmin = reward_min(k, "workspace", constraint_force=a, workspace_radius=r)
    d = np.linspace(1e-6, r, 10_001)
    worst = base_reward(d, a + 2 * k * d, alpha(k)).min()  # constrained zone is the worst angle
    assert rmin == pytest.approx(worst, rel=1e-6)
    # it squeezes the grasp point close to +1: the learnability problem docs/task.md warns about
    spec = RewardSpec(r_min="workspace")
    assert spec(0.0, 0.0, spec.coefficients(k)) > 0.7


def test_fixed_reward_does_not_adapt():
    fixed = RewardSpec(mode="fixed", k_ref=50.0)
    adaptive = RewardSpec(mode="adaptive")
    for k in KS:
        c = fixed.coefficients(np.asarray(k))
        assert c.alpha == pytest.approx(alpha(50.0))
        assert c.r_max == pytest.approx(reward_max(50.0))
    # at k = k_ref both rewards agree
    np.testing.assert_allclose(
        fixed(D, 50 * D, fixed.coefficients(np.asarray(50.0))), adaptive(D, 50 * D, adaptive.coefficients(np.asarray(50.0)))
    )
    # elsewhere the fixed reward's peak moves: for stiffer elements it sits close to G
    r200 = fixed(D, 200 * D, fixed.coefficients(np.asarray(200.0)))
    assert D[r200.argmax()] < 0.05
    r10 = fixed(D, 10 * D, fixed.coefficients(np.asarray(10.0)))
    assert D[r10.argmax()] > 0.15  # saturated at +1 well before d_s and beyond it


def test_off_axis_optimum_moves_inward():
    # SPEC: d* = d_s / (1 + sin theta)^2 off the ideal line
    k, theta = 200.0, np.radians(30.0)
    r = base_reward(D, k * D * (1 + np.sin(theta)), alpha(k))
    assert D[r.argmax()] == pytest.approx(EXTRACTION_DISTANCE / (1 + np.sin(theta)) ** 2, abs=1e-4)


def test_bad_spec_is_refused_by_name():
    with pytest.raises(ValueError, match="r_min"):
        RewardSpec(r_min="lowest")
    with pytest.raises(ValueError, match="mode"):
        RewardSpec(mode="static")
    with pytest.raises(ValueError, match="k_ref"):
        RewardSpec(k_ref=0)


def test_convenience_matches_spec():
    assert normalized_reward(0.2, 40.0, 200.0) == RewardSpec()(0.2, 40.0, RewardSpec().coefficients(200.0))
