"""Rendered cameras: pictures of the world, a marker found in pixels, occlusion (docs/cameras.md)."""

import numpy as np
import pytest

from vmc import BOOK_CAMERAS, ArmModel, ConfigError, RobotModelError, WorkSpace
from vmc.experiments.cameras import centroid_bias
from vmc.world.detect import detect, score
from vmc.world.render import MARKER_COLOUR, TARGET_COLOUR, render
from vmc.world.rendered import RenderedSensor, RenderedWorld, parse_rendered


@pytest.fixture(scope="module")
def world():
    return RenderedWorld(ArmModel.from_urdf("arm3"), BOOK_CAMERAS, WorkSpace(), RenderedSensor())


# --- the detector, on pictures made here ------------------------------------------------------


def disc(size, centre, radius, colour, background=0.5, samples=8, more=()):
    """A picture (size, size, 3) of discs of `colour` over grey, each pixel's coverage integrated:
    one of `radius` at `centre`, and one at each (centre, radius) of `more`."""
    offsets = (np.arange(samples) + 0.5) / samples
    y, x = np.mgrid[0:size, 0:size]
    cover = np.zeros((size, size))
    for (cx, cy), r in ((centre, radius), *more):
        for a in offsets:
            for b in offsets:
                cover += (x + b - cx) ** 2 + (y + a - cy) ** 2 <= r ** 2
    cover /= samples * samples
    return cover[..., None] * colour + (1 - cover[..., None]) * background


def test_the_detector_finds_a_disc_at_its_centre_to_a_fiftieth_of_a_pixel():
    rng = np.random.default_rng(0)
    for _ in range(20):
        centre, radius = rng.uniform(8, 24, 2), rng.uniform(1.5, 5)
        found, weight = detect(disc(32, centre, radius, MARKER_COLOUR)[None], MARKER_COLOUR, np.zeros((1, 2)),
                               (32, 32), 2.0)
        assert np.abs(found[0] - centre).max() < 0.02
        assert weight[0] == pytest.approx(np.pi * radius ** 2, rel=0.02)


def test_the_detector_reports_not_seen_when_cut_by_the_border_too_small_or_absent():
    cut = disc(32, (3.5, 16.0), 3.0, MARKER_COLOUR)  # whole, its edge in the first column
    small = disc(32, (16.5, 16.5), 0.7, MARKER_COLOUR)  # 1.5 pixels of weight, below 2
    other = disc(32, (16.0, 16.0), 3.0, TARGET_COLOUR)  # the target's colour, not the marker's
    found, weight = detect(np.stack([cut, small, other]), MARKER_COLOUR, np.zeros((3, 2)), (32, 32), 2.0)
    assert np.all(np.isnan(found))
    assert weight[0] > 2 and 0 < weight[1] < 2 and weight[2] == 0
    # The same disc away from the sensor's border is seen: "cut" means the sensor's edge, not the picture's.
    found, _ = detect(cut[None], MARKER_COLOUR, np.array([[100, 100]]), (512, 512), 2.0)
    assert found[0] == pytest.approx([103.5, 116.0], abs=0.02)


def test_of_two_blobs_the_detector_takes_the_heavier():
    picture = disc(40, (10, 10), 2.0, MARKER_COLOUR, more=[((28, 28), 4.0)])
    found, _ = detect(picture[None], MARKER_COLOUR, np.zeros((1, 2)), (40, 40), 2.0)
    assert found[0] == pytest.approx([28.0, 28.0], abs=0.02)


def test_grey_scores_zero_and_the_arms_colours_score_below_it():
    grey = np.array([[0.1, 0.1, 0.1], [0.8, 0.8, 0.8]])
    arm3 = np.array([[0.93, 0.55, 0.15], [0.20, 0.50, 0.85], [0.85, 0.15, 0.20]])  # robots/arm3.urdf's links
    for colour in (MARKER_COLOUR, TARGET_COLOUR):
        assert np.all(score(grey, colour) == 0) and np.all(score(arm3, colour) < 0.1)
        assert score(colour[None], colour)[0] == 1


# --- pictures against the pinhole model ---------------------------------------------------------


def test_the_marker_centroid_lands_where_the_pinhole_model_puts_it(world):
    bias = centroid_bias(world, n=400, seed=1)
    assert bias.unoccluded.mean() > 0.8  # most views of the marker are whole: the figures below mean something
    lengths = bias.lengths()
    assert np.median(lengths) <= 0.1 and np.quantile(lengths, 0.99) <= 0.5


