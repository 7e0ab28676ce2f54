"""Phantom solids and scan plans; pinhole projection of the AR overlay."""

from pathlib import Path

import numpy as np
import pytest
import yaml

from sensorbot.guidance.ar_overlay import Camera, look_at, overlay_figure, project, render_frame
from sensorbot.guidance.phantom import Phantom, Solid, plan_targets

ROOT = Path(__file__).resolve().parents[2]


def test_solids_inside_outside_and_surface():
    rng = np.random.default_rng(0)
    solids = [
        Solid("s", "sphere", (0, 0, 0), "A", radius_mm=10),
        Solid("b", "box", (0, 0, 0), "A", size_mm=(20, 10, 4)),
        Solid("c", "cylinder", (0, 0, 0), "A", radius_mm=5, height_mm=8),
    ]
    for solid in solids:
        surface = solid.surface_points(200, rng)
        np.testing.assert_allclose(solid.signed_distance_mm(surface), 0, atol=1e-9)
        assert solid.signed_distance_mm(np.zeros((1, 3)))[0] < 0
        assert solid.signed_distance_mm(np.array([[50.0, 0, 0]]))[0] > 0
    # Exact distances outside a box corner and a cylinder rim.
    assert solids[1].signed_distance_mm(np.array([[13.0, 9.0, 2.0]]))[0] == pytest.approx(5.0)
    assert solids[2].signed_distance_mm(np.array([[8.0, 0.0, 8.0]]))[0] == pytest.approx(5.0)
    with pytest.raises(ValueError, match="positive"):
        Solid("x", "sphere", (0, 0, 0), "A")


def test_phantom_file_materials_and_grid_plan():
    node = yaml.safe_load((ROOT / "conf/phantom/skull_plastics.yaml").read_text())
    phantom = Phantom.from_node(node)
    assert len(phantom.fiducials_mm) == 7
    assert phantom.material_at(np.array([[-25.0, -20, 0], [25, -20, 0], [0, 0, 0]])).tolist() == ["PS", "PC", ""]
    targets = plan_targets(node["plan"])
    assert targets.shape == (9 * 8, 3) and np.all(targets[:, 2] == 0)
    with pytest.raises(ValueError, match="grid"):
        plan_targets({"kind": "spiral"})
    with pytest.raises(ValueError, match="unknown keys"):
        Phantom.from_node({**node, "objects": [{**node["objects"][0], "colour": "red"}]})


def test_projection_of_a_look_at_camera():
    camera = Camera(fx=500, fy=500, cx=320, cy=240, width=640, height=480)
    pose = look_at([0, -300, 0], [0, 0, 0])
    uv, front = project(np.array([[0, 0, 0], [10, 0, 0], [0, 0, 10], [0, -400, 0]]), pose, camera)
    np.testing.assert_allclose(uv[0], [320, 240])
    # 10 mm at 300 mm depth is 500 * 10 / 300 px; image x is world x, image y is world -z.
    np.testing.assert_allclose(uv[1], [320 + 500 * 10 / 300, 240])
    np.testing.assert_allclose(uv[2], [320, 240 - 500 * 10 / 300])
    assert front.tolist() == [True, True, True, False]
    frame = render_frame([np.zeros((1, 3))], [(1.0, 0.0, 0.0)], pose, camera)
    assert frame.shape == (480, 640, 3) and frame[240, 320].tolist() == [1.0, 0.0, 0.0]
    figure = overlay_figure(frame, [np.zeros((1, 3))], np.zeros((1, 3)), [(0, 1, 0, 1)], ["A"], pose, camera)
    assert figure.axes
