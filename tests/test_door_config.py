"""Door configs: validation, grasp points and their local frames, the generated MJCF."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from flexdisassembly.planning.door_config import DoorConfig, DoorConfigError
from flexdisassembly.planning.door_files import door_config_dir, load_door
from flexdisassembly.planning.grasp import grasp_points, seal_vertices


def test_shipped_doors_load():
    names = sorted(p.stem for p in door_config_dir().glob("*.yaml"))
    assert {"refrigerator", "small"} <= set(names)
    fridge = load_door()  # the default
    assert fridge.name == "refrigerator"
    assert (fridge.door.width, fridge.door.length) == (0.60, 1.50)
    assert load_door("small").name == "small"


def test_refrigerator_grasp_points():
    pts = grasp_points(load_door("refrigerator"))
    assert len(pts) == 22
    assert [p.index for p in pts if p.kind == "corner"] == [0, 3, 11, 14]
    spans = [p.span for p in pts]
    assert max(spans) <= 0.18 + 1e-9
    # consecutive points are one span apart along the seal
    for a, b in zip(pts, pts[1:]):
        assert np.linalg.norm(b.position - a.position) == pytest.approx(a.span, abs=1e-9)
    # corners and straight runs carry their own element
    assert {(p.element.k, p.element.phi_deg) for p in pts if p.kind == "corner"} == {(550.0, 20.0)}
    assert {(p.element.k, p.element.phi_deg) for p in pts if p.kind == "straight"} == {(300.0, -10.0)}


def test_local_frames_are_right_handed_with_x_the_door_normal():
    for p in grasp_points(DoorConfig()):
        R = p.frame
        assert np.allclose(R.T @ R, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0)
        assert np.allclose(p.normal, [0, 0, 1])
        # the in-plane axis points into the door: toward its centre
        assert p.inward @ (-p.position * [1, 1, 0]) > 0
        # preferred direction: (cos phi, sin phi, 0) in the local frame
        assert np.allclose(p.to_local(p.preferred_direction()),
                           [math.cos(math.radians(p.element.phi_deg)), math.sin(math.radians(p.element.phi_deg)), 0])


def test_tool_points_down_at_the_seal_with_fingers_across_it():
    import mujoco

    for p in grasp_points(DoorConfig())[:4]:
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, p.tool_quat())
        R = R.reshape(3, 3)
        assert np.allclose(R[:, 2], -p.normal)  # tool axis
        assert abs(R[:, 0] @ p.tangent) < 1e-9  # fingers open across the seal


def test_overrides_by_index():
    cfg = DoorConfig.from_dict({"seal": {"points": [{"index": 5, "k": 650, "phi_deg": -25}]}})
    pts = grasp_points(cfg)
    assert (pts[5].element.k, pts[5].element.phi_deg) == (650, -25)
    assert pts[4].element.k == 300


@pytest.mark.parametrize("data, message", [
    ({"door": {"widht": 0.6}}, r"door\.widht: unknown setting; allowed: .*width"),
    ({"door": {"width": 5.0}}, r"door\.width: 5\.0 is out of range; allowed: \[0\.1, 2\]"),
    ({"seal": {"spacing": "0.2"}}, r"seal\.spacing: must be a finite number"),
    ({"seal": {"straight": {"k": -3}}}, r"seal\.straight\.k: -3 is out of range"),
    ({"seal": {"corner": {"phi_deg": 90}}}, r"seal\.corner\.phi_deg: 90 is out of range; allowed: \[-60, 60\]"),
    ({"seal": {"segments_per_span": 1.5}}, r"seal\.segments_per_span: must be an integer"),
    ({"seal": {"points": [{"index": 99}]}}, r"seal\.points\[0\]\.index: 99 is out of range; allowed: \[0, 21\]"),
    ({"seal": {"k_scale": {"curved": 1.0}}}, r"seal\.k_scale\.curved: unknown point kind"),
    ({"process": {"retries": -1}}, r"process\.retries: -1 is out of range"),
    ({"cell": {"standoff": 2.0}}, r"cell\.standoff: 2\.0 is out of range"),
    ({"robot": {}}, r"config\.robot: unknown setting"),
])
def test_bad_settings_name_the_field_and_the_range(data, message):
    with pytest.raises(DoorConfigError, match=message):
        DoorConfig.from_dict(data)


def test_yaml_file_round_trip(tmp_path):
    cfg = load_door("small")
    path = tmp_path / "door.yaml"
    path.write_text(yaml.safe_dump(cfg.to_dict()))
    assert load_door(path) == cfg
    bad = tmp_path / "bad.yaml"
    bad.write_text("seal:\n  spacing: 7\n")
    with pytest.raises(DoorConfigError, match=r"bad\.yaml: seal\.spacing: 7 is out of range"):
        load_door(bad)
    with pytest.raises(FileNotFoundError, match="neither a file nor a shipped door"):
        load_door("no-such-door")


def test_seal_polyline_passes_every_grasp_point():
    cfg = load_door("small")
    verts, at = seal_vertices(cfg)
    pts = grasp_points(cfg)
    assert len(verts) == cfg.seal.segments_per_span * len(pts) + 1
    for p, v in zip(pts, at):
        assert np.allclose(verts[v], p.position)


def test_generated_mjcf_compiles_with_the_seal_and_its_attachments():
    mujoco = pytest.importorskip("mujoco")
    from flexdisassembly.planning.scene import compile_scene, door_mjcf

    cfg = load_door("small")
    xml = door_mjcf(cfg, "deformable")
    assert "<flex" in xml and "attach0" in xml
    model = compile_scene(cfg, "deformable")
    n = len(grasp_points(cfg))
    assert model.nflex == 1
    names = [model.eq(i).name for i in range(model.neq)]
    assert sum(nm.startswith("seal/attach") for nm in names) == n
    assert sum(nm.startswith("grasp") for nm in names) == n
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_DISCRETE
    analytic = compile_scene(cfg, "analytic")
    assert analytic.nflex == 0
