"""The least-squares direction fit (``line_fit``) and the ``fit_line`` controller: the closed
form (exact readings give the direction exactly, nuisances do not move it), numpy == JAX,
the controller's success under noise, the residual features' shapes."""

import numpy as np
import pytest

from flexdisassembly.baselines.controllers import make_controller
from flexdisassembly.evaluation.evaluate import evaluate_policy
from flexdisassembly.observation.features import make_features
from flexdisassembly.observation.line_fit import SCALARS, LineFitResidual
from flexdisassembly.physics.force import force_components
from flexdisassembly.task import TaskConfig

#: The sixth round's probe (docs/generalisation.md): the closed forms below that name 4 N, a 10-degree
#: clean bracket or the 22.5-degree clean step are computed for it.
SIXTH = {"force_threshold_clean": 4.0, "bracket_clean_deg": 10.0, "confidence": 9.0, "quiet_holds": 2,
         "arc_step_clean_deg": 22.5, "arc_turn_clean": 1.0, "min_dof": 0}

ARC = [(0.004, -0.003, 0.002)] + [(0.03 * np.cos(a), 0.03 * np.sin(a), 0.0) for a in np.radians(np.arange(0, 91, 15))] \
    + [(0.03 * np.cos(a), 0.03 * np.sin(a), 0.0) for a in np.radians(np.arange(75, -91, -15))]


def _readings(k, phi_deg, path, bias=0.0, motion=0.0):
    """Observations ``(T, 5)`` of the model force along ``path`` plus a bias and a motion term."""
    p = np.radians(phi_deg)
    obs, last = [], np.asarray(path[0])
    for i, e in enumerate(np.asarray(path, dtype=np.float64)):
        f = force_components(e[0], e[1], e[2], np.cos(p), np.sin(p), 0.0, k, 5.0).total
        moved = 0.0 if i == 0 else np.linalg.norm(e - last)
        obs.append([*e, f + bias + motion * moved, np.linalg.norm(e)])
        last = e
    return np.asarray(obs)


def _estimate(feats, obs):
    feats.reset(obs[:1])
    for o in obs[1:]:
        feats.push(o[None])
    return np.degrees(feats.psi[0])


@pytest.mark.parametrize("k, phi", [(10.0, 0.0), (150.0, 75.0), (1500.0, -85.0), (300.0, -90.0), (600.0, 37.0)])
def test_exact_readings_give_the_direction_exactly(k, phi):
    assert _estimate(LineFitResidual(), _readings(k, phi, ARC)) == pytest.approx(phi, abs=1e-9)


@pytest.mark.parametrize("bias, motion", [(3.0, 0.0), (-1.5, 0.0), (0.0, -40.0), (2.0, 60.0)])
def test_bias_and_motion_do_not_move_the_estimate(bias, motion):
    for k, phi in [(50.0, -60.0), (800.0, 45.0)]:
        obs = _readings(k, phi, ARC, bias, motion)
        # (sticky off: the fit alone, not the pull's line, which the probe's phase may already hold)
        assert _estimate(LineFitResidual(sticky=False), obs) == pytest.approx(phi, abs=1e-9), (k, phi)
    # without the nuisance regressors a bias does move it (the test can fail)
    off = _estimate(LineFitResidual(nuisance=()), _readings(50.0, -60.0, ARC, 3.0))
    assert abs(off + 60.0) >= 1.0


def test_one_ray_carries_no_direction_information():
    """Readings along the door normal fit every candidate alike: the tie goes to the normal."""
    ray = [(0.01 * i, 0.0, 0.0) for i in range(1, 8)]
    assert _estimate(LineFitResidual(), _readings(300.0, 50.0, ray)) == pytest.approx(0.0, abs=1e-9)


def test_numpy_and_jax_agree():
    jax = pytest.importorskip("jax")
    import jax.numpy as jnp

    feats = LineFitResidual()
    obs = _readings(300.0, 20.0, ARC, 1.0, -40.0)
    state = feats.initial(jnp.asarray(obs[0], jnp.float32), jnp)
    push = jax.jit(lambda s, o: feats.pushed(*s, o, jnp))
    for o in obs[1:]:
        state = push(state, jnp.asarray(o, jnp.float32))
    assert _estimate(feats, obs) == pytest.approx(float(np.degrees(state[2])), abs=1.01)
    x_np = feats.features()[0]
    x_jax = np.asarray(feats.compute(*state, jnp))
    np.testing.assert_allclose(x_jax[:8], x_np[:8], atol=1e-4)  # position, phase, probe radius
    a_jax = np.asarray(feats.world(state[2], jnp.zeros(3), jnp, state[0], state[3], state[1]))
    np.testing.assert_allclose(a_jax, feats.to_world(np.zeros((1, 3)))[0], atol=1e-4)


