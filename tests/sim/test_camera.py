"""The front camera: image format, determinism, batching, what is seen where, appearance.

These tests need an OpenGL 4.3 context (Mesa's llvmpipe over EGL on a CPU). Without one
they fail, on purpose: CI installs the packages (libegl1 libegl-mesa0 libgl1-mesa-dri).
"""

from __future__ import annotations

import math

import moderngl
import numpy as np
import pytest

from cildrive.core.errors import ConfigError, RendererError
from cildrive.sim import camera as camera_mod
from cildrive.sim.camera import Appearance, CameraConfig, Renderer, create_context
from cildrive.sim.ground import encode, ground_image
from cildrive.sim.meshes import draw_commands, obstacle_mesh
from cildrive.sim.scene import (
    DEFAULT_COLOUR,
    Ground,
    GroundMaterial,
    Marking,
    MarkingKind,
    Node,
    Obstacle,
    ObstacleKind,
    ObstacleShape,
    Pose2D,
    Road,
    Scene,
    StartPose,
)

H, W = 120, 360
RED = (0.8, 0.02, 0.02)


def obstacle(oid: str, kind: ObstacleKind, x: float, y: float, *, shape=ObstacleShape.BOX,
             size=(4.5, 1.9), height=1.5, colour=None, yaw=0.0) -> Obstacle:
    return Obstacle(id=oid, kind=kind, pose=Pose2D(x=x, y=y, yaw=yaw), length_m=size[0],
                    width_m=size[1], height_m=height, colour=colour or DEFAULT_COLOUR[kind],
                    shape=shape)


def make_scene(obstacles=(), markings=None) -> Scene:
    """An L of two 7 m roads, (0, 0) -> (40, 0) -> (40, 30), on grass."""
    if markings is None:
        markings = (
            Marking(kind=MarkingKind.LANE_LINE, points=((0.0, 0.0), (40.0, 0.0)),
                    dash_m=(2.0, 2.0)),
            Marking(kind=MarkingKind.STOP_LINE, points=((36.5, 20.0), (43.5, 20.0)),
                    width_m=0.3),
        )
    return Scene(
        name="camera_test",
        nodes=(Node(id="a", x=0.0, y=0.0), Node(id="b", x=40.0, y=0.0),
               Node(id="c", x=40.0, y=30.0)),
        roads=(Road(id="ab", start="a", end="b", width_m=7.0, points=((0.0, 0.0), (40.0, 0.0))),
               Road(id="bc", start="b", end="c", width_m=7.0, points=((40.0, 0.0), (40.0, 30.0)))),
        obstacles=tuple(obstacles),
        markings=markings,
        starts=(StartPose(id="s", pose=Pose2D(x=2.0, y=0.0, yaw=0.0)),),
        ground=Ground(offroad=GroundMaterial.GRASS),
    )


MIXED = (
    obstacle("car", ObstacleKind.PARKED_CAR, 25.0, 5.5, yaw=0.3),
    obstacle("pillar", ObstacleKind.PILLAR, 38.0, 12.0, shape=ObstacleShape.CYLINDER,
             size=(0.8, 0.8), height=3.0),
    obstacle("cone", ObstacleKind.CONE, 30.0, -2.0, shape=ObstacleShape.CONE, size=(0.4, 0.4),
             height=0.7),
    obstacle("wall", ObstacleKind.WALL, 44.5, 15.0, size=(10.0, 0.3), height=2.5, yaw=math.pi / 2),
)
POSES = np.array([[2.0, 0.0, 0.0], [20.0, 1.0, 0.2], [40.0, 3.0, math.pi / 2],
                  [30.0, 0.0, math.pi]])


@pytest.fixture(scope="module")
def renderer():
    with Renderer(make_scene(MIXED), max_batch=4) as r:
        yield r


def test_image_shape_and_dtype(renderer):
    images = renderer.render(POSES)
    assert images.shape == (4, H, W, 3) and images.dtype == np.uint8
    assert renderer.render(POSES[:1]).shape == (1, H, W, 3)
    with Renderer(make_scene(), CameraConfig(width=64, height=32)) as small:
        assert small.render(POSES[:1]).shape == (1, 32, 64, 3)


def test_same_state_same_bytes_across_calls_and_instances(renderer):
    first = renderer.render(POSES[:2]).copy()
    renderer.render(POSES[2:])  # something else in between: no state may leak
    assert renderer.render(POSES[:2]).tobytes() == first.tobytes()
    with Renderer(make_scene(MIXED), max_batch=4) as other:  # a context of its own
        assert other.render(POSES[:2]).tobytes() == first.tobytes()


