"""The front RGB camera: real rasterisation with moderngl (EGL; llvmpipe on a CPU).

A :class:`Renderer` holds one scene on one OpenGL context and renders N cameras at once:
camera k draws into layer k of one layered framebuffer (2D array textures; the vertex
shader picks the layer), with four draw calls for the whole batch (instanced sky and
ground, one multi-draw-indirect for the obstacles, the camera as base instance), and one
``glGetTexImage`` returns all N images as an ``(N, H, W, 3)`` uint8 array, rows top first
(each layer is drawn upside down, so no flip is needed).

What is drawn: a sky gradient; the ground, textured with the top-down image of
:func:`cildrive.sim.ground.ground_image` (mipmapped; plain off-road colour beyond it, to
the horizon); obstacles as solids with face normals (:func:`cildrive.sim.meshes.obstacle_mesh`)
lit by a sun and an ambient light; moving agents (:func:`cildrive.sim.meshes.agent_mesh`)
the same way, placed per camera from a texture of their poses in that camera's episode.
Per batch slot an :class:`Appearance` sets the light,
the sky, the ground's tint and noise and the obstacles' colour jitter.

Frames are deterministic: scene, camera config, pose and appearance give the same bytes on
every run, in every Renderer and in every batch slot (each layer is rasterised exactly
like a lone image), on one OpenGL driver.

Colours in scenes and appearances are linear RGB; images are display-encoded with a gamma
of 2 (``sqrt``), which commutes with the lighting's products.
"""

from __future__ import annotations

import enum
import importlib
import importlib.util
import logging
import math
from dataclasses import dataclass
from importlib import resources
from typing import Any, TypeVar, cast

import moderngl
import numpy as np

from cildrive.core.checks import (
    all_finite,
    finite,
    in_range,
    integer,
    is_number,
    non_negative,
    positive,
)
from cildrive.core.config import check
from cildrive.core.errors import ConfigError, RendererError
from cildrive.sim.agents import AgentTrack
from cildrive.sim.gl_layers import Layers
from cildrive.sim.ground import encode, ground_image
from cildrive.sim.meshes import agent_mesh, draw_commands, ground_mesh, obstacle_mesh
from cildrive.sim.scene import Scene

GL_VERSION = 430  # multi-draw indirect with a base instance
LAYER_EXTENSIONS = ("GL_ARB_shader_viewport_layer_array", "GL_AMD_vertex_shader_layer")
MAX_LAYERS = 512  # cameras per pass: the uniform blocks must stay under 64 KiB
log = logging.getLogger(__name__)

EGL_PACKAGES = "libegl1 libegl-mesa0 libgl1-mesa-dri"
RGB = tuple[float, float, float]
_GL = TypeVar("_GL")  # an OpenGL object of moderngl's
_NO_COMMANDS = np.zeros((0, 5), np.uint32)  # no indirect draws (as draw_commands gives)

__all__ = ["Appearance", "CameraConfig", "GroundFilter", "Renderer", "create_context"]


class GroundFilter(enum.StrEnum):
    """How the ground texture is filtered between mipmap levels."""

    TRILINEAR = "trilinear"  # smooth: blends the two nearest levels
    BILINEAR = "bilinear"  # the nearest level only: ~15 % faster on llvmpipe, seams show