def test_residual_features_shapes_and_zero_residual_is_the_base():
    feats = make_features({"type": "line_fit", "residual_scale": 0.3})
    obs = _readings(150.0, 30.0, ARC[:5])
    x = feats.reset(np.repeat(obs[:1], 4, axis=0))
    assert x.shape == (4, feats.dim) and x.dtype == np.float32
    base = feats.base_action(feats.pos, feats.force, feats.psi, feats.t)
    np.testing.assert_allclose(feats.to_world(np.zeros((4, 3))), base, atol=1e-6)
    moved = feats.to_world(np.ones((4, 3)))
    assert np.all(np.abs(moved) <= 1.0) and not np.allclose(moved, base)


@pytest.mark.parametrize("element, task", [("k=50,phi=-60", {"force_noise_std": 0.5}),
                                           ("k=300,phi=-90", {"force_bias_std": 1.0, "force_lag": 0.5}),
                                           ("k=1500,phi=10", {"force_noise_std": 2.0})])
def test_fit_line_extracts_under_the_gap(element, task):
    cfg = TaskConfig(**task)
    metrics, _ = evaluate_policy(make_controller("fit_line", cfg), element, 20, seed=0, config=cfg)
    assert metrics["success_rate"] >= 0.9, metrics["success_rate"]


def test_fit_line_clean_force_is_near_ideal():
    cfg = TaskConfig()
    for element in ("k=10,phi=0", "k=800,phi=45"):
        metrics, _ = evaluate_policy(make_controller("fit_line", cfg), element, 10, seed=0, config=cfg)
        assert metrics["success_rate"] == 1.0 and metrics["force_ratio_ideal"] < 1.2, (element, metrics)


@pytest.mark.parametrize("kwargs, field", [({"force_threshold": -1.0}, "force_threshold"),
                                           ({"nuisance": ("drift",)}, "nuisance"),
                                           ({"probe_max": 0.001}, "probe_max"),
                                           ({"phi_range_deg": (-120.0, 90.0)}, "phi_range_deg"),
                                           ({"pull_reserve": 99}, "pull_reserve"),
                                           ({"force_threshold_clean": 20.0}, "force_threshold_clean"),
                                           ({"noise_sigmas": -1.0}, "noise_sigmas"),
                                           ({"quiet_holds": 3}, "quiet_holds"),
                                           ({"quiet_settled": -0.1}, "quiet_settled"),
                                           ({"arc_step_clean_deg": 120.0}, "arc_step_clean_deg"),
                                           ({"arc_turn": -1.0}, "arc_turn"),
                                           ({"arc_turn_clean": 11.0}, "arc_turn_clean"),
                                           ({"arc_turn_steps": -0.5}, "arc_turn_steps"),
                                           ({"out_min_grow": 2.5}, "out_min_grow")])
def test_bad_settings_are_refused_by_name(kwargs, field):
    with pytest.raises(ValueError, match=f"^{field}:"):
        LineFitResidual(**kwargs)


def test_a_residual_holding_back_does_not_stall_the_probe():
    """A residual that keeps the gripper short of probe_max still gets the arc by out_steps."""
    from flexdisassembly.envs import FlexibleExtractionEnv
    from flexdisassembly.observation.features import FeatureWrapper

    feats = LineFitResidual(residual_scale=0.1, out_steps=10)
    env = FeatureWrapper(FlexibleExtractionEnv("S"), feats)
    env.reset(seed=0, options={"k": 10.0, "phi_deg": 0.0, "offset": np.zeros(3)})
    for _ in range(11):
        env.step(np.array([-1.0, 0.0, 0.0], np.float32))  # 5 mm inward on every step
    assert feats.scalars(feats.force)["r_probe"][0] > 0


