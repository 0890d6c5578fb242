from __future__ import annotations

import numpy as np
import pytest

from vsrun.errors import ConfigError
from vsrun.sim.obstacles import ObstacleSpec, obstacles_from_config

WP = [[1.0, 0.0, 0.0, 0.0], [3.0, 2.0, 0.0, 0.0], [4.0, 2.0, 1.0, 0.0]]


def test_piecewise_linear_held_at_both_ends():
    o = ObstacleSpec(0.06, WP)
    np.testing.assert_allclose(o.position(0.0), [0, 0, 0])
    np.testing.assert_allclose(o.position(2.0), [1, 0, 0])
    np.testing.assert_allclose(o.position(3.5), [2, 0.5, 0])
    np.testing.assert_allclose(o.position(10.0), [2, 1, 0])
    np.testing.assert_allclose(o.velocity(0.5), 0.0)
    np.testing.assert_allclose(o.velocity(2.0), [1, 0, 0])
    np.testing.assert_allclose(o.velocity(3.5), [0, 1, 0])
    np.testing.assert_allclose(o.velocity(4.0), 0.0)
    # velocity is the derivative of position
    h = 1e-6
    for t in (1.5, 2.7, 3.2):
        fd = (o.position(t + h) - o.position(t - h)) / (2 * h)
        np.testing.assert_allclose(fd, o.velocity(t), atol=1e-6)


def test_single_waypoint_is_static():
    o = ObstacleSpec(0.05, [[0.0, 1.0, 2.0, 3.0]])
    np.testing.assert_allclose(o.position(5.0), [1, 2, 3])
    np.testing.assert_allclose(o.velocity(5.0), 0.0)


@pytest.mark.parametrize(("item", "message"), [
    ({"radius": 0.0, "waypoints": WP}, r"scenario.obstacles\[0\].radius: must be positive"),
    ({"radius": "big", "waypoints": WP}, r"scenario.obstacles\[0\].radius: must be a number"),
    ({"radius": 0.1, "waypoints": [WP[0], WP[1], [2.0, 0, 0, 0]]},
     r"scenario.obstacles\[0\].waypoints\[2\]: times must increase"),
    ({"radius": 0.1, "waypoints": [WP[0], [2.0, 0, 0]]},
     r"scenario.obstacles\[0\].waypoints\[1\]: must be 4"),
    ({"radius": 0.1, "waypoints": []}, r"scenario.obstacles\[0\].waypoints: at least one"),
    ({"radius": 0.1}, r"scenario.obstacles\[0\].waypoints: missing"),
    ({"radius": 0.1, "waypoints": WP, "speed": 1}, r"scenario.obstacles\[0\]: unknown key"),
])
def test_config_errors_name_the_bad_key(item, message):
    with pytest.raises(ConfigError, match=message):
        obstacles_from_config([item])


def test_from_config():
    obs = obstacles_from_config([{"radius": 0.06, "waypoints": WP}, {"radius": 0.1, "waypoints": WP[:1]}])
    assert [o.radius for o in obs] == [0.06, 0.1]
    assert obstacles_from_config(None) == [] and obstacles_from_config([]) == []
    with pytest.raises(ConfigError, match=r"scenario.obstacles\[1\]: must be a mapping"):
        obstacles_from_config([{"radius": 0.06, "waypoints": WP}, 3])