@dataclass(frozen=True, kw_only=True)
class CameraConfig:
    """The front camera: image size, lens, mount on the vehicle, ground texture detail."""

    width: int = 360  # [px]
    height: int = 120  # [px]
    hfov_deg: float = 90.0  # horizontal field of view
    mount_x_m: float = 1.6  # forward of the rear axle (the vehicle's reference point)
    mount_y_m: float = 0.0  # to the left
    mount_z_m: float = 1.5  # above the ground
    pitch_rad: float = 0.10  # positive looks down
    near_m: float = 0.1
    far_m: float = 150.0  # obstacles beyond are not drawn (the ground reaches the horizon)
    texel_m: float = 0.05  # ground texture resolution
    ground_margin_m: float = 30.0  # textured ground beyond the scene bounds
    ground_filter: GroundFilter = GroundFilter.TRILINEAR
    texture_seed: int = 0  # seeds the ground's noise

    def __post_init__(self) -> None:
        integer(self.width, "camera.width", low=1, high=8192)  # [px]
        integer(self.height, "camera.height", low=1, high=8192)  # [px]
        integer(self.texture_seed, "camera.texture_seed", low=0)
        in_range(self.hfov_deg, "camera.hfov_deg", low=10.0, high=170.0, low_open=True,
                 high_open=True)
        finite(self.mount_x_m, "camera.mount_x_m")
        finite(self.mount_y_m, "camera.mount_y_m")
        positive(self.mount_z_m, "camera.mount_z_m")  # above the ground
        in_range(self.pitch_rad, "camera.pitch_rad", low=-1.4, high=1.4, low_open=True,
                 high_open=True)
        positive(self.near_m, "camera.near_m")
        check(finite(self.far_m, "camera.far_m") > self.near_m, "camera.far_m",
              f"must be greater than near_m ({self.near_m}), got {self.far_m!r}")
        in_range(self.texel_m, "camera.texel_m", low=0.005, high=5.0)
        non_negative(self.ground_margin_m, "camera.ground_margin_m")
        check(self.ground_filter in {f.value for f in GroundFilter}, "camera.ground_filter",
              f"must be one of {', '.join(f.value for f in GroundFilter)}, "
              f"got {self.ground_filter!r}")
        half_vfov_rad = math.atan(self.half_fov_tan / self.aspect)
        if half_vfov_rad + abs(self.pitch_rad) > math.radians(85.0):
            raise ConfigError(
                f"camera.pitch_rad: the view must stay within 85 deg of the horizontal, but "
                f"half the vertical field of view ({math.degrees(half_vfov_rad):.1f} deg at "
                f"hfov_deg {self.hfov_deg} and {self.width} x {self.height} px) plus the "
                f"pitch is {math.degrees(half_vfov_rad + abs(self.pitch_rad)):.1f} deg")

    @property
    def aspect(self) -> float:
        return self.width / self.height

    @property
    def half_fov_tan(self) -> float:
        """tan(hfov / 2): the image's half width at unit depth."""
        return math.tan(math.radians(self.hfov_deg) / 2.0)


class AppearanceStyle(enum.StrEnum):
    """Which random looks ``SimConfig.randomize_appearance`` draws per episode."""

    DAY = "day"  # Appearance.random: sun anywhere from low to high, sometimes overcast
    DUSK = "dusk"  # Appearance.dusk: low, dim, warm sun
    DAY_OR_DUSK = "day_or_dusk"  # dusk with probability DUSK_SHARE, else day


DUSK_SHARE = 0.35  # the share of dusk episodes under AppearanceStyle.DAY_OR_DUSK