def test_jax_feature_env_matches_the_numpy_wrapper():
    """The line_fit features inside the jitted FeatureEnv step equal the numpy wrapper's on one trajectory."""
    jax = pytest.importorskip("jax")
    import jax.numpy as jnp

    from flexdisassembly.agents.jax_backend.feature_env import FeatureEnv, FeatureEnvState
    from flexdisassembly.envs import FlexibleExtractionEnv
    from flexdisassembly.envs.jax_env import JaxExtractionEnv
    from flexdisassembly.observation.features import FeatureWrapper

    spec = {"type": "line_fit", "residual_scale": 0.1}
    offset = np.array([0.004, -0.003, 0.002])
    wrapped = FeatureWrapper(FlexibleExtractionEnv("S"), make_features(spec))
    wrapped.reset(seed=0, options={"k": 300.0, "phi_deg": -40.0, "offset": offset})
    fenv = FeatureEnv(JaxExtractionEnv("S"), make_features(spec))
    obs, es = fenv.env.reset_to(300.0, -40.0, offset)
    state = FeatureEnvState(es, fenv._start(obs))
    step = jax.jit(fenv.step_autoreset)
    for t in range(20):
        x_np, *_ = wrapped.step(np.zeros(3, np.float32))
        x_jax, state, *_ = step(jax.random.PRNGKey(t), state, jnp.zeros(3))
        np.testing.assert_allclose(np.asarray(x_jax)[:8], x_np[:8], atol=2e-3, err_msg=f"step {t + 1}")
    assert abs(np.degrees(float(state.feat.psi)) + 40.0) <= 1.01
    assert abs(np.degrees(wrapped.features.psi[0]) + 40.0) <= 1e-6


def test_noise_sigma_is_the_weighted_residual_closed_form():
    """On one ray ``F = k' d``: the sigma estimate is sqrt(sum w r^2 / sum w * n / (n - 1) + 0.05^2)
    of the weighted least-squares line through the origin, computed here from scratch."""
    feats = LineFitResidual(nuisance=())
    rng = np.random.default_rng(3)
    d = 0.01 * np.arange(1, 13)
    y = 120.0 * d + rng.normal(0.0, 1.5, d.size) + 2.0
    obs = np.array([[di, 0.0, 0.0, yi, di] for di, yi in zip(d, y)])
    _estimate(feats, obs)
    w = 1.0 / (1.0 + (y / feats.force_ref) ** 2)
    slope = np.sum(w * d * y) / np.sum(w * d * d)
    expect = np.sqrt(np.sum(w * (y - slope * d) ** 2) / np.sum(w) * d.size / (d.size - 1) + 0.05 ** 2)
    assert feats.scalars(feats.force)["sigma"][0] == pytest.approx(expect, rel=1e-4)


def test_noise_sigma_tracks_the_sensor_noise_and_sets_the_probe():
    for sigma in (0.5, 2.0):
        cfg = TaskConfig(force_noise_std=sigma)
        ctrl = make_controller("fit_line", cfg)
        evaluate_policy(ctrl, "k=300,phi=-90", 1, seed=0, config=cfg)
        assert ctrl.features.scalars(ctrl.features.force)["sigma"][0] == pytest.approx(sigma, rel=0.35)
    feats = LineFitResidual(**SIXTH)
    thr, r_min, bracket = feats.probe_targets(np.array([0.0, 0.1, 1.0, 2.0, 5.0]))
    np.testing.assert_allclose(thr, [15.0, 4.0, 12.0, 15.0, 15.0])  # 0: the noise not yet known; 12 sigmas in [4, 15] N
    np.testing.assert_allclose(r_min, [0.01, 0.005, 0.005 + 0.005 * 8.0 / 11.0, 0.01, 0.01])
    np.testing.assert_allclose(np.degrees(bracket), [20.0, 10.0, 10.0 + 10.0 * 8.0 / 11.0, 20.0, 20.0])
    # the arc's step moves alike, 22.5 degrees at the clean threshold to 15 at the noisy one (a chord within a step)
    np.testing.assert_allclose(np.degrees(feats.arc_increment(0.02, np, thr)), [15.0, 22.5, 22.5 - 7.5 * 8.0 / 11.0, 15.0, 15.0])


