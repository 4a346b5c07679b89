"""The panoramic camera: pin-hole TinyRenderer views stitched into one cylindrical panorama.

Panorama geometry (the project convention, :mod:`topo_nav.homing.panorama`):

* columns: equal angle per column, ``bearing_of_column(c, W) = wrap(pi - 2*pi*c/W)`` with ``c``
  the OpenCV pixel-centre coordinate; column W/2 looks straight ahead, bearings grow
  counter-clockwise (to the robot's left).
* rows: **equal angle per row** from ``elevation_max`` at the top edge of row 0 to
  ``elevation_min`` at the bottom edge of row H-1, so the centre of row ``r`` looks at
  ``elevation_of_row(r) = e_max - (r + 0.5) * (e_max - e_min) / H``. The default
  -30..+30 deg over 172 rows is 0.349 deg per row against 0.355 deg per column at W = 1014:
  pixels are square to within 2 %.

How it renders: ``n_views`` pin-hole cameras at the mount height, looking horizontally at
bearings ``2*pi*k/n`` (k = 0..n-1), each just wide enough for its ``2*pi/n`` sector and just tall
enough for the elevation band at the sector edges (where ``tan(e) / cos(a)`` is largest), are
rendered with ``pybullet.ER_TINY_RENDERER`` side by side into one atlas; one ``cv2.remap`` with
tables computed once per :class:`CameraParams` turns the atlas into the panorama. The pin-hole
focal length is ``view_scale * W / (2*pi)`` px: 1 matches the panorama's angular resolution at
the view centres (the sector edges are then sampled ``1/cos^2(pi/n)`` times finer), smaller is
faster and blurrier (the remap upsamples).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from sim._bullet import p
from sim.worldfile import Light
from topo_nav.checks import POSITIVE, Range, check_fields
from topo_nav.errors import InputError
from topo_nav.homing.panorama import bearing_of_column, wrap_angle

# TinyRenderer divides by the camera-space depth of every vertex: a vertex exactly in the
# camera plane (depth 0, e.g. a floor-mesh corner right below a camera at round coordinates
# looking along an axis) gives NaN screen coordinates and a rasterisation loop of seconds. The
# eye is nudged by a few micrometres in a direction no round-number geometry lines up with.
_EYE_NUDGE = (3.1e-6, 1.7e-6)  # [m]
_MARGIN = 1.5  # [px] of the pin-hole views kept outside the sampled region, for interpolation


#: Largest panorama side [px] (a 8192 x 8192 RGB frame is 200 MB; the default is 1014 x 172).
MAX_PIXELS = 8192


@dataclass(frozen=True)
class CameraParams:
    """A panoramic camera.

    Attributes:
        width: panorama width W [px].
        height: panorama height H [px].
        elevation_min_deg: elevation at the bottom edge of the last row [deg].
        elevation_max_deg: elevation at the top edge of row 0 [deg].
        mount_height: height of the optical centre above the floor [m].
        n_views: number of pin-hole renders around the circle (>= 3).
        view_scale: focal length of the pin-hole views relative to the panorama's ``W/(2*pi)``.
            The default 0.75 (with 8 views) was chosen with ``benchmarks/bench_render.py``:
            render time is about proportional to the pixels rendered (0.75 renders 129 k px,
            0.9 renders 184 k px for 1.4x the time and +1 dB PSNR against a supersampled
            reference); more than 8 views saves little.
        near: near clipping distance [m].
        far: far clipping distance [m].
    """

    width: int = 1014
    height: int = 172
    elevation_min_deg: float = -30.0
    elevation_max_deg: float = 30.0
    mount_height: float = 0.5
    n_views: int = 8
    view_scale: float = 0.75
    near: float = 0.05
    far: float = 60.0

    def __post_init__(self) -> None:
        side = Range(8, MAX_PIXELS, integer=True)
        check_fields(self, width=side, height=side, n_views=Range(3, 64, integer=True),
                     mount_height=POSITIVE, view_scale=POSITIVE, near=POSITIVE, far=POSITIVE)
        if not -89.0 < self.elevation_min_deg < self.elevation_max_deg < 89.0:
            raise InputError(
                "expected -89 < elevation_min_deg < elevation_max_deg < 89, got "
                f"{self.elevation_min_deg}, {self.elevation_max_deg}"
            )
        if self.far <= self.near:
            raise InputError(f"expected far > near, got near={self.near}, far={self.far}")


def elevation_of_row(row: ArrayLike, params: CameraParams) -> NDArray[np.float64]:
    """Elevation [rad] seen by panorama row coordinate(s) (pixel-centre, 0 = top)."""
    e_max, e_min = math.radians(params.elevation_max_deg), math.radians(params.elevation_min_deg)
    return e_max - (np.asarray(row, dtype=np.float64) + 0.5) * (e_max - e_min) / params.height


def row_of_elevation(elevation: ArrayLike, params: CameraParams) -> NDArray[np.float64]:
    """Panorama row coordinate (pixel-centre) at which elevation(s) [rad] appear."""
    e_max, e_min = math.radians(params.elevation_max_deg), math.radians(params.elevation_min_deg)
    return (e_max - np.asarray(elevation, dtype=np.float64)) * params.height / (e_max - e_min) - 0.5


@dataclass(frozen=True)
class ViewLayout:
    """The pin-hole views a panorama is stitched from.

    Attributes:
        n_views: number of views.
        width: width of each view [px].
        height: height of each view [px].
        focal: focal length [px] (square pixels).
        top: distance from the top edge of a view to its principal point [px] (the frustum is
            vertically asymmetric when the elevation band is).
        yaws: (n_views,) bearing of each view's optical axis in the robot frame [rad].
    """

    n_views: int
    width: int
    height: int
    focal: float
    top: float
    yaws: tuple[float, ...]


def view_layout(params: CameraParams) -> ViewLayout:
    """Size the pin-hole views so that together they cover the panorama with a small margin."""
    n = params.n_views
    f = params.view_scale * params.width / (2 * math.pi)
    a_max = math.pi / n
    t_max = math.tan(math.radians(params.elevation_max_deg))
    t_min = math.tan(math.radians(params.elevation_min_deg))
    up = f * max(t_max, t_max / math.cos(a_max))  # highest image point needed, up > 0 above
    down = f * min(t_min, t_min / math.cos(a_max))
    width = 2 * math.ceil(f * math.tan(a_max) + _MARGIN)
    top = up + _MARGIN
    height = math.ceil(top - down + _MARGIN)
    yaws = tuple(2 * math.pi * k / n for k in range(n))
    return ViewLayout(n, width, height, f, top, yaws)


def remap_tables(
    params: CameraParams, layout: ViewLayout
) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """Atlas coordinates sampled by every panorama pixel.

    The atlas is the ``n_views`` renders side by side, view k at columns ``k*w .. (k+1)*w-1``.

    Returns:
        (map_x, map_y): (H, W) float32 OpenCV pixel-centre coordinates into the atlas.
    """
    w_pano, h_pano = params.width, params.height
    bearing = np.asarray(bearing_of_column(np.arange(w_pano, dtype=np.float64), w_pano))
    elev = elevation_of_row(np.arange(h_pano), params)
    sector = 2 * math.pi / layout.n_views
    k = np.mod(np.round(bearing / sector), layout.n_views).astype(np.int64)
    a = np.asarray(wrap_angle(bearing - np.asarray(layout.yaws)[k]))
    f = layout.focal
    # TinyRenderer samples view column i at viewport x = i (not i + 0.5, as OpenGL does), and
    # after PyBullet's vertical flip row j at viewport y = h - 1 - j, i.e. at j + 1 from the top
    # edge. Measured with thin markers (tests/test_sim_camera.py): both offsets are needed to
    # put a marker within a tenth of a pixel of its predicted place on average.
    x = k * layout.width + layout.width / 2 - f * np.tan(a)
    y = layout.top - 1.0 - f * np.tan(elev)[:, None] / np.cos(a)[None, :]
    map_x = np.broadcast_to(x[None, :], (h_pano, w_pano)).astype(np.float32)
    return map_x, y.astype(np.float32)


class PanoramaCamera:
    """Renders panoramas of one PyBullet client with one :class:`CameraParams`.

    The view layout, projection matrix and remap tables are computed once here.
    """

    def __init__(self, params: CameraParams) -> None:
        self.params = params
        self.layout = view_layout(params)
        lay = self.layout
        scale = params.near / lay.focal
        self._proj = p.computeProjectionMatrix(
            left=-lay.width / 2 * scale,
            right=lay.width / 2 * scale,
            bottom=(lay.top - lay.height) * scale,
            top=lay.top * scale,
            nearVal=params.near,
            farVal=params.far,
        )
        map_x, map_y = remap_tables(params, lay)
        self._map1, self._map2 = cv2.convertMaps(map_x, map_y, cv2.CV_16SC2)
        self._atlas = np.zeros((lay.height, lay.n_views * lay.width, 3), dtype=np.uint8)
        # depth: nearest-neighbour lookups (no blending across a depth edge) in the same
        # tables, and the factor from a view's z-depth to the distance along the panorama ray
        self._depth_rows = np.clip(np.rint(map_y), 0, lay.height - 1).astype(np.intp)
        self._depth_cols = np.clip(np.rint(map_x), 0, lay.n_views * lay.width - 1).astype(np.intp)
        self._zatlas = np.zeros((lay.height, lay.n_views * lay.width), dtype=np.float32)
        self._ray_factor = ray_length_factor(params, lay)

    def render_views(
        self, client: int, x: float, y: float, theta: float, light: Light, depth: bool = False
    ):
        """Render the pin-hole views into the atlas (and their z-depth with ``depth``).

        Returns:
            (h, n_views * w, 3) uint8 atlas (a buffer reused by the next call).
        """
        lay, z = self.layout, self.params.mount_height
        x, y = x + _EYE_NUDGE[0], y + _EYE_NUDGE[1]
        for k, yaw in enumerate(lay.yaws):
            phi = theta + yaw
            view = p.computeViewMatrix(
                cameraEyePosition=(x, y, z),
                cameraTargetPosition=(x + math.cos(phi), y + math.sin(phi), z),
                cameraUpVector=(0.0, 0.0, 1.0),
            )
            _, _, rgba, zbuf, _ = p.getCameraImage(
                lay.width,
                lay.height,
                viewMatrix=view,
                projectionMatrix=self._proj,
                lightDirection=light.direction,
                lightColor=light.color,
                lightAmbientCoeff=light.ambient,
                lightDiffuseCoeff=light.diffuse,
                lightSpecularCoeff=light.specular,
                shadow=0,
                flags=p.ER_NO_SEGMENTATION_MASK,
                renderer=p.ER_TINY_RENDERER,
                physicsClientId=client,
            )
            rgba = np.asarray(rgba, dtype=np.uint8).reshape(lay.height, lay.width, 4)
            self._atlas[:, k * lay.width : (k + 1) * lay.width] = rgba[:, :, :3]
            if depth:
                zb = np.asarray(zbuf, dtype=np.float32).reshape(lay.height, lay.width)
                self._zatlas[:, k * lay.width : (k + 1) * lay.width] = zb
        return self._atlas

    def render(self, client: int, x: float, y: float, theta: float, light: Light):
        """A panorama from the pose (x [m], y [m], theta [rad]) at the mount height.

        Returns:
            (H, W, 3) uint8 RGB, a new array.
        """
        atlas = self.render_views(client, x, y, theta, light)
        return cv2.remap(
            atlas, self._map1, self._map2, interpolation=cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_REPLICATE,
        )  # fmt: skip

    def render_with_depth(self, client: int, x: float, y: float, theta: float, light: Light):
        """A panorama and its distance panorama from one pose (one render of each view).

        The colour is :meth:`render`'s, pixel for pixel. The distance of a pixel is the length
        of the ray from the optical centre to the surface it sees [m]: the depth buffer of each
        view linearised with the near and far planes (``z = n f / (f - (f - n) d)``, the
        distance along the view's optical axis), looked up in the colour's remap tables (nearest
        pixel: no blend across a depth edge) and divided by ``cos(elevation) cos(a)``, ``a`` the
        bearing off the view's axis. Where nothing is hit the distance is ``far``.

        Returns:
            ``(rgb, distance)``: (H, W, 3) uint8 and (H, W) float32 [m], new arrays.
        """
        atlas = self.render_views(client, x, y, theta, light, depth=True)
        rgb = cv2.remap(
            atlas, self._map1, self._map2, interpolation=cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_REPLICATE,
        )  # fmt: skip
        near, far = self.params.near, self.params.far
        z = near * far / (far - (far - near) * self._zatlas)
        zp = z[self._depth_rows, self._depth_cols]
        return rgb, np.minimum(zp * self._ray_factor, far).astype(np.float32)


def ray_length_factor(params: CameraParams, layout: ViewLayout) -> NDArray[np.float32]:
    """(H, W) ratio of a panorama ray's length to its pin-hole view's z-depth.

    The ray of column ``c`` and row ``r`` has elevation ``e`` and bearing ``a`` off the axis of
    the view that renders it; its unit direction has ``cos(e) cos(a)`` along that axis, so a
    surface at z-depth ``z`` is ``z / (cos(e) cos(a))`` away.
    """
    bearing = np.asarray(bearing_of_column(np.arange(params.width, dtype=np.float64),
                                           params.width))  # fmt: skip
    sector = 2 * math.pi / layout.n_views
    k = np.mod(np.round(bearing / sector), layout.n_views).astype(np.int64)
    a = np.asarray(wrap_angle(bearing - np.asarray(layout.yaws)[k]))
    elev = elevation_of_row(np.arange(params.height), params)
    return (1.0 / (np.cos(elev)[:, None] * np.cos(a)[None, :])).astype(np.float32)