@dataclass(frozen=True, kw_only=True)
class Appearance:
    """The look of one camera's world: light, sky, ground tint and noise, obstacle colours.

    Colours are linear RGB. :meth:`random` draws a variation for domain randomisation; the
    same generator state gives the same appearance.
    """

    sun_azimuth_rad: float = 2.3  # direction towards the sun, counter-clockwise from +x
    sun_elevation_rad: float = 0.9  # above the horizon
    sun_rgb: RGB = (0.78, 0.76, 0.70)
    ambient_rgb: RGB = (0.40, 0.42, 0.46)
    sky_zenith_rgb: RGB = (0.13, 0.27, 0.62)
    sky_horizon_rgb: RGB = (0.55, 0.66, 0.80)
    ground_tint_rgb: RGB = (1.0, 1.0, 1.0)  # multiplies the ground's albedo
    ground_brightness: float = 1.0
    ground_noise: float = 0.0  # signed strength of a second ground noise layer, [-1, 1]
    obstacle_jitter: float = 0.0  # relative per-obstacle colour variation, [0, 1]
    obstacle_phase: RGB = (0.0, 0.0, 0.0)  # selects the jitter pattern, each in [0, 1)

    def __post_init__(self) -> None:
        for key in ("sun_rgb", "ambient_rgb", "sky_zenith_rgb", "sky_horizon_rgb",
                    "ground_tint_rgb", "obstacle_phase"):
            value = getattr(self, key)
            check(isinstance(value, tuple | list) and len(value) == 3
                  and all(is_number(v) and v >= 0.0 for v in value),
                  f"appearance.{key}", f"must be 3 finite numbers >= 0, got {value!r}")
        finite(self.sun_azimuth_rad, "appearance.sun_azimuth_rad")
        in_range(self.sun_elevation_rad, "appearance.sun_elevation_rad", low=-math.pi / 2,
                 high=math.pi / 2)
        in_range(self.ground_brightness, "appearance.ground_brightness", low=0.0, high=4.0)
        in_range(self.ground_noise, "appearance.ground_noise", low=-1.0, high=1.0)
        in_range(self.obstacle_jitter, "appearance.obstacle_jitter", low=0.0, high=1.0)

    @classmethod
    def default(cls) -> Appearance:
        """A clear, bright day; every batch slot starts with it."""
        return cls()

    @classmethod
    def random(cls, rng: np.random.Generator) -> Appearance:
        """A random day: sun direction and strength, haze, sky, ground tint and noise, car
        colours. Draws a fixed number of values from ``rng``."""
        u = rng.random(17)
        overcast = u[4] ** 2  # mostly clear, sometimes grey
        warm = np.array([1.0, 0.96 - 0.1 * u[3], 0.88 - 0.2 * u[3]])
        zenith = np.array([0.13, 0.27, 0.62]) * (1 - overcast) + 0.45 * overcast
        horizon = np.array([0.55, 0.66, 0.80]) * (1 - overcast) + 0.6 * overcast
        return cls(
            sun_azimuth_rad=float(2.0 * math.pi * u[0]),
            sun_elevation_rad=float(0.25 + 1.1 * u[1]),
            sun_rgb=_rgb(warm * (0.45 + 0.55 * u[2]) * (1.0 - 0.6 * overcast)),
            ambient_rgb=_rgb(np.array([0.40, 0.42, 0.46]) * (0.65 + 0.6 * u[5])),
            sky_zenith_rgb=_rgb(zenith * (0.75 + 0.5 * u[6])),
            sky_horizon_rgb=_rgb(horizon * (0.8 + 0.4 * u[7])),
            ground_tint_rgb=_rgb(0.88 + 0.24 * u[8:11]),
            ground_brightness=float(0.75 + 0.5 * u[11]),
            ground_noise=float(0.8 * u[12] - 0.4),
            obstacle_jitter=float(0.3 * u[13]),
            obstacle_phase=_rgb(u[14:17]),
        )

    @classmethod
    def dusk(cls, rng: np.random.Generator) -> Appearance:
        """A random dusk: the sun low (3 to 12 degrees) and dim, warm orange light, a dark
        blue sky with an orange horizon, dim bluish ambient light, a darker ground. Draws
        a fixed number of values from ``rng``."""
        u = rng.random(12)
        warm = np.array([1.0, 0.55 + 0.15 * u[2], 0.28 + 0.12 * u[2]])
        return cls(
            sun_azimuth_rad=float(2.0 * math.pi * u[0]),
            sun_elevation_rad=float(0.05 + 0.16 * u[1]),
            sun_rgb=_rgb(warm * (0.45 + 0.25 * u[3])),
            ambient_rgb=_rgb(np.array([0.20, 0.20, 0.27]) * (0.8 + 0.4 * u[4])),
            sky_zenith_rgb=_rgb(np.array([0.05, 0.07, 0.20]) * (0.8 + 0.4 * u[5])),
            sky_horizon_rgb=_rgb(np.array([0.70, 0.38, 0.20]) * (0.8 + 0.4 * u[6])),
            ground_tint_rgb=_rgb(np.array([1.0, 0.93, 0.85]) * (0.95 + 0.1 * u[7])),
            ground_brightness=float(0.8 + 0.3 * u[8]),
            ground_noise=float(0.6 * u[9] - 0.3),
            obstacle_jitter=float(0.3 * u[10]),
            obstacle_phase=_rgb(np.array([u[11], u[11] * 0.5, 1.0 - u[11]]) % 1.0),
        )

    @classmethod
    def draw(cls, style: AppearanceStyle, rng: np.random.Generator) -> Appearance:
        """A random appearance of ``style``: ``day`` is :meth:`random` (exactly, so the
        default draws what it always drew), ``dusk`` is :meth:`dusk`, ``day_or_dusk`` is
        dusk with probability :data:`DUSK_SHARE`, else day."""
        style = AppearanceStyle(style)
        if style is AppearanceStyle.DAY:
            return cls.random(rng)
        if style is AppearanceStyle.DUSK:
            return cls.dusk(rng)
        return cls.dusk(rng) if rng.random() < DUSK_SHARE else cls.random(rng)

    def block_rows(self) -> np.ndarray:
        """This appearance as the seven vec4 rows of the shaders' ``Looks`` block."""
        ce = math.cos(self.sun_elevation_rad)
        sun_dir = np.array([ce * math.cos(self.sun_azimuth_rad),
                            ce * math.sin(self.sun_azimuth_rad), math.sin(self.sun_elevation_rad)])
        sun, ambient = np.asarray(self.sun_rgb), np.asarray(self.ambient_rgb)
        ground = (np.asarray(self.ground_tint_rgb) * self.ground_brightness
                  * (ambient + sun * max(sun_dir[2], 0.0)))
        rows = np.zeros((7, 4), np.float32)
        rows[0, :3], rows[1, :3], rows[2, :3] = sun_dir, sun, ambient
        rows[3, :3], rows[3, 3] = np.sqrt(ground), self.ground_noise  # unclamped: may brighten
        rows[4, :3] = encode(np.asarray(self.sky_zenith_rgb))
        rows[5, :3] = encode(np.asarray(self.sky_horizon_rgb))
        rows[6, :3], rows[6, 3] = self.obstacle_phase, self.obstacle_jitter
        return rows