def test_a_clean_sensor_probes_closer_than_a_noisy_one():
    """The quiet test and the noise estimate: the arc's radius on a clean sensor is smaller."""
    radius = {}
    for sigma in (0.0, 2.0):
        cfg = TaskConfig(force_noise_std=sigma)
        ctrl = make_controller("fit_line", cfg)
        evaluate_policy(ctrl, "k=150,phi=75", 4, seed=0, config=cfg)
        radius[sigma] = ctrl.features.scalars(ctrl.features.force)["r_probe"]
    assert np.all(radius[0.0] < 0.031) and np.mean(radius[2.0]) > 2 * np.mean(radius[0.0]), radius


def test_an_array_module_without_linalg_is_refused_by_name():
    """The fit needs ``xp.linalg.solve`` (the ONNX tracer has one: tests/test_onnx_line_fit.py): one line."""
    from types import SimpleNamespace

    feats = LineFitResidual()
    with pytest.raises(ValueError, match="^features: line_fit needs an array module with linalg.solve"):
        feats.initial(np.zeros(5), SimpleNamespace(repeat=np.repeat))


def test_pretrained_robust_loads_and_extracts_under_noise():
    """The shipped line_fit residual policy: a clean and a 2 N noise element, fixed seed."""
    pytest.importorskip("jax")
    from flexdisassembly.agents import load_run_policy

    for element, task in (("k=800,phi=45", {}), ("k=1500,phi=10", {"force_noise_std": 2.0})):
        cfg = TaskConfig(**task)
        metrics, _ = evaluate_policy(load_run_policy("pretrained:robust"), element, 5, seed=0, config=cfg)
        assert metrics["success_rate"] == 1.0 and metrics["force_ratio_ideal"] < 1.25, (element, metrics)


def test_the_second_hold_reads_the_arms_motion_term_as_motion_not_noise():
    """With the motion term (the reading after a move is off by ``g s``, a held one is not) one
    hold compares a moving and a settled reading and fails; the second compares two settled ones."""
    cfg = TaskConfig(force_motion_gain=-40.0)
    radius, passed = {}, {}
    for holds in (1, 2):
        ctrl = make_controller("fit_line", cfg, quiet_holds=holds)
        evaluate_policy(ctrl, "k=150,phi=75", 4, seed=0, config=cfg)
        sc = ctrl.features.scalars(ctrl.features.force)
        radius[holds] = sc["r_probe"]
        passed[holds] = sc["held"]
    assert np.all(passed[2] == 2) and np.mean(radius[2]) < 0.8 * np.mean(radius[1]), radius


def test_pulling_the_line_moves_only_for_a_better_fit_by_the_confidence_margin():
    """``sticky``: once pulling, readings that favour another line by less than the margin keep
    the line; enough of them move it (the test can fail both ways)."""
    def pulled(sticky, n_pull):
        feats = LineFitResidual(sticky=sticky)
        obs = _readings(300.0, 20.0, ARC)
        feats.reset(obs[:1])
        for o in obs[1:]:
            feats.push(o[None])
        feats.force[..., feats.n_sums + SCALARS.index("pull")] = 1.0
        line = np.radians(20.0)
        way = [(0.05 + 0.03 * i) * np.array([np.cos(line), np.sin(line), 0.0]) for i in range(n_pull)]
        for o in _readings(300.0, 30.0, way):  # readings of a line 10 degrees away
            feats.push(o[None])
        return np.degrees(feats.psi[0])

    assert pulled(False, 2) != pytest.approx(20.0, abs=0.5)
    assert pulled(True, 2) == pytest.approx(20.0, abs=1e-9)
    assert pulled(True, 12) != pytest.approx(20.0, abs=0.5)


def test_the_way_out_aims_at_the_clean_threshold_until_the_quiet_test():
    """``aim_clean``: on a clean sensor the step out is aimed at 4 N (not at the 15 N of a noise not
    yet known), so the arc starts nearer the clean threshold's radius."""
    cfg = TaskConfig()
    radius = {}
    for aim in (False, True):
        ctrl = make_controller("fit_line", cfg, **SIXTH, aim_clean=aim)
        evaluate_policy(ctrl, "k=50,phi=-60", 4, seed=0, config=cfg)
        radius[aim] = ctrl.features.scalars(ctrl.features.force)["r_probe"]
    clean_radius = 4.0 / (50.0 * (1.0 + np.sin(np.radians(60.0))))  # F = k d (1 + |sin 60|) = 4 N out along the normal
    assert np.mean(radius[True]) < 0.8 * np.mean(radius[False]), radius
    assert np.all(radius[True] < 1.6 * clean_radius), (radius[True], clean_radius)


