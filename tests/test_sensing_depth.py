"""The depth camera's geometry and measurement model (vsrun.sensing.depth)."""

from __future__ import annotations

import numpy as np
import pytest

from vsrun.errors import ConfigError
from vsrun.sensing.depth import depth_geometry, measure_depth
from vsrun.sensing.params import SensingParams

PARAMS = SensingParams(kind="depth", camera_position=(2.0, -1.0, 1.5), camera_look_at=(0.3, 0.2, 0.6), width=40,
                       height=30, fovy_deg=43.0)


def test_every_ray_projects_back_onto_its_pixel_centre():
    g = depth_geometry(PARAMS)
    camera = g.directions @ g.rotation  # world → camera frame (x right, y down, z forward)
    u = g.focal_px * camera[:, 0] / camera[:, 2] + g.width / 2.0
    v = g.focal_px * camera[:, 1] / camera[:, 2] + g.height / 2.0
    rows, cols = np.divmod(np.arange(g.n_pixels), g.width)
    np.testing.assert_allclose(u, cols + 0.5, atol=1e-9)
    np.testing.assert_allclose(v, rows + 0.5, atol=1e-9)
    np.testing.assert_allclose(g.axial, camera[:, 2], atol=1e-12)  # depth = range × axial
    assert g.rotation[2, 0] == pytest.approx(0.0, abs=1e-12)  # x stays horizontal: no roll
    assert g.rotation[2, 1] < 0.0  # image rows go down in the world
    np.testing.assert_allclose(2 * np.degrees(np.arctan(g.height / 2 / g.focal_px)), 43.0)


def test_tiles_hold_every_pixel_once_within_their_angle():
    g = depth_geometry(PARAMS, tile_px=8)
    assert sorted(g.tile_pixels.tolist()) == list(range(g.n_pixels))
    for t in range(len(g.tile_start) - 1):
        rays = g.directions[g.tile_pixels[g.tile_start[t]: g.tile_start[t + 1]]]
        assert np.arccos(np.clip(rays @ g.tile_directions[t], -1, 1)).max() + g.pixel_angle <= g.tile_angle[t] + 1e-12


def test_depth_noise_grows_with_depth_squared_and_pixels_drop_out():
    params = SensingParams(kind="depth", depth_noise_per_m=0.002, invalid_share=0.05, min_range_m=0.5,
                           max_range_m=4.5)
    rng = np.random.default_rng(0)
    for z in (1.0, 2.0, 4.0):
        readings = measure_depth(np.full(40_000, z), params, rng)
        valid = np.isfinite(readings)
        assert valid.mean() == pytest.approx(0.95, abs=0.01)
        assert np.std(readings[valid]) == pytest.approx(0.002 * z**2, rel=0.05)
    out_of_range = measure_depth(np.array([0.3, 5.0, np.inf]), params, rng)
    assert np.isnan(out_of_range).all()


@pytest.mark.parametrize(("key", "value", "message"), [
    ("width", 1, "sensing.width: must be a whole number"), ("fovy_deg", 0.0, "sensing.fovy_deg"),
    ("camera_look_at", (2.0, -1.2, 1.5), "sensing.camera_look_at: must differ"),
    ("max_range_m", 0.4, "sensing.max_range_m: must exceed"), ("invalid_share", 1.0, "sensing.invalid_share"),
])
def test_bad_depth_settings_name_their_key(key, value, message):
    with pytest.raises(ConfigError, match=message):
        SensingParams(kind="depth", **{key: value})