def _rgb(values: np.ndarray) -> RGB:
    return (float(values[0]), float(values[1]), float(values[2]))


def _preload_llvm_users() -> None:
    """Load Triton's native library (shipped with CUDA builds of PyTorch) before Mesa.

    Triton and Mesa's llvmpipe each bundle their own LLVM. Once llvmpipe is loaded, loading
    Triton later in the same process (torch imports it lazily, e.g. when timm builds a
    model) crashes with a segmentation fault; the other order works. So a process that
    renders and then trains or runs a policy (the demo, the test suite) loads Triton
    first. Without Triton installed this does nothing. (Importing moderngl does not load
    Mesa; creating the first context does, so this runs at the top of
    :func:`create_context`.)
    """
    # lazy: Triton is optional and heavy, and must be loaded just before Mesa, so it is
    # imported here, by name, when the first context is made; never at module level.
    try:
        if importlib.util.find_spec("triton") is not None:
            importlib.import_module("triton._C.libtriton")
    except Exception:  # a broken Triton must not stop the simulator
        log.debug("could not preload triton", exc_info=True)


def create_context() -> moderngl.Context:
    """A standalone, headless OpenGL 4.3 context: EGL first, then the platform default."""
    _preload_llvm_users()
    errors = []
    attempts: tuple[dict[str, Any], ...] = ({"backend": "egl"}, {})
    for kwargs in attempts:
        try:
            return moderngl.create_standalone_context(require=GL_VERSION, **kwargs)
        except Exception as exc:  # moderngl's loaders raise plain Exceptions
            errors.append(f"{kwargs.get('backend', 'default')}: {exc}")
    raise RendererError(
        f"cannot create a headless OpenGL 4.3 context ({'; '.join(errors)}). Install Mesa's "
        f"EGL and its software rasteriser (Debian/Ubuntu: apt-get install {EGL_PACKAGES}); to "
        "render on a GPU, install its vendor driver with EGL support (e.g. NVIDIA's)."
    )


def _shader(name: str) -> str:
    return resources.files("cildrive.sim").joinpath("shaders", name).read_text()


