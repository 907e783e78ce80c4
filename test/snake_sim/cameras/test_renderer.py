"""The simulated stereo cameras: geometry consistent with the CameraInfo, appearance, noise."""
from test.snake_sim.cameras.support import configuration, plumb_bob, raw_renderer

import numpy as np
import pytest
from snake_control.kinematics import forward_kinematics

Q = configuration(0.5, 0.7, 0.4)


def test_camera_info_is_the_rig(renderer):
    left, right = renderer.camera_info_messages()
    p_left, p_right = renderer.rig.intrinsics.projection_matrices()
    assert np.reshape(left.p, (3, 4)) == pytest.approx(p_left)
    assert np.reshape(right.p, (3, 4)) == pytest.approx(p_right)
    assert right.p[3] == pytest.approx(-right.p[0] * 0.3)
    assert (left.width, left.height) == (640, 480)
    assert left.header.frame_id != right.header.frame_id


def test_same_seed_same_images_other_seed_other_noise(renderer):
    a = renderer.render(Q, np.random.default_rng(1))
    b = renderer.with_scene().render(Q, np.random.default_rng(1))
    c = renderer.render(Q, np.random.default_rng(2))
    np.testing.assert_array_equal(a[0], b[0])
    assert np.any(a[0] != c[0])


@pytest.mark.parametrize('pool', [True, False])
def test_noise_has_the_configured_sigma(renderer, pool):
    noisy = renderer.with_scene(noise_pool=pool).render(Q, np.random.default_rng(3))[0]
    clean = renderer.with_scene(noise_sigma=0.0).render(Q, np.random.default_rng(3))[0]
    difference = noisy.astype(float) - clean
    assert abs(np.mean(difference)) < 0.05
    # rounding to integers adds 1/12 to the variance
    assert np.std(difference) == pytest.approx(np.sqrt(4.0 + 1 / 12), rel=0.05)


def test_body_floor_and_markers_where_the_model_puts_them(renderer):
    scene = renderer.scene
    left, right = renderer.with_scene(noise_sigma=0.0).render(Q, np.random.default_rng(0))
    body = forward_kinematics(renderer.robot, Q)
    top = renderer.layout.height
    mids = np.column_stack([body.link_midpoints[2:], np.full(len(body.link_midpoints) - 2, top)])
    floor = np.array([[0.0, 1.3, 0.0]])
    for image, (link_pixels, floor_pixel, marker_pixels) in zip(
            (left, right), zip(renderer.project(mids), renderer.project(floor),
                               renderer.project(renderer.marker_points_world(Q)))):
        for u, v in np.rint(link_pixels).astype(int):
            assert image[v, u] == pytest.approx([scene.body_grey] * 3, abs=1)
        u, v = np.rint(floor_pixel[0]).astype(int)
        assert image[v, u] == pytest.approx([scene.floor_grey] * 3, abs=scene.floor_grey * 0.1)
        for marker, (u, v) in zip(renderer.layout.markers, np.rint(marker_pixels).astype(int)):
            assert image[v, u] == pytest.approx(marker.render_bgr, abs=1)


def test_lighting_gain_scales_the_image(renderer):
    clean = renderer.with_scene(noise_sigma=0.0).render(Q, np.random.default_rng(0))[0]
    dim = renderer.with_scene(noise_sigma=0.0, lighting_gain=0.5).render(
        Q, np.random.default_rng(0))[0]
    assert np.mean(dim) == pytest.approx(0.5 * np.mean(clean), rel=0.02)


def test_floor_shapes_are_regions_then_discs_and_nothing_else(renderer):
    from snake_vision.floor_shapes import FloorDisc, FloorRegion
    clean = renderer.with_scene(noise_sigma=0.0)
    square = ((0.3, 0.6), (0.5, 0.6), (0.5, 0.8), (0.3, 0.8))
    disc = FloorDisc(0.4, 0.7, 0.03, (200, 90, 20))
    region = FloorRegion(square, (25, 25, 25))
    # The disc lies inside the region: given in either order, it is painted over the region.
    a = clean.render(None, np.random.default_rng(0), floor_shapes=[disc, region])
    b = clean.render(None, np.random.default_rng(0), floor_shapes=[region, disc])
    np.testing.assert_array_equal(a[0], b[0])
    (u, v), = np.rint(renderer.project(np.array([[0.4, 0.7, 0.0]]))[0]).astype(int)
    assert a[0][v, u] == pytest.approx(disc.bgr, abs=1)
    with pytest.raises(TypeError, match='FloorRegion or FloorDisc'):
        clean.render(None, np.random.default_rng(0), floor_shapes=[square])


