"""Pinhole projection of hand-checked points, and points the camera cannot see."""

import numpy as np
import pytest

from vmc.world.cameras import BOOK_CAMERAS, PinholeCamera, StereoPair


def test_hand_checked_projection():
    # At the origin looking along +x with z up: image right is -y, image up is +z.
    cam = PinholeCamera(position=(0, 0, 0), look_at=(1, 0, 0), focal_length=0.05)
    np.testing.assert_allclose(cam.project([2.0, 0.5, 0.25]), [0.05 * -0.5 / 2, 0.05 * 0.25 / 2])
    np.testing.assert_allclose(cam.project([[1, 0, 0], [4, -1, 0]]), [[0, 0], [0.05 * 1 / 4, 0]])


def test_book_cameras_centre_their_look_at_points():
    cam1, cam2 = BOOK_CAMERAS.cameras
    np.testing.assert_allclose(cam1.project([0.15, 0, 0]), [0, 0], atol=1e-15)
    np.testing.assert_allclose(cam2.project([0.3, 0, 0.2]), [0, 0], atol=1e-15)
    # Camera 1 faces the robot: +y of the world is to the image's right, +z up.
    assert cam1.project([0.15, 0.1, 0])[0] > 0
    assert cam1.project([0.15, 0, 0.1])[1] > 0
    # Camera 2 is on the robot's left looking along -y: +x (away from the robot) is to the left.
    assert cam2.project([0.4, 0, 0.2])[0] < 0


def test_stereo_pair_agrees_with_each_camera():
    rng = np.random.default_rng(0)
    p = rng.uniform([0.1, -0.35, 0], [0.5, 0.35, 0.23], (100, 3))
    u = BOOK_CAMERAS.see(p)
    np.testing.assert_allclose(u[:, :2], BOOK_CAMERAS.cameras[0].project(p), atol=1e-15)
    np.testing.assert_allclose(u[:, 2:], BOOK_CAMERAS.cameras[1].project(p), atol=1e-15)
    # The work space spans about +-0.1 in camera 1 and +-0.015 in camera 2 (docs/model.md §1).
    assert 0.05 < np.abs(u[:, :2]).max() < 0.15
    assert 0.01 < np.abs(u[:, 2:]).max() < 0.03


def test_points_behind_the_camera_have_no_image():
    cam = PinholeCamera(position=(0, 0, 0), look_at=(1, 0, 0))
    uv = cam.project([[-1, 0.2, 0.1], [0, 1, 0], [1, 0.2, 0.1]])
    assert np.isnan(uv[0]).all() and np.isnan(uv[1]).all() and np.isfinite(uv[2]).all()
    assert cam.in_front([[-1, 0, 0], [1, 0, 0]]).tolist() == [False, True]
    # In the stereo pair, only the blind camera's half is NaN.
    u = BOOK_CAMERAS.see([[0.3, 1.5, 0.2]])  # behind camera 2, in front of camera 1
    assert np.isfinite(u[0, :2]).all() and np.isnan(u[0, 2:]).all()


def test_opencv_pose_looks_along_plus_z():
    cam = BOOK_CAMERAS.cameras[0]
    T = cam.T_world_camera_opencv
    forward = np.subtract(cam.look_at, cam.position)
    np.testing.assert_allclose(T[:3, 2], forward / np.linalg.norm(forward))
    np.testing.assert_allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-12)
    assert T[2, 1] < 0  # image "down" has a downward world component


def test_moved_camera():
    cam = BOOK_CAMERAS.cameras[1]
    moved = cam.moved(dx=0.02, yaw_deg=5)
    assert moved.position[0] == pytest.approx(cam.position[0] + 0.02)
    before = np.subtract(cam.look_at, cam.position)
    after = np.subtract(moved.look_at, moved.position)
    heading = lambda v: np.degrees(np.arctan2(v[1], v[0]))  # yaw turns about world up
    assert heading(after) - heading(before) == pytest.approx(5)
    assert after[2] == pytest.approx(before[2])
    pitched = cam.moved(pitch_deg=3)
    elevation = lambda v: np.degrees(np.arctan2(v[2], np.hypot(v[0], v[1])))
    assert abs(elevation(np.subtract(pitched.look_at, pitched.position)) - elevation(before)) == pytest.approx(3)


@pytest.mark.parametrize("kwargs, message", [
    (dict(position=(0, 0, 0), look_at=(0, 0, 0)), "equals its position"),
    (dict(position=(0, 0, 0), look_at=(0, 0, 1)), "parallel"),
    (dict(position=(0, 0, 0), look_at=(1, 0, 0), focal_length=0), "focal_length must be > 0"),
    (dict(position=(0, 0, float("nan")), look_at=(1, 0, 0)), "finite"),
])
def test_impossible_cameras(kwargs, message):
    with pytest.raises(ValueError, match=message):
        PinholeCamera(**kwargs)


def test_stereo_pair_needs_two():
    with pytest.raises(ValueError, match="exactly 2"):
        StereoPair((BOOK_CAMERAS.cameras[0],))