class Renderer:
    """Renders the front cameras of up to ``max_batch`` vehicles in one scene, together.

    More than ``MAX_LAYERS`` poses are rendered in several passes.
    """

    def __init__(self, scene: Scene, camera: CameraConfig = CameraConfig(), *,
                 max_batch: int = 1, ctx: moderngl.Context | None = None) -> None:
        if not isinstance(max_batch, int) or max_batch < 1:
            raise RendererError(f"max_batch: must be a positive integer, got {max_batch!r}")
        self.scene, self.camera, self.max_batch = scene, camera, max_batch
        self._owns_ctx = ctx is None
        self.ctx: moderngl.Context | None = create_context() if ctx is None else ctx
        self._objects: list[Any] = []  # every OpenGL object made here, released by close()
        self._layers: dict[int, Layers] = {}
        self._per_pass = min(max_batch, MAX_LAYERS)
        self._looks = np.tile(Appearance.default().block_rows(), (max_batch, 1, 1))
        self._looks_loaded: tuple[int, int] | None = None
        try:
            self._build()
        except moderngl.Error as exc:
            self.close()
            raise RendererError(f"OpenGL setup failed: {exc}") from exc

    def _activate(self) -> None:
        """Make this Renderer's context current: another context (another Renderer's, say)
        may have been made current since. ``__enter__`` without ``__exit__`` just binds."""
        self._context.__enter__()

    @property
    def _context(self) -> moderngl.Context:
        """The live context (``ctx`` is None once closed)."""
        if self.ctx is None:
            raise RendererError("this Renderer is closed")
        return self.ctx

    def _gl(self, obj: _GL) -> _GL:
        self._objects.append(obj)
        return obj

    def _build(self) -> None:
        self._activate()
        self._lens()
        ctx, cam = self._context, self.camera
        self._per_pass = min(self._per_pass, int(ctx.info["GL_MAX_ARRAY_TEXTURE_LAYERS"]))
        t = self._per_pass
        layer_ext = next((e for e in LAYER_EXTENSIONS if e in ctx.extensions), None)
        if layer_ext is None:
            raise RendererError(
                f"the OpenGL driver ({ctx.info['GL_RENDERER']}) supports none of "
                f"{', '.join(LAYER_EXTENSIONS)}; use Mesa (LIBGL_ALWAYS_SOFTWARE=1 picks "
                "llvmpipe) or a newer GPU driver")
        head = (f"#version 330\n#extension {layer_ext} : require\n#define CAMERAS {t}\n"
                + _shader("header.glsl"))
        progs = {name: self._gl(ctx.program(
            vertex_shader=head + _shader(f"{name}_vs.glsl"),
            fragment_shader="#version 330\n" + _shader(f"{name}_fs.glsl")))
            for name in ("sky", "ground", "obstacle")}
        if self.scene.agents:
            progs["agent"] = self._gl(ctx.program(
                vertex_shader=head + _shader("agent_vs.glsl"),
                fragment_shader="#version 330\n" + _shader("obstacle_fs.glsl")))
        for prog in progs.values():  # a program's member is typed as any kind of member
            cast(moderngl.UniformBlock, prog["Frame"]).binding = 0
            cast(moderngl.UniformBlock, prog["Looks"]).binding = 1
        self._frame = np.zeros(t * 20, np.float32)  # Frame block: view_proj[t], eye[t]
        self._frame_ubo = self._gl(ctx.buffer(reserve=self._frame.nbytes, dynamic=True))
        self._looks_ubo = self._gl(ctx.buffer(reserve=t * 7 * 16, dynamic=True))
        quad = self._gl(ctx.buffer(np.array([0, 1, 2, 0, 2, 3], np.int32).tobytes()))

        self._sky_vao: moderngl.VertexArray | None = None
        y_h = math.tan(cam.pitch_rad) * cam.aspect / cam.half_fov_tan  # the horizon's NDC y
        y_lo = max(-1.0, y_h - 6.0 / cam.height)  # 3 px below it, under the ground's edge
        if y_lo < 1.0:
            t_lo = max(0.0, (y_lo - y_h) / max(1.0 - y_h, 1e-6))  # 0 at the horizon, 1 at top
            sky = np.array([[-1, y_lo, t_lo], [1, y_lo, t_lo], [1, 1, 1], [-1, 1, 1]], np.float32)
            self._sky_vao = self._gl(ctx.vertex_array(
                progs["sky"], [(self._gl(ctx.buffer(sky.tobytes())), "3f", "a_sky")],
                index_buffer=quad))

        image = ground_image(self.scene, texel_m=cam.texel_m, margin_m=cam.ground_margin_m,
                             seed=cam.texture_seed)
        rows, cols = image.rgba.shape[:2]
        self._texture = self._gl(ctx.texture((cols, rows), 4, image.rgba.tobytes()))
        self._texture.build_mipmaps()
        trilinear = cam.ground_filter == GroundFilter.TRILINEAR
        self._texture.filter = (moderngl.LINEAR_MIPMAP_LINEAR if trilinear
                                else moderngl.LINEAR_MIPMAP_NEAREST, moderngl.LINEAR)
        self._texture.repeat_x = self._texture.repeat_y = False  # plain ground beyond
        (w_m, h_m), (x0, y0) = image.size_m, image.origin_xy_m
        u_uv = cast(moderngl.Uniform, progs["ground"]["u_uv"])
        u_uv.value = (1.0 / w_m, 1.0 / h_m, -x0 / w_m, -y0 / h_m)
        self._ground_vao: moderngl.VertexArray | None = None
        vertices, indices = ground_mesh(
            half_fov_tan=cam.half_fov_tan, aspect=cam.aspect, mount_z_m=cam.mount_z_m,
            pitch_rad=cam.pitch_rad, to_clip=self._view_proj(
                np.array([[-cam.mount_x_m, -cam.mount_y_m, 0.0]]))[0][0].T)
        if len(indices):
            self._ground_vao = self._gl(ctx.vertex_array(
                progs["ground"], [(self._gl(ctx.buffer(vertices.tobytes())), "4f 2f",
                                   "a_clip", "a_local")],
                index_buffer=self._gl(ctx.buffer(indices.tobytes()))))

        self._mesh = obstacle_mesh(self.scene)
        self._obstacle_vao: moderngl.VertexArray | None = None
        if len(self._mesh.indices):  # the camera index comes per instance (base instance)
            cams = np.arange(t, dtype=np.float32)
            self._obstacle_vao = self._gl(ctx.vertex_array(
                progs["obstacle"],
                [(self._gl(ctx.buffer(self._mesh.vertices.tobytes())), "3f 3f 3f 3f",
                  "a_position", "a_normal", "a_colour", "a_seed"),
                 (self._gl(ctx.buffer(cams.tobytes())), "1f/i", "a_camera")],
                index_buffer=self._gl(ctx.buffer(self._mesh.indices.tobytes())),
                index_element_size=4))
            self._indirect = self._gl(ctx.buffer(reserve=20 * 4 * t, dynamic=True))

        self._agent_vao: moderngl.VertexArray | None = None
        self._agent_rest = np.zeros((0, 3))
        if self.scene.agents:  # placed per camera from a texture of poses (unit 1)
            agents = agent_mesh(self.scene.agents)
            count = len(self.scene.agents)
            self._agent_rest = np.stack([AgentTrack(a).pose(np.array(np.nan))[0]
                                         for a in self.scene.agents])
            self._agent_poses = np.zeros((t, count, 4), np.float32)
            self._agent_tex = self._gl(ctx.texture((count, t), 4, dtype="f4"))
            self._agent_tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
            cast(moderngl.Uniform, progs["agent"]["u_agent_poses"]).value = 1
            cams = np.arange(t, dtype=np.float32)
            self._agent_vao = self._gl(ctx.vertex_array(
                progs["agent"],
                [(self._gl(ctx.buffer(agents.vertices.tobytes())), "3f 3f 3f 3f 1f",
                  "a_position", "a_normal", "a_colour", "a_seed", "a_agent"),
                 (self._gl(ctx.buffer(cams.tobytes())), "1f/i", "a_camera")],
                index_buffer=self._gl(ctx.buffer(agents.indices.tobytes())),
                index_element_size=4))

    def _target(self, count: int) -> Layers:
        """A layered framebuffer of exactly ``count`` layers (clearing costs what it covers);
        the last few sizes are kept."""
        layers = self._layers.pop(count, None)
        if layers is None:
            if len(self._layers) >= 3:
                self._layers.pop(next(iter(self._layers))).release()
            layers = Layers(self._context, self.camera.width, self.camera.height, count)
        self._layers[count] = layers  # most recently used last
        return layers

    # -------------------------------------------------------------------- rendering
    def set_appearance(self, index: int, appearance: Appearance) -> None:
        """Use ``appearance`` for the camera in batch slot ``index`` (row ``index`` of poses)."""
        if not 0 <= index < self.max_batch:
            raise RendererError(f"appearance slot {index} is outside [0, {self.max_batch})")
        self._looks[index] = appearance.block_rows()
        self._looks_loaded = None

    def render(self, poses: np.ndarray, out: np.ndarray | None = None,
               agent_poses: np.ndarray | None = None) -> np.ndarray:
        """Images (N, H, W, 3) uint8, row 0 the top, for vehicle rear-axle poses (N, 3)
        [x m, y m, yaw rad], N <= max_batch. ``out``, if given, is filled and returned.
        ``agent_poses`` (N, A, 3): where the scene's A agents are in each vehicle's
        episode (default: where they stand before they start)."""
        if self.ctx is None:
            raise RendererError("render: this Renderer is closed")
        poses = np.asarray(poses, np.float64)
        n = len(poses) if poses.ndim == 2 else -1
        if poses.ndim != 2 or poses.shape[1] != 3 or not 1 <= n <= self.max_batch:
            raise RendererError(f"poses: expected shape (N, 3) with 1 <= N <= {self.max_batch}, "
                                f"got {poses.shape}")
        all_finite(poses, "poses", error=RendererError)
        shape = (n, self.camera.height, self.camera.width, 3)
        if out is None:
            out = np.empty(shape, np.uint8)
        elif out.shape != shape or out.dtype != np.uint8 or not out.flags.c_contiguous:
            raise RendererError(f"out: expected a C-contiguous uint8 array of shape {shape}, "
                                f"got {out.dtype} {out.shape}")
        agents: np.ndarray = self._agent_rest
        if agent_poses is not None:
            agents = np.asarray(agent_poses, np.float64)
            want = (n, len(self.scene.agents), 3)
            if agents.shape != want:
                raise RendererError(f"agent_poses: expected shape {want}, got {agents.shape}")
            all_finite(agents, "agent_poses", error=RendererError)
        agents = np.broadcast_to(agents, (n, len(self.scene.agents), 3))
        self._activate()
        view_proj, eyes = self._view_proj(poses)
        visible = None
        if self._obstacle_vao is not None:
            cam = self.camera
            visible = self._mesh.visible(
                poses, mount_xyz_m=(cam.mount_x_m, cam.mount_y_m, cam.mount_z_m),
                pitch_rad=cam.pitch_rad, half_fov_tan=cam.half_fov_tan, near_m=cam.near_m,
                far_m=cam.far_m)
        for c0 in range(0, n, self._per_pass):
            c1 = min(n, c0 + self._per_pass)
            self._render_pass(c0, c1, view_proj, eyes,
                              None if visible is None else visible[c0:c1], out[c0:c1],
                              agents[c0:c1])
        return out

    def _render_pass(self, c0: int, c1: int, view_proj: np.ndarray, eyes: np.ndarray,
                     visible: np.ndarray | None, out: np.ndarray, agents: np.ndarray) -> None:
        ctx, k, t, frame = self._context, c1 - c0, self._per_pass, self._frame
        frame[: k * 16] = view_proj[c0:c1].ravel()
        frame[t * 16: t * 16 + 4 * k] = eyes[c0:c1].ravel()
        self._frame_ubo.write(frame)
        if self._looks_loaded != (c0, c1):
            looks = np.zeros((7, t, 4), np.float32)
            looks[:, :k] = self._looks[c0:c1].transpose(1, 0, 2)
            self._looks_ubo.write(looks)
            self._looks_loaded = (c0, c1)
        self._frame_ubo.bind_to_uniform_block(0)
        self._looks_ubo.bind_to_uniform_block(1)
        target = self._target(k)
        fbo = target.fbo
        fbo.depth_mask = True
        fbo.use()
        fbo.clear(0.0, 0.0, 0.0, 1.0, depth=1.0)
        # Obstacles first, so that the sky and the ground (at depth 1, drawn with <=) skip
        # the pixels obstacles cover.
        commands = (draw_commands(self._mesh.index_start, visible) if visible is not None
                    else _NO_COMMANDS)
        if len(commands) and self._obstacle_vao is not None:  # commands imply obstacles
            ctx.enable_only(moderngl.DEPTH_TEST | moderngl.CULL_FACE)
            ctx.depth_func, ctx.front_face, ctx.cull_face = "<", "cw", "back"  # drawn flipped
            if self._indirect.size < commands.nbytes:
                self._indirect.orphan(2 * commands.nbytes)
            self._indirect.write(commands)
            self._obstacle_vao.render_indirect(self._indirect, moderngl.TRIANGLES,
                                               count=len(commands))
        if self._agent_vao is not None:
            ctx.enable_only(moderngl.DEPTH_TEST | moderngl.CULL_FACE)
            ctx.depth_func, ctx.front_face, ctx.cull_face = "<", "cw", "back"
            table = self._agent_poses
            table[:k, :, 0:2] = agents[:, :, 0:2]
            table[:k, :, 2], table[:k, :, 3] = np.cos(agents[:, :, 2]), np.sin(agents[:, :, 2])
            self._agent_tex.write(table)
            self._agent_tex.use(1)
            self._agent_vao.render(moderngl.TRIANGLES, instances=k)
        ctx.enable_only(moderngl.DEPTH_TEST)
        ctx.depth_func = "<="
        fbo.depth_mask = False
        fbo.use()  # moderngl applies a framebuffer's masks when it is bound
        if self._sky_vao is not None:
            self._sky_vao.render(moderngl.TRIANGLES, instances=k)
        if self._ground_vao is not None:
            self._texture.use(0)
            self._ground_vao.render(moderngl.TRIANGLES, instances=k)
        target.read_into(out)

    def _view_proj(self, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World-to-clip matrices (N, 4, 4) float32, transposed (OpenGL's column order),
        and each camera's [x m, y m, cos yaw, sin yaw] (N, 4) float32."""
        cam = self.camera
        cs = np.column_stack([np.cos(poses[:, 2]), np.sin(poses[:, 2])])
        eye = poses[:, :2] + cs @ self._mount  # the camera's x, y [m]
        mt = np.empty((len(cs), 4, 4))  # transposed: mt[n, j, i] = matrix[n, i, j]
        mt[:, :3] = np.einsum("ijk,nk->nji", self._basis, np.column_stack([cs, np.ones(len(cs))]))
        eye3 = np.column_stack([eye, np.full(len(cs), cam.mount_z_m)])
        mt[:, 3] = self._offset - np.einsum("nji,nj->ni", mt[:, :3], eye3)
        eyes = np.column_stack([eye, cs]).astype(np.float32)
        return mt.astype(np.float32), eyes

    def _lens(self) -> None:
        """The constant parts of the view-projection matrices (see ``_view_proj``)."""
        cam = self.camera
        cp, sp, t = math.cos(cam.pitch_rad), math.sin(cam.pitch_rad), cam.half_fov_tan
        n, f = cam.near_m, cam.far_m
        a, b = -(f + n) / (f - n), -2.0 * f * n / (f - n)
        k = cam.aspect / t
        # Row i of world-to-clip = basis[i] @ (cos yaw, sin yaw, 1): right / t,
        # up * aspect / t, -a * forward, forward (clip w = depth along the optical axis).
        right = [[0, 1 / t, 0], [-1 / t, 0, 0], [0, 0, 0]]
        up = [[sp * k, 0, 0], [0, sp * k, 0], [0, 0, cp * k]]
        fwd = np.array([[cp, 0, 0], [0, cp, 0], [0, 0, -sp]])
        self._basis = np.array([right, up, -a * fwd, fwd])  # (4 rows, xyz, cos/sin/1)
        self._offset = np.array([0.0, 0.0, b, 0.0])
        self._mount = np.array([[cam.mount_x_m, cam.mount_y_m], [-cam.mount_y_m, cam.mount_x_m]])

    # -------------------------------------------------------------------- lifecycle
    def close(self) -> None:
        """Release every OpenGL object made here, and the context if this Renderer made it."""
        if self.ctx is None:
            return
        self._activate()
        if self._owns_ctx:
            self.ctx.release()
        else:
            for layers in self._layers.values():
                layers.release()
            for obj in reversed(self._objects):
                obj.release()
        self._objects, self._layers, self.ctx = [], {}, None

    def __enter__(self) -> Renderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
