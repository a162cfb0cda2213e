"""/scene messages are written from memoised bytes (issue 11 point 9): they must be exactly the
bytes of the scene serialised whole, for every leg configuration, also at 0.0 and -0.0 travel."""

import math
import random

from scenarios.mcaplog import WalkedPath, _scene_tail, minified, scene_bytes, scene_update


def test_scene_bytes_are_the_whole_scene_serialised():
    r = random.Random(7)
    values = [0.0, -0.0, 0.1, 0.5, 1.0, 0.30000000000000004]
    for _ in range(3000):
        leglim = tuple(r.choice(values + [r.random()]) for _ in range(6))
        stance = tuple(r.random() < 0.5 for _ in range(6))
        leg_ok = tuple(r.random() < 0.9 for _ in range(6))
        stable = r.random() < 0.8
        t_ns = r.choice([0, 999_999_999, 10**9, r.randrange(10**15)])
        assert scene_bytes(t_ns, leglim, stance, leg_ok, stable) == minified(scene_update(t_ns, leglim, stance, leg_ok, stable))


def test_a_repeated_configuration_is_served_from_the_memo():
    _scene_tail.cache_clear()
    leglim, stance, ok = (0.9, 0.8, 0.7, 0.6, 0.5, 0.4), (True, False) * 3, (True,) * 6
    first = scene_bytes(10**9, leglim, stance, ok)
    again = scene_bytes(2 * 10**9, list(leglim), list(stance), list(ok))
    assert _scene_tail.cache_info().hits == 1 and _scene_tail.cache_info().misses == 1
    assert again == minified(scene_update(2 * 10**9, leglim, stance, ok)) and again != first


def test_scene_bytes_with_the_path_walked_and_waypoints_are_the_whole_scene_serialised():
    """Issue 13 point 6: the path strip grows every step (its points' bytes are kept as it grows,
    a straight stretch moves its end point), the waypoints stay: still the bytes of the whole scene."""
    r = random.Random(13)
    path = WalkedPath()
    x = y = heading = 0.0
    waypoints = ((0.0, 0.0), (12.0, 12.0), (-3.5, 24.25))
    for k in range(600):
        if r.random() < 0.1:
            pass  # a fall: the pose stays
        else:
            heading += r.choice([0.0, 0.0, 0.0, 0.4166666666666667, -0.2, -0.0])
            d = r.choice([5.0, 3.3333333333333335, 10.0])
            x, y = x + d * math.cos(heading), y + d * math.sin(heading)
        path.add(x, y, heading)
        leglim = tuple(r.choice([0.0, -0.0, 0.5, r.random()]) for _ in range(6))
        stance = tuple(r.random() < 0.5 for _ in range(6))
        ok = tuple(r.random() < 0.9 for _ in range(6))
        wp, closed = r.choice([((), False), (waypoints, False), (waypoints, True)])
        t_ns = k * 10**9
        want = minified(scene_update(t_ns, leglim, stance, ok, True, list(path.points), wp, closed))
        assert scene_bytes(t_ns, leglim, stance, ok, True, path, wp, closed) == want
        assert scene_bytes(t_ns, leglim, stance, ok, True, list(path.points), wp, closed) == want
    assert 2 < len(path.points) < 600  # straight stretches merged, turns kept