def test_the_turn_margin_moves_from_one_bracket_clean_to_two_noisy():
    """``turn_margin``: ``arc_turn_clean`` (1) bracket margins at the clean threshold, ``arc_turn`` (2) at
    the noisy one (and while the noise is unknown), linear in the threshold between them."""
    feats = LineFitResidual(**SIXTH)
    sigma = np.array([0.0, 0.1, 1.0, 2.0])
    thr, _, bracket = feats.probe_targets(sigma)
    u = np.array([1.0, 0.0, 8.0 / 11.0, 1.0])  # (12 sigma - 4) / (15 - 4), clipped
    np.testing.assert_allclose(feats.turn_margin(thr, bracket), (1.0 + u) * bracket)
    np.testing.assert_allclose(LineFitResidual(**{**SIXTH, "arc_turn_clean": 2.0}).turn_margin(thr, bracket),
                               2.0 * bracket)


def test_a_clean_sensors_arc_keeps_close_to_its_estimate():
    """At a 0.3 N sensor (about the arm's scatter) the soft element on the door normal: turning one
    bracket past the estimate visits a narrower arc and costs less force than turning two."""
    cfg = TaskConfig(force_noise_std=0.3)
    width, force = {}, {}
    for turn in (1.0, 2.0):
        ctrl = make_controller("fit_line", cfg, arc_turn_clean=turn)
        metrics, _ = evaluate_policy(ctrl, "k=10,phi=0", 10, seed=0, config=cfg)
        sc = ctrl.features.scalars(ctrl.features.force)
        assert metrics["success_rate"] == 1.0, (turn, metrics)
        width[turn], force[turn] = np.mean(sc["hi"] - sc["lo"]), metrics["force_ratio_ideal"]
    assert width[1.0] < 0.8 * width[2.0] and force[1.0] < force[2.0] - 0.02, (width, force)


def _arc_state(feats, psi, alpha, r=0.05, direction=1.0, lo=None, hi=None):
    """One arcing step's inputs: at ``alpha`` (deg), not confident, clean sensor; visited azimuths ``[lo, hi]``
    (deg; default bracketed about ``psi``: from 34 deg under it to ``alpha``)."""
    a, p = np.radians(alpha), np.radians(psi)
    lo = p - 0.6 if lo is None else np.radians(lo)
    hi = a if hi is None else np.radians(hi)
    sc = {name: np.array([0.0]) for name in SCALARS}
    sc.update(r_probe=np.array([r]), alpha=np.array([a]), lo=np.array([lo]), hi=np.array([hi]),
              dir=np.array([direction]), prev=np.array([5.0]), held=np.array([2.0]))
    e = np.array([[r * np.cos(a), r * np.sin(a), 0.0]])
    return feats._phase(e, np.array([5.0]), np.array([p]), np.array([5.0]), sc, np.array([False]),
                        np.array([0.1]), np.array([0.0]), np)


def test_an_unconfident_arc_swings_over_three_azimuths_not_two():
    """On a clean sensor the turn margin is one bracket (10 deg) but the arc's step is 22.5 deg: the arc
    turns only past ``max(margin, 0.6 step)`` = 13.5 deg, so it never swings between two azimuths (which
    fit any line between them); past that it turns."""
    feats = LineFitResidual(**SIXTH)
    assert np.degrees(feats.turn_margin(4.0, np.radians(10.0))) == pytest.approx(10.0)
    assert np.degrees(feats.arc_increment(0.05, np, 4.0)) == pytest.approx(22.5)
    keep = _arc_state(feats, psi=11.0, alpha=23.0)  # 12 deg past: over one margin, short of 0.6 step
    assert keep["dir"][0] == 1.0 and np.degrees(keep["alpha"][0]) == pytest.approx(45.5)
    turn = _arc_state(feats, psi=11.0, alpha=25.0)  # 14 deg past: over 0.6 step
    assert turn["dir"][0] == -1.0 and np.degrees(turn["alpha"][0]) == pytest.approx(2.5)
    # the fifth round's rule (arc_turn_steps=0) turns at one margin, so it swings between two azimuths
    assert _arc_state(LineFitResidual(**SIXTH, arc_turn_steps=0.0), psi=11.0, alpha=23.0)["dir"][0] == -1.0