def test_batch_gives_each_camera_exactly_its_single_image(renderer):
    batch = renderer.render(POSES)
    for k, pose in enumerate(POSES):
        assert batch[k].tobytes() == renderer.render(pose[None])[0].tobytes(), k
    # ... and the cameras do see different things, so the check above means something.
    assert np.abs(batch[0].astype(int) - batch[1]).mean() > 10


def test_batch_sizes_come_and_go(renderer):
    expected = renderer.render(POSES)
    for n in (1, 2, 3, 4, 2, 1):  # more sizes than the Renderer keeps framebuffers for
        assert renderer.render(POSES[:n]).tobytes() == expected[:n].tobytes(), n
    assert len(renderer._layers) <= 3


def test_out_buffer_is_filled_and_returned(renderer):
    out = np.zeros((2, H, W, 3), np.uint8)
    assert renderer.render(POSES[:2], out) is out
    assert out.tobytes() == renderer.render(POSES[:2]).tobytes()


def centre(image: np.ndarray) -> np.ndarray:
    return image[H // 2 - 8: H // 2 + 8, W // 2 - 8: W // 2 + 8].reshape(-1, 3).mean(axis=0)


def test_obstacle_ahead_is_seen_and_one_behind_is_not():
    wall = dict(kind=ObstacleKind.WALL, size=(0.4, 6.0), height=3.0, colour=RED)
    pose = np.array([[20.0, 0.0, 0.0]])  # the camera is at x = 21.6, looking along +x
    with Renderer(make_scene()) as empty:
        free = empty.render(pose)[0]
    with Renderer(make_scene([obstacle("ahead", x=30.0, y=0.0, **wall)])) as r:
        seen = r.render(pose)[0]
    with Renderer(make_scene([obstacle("behind", x=12.0, y=0.0, **wall)])) as r:
        behind = r.render(pose)[0]
    red = centre(seen)
    assert red[0] > 3 * red[1] and red[0] > 3 * red[2] and red[0] > 100, red
    free_centre = centre(free)
    assert not (free_centre[0] > 2 * free_centre[1]), free_centre  # the road is grey
    assert behind.tobytes() == free.tobytes()


def test_sky_on_top_ground_below(renderer):
    image = renderer.render(np.array([[2.0, 0.0, 0.0]]))[0].astype(int)
    zenith = np.round(encode(np.array(Appearance.default().sky_zenith_rgb)) * 255)
    assert np.abs(image[0, 5] - zenith).max() <= 3, image[0, 5]  # the top row: zenith
    sky = image[:30].reshape(-1, 3).mean(axis=0)
    assert sky[2] > sky[0] + 40  # blue
    road = image[-10:, W // 2 - 60: W // 2 - 20].reshape(-1, 3).mean(axis=0)  # asphalt
    assert np.ptp(road) < 8 and 60 < road.mean() < 100, road
    grass = image[66:72, :20].reshape(-1, 3).mean(axis=0)  # 10 m ahead, 10 m left: grass
    assert grass[1] > grass[0] + 20 and grass[1] > grass[2] + 20, grass


def test_projection_matches_the_pinhole_model():
    """A pitch-free camera: the horizon is the middle row; a pole 10 m ahead and 3 m to the
    left is at x_ndc = -3 / (10 tan(45 deg)) = -0.3, i.e. column (1 - 0.3) / 2 * 360 = 126."""
    cam = CameraConfig(pitch_rad=0.0, far_m=500.0)
    pole = obstacle("pole", ObstacleKind.PILLAR, 20.0 + cam.mount_x_m + 10.0, 3.0,
                    size=(0.4, 0.4), height=3.0, colour=RED)
    with Renderer(make_scene([pole]), cam) as r:
        image = r.render(np.array([[20.0, 0.0, 0.0]]))[0].astype(int)
    row = image[H // 2 + 3]  # just below the camera's height: the pole's lower half
    red = np.flatnonzero((row[:, 0] > 2 * row[:, 1] + 40) & (row[:, 0] > 100))
    # 0.4 m wide at 10 m: 0.04 NDC = 7.2 px (a little more, seen at an angle)
    assert 6 <= len(red) <= 10 and abs(red.mean() + 0.5 - 126.0) <= 1.0, red
    sky, ground = image[H // 2 - 2, 300], image[H // 2 + 2, 300]  # far right: grass to 20 km
    assert sky[2] > sky[0] + 40 and ground[1] > ground[2], (sky, ground)
    with Renderer(make_scene(), CameraConfig()) as r:  # pitched down by 0.1 rad
        image = r.render(np.array([[20.0, 0.0, 0.0]]))[0].astype(int)
    horizon = (1.0 - math.tan(0.1) * 3.0) / 2.0 * H  # NDC y = tan(pitch) * aspect / tan(hfov/2)
    above, below = image[int(horizon) - 2, 300], image[int(horizon) + 2, 300]
    assert above[2] > above[0] + 40 and below[1] > below[2], (above, below)


def test_a_different_yaw_sees_a_different_image(renderer):
    a, b = renderer.render(np.array([[20.0, 0.0, 0.0], [20.0, 0.0, 0.6]])).astype(int)
    assert np.abs(a - b).mean() > 10


def test_appearance_random_is_seeded_and_per_slot():
    def seeded(seed: int) -> Appearance:
        return Appearance.random(np.random.default_rng(seed))

    assert seeded(1) == seeded(1) and seeded(1) != seeded(2)
    with Renderer(make_scene(MIXED), max_batch=3) as r:
        plain = r.render(POSES[1:2]).copy()
        poses = np.repeat(POSES[1:2], 3, axis=0)
        r.set_appearance(1, seeded(1))
        r.set_appearance(2, seeded(2))
        images = r.render(poses).astype(int)
        with Renderer(make_scene(MIXED), max_batch=3) as again:
            again.set_appearance(1, seeded(1))
            assert again.render(poses)[1].tobytes() == images[1].astype(np.uint8).tobytes()
    assert images[0].astype(np.uint8).tobytes() == plain[0].tobytes()  # slot 0: the default
    assert np.abs(images[1] - images[0]).mean() > 3
    assert np.abs(images[2] - images[1]).mean() > 3


@pytest.mark.parametrize(("key", "value"), [
    ("hfov_deg", 5.0), ("hfov_deg", 180.0), ("width", 0), ("height", 2.5), ("far_m", 0.05),
    ("near_m", 0.0), ("texel_m", 0.0), ("mount_z_m", -1.0), ("pitch_rad", math.nan),
    ("ground_filter", "cubic"), ("texture_seed", -1), ("pitch_rad", 1.2),
])
def test_bad_camera_config_names_the_key(key, value):
    with pytest.raises(ConfigError, match=rf"camera\.{key}:"):
        CameraConfig(**{key: value})


def test_bad_appearance_names_the_key():
    with pytest.raises(ConfigError, match=r"appearance\.ground_noise"):
        Appearance(ground_noise=2.0)
    with pytest.raises(ConfigError, match=r"appearance\.sun_rgb"):
        Appearance(sun_rgb=(1.0, -1.0, 0.0))


def test_bad_render_arguments(renderer):
    for poses in (np.zeros((5, 3)), np.zeros((0, 3)), np.zeros((2, 2)), np.zeros(3)):
        with pytest.raises(RendererError, match="poses"):
            renderer.render(poses)
    with pytest.raises(RendererError, match="NaN"):
        renderer.render(np.array([[0.0, np.nan, 0.0]]))
    with pytest.raises(RendererError, match="out"):
        renderer.render(POSES[:2], np.zeros((2, H, W, 4), np.uint8))
    with pytest.raises(RendererError, match="slot"):
        renderer.set_appearance(4, Appearance())


def test_more_poses_than_one_pass_holds(monkeypatch, renderer):
    monkeypatch.setattr(camera_mod, "MAX_LAYERS", 3)
    with Renderer(make_scene(MIXED), max_batch=7) as r:
        assert r._per_pass == 3
        r.set_appearance(5, Appearance.random(np.random.default_rng(5)))
        poses = np.concatenate([POSES, POSES[:3]])
        images = r.render(poses)  # three passes: 3 + 3 + 1 cameras
    expected = renderer.render(POSES)
    for k in (0, 1, 2, 3, 4, 6):
        assert images[k].tobytes() == expected[k % 4].tobytes(), k
    assert images[5].tobytes() != expected[1].tobytes()  # its own appearance


def test_close_releases_and_a_shared_context_survives():
    ctx = create_context()
    with Renderer(make_scene(), ctx=ctx) as r:
        r.render(POSES[:1])
    with pytest.raises(RendererError, match="closed"):
        r.render(POSES[:1])
    with Renderer(make_scene(), ctx=ctx) as again:  # the caller's context still works
        assert again.render(POSES[:1]).shape == (1, H, W, 3)
    ctx.release()


def test_missing_egl_says_what_to_install(monkeypatch):
    def fail(**kwargs):
        raise moderngl.Error("no EGL display")

    monkeypatch.setattr(camera_mod.moderngl, "create_standalone_context", fail)
    with pytest.raises(RendererError, match="libegl1 libegl-mesa0 libgl1-mesa-dri"):
        create_context()


def test_ground_image_has_road_markings_and_offroad():
    scene = make_scene()
    image = ground_image(scene, texel_m=0.05, margin_m=5.0, seed=0)
    x0, y0 = image.origin_xy_m

    def texel(x: float, y: float) -> np.ndarray:
        return image.rgba[int((y - y0) / image.texel_m), int((x - x0) / image.texel_m), :3]

    grass, asphalt = texel(20.0, 10.0).astype(int), texel(20.0, 2.0).astype(int)
    assert grass[1] > grass[0] + 20 and np.ptp(asphalt) < 10
    assert texel(1.0, 0.0).min() > 200  # a dash of the lane line (on for 0-2 m)
    assert np.abs(texel(3.0, 0.0).astype(int) - asphalt).max() < 20  # a gap between dashes
    assert texel(40.0, 20.0).min() > 200  # the 0.3 m stop line
    again = ground_image(scene, texel_m=0.05, margin_m=5.0, seed=0)
    assert again.rgba.tobytes() == image.rgba.tobytes()
    other = ground_image(scene, texel_m=0.05, margin_m=5.0, seed=1)
    assert other.rgba.tobytes() != image.rgba.tobytes()


def test_a_big_scene_gets_coarser_ground_texels(monkeypatch, caplog):
    from cildrive.sim import ground

    monkeypatch.setattr(ground, "MAX_GROUND_TEXELS", 200_000)
    scene = make_scene()
    image = ground_image(scene, texel_m=0.05, margin_m=5.0, seed=0)
    assert image.rgba.shape[0] * image.rgba.shape[1] <= 200_000 and image.texel_m > 0.05
    assert "texel grown" in caplog.text
    xmin, ymin, xmax, ymax = scene.bounds  # still covers the scene and its margin
    width_m, height_m = image.size_m
    assert width_m >= xmax - xmin + 10.0 and height_m >= ymax - ymin + 10.0


def test_obstacle_mesh_faces_point_outwards_and_culling():
    scene = make_scene(MIXED)
    mesh = obstacle_mesh(scene)
    assert len(mesh.order) == len(MIXED) and mesh.index_start[-1] == len(mesh.indices)
    normals, positions = mesh.vertices[:, 3:6], mesh.vertices[:, :3]
    assert np.allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-5)
    for k in range(len(mesh.order)):
        idx = mesh.indices[mesh.index_start[k]: mesh.index_start[k + 1]]
        centre_xy = mesh.centre_xy_m[k]
        outward = positions[idx, :2] - centre_xy  # from the obstacle's axis
        side = np.abs(normals[idx, 2]) < 0.99
        assert ((normals[idx, :2] * outward).sum(axis=1)[side] > -1e-6).all()
    cam = CameraConfig()
    kwargs = dict(mount_xyz_m=(cam.mount_x_m, cam.mount_y_m, cam.mount_z_m),
                  pitch_rad=cam.pitch_rad, half_fov_tan=cam.half_fov_tan, near_m=cam.near_m,
                  far_m=cam.far_m)
    cone = int(np.flatnonzero(mesh.order == 2)[0])  # the cone at (30, -2)
    ahead, behind = np.array([[20.0, 0.0, 0.0]]), np.array([[35.0, 0.0, 0.0]])
    assert mesh.visible(ahead, **kwargs)[0, cone] and not mesh.visible(behind, **kwargs)[0, cone]


def test_draw_commands_cover_exactly_the_visible_runs():
    starts = np.array([0, 30, 60, 90, 1590, 1620])  # obstacle 3 is big (1500 indices)
    visible = np.array([[True, True, False, True, False],
                        [False, False, False, False, False],
                        [False, True, False, False, True]])
    cmds = draw_commands(starts, visible)
    # camera 0: obstacles 0-1 and 3, merged across the small gap of obstacle 2;
    # camera 2: 1 and 4 stay apart, as the big obstacle 3 lies between them.
    assert cmds.tolist() == [[1590, 1, 0, 0, 0], [30, 1, 30, 0, 2], [30, 1, 1590, 0, 2]]
    assert len(draw_commands(starts, np.zeros((2, 5), bool))) == 0