def test_raw_camera_info_is_the_lens_and_the_rectified_p():
    raw = raw_renderer()
    left, right = raw.camera_info_messages()
    p_left, p_right = raw.rig.intrinsics.projection_matrices()
    for info, p, lens in ((left, p_left, raw.rig.lenses[0]), (right, p_right, raw.rig.lenses[1])):
        assert np.reshape(info.p, (3, 4)) == pytest.approx(p)
        assert info.distortion_model == 'plumb_bob'
        assert list(info.d) == pytest.approx([-0.28, 0.07, 1e-3, -5e-4, 0.0])
        assert np.reshape(info.k, (3, 3)) == pytest.approx(lens.k)
        assert np.reshape(info.r, (3, 3)) == pytest.approx(lens.r)
    assert not np.allclose(np.reshape(left.r, (3, 3)), np.eye(3))


def test_raw_markers_are_where_the_lens_formula_puts_them():
    """
    Check raw marker centres by the plumb-bob formula written out against the rendered image.

    The formula: the raw camera's ray = R^T times the rectified camera's ray; against the centroid
    of the marker's colour in the rendered raw image, near the corners where the lens moves them by
    tens of pixels.
    """
    from snake_vision.accuracy import common_view
    raw = raw_renderer()
    clean = raw.with_scene(noise_sigma=0.0)
    region = common_view(raw, raw.layout.height, 0.1)
    extrinsics = raw.rig.extrinsics
    for x, y in ((region[0], region[2]), (region[1], region[3])):
        q = configuration(x, y, 0.4)
        images = clean.render(q, np.random.default_rng(0))
        centres = raw.marker_points_world(q)
        for side, (image, pose, lens) in enumerate(zip(images, (extrinsics.left, extrinsics.right),
                                                       raw.rig.lenses)):
            rays = (centres - pose.translation) @ pose.rotation        # rectified camera frame
            expected = plumb_bob(lens.k, [-0.28, 0.07, 1e-3, -5e-4, 0.0], rays @ lens.r)
            ideal = rays[:, :2] / rays[:, 2:] * raw.rig.intrinsics.fx + [319.5, 239.5]
            assert np.max(np.linalg.norm(expected - ideal, axis=1)) > 15
            for marker, (u, v) in zip(raw.layout.markers, expected):
                u0, v0 = int(round(u)), int(round(v))
                patch = image[v0 - 9:v0 + 10, u0 - 9:u0 + 10].astype(float)
                weight = np.clip(1.0 - np.abs(patch - marker.render_bgr).max(axis=2) / 60.0, 0, 1)
                vs, us = np.mgrid[v0 - 9:v0 + 10, u0 - 9:u0 + 10]
                centroid = np.array([(us * weight).sum(), (vs * weight).sum()]) / weight.sum()
                assert weight.sum() > 20
                assert np.linalg.norm(centroid - (u, v)) < 0.3


@pytest.mark.parametrize('radius', [0.004, 0.02, 0.06])
@pytest.mark.parametrize('side', [0, 1])
def test_a_disc_supersampled_at_its_rim_only_is_the_disc_supersampled_everywhere(
        renderer, side, radius):
    centre, z, bgr = np.array([0.43, 0.71]), 0.0, (200.0, 90.0, 20.5)
    pixels, _ = renderer._project(side, np.array([[centre[0] + dx, centre[1] + dy, z]
                                                  for dx in (-radius, radius)
                                                  for dy in (-radius, radius)]))
    box = renderer._pixel_box(pixels)

    def inside(x, y):
        return (x - centre[0]) ** 2 + (y - centre[1]) ** 2 <= radius * radius
    background = renderer._backgrounds[side]
    everywhere, rim_only = background.copy(), background.copy()
    renderer._blend(everywhere, side, z, box, inside, bgr)
    renderer._blend(rim_only, side, z, box, inside, bgr, (centre, radius))
    np.testing.assert_array_equal(rim_only, everywhere)
    assert np.count_nonzero(np.any(everywhere != background, axis=2)) > 0
    h = renderer._pixel_to_plane(side, z)
    full, rim = renderer._disc_pixel_classes(h, box, centre, radius)
    assert not np.any(full & rim)
    if radius >= 0.02:          # a disc many pixels wide: most of its box is not supersampled
        assert np.count_nonzero(rim) < 0.5 * rim.size and np.any(full)


def test_one_opencv_thread_draws_the_same_images_as_its_pool(renderer):
    """What render_on_one_thread's docstring promises: the simulator's images do not change."""
    import cv2
    from snake_sim.cameras.renderer import render_on_one_thread
    threads = cv2.getNumThreads()
    try:
        cv2.setNumThreads(max(2, threads))
        pooled = [renderer.render(Q + 0.002 * k, np.random.default_rng(k)) for k in range(5)]
        render_on_one_thread()
        assert cv2.getNumThreads() == 1
        alone = [renderer.render(Q + 0.002 * k, np.random.default_rng(k)) for k in range(5)]
    finally:
        cv2.setNumThreads(threads)
    for (left, right), (left_alone, right_alone) in zip(pooled, alone):
        assert np.array_equal(left, left_alone) and np.array_equal(right, right_alone)
