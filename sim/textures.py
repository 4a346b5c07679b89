"""Procedural textures: seamless, seeded RGB tiles for walls, floors and objects.

SIFT needs texture: a plain-coloured world gives no key points. These generators make tileable
(periodic) images from a seed, so a world file can ask for ``{procedural = "noise", seed = 7}``
and nothing large has to be shipped. Every generator is a pure function of its arguments: the
same ``(kind, seed, pixels, colors)`` gives the same bytes.

Kinds:
    noise: multi-scale band-limited noise (periodic by construction: it is filtered in the
        Fourier domain) mapped between two colours, with a second noise field varying the hue.
    checker: an 8 x 8 checkerboard whose squares vary slightly in colour, over faint noise.
    stripes: vertical stripes of random widths and colours (periodic: widths sum to the tile).
    bricks: a running-bond brick wall with mortar lines; each brick has its own shade.
    mottle: multi-scale noise between the two colours and nothing else (no hue variation):
        concrete, soil, carpet.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from topo_nav.checks import COUNT, Range, check_value
from topo_nav.errors import InputError

KINDS = ("noise", "checker", "stripes", "bricks", "mottle")

#: Largest side of a generated tile [px] (48 MB of RGB floats while it is made).
MAX_PIXELS = 4096
PIXELS = Range(16, MAX_PIXELS, integer=True)

Color = tuple[float, float, float]


def _palette(rng: np.random.Generator, colors: Sequence[Color] | None) -> NDArray[np.float64]:
    """Two colours in [0, 1]: the given ones, or a random pair of related hues."""
    if colors is not None:
        pal = np.asarray(colors, dtype=np.float64).reshape(-1, 3)
        if len(pal) == 1:
            pal = np.vstack([pal, pal * 0.45])
        return np.clip(pal[:2], 0.0, 1.0)
    base = rng.uniform(0.25, 0.9, size=3)
    other = np.clip(base * rng.uniform(0.2, 0.6) + rng.uniform(-0.15, 0.15, size=3), 0.0, 1.0)
    return np.vstack([base, other])


def periodic_noise(
    pixels: int, rng: np.random.Generator, *, slope: float = 1.6, min_wavelength: float = 4.0
) -> NDArray[np.float64]:
    """Seamless noise with a ``1/f**slope`` amplitude spectrum, normalised to [0, 1].

    Args:
        pixels: side of the square tile [px].
        rng: the random source.
        slope: spectral slope; larger gives smoother, blobbier noise.
        min_wavelength: shortest wavelength kept [px] (band limit, fights aliasing when the
            renderer samples the texture with nearest-neighbour lookups).

    Returns:
        (pixels, pixels) float64 in [0, 1].
    """
    fy = np.fft.fftfreq(pixels)[:, None]
    fx = np.fft.rfftfreq(pixels)[None, :]
    f = np.hypot(fx, fy)
    amp = np.zeros_like(f)
    band = (f > 0) & (f <= 1.0 / min_wavelength)
    amp[band] = f[band] ** (-slope)
    spec = amp * np.exp(2j * np.pi * rng.random(f.shape))
    field = np.fft.irfft2(spec, s=(pixels, pixels))
    lo, hi = np.percentile(field, [1.0, 99.0])
    return np.clip((field - lo) / max(hi - lo, 1e-12), 0.0, 1.0)


def _mix(pal: NDArray[np.float64], t: NDArray[np.float64]) -> NDArray[np.float64]:
    return pal[0] * (1.0 - t[..., None]) + pal[1] * t[..., None]


def _noise(pixels: int, rng: np.random.Generator, pal: NDArray[np.float64]) -> NDArray:
    t = periodic_noise(pixels, rng, slope=1.3)
    hue = periodic_noise(pixels, rng, slope=2.2) - 0.5
    img = _mix(pal, t)
    tint = rng.uniform(-0.25, 0.25, size=3)
    return img + hue[..., None] * tint


def _checker(pixels: int, rng: np.random.Generator, pal: NDArray[np.float64]) -> NDArray:
    n = 8
    idx = (np.arange(pixels) * n) // pixels
    parity = (idx[:, None] + idx[None, :]) % 2
    jitter = rng.uniform(-0.12, 0.12, size=(n, n, 3))
    img = pal[parity] + jitter[idx[:, None], idx[None, :]]
    return img + 0.15 * (periodic_noise(pixels, rng) - 0.5)[..., None]


def _stripes(pixels: int, rng: np.random.Generator, pal: NDArray[np.float64]) -> NDArray:
    widths = rng.uniform(0.5, 2.0, size=rng.integers(5, 12))
    edges = np.round(np.cumsum(widths) / widths.sum() * pixels).astype(int)
    col_stripe = np.searchsorted(edges, np.arange(pixels), side="right")
    t = rng.random(len(edges) + 1)
    colors = _mix(pal, t) + rng.uniform(-0.1, 0.1, size=(len(t), 3))
    img = np.broadcast_to(colors[col_stripe][None, :, :], (pixels, pixels, 3)).copy()
    return img + 0.12 * (periodic_noise(pixels, rng) - 0.5)[..., None]


def _bricks(pixels: int, rng: np.random.Generator, pal: NDArray[np.float64]) -> NDArray:
    rows, cols = 8, 4
    bh, bw = pixels / rows, pixels / cols
    y = np.arange(pixels)[:, None] + 0.5
    x = np.arange(pixels)[None, :] + 0.5
    r = np.floor(y / bh).astype(int) % rows
    shift = (r % 2) * (bw / 2.0)
    c = np.floor((x + shift) / bw).astype(int) % cols
    shade = rng.uniform(-0.18, 0.18, size=(rows, cols, 3)) + rng.uniform(-0.1, 0.1, (rows, cols, 1))
    img = pal[0] + shade[r, c]
    mortar_w = max(1.0, pixels / 128.0)
    in_mortar = (np.mod(y, bh) < mortar_w) | (np.mod(x + shift, bw) < mortar_w)
    img = np.where(in_mortar[..., None], np.clip(pal[1] + 0.35, 0.0, 1.0), img)
    return img + 0.18 * (periodic_noise(pixels, rng, slope=1.2) - 0.5)[..., None]


def _mottle(pixels: int, rng: np.random.Generator, pal: NDArray[np.float64]) -> NDArray:
    coarse = periodic_noise(pixels, rng, slope=1.4)
    fine = periodic_noise(pixels, rng, slope=0.6, min_wavelength=3.0)
    return _mix(pal, 0.75 * coarse + 0.25 * fine)


_GENERATORS = {"noise": _noise, "checker": _checker, "stripes": _stripes, "bricks": _bricks,
               "mottle": _mottle}  # fmt: skip


def procedural_texture(
    kind: str, seed: int, *, pixels: int = 256, colors: Sequence[Color] | None = None
) -> NDArray[np.uint8]:
    """A seamless RGB texture tile.

    Args:
        kind: one of :data:`KINDS`.
        seed: seed of the pattern and, without ``colors``, of its palette.
        pixels: side of the square tile [px], 16 to :data:`MAX_PIXELS`.
        colors: one or two RGB colours in [0, 1] to use instead of a random palette.

    Returns:
        (pixels, pixels, 3) uint8 RGB.

    Raises:
        InputError (a ValueError): unknown kind, a tile side outside [16, 4096] px or a seed
            that is not an integer >= 0 (the world-file parser checks these first and reports
            them as WorldSpecError).
    """
    if kind not in _GENERATORS:
        raise InputError(f"expected a texture kind in {KINDS}, got {kind!r}")
    check_value("texture pixels", pixels, PIXELS)
    check_value("texture seed", seed, COUNT)
    rng = np.random.default_rng(seed)
    pal = _palette(rng, colors)
    img = _GENERATORS[kind](pixels, rng, pal)
    return np.round(np.clip(img, 0.0, 1.0) * 255.0).astype(np.uint8)