def test_the_way_out_steps_on_when_a_reading_sits_just_under_the_threshold():
    """``out_min_grow``: 3.99 N at 42.6 mm on k=50,phi=-60 (the clean threshold is 4 N, so the aim is
    0.3 mm further): the base still steps 10% of d (4.26 mm) out, more than a 2.5 mm residual can take
    back (a policy learned to hold there and never start the quiet test); without it the 0.3 mm aim."""
    ray = [(0.003, 0.0, 0.0), (0.01, 0.0, 0.0), (0.03, 0.0, 0.0), (0.0426, 0.0, 0.0)]
    for grow, lo, hi in ((0.1, 0.00425, 0.00427), (0.0, 0.0, 0.0005)):
        feats = LineFitResidual(**SIXTH, out_min_grow=grow)
        obs = _readings(50.0, -60.0, ray)
        assert 3.9 < obs[-1, 3] < 4.0
        feats.reset(obs[:1])
        for o in obs[1:]:
            feats.push(o[None])
        step = feats.base_action(feats.pos, feats.force, feats.psi, feats.t)[0] * feats.max_step
        assert lo <= step[0] <= hi and abs(step[1]) < 1e-9, (grow, step)


def test_with_both_sides_open_the_arc_sweeps_on_rather_than_swinging_in_place():
    """``sweep``: visited 0 to 15 deg, the estimate at 7 deg with a 10-deg margin, so neither side is
    bracketed. Going up at 15, the arc goes on up (to 37.5, the step 22.5); turning toward the
    estimate at every step instead (``sweep=False``, the fifth round) swings between two azimuths,
    which under a lag kept the fit on a wrong line (docs/generalisation.md, "Sixth round")."""
    on = _arc_state(LineFitResidual(**SIXTH), psi=7.0, alpha=15.0, lo=0.0, hi=15.0)
    assert on["dir"][0] == 1.0 and np.degrees(on["alpha"][0]) == pytest.approx(37.5)
    off = _arc_state(LineFitResidual(**SIXTH, sweep=False), psi=7.0, alpha=15.0, lo=0.0, hi=15.0)
    assert off["dir"][0] == -1.0 and np.degrees(off["alpha"][0]) == pytest.approx(-7.5)


def _probe(feats, path, k=50.0, phi=-60.0):
    """Push the model's exact readings along ``path`` through the probe; its scalars after each reading."""
    obs = _readings(k, phi, path)
    feats.reset(obs[:1])
    out = [{n: float(v[0]) for n, v in feats.scalars(feats.force).items()}]
    for o in obs[1:]:
        feats.push(o[None])
        out.append({n: float(v[0]) for n, v in feats.scalars(feats.force).items()})
    return out


def test_with_no_hold_the_arc_starts_at_the_first_reading_over_the_clean_threshold():
    """``quiet_holds=0`` (the default): on k=50,phi=-60 the reading at 30 mm (2.8 N) is over the
    1.8 N clean threshold, so the arc starts there, at that radius, and nothing holds on the door
    normal, where the force is 1.87 times the ideal path's (docs/generalisation.md, "Seventh
    round"); with one hold the same reading only starts the quiet test."""
    ray = [(0.004, -0.003, 0.0), (0.011, 0.0, 0.0), (0.03, 0.0, 0.0)]
    none = _probe(LineFitResidual(), ray)[-1]
    assert none["held"] == 2.0 and none["r_probe"] == pytest.approx(0.03)
    one = _probe(LineFitResidual(quiet_holds=1), ray)[-1]
    assert one["held"] == 1.0 and one["r_probe"] == 0.0


