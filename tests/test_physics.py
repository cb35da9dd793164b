"""Pins every formula of docs/task.md's force model."""

import math

import numpy as np
import pytest

from flexdisassembly.physics import (
    force_components,
    force_on_gripper,
    force_state,
    interaction_force,
    off_axis_force,
    preferred_direction,
    sensed_force,
)

K, A = 200.0, 5.0


def at_angle(d, theta_deg, phi_deg=0.0, tilt_deg=0.0):
    """Point at distance d, angle theta from p (rotated about an axis tilted by tilt)."""
    p = preferred_direction(np.radians(phi_deg))
    q = np.array([-math.sin(math.radians(phi_deg)), math.cos(math.radians(phi_deg)), 0.0])
    z = np.array([0.0, 0.0, 1.0])
    side = math.cos(math.radians(tilt_deg)) * q + math.sin(math.radians(tilt_deg)) * z
    th = math.radians(theta_deg)
    return d * (math.cos(th) * p + math.sin(th) * side), p


@pytest.mark.parametrize("d", [0.01, 0.1, 1 / 3, 0.5])
@pytest.mark.parametrize("phi", [0.0, 30.0, -60.0, 170.0])
def test_force_along_p_is_elastic_only(d, phi):
    e, p = at_angle(d, 0.0, phi)
    assert interaction_force(e, p, K, A) == pytest.approx(K * d, rel=1e-12)


@pytest.mark.parametrize("d", [0.05, 0.2, 0.4])
def test_force_at_45_deg(d):
    e, p = at_angle(d, 45.0)
    assert interaction_force(e, p, K, A) == pytest.approx((1 + math.sin(math.pi / 4)) * K * d, rel=1e-12)
    # ~1.71 times the ideal path at the same distance
    assert interaction_force(e, p, K, A) / (K * d) == pytest.approx(1.7071, abs=1e-4)


@pytest.mark.parametrize("theta", [90.5, 120.0, 180.0])
@pytest.mark.parametrize("d", [0.05, 0.3])
def test_constrained_zone(theta, d):
    e, p = at_angle(d, theta)
    assert interaction_force(e, p, K, A) == pytest.approx(A + 2 * K * d, rel=1e-12)


def test_boundary_at_90_deg_belongs_to_front():
    e, p = at_angle(0.2, 90.0)
    # theta = 90 exactly is not "> 90": sin(90) k d + k d
    assert interaction_force(e, p, K, A) == pytest.approx(2 * K * 0.2, rel=1e-9)


def test_zero_at_grasp_point():
    p = preferred_direction(np.array(0.3))
    assert interaction_force(np.zeros(3), p, K, A) == 0.0
    assert np.all(force_on_gripper(np.zeros((4, 3)), np.broadcast_to(p, (4, 3)), K, A) == 0.0)


def test_symmetric_about_p():
    rng = np.random.default_rng(0)
    for _ in range(50):
        d, theta, tilt, phi = rng.uniform(0.01, 0.5), rng.uniform(0, 180), rng.uniform(0, 360), rng.uniform(-180, 180)
        e1, p = at_angle(d, theta, phi, tilt)
        e2, _ = at_angle(d, theta, phi, tilt + rng.uniform(0, 360))
        assert interaction_force(e1, p, K, A) == pytest.approx(interaction_force(e2, p, K, A), rel=1e-9)


def test_monotone_in_angle_at_fixed_distance():
    thetas = np.linspace(0, 180, 181)
    pts = np.stack([at_angle(0.25, t)[0] for t in thetas])
    p = preferred_direction(np.zeros(len(thetas)))
    f = interaction_force(pts, p, K, A)
    assert np.all(np.diff(f) >= -1e-9)
    assert f.argmin() == 0


def test_batch_matches_scalar_path_and_closed_form():
    rng = np.random.default_rng(1)
    e = rng.uniform(-0.5, 0.5, (200, 3))
    phi = rng.uniform(-np.pi, np.pi, 200)
    p = preferred_direction(phi)
    k = rng.uniform(10, 1000, 200)
    batch = force_state(e, p, k, A)
    for i in range(0, 200, 17):
        s = force_components(*map(float, e[i]), *map(float, p[i]), float(k[i]), A)
        assert s.total == batch.total[i]
        assert s.distance == batch.distance[i]
    closed = off_axis_force(batch.distance, k, batch.theta, A)
    np.testing.assert_allclose(batch.total, closed, rtol=1e-9)


def test_force_vector_points_back_to_grasp_point():
    e, p = at_angle(0.3, 30.0)
    f = force_on_gripper(e, p, K, A)
    assert np.linalg.norm(f) == pytest.approx(interaction_force(e, p, K, A))
    assert np.dot(f, e) < 0 and np.linalg.norm(np.cross(f, e)) < 1e-9


def test_sensor_noise_is_clipped_at_zero_and_zero_mean():
    f = np.full(100_000, 10.0)
    n = np.random.default_rng(2).standard_normal(f.shape)
    s = sensed_force(f, 0.5, n)
    assert s.min() >= 0.0
    assert abs(s.mean() - 10.0) < 0.01
    assert abs(s.std() - 0.5) < 0.01
    assert np.all(sensed_force(np.zeros(5), 2.0, -np.ones(5)) == 0.0)
    assert np.array_equal(sensed_force(f, 0.0, n), f)