def test_the_arm_model_ends_at_the_marker(world):
    theta = np.random.default_rng(2).uniform(-1, 1, (20, 3)) + [0.0, 0.5, 1.0]
    frames = world.body.frames(theta)
    assert np.allclose(world.arm.forward(theta), world.scene().marker_centres(frames), atol=1e-12)
    # The marker sits beyond the end effector along the last segment, two radii clear of its end.
    gap = np.linalg.norm(world.arm.forward(theta) - world.body.forward(theta), axis=1)
    assert np.allclose(gap, 3 * world.radius)


def test_targets_are_seen_where_the_pinhole_model_puts_them(world):
    x = world.workspace.sample(np.random.default_rng(3), 200)
    rest = np.array([0.0, -1.5, 3.0])  # the arm folded down behind the base, out of the way
    u = world.look(x, pose=rest)
    ideal = world.cameras.see(x)
    seen = np.isfinite(u).all(-1)
    assert seen.mean() > 0.95
    pixels = np.abs(u - ideal)[seen] / np.repeat(world.pitch, 2)
    assert np.median(pixels) < 0.1 and pixels.max() < 1.0


def test_a_window_gives_the_full_pictures_centroid(world):
    """The learner's pictures are windows round the ball (chosen from ground truth, a speed-up only):
    the whole sensor's picture, cast and detected, puts the marker at exactly the same place."""
    geometry, grids, P = world.scene(), world.grids(), world.rendered.pixels
    theta = np.array([[0.2, 0.6, 1.2], [-0.4, 0.9, 1.6], [0.1, 0.3, 2.2]])
    v = world.move(theta)
    frames = world.body.frames(theta)
    balls = geometry.marker_centres(frames)[:, None]
    for k in range(len(theta)):
        for c in range(2):
            picture = render(geometry, grids, [c], [[0, 0, P, P]], geometry.link_poses(frames[k:k + 1]), balls[k:k + 1],
                             MARKER_COLOUR[None], world.rendered.samples)
            found = detect(picture, MARKER_COLOUR, np.zeros((1, 2)), (P, P), world.rendered.min_area)[0][0]
            assert np.array_equal(grids[c].image(found), v[k, 2 * c:2 * c + 2])


# --- occlusion -----------------------------------------------------------------------------------


def hidden_pose(world, camera: int, rng) -> np.ndarray:
    """A pose whose upper arm (link 2, radius 0.018) stands wholly in front of the marker as camera
    `camera` sees it, found from geometry alone (segment distances, not the renderer)."""
    C = np.asarray(world.cameras.cameras[camera].position)
    for _ in range(200):
        theta = rng.uniform([-np.pi / 2, -1.7, 0.0], [np.pi / 2, 1.9, 3.0], (2000, 3))
        frames = world.body.frames(theta)
        A, B, M = frames[:, 1, :3, 3], frames[:, 2, :3, 3], world.arm.forward(theta)
        # Closest points of the sight line C -> M (s in [0, 1]) and the segment's axis A -> B (t).
        d1, d2, r = M - C, B - A, C - A
        a, e, b = (d1 * d1).sum(1), (d2 * d2).sum(1), (d1 * d2).sum(1)
        c, f = (d1 * r).sum(1), (d2 * r).sum(1)
        den = a * e - b * b
        s = (b * f - c * e) / den
        t = (a * f - b * c) / den
        gap = np.linalg.norm(C + s[:, None] * d1 - (A + t[:, None] * d2), axis=1)
        near = s * np.sqrt(a)  # the crossing's distance from the camera
        covered = gap + world.radius * near / np.sqrt(a) * 1.5 < 0.8 * 0.018
        ok = covered & (s > 0.05) & (s < 0.9) & (t > 0.2) & (t < 0.8) & np.isfinite(world.cameras.see(M)).all(1)
        if ok.any():
            return theta[np.flatnonzero(ok)[0]]
    raise AssertionError("no hiding pose found")


def test_an_occluding_link_hides_the_marker_and_the_step_is_counted(world):
    from vmc import Config, Learner

    theta = hidden_pose(world, 0, np.random.default_rng(4))
    v = world.move(theta[None])[0]
    assert np.all(np.isnan(v[:2]))  # camera 1 does not see the marker behind the upper arm
    learner = Learner(Config(rendered=RenderedSensor()), world=world)
    learner.theta[:] = theta  # every node's gross move goes to the hiding pose
    learner.A[:] = 0.0
    before = {name: getattr(learner, name).copy() for name in ("w", "theta", "A")}
    learner.step(1)
    assert learner.unseen_count[0] == 1
    assert np.array_equal(learner.theta, before["theta"]) and np.array_equal(learner.A, before["A"])
    assert not np.array_equal(learner.w, before["w"])  # the target was seen: the input map learnt from it
    assert np.array_equal(learner.pose[0], theta)  # no correction without v_i: the arm stays at θ_i