@pytest.mark.parametrize("phi", [-60.0, 60.0])
@pytest.mark.parametrize("reset_deg, estimate_deg", [(45.0, 24.0), (20.0, 10.0)])
def test_with_no_hold_the_first_arc_step_goes_toward_the_two_reading_estimate(phi, reset_deg, estimate_deg):
    """The reset's reading off the normal (here 45 or 20 deg to the line's side, 5 mm out) and the
    first one over the threshold (30 mm out on the normal) already tell the line's side: the arc's
    first step goes that way, not always ``+`` (which, for a line at -60, walked into the
    constraint's zone at +30 deg: 8 N on the arm)."""
    side = np.sign(phi)
    a = np.radians(reset_deg)
    ray = [(0.005 * np.cos(a), side * 0.005 * np.sin(a), 0.0), (0.03, 0.0, 0.0)]
    feats = LineFitResidual()
    last = _probe(feats, ray, phi=phi)[-1]  # two readings: the estimate is on the line's side
    # (at 10 deg it is inside the unknown noise's 20-deg margin, so both sides are open: the first step
    # must still go toward it, where the sweep would keep the start's + direction)
    assert np.degrees(feats.psi[0]) == pytest.approx(side * estimate_deg, abs=1.0)
    assert last["r_probe"] > 0 and np.sign(last["alpha"]) == side and last["dir"] == side, last


def test_the_pull_waits_for_min_dof_residual_degrees_of_freedom():
    """``min_dof``: the noise variance behind the confidence margin is estimated from ``n - p``
    residual degrees of freedom; with a handful of readings it is often far too small (a 0.5 N sensor
    read 0.2 N after 7 readings and pulled 35 degrees off). Exact readings are confident at once, so
    the pull starts with ``p + 1 + min_dof`` readings in, and earlier without the guard."""
    def pull_at(min_dof):
        feats = LineFitResidual(min_dof=min_dof)
        log = _probe(feats, ARC, k=300.0, phi=20.0)
        i = next(i for i, sc in enumerate(log) if sc["pull"] > 0)
        return log[i]["n"], feats.n_reg

    n5, p = pull_at(5)
    n0, _ = pull_at(0)
    assert n5 >= p + 1 + 5 and n0 < n5, (n0, n5, p)


def test_min_dof_keeps_a_half_newton_sensor_from_pulling_on_a_handful_of_readings():
    """The soft element at 0.5 N, 50 episodes (seed 1000000, the suite's): the guard keeps them all;
    without it two episodes pull on an under-estimated noise and miss the line."""
    cfg = TaskConfig(force_noise_std=0.5)
    rate = {}
    for min_dof in (0, 5):
        metrics, _ = evaluate_policy(make_controller("fit_line", cfg, min_dof=min_dof), "k=50,phi=-60", 50,
                                     seed=1000000, config=cfg)
        rate[min_dof] = metrics["success_rate"]
    assert rate[5] == 1.0 and rate[0] < 1.0, rate


@pytest.mark.parametrize("bad, match", [({"min_dof": -1}, "min_dof"), ({"min_dof": 2.5}, "min_dof"),
                                        ({"quiet_holds": 3}, "quiet_holds: must be 0, 1 or 2")])
def test_bad_probe_settings_are_refused_by_name(bad, match):
    with pytest.raises(ValueError, match=match):
        LineFitResidual(**bad)


def test_residual_k_ref_scales_the_residuals_authority_down_on_stiff_elements():
    """``residual_k_ref``: the residual moves at most ``residual_scale min(1, k_ref / k)`` once ``k`` is
    fitted (a 2.5 mm move on k=1500 is 3.75 N), the whole ``residual_scale`` before and on soft elements."""
    feats = LineFitResidual(residual_scale=0.05, residual_k_ref=300.0)
    _probe(feats, ARC[:4], k=300.0, phi=20.0)
    a = np.array([[1.0, 0.0, 0.0]], dtype=np.float32)
    zero = np.zeros_like(a)
    for k, share in ((0.0, 1.0), (100.0, 1.0), (300.0, 1.0), (1500.0, 0.2)):
        force = feats.force.copy()
        force[..., feats.n_sums + SCALARS.index("k")] = k
        moved = feats.world(feats.psi, a, np, feats.pos, feats.t, force) - feats.world(feats.psi, zero, np, feats.pos,
                                                                                        feats.t, force)
        assert np.linalg.norm(moved) == pytest.approx(0.05 * share, rel=1e-5), k
    with pytest.raises(ValueError, match="residual_k_ref"):
        LineFitResidual(residual_k_ref=0.0)
