"""Ball scenes' throw starts (scenes.toml `throw_heights`): `ball_level` starts every throw on the sphere within its
band of heights, `ball` anywhere on it above the table top; a malformed band is refused."""

import numpy as np
import pytest

import scenes
from scenes.obstacles.ball import THROW_MIN_HEIGHT, THROW_SPHERE_RADIUS

CENTRE = np.array([0.0, 0.0, 0.5])


def _starts(name: str, worlds: int = 1500) -> np.ndarray:
    scene = scenes.make(name, num_worlds=worlds, fidelity="kinematic", seed=4)
    scene.moving.reset()
    return scene.moving.start.numpy().astype(np.float64)


def test_level_throws_start_on_the_sphere_within_the_band():
    start = _starts("ball_level")
    np.testing.assert_allclose(np.linalg.norm(start - CENTRE, axis=1), THROW_SPHERE_RADIUS, rtol=1e-5)
    height = start[:, 2] - CENTRE[2]
    assert height.min() >= max(-0.5, THROW_MIN_HEIGHT - CENTRE[2]) - 1e-6 and height.max() <= 0.5 + 1e-6
    # uniform on the band's area is uniform in height: both halves of the band get their share
    lo, hi = max(-0.5, THROW_MIN_HEIGHT - CENTRE[2]), 0.5
    assert abs(np.mean(height < (lo + hi) / 2) - 0.5) < 0.06
    assert np.ptp(np.arctan2(start[:, 1], start[:, 0])) > 6.0  # from all around


def test_plain_throws_start_anywhere_above_the_table_top():
    start = _starts("ball")
    np.testing.assert_allclose(np.linalg.norm(start - CENTRE, axis=1), THROW_SPHERE_RADIUS, rtol=1e-5)
    assert start[:, 2].min() >= THROW_MIN_HEIGHT - 1e-6
    assert np.mean(start[:, 2] > 1.0) > 0.4  # most of the sphere above the table lies above the band
    assert scenes.make("ball", num_worlds=1, fidelity="kinematic").spec.throw_heights is None


def test_a_malformed_band_is_refused():
    from scenes.catalog import parse_throw_heights

    assert parse_throw_heights("s", None, "ball") is None
    assert parse_throw_heights("s", [-0.5, 0.5], "ball") == (-0.5, 0.5)
    with pytest.raises(ValueError, match="throw_heights is for ball scenes"):
        parse_throw_heights("s", [-0.5, 0.5], "space")
    for bad in ([0.5, -0.5], [-3.0, 0.0], [0.0], "band", [0.0, float("nan")]):
        with pytest.raises(ValueError, match="throw_heights must be"):
            parse_throw_heights("s", bad, "ball")