def test_a_target_the_arm_hides_is_drawn_again(world):
    from vmc import Config, Learner
    from vmc.model.guards import redrawn

    learner = Learner(Config(rendered=RenderedSensor()), world=world)
    learner.pose[0] = [0.0, 1.3, 0.6]  # the forearm reaching out towards camera 1, over the box
    frames = world.body.frames(learner.pose[0])
    middle = 0.5 * (frames[2, :3, 3] + world.body.forward(learner.pose[0]))
    C = np.asarray(world.cameras.cameras[0].position)
    x = C + 2.0 * (middle - C)  # straight behind the forearm (radius 0.018), seen from camera 1
    assert world.workspace.contains(x[None])[0]
    assert np.isnan(world.look(x[None], pose=learner.pose)[0, :2]).all()
    x2, u = redrawn(learner, x[None].copy())
    assert learner.redrawn_count[0] >= 1 and np.isfinite(u).all() and not np.array_equal(x2[0], x)


# --- bad input ----------------------------------------------------------------------------------


@pytest.mark.parametrize("text, words", [
    ("rendered:abc", "PIXELS"), ("rendered:8", ">= 16"), ("rendered:512:-1", "> 0"),
    ("rendered:512:0.1:3", "PIXELS"), ("rendered:512:nan", "finite"),
])
def test_bad_rendered_cameras_are_refused_in_one_line(text, words):
    with pytest.raises(ConfigError) as info:
        parse_rendered(text)
    assert words in str(info.value) and "\n" not in str(info.value)


def test_a_marker_too_small_or_too_large_for_the_cameras_is_refused():
    arm = ArmModel.from_urdf("arm3")
    with pytest.raises(ConfigError, match="use more pixels or a larger marker"):
        RenderedWorld(arm, BOOK_CAMERAS, WorkSpace(), RenderedSensor(pixels=128))
    with pytest.raises(ConfigError, match="more than 5 %"):
        RenderedWorld(arm, BOOK_CAMERAS, WorkSpace(), RenderedSensor(marker=0.05))
    for bad in ({"samples": 0}, {"min_area": 0}, {"margin": 0.5}, {"pixels": 100000}):
        with pytest.raises(ConfigError):
            RenderedSensor(**bad)


def test_an_arm_whose_meshes_are_missing_is_refused_in_one_line(tmp_path):
    urdf = tmp_path / "meshy.urdf"
    text = (ArmModel.from_urdf("arm3").urdf_string()
            .replace('<cylinder radius="0.018" length="0.31"/>', '<mesh filename="package://gone/upper.stl"/>'))
    assert "gone/upper.stl" in text
    urdf.write_text(text)
    with pytest.raises(RobotModelError) as info:
        RenderedWorld(ArmModel.from_urdf(urdf), BOOK_CAMERAS, WorkSpace(), RenderedSensor())
    message = str(info.value)
    assert "rendered cameras need every mesh" in message and "gone/upper.stl" in message and "\n" not in message


# --- meshes: the gallery's arms --------------------------------------------------------------


def test_the_link_poses_follow_the_urdf_forward_kinematics():
    """A link's pose from the chain's frames and its offset equals yourdfpy's forward kinematics at any pose."""
    from vmc.io.config_file import gallery_config
    from vmc.world.gallery import available
    from vmc.world.world import World

    if not available():
        pytest.skip("example-robot-data (the robots extra) is not installed")
    world = World.from_config(gallery_config("panda").replace(rendered=RenderedSensor()))
    from vmc.world.meshes import visual_model

    urdf = visual_model(world.body)
    theta = np.random.default_rng(5).uniform(world.body.lower, world.body.upper)
    urdf.update_cfg(world.body.urdf_configuration(theta))
    poses = world.scene().link_poses(world.body.frames(theta))
    for link, pose in zip(world.scene().links, poses):
        assert np.allclose(pose, urdf.get_transform(frame_to=link.name), atol=1e-9), link.name
    assert world.scene().faces > 100_000  # the Panda's meshes, every triangle
