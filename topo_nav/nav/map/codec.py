"""How a keyframe is stored: feature arrays as little-endian BLOBs, thumbnails as PNG, descriptors.

Nothing is pickled. A node's feature arrays are BLOBs of raw little-endian numbers whose numpy
dtype string is written next to them (the node's ``dtypes`` column), so any tool reads them
(``numpy.frombuffer(blob, dtype)``): descriptors ``<u1``, the float arrays ``<f4`` when every
value survives a float32 round trip (SIFT measures in float32), else ``<f8``. The global
appearance descriptor is ``<f4``; the thumbnail is a grey PNG. ``docs/map-format.md`` has the
layout and the measured bytes per node.

Size: a keyframe keeps at most ``MapParams.max_features`` features, the strongest by SIFT
response (:func:`keep_strongest`).
"""

from __future__ import annotations

import json
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from topo_nav.errors import InputError, MapFileError
from topo_nav.homing.features import Features
from topo_nav.nav.map.schema import ARRAYS

__all__ = [
    "decode_descriptor",
    "decode_features",
    "decode_keyframe",
    "decode_png",
    "encode_descriptor",
    "encode_features",
    "encode_keyframe",
    "keep_strongest",
    "make_thumbnail",
    "thumbnail_png",
]

_PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
_DESCRIPTOR_DTYPE = np.dtype("<f4")


def keep_strongest(features: Features, n: int) -> Features:
    """The ``n`` strongest features by response, in their original order (all if N <= n or n == 0).

    Args:
        features: any features.
        n: how many to keep; 0 keeps all.

    Returns:
        The selected features.
    """
    if n < 0:
        raise InputError(f"expected n >= 0 features to keep, got {n}")
    if n == 0 or len(features) <= n:
        return features
    idx = np.sort(np.argsort(-features.responses, kind="stable")[:n])
    return features.subset(idx)


# --------------------------------------------------------------------------- feature arrays


def _narrowest_float(arr: NDArray[np.floating]) -> np.dtype:
    """``<f4`` if every value survives a float32 round trip (SIFT measures in float32), else f8."""
    if arr.dtype == np.float32:
        return np.dtype("<f4")
    with np.errstate(over="ignore"):
        f32 = arr.astype(np.float32)
    same = (f32.astype(arr.dtype) == arr) | (np.isnan(arr) & np.isnan(f32))
    return np.dtype("<f4") if bool(np.all(same)) else np.dtype("<f8")


def _encode(arr: NDArray[Any], dtype: np.dtype) -> bytes:
    return np.ascontiguousarray(arr, dtype=dtype).tobytes()


def _decode(blob: bytes, dtype: str, count: int, what: str) -> NDArray[Any]:
    dt = np.dtype(dtype)
    if len(blob) != dt.itemsize * count:
        raise MapFileError(
            f"{what}: expected {count} x {dt.itemsize} bytes of {dtype}, got {len(blob)} bytes"
        )
    return np.frombuffer(blob, dtype=dt, count=count)


def encode_features(features: Features) -> tuple[dict[str, str], list[bytes]]:
    """The BLOBs of a keyframe's feature arrays.

    Args:
        features: the features to store.

    Returns:
        ``(dtypes, blobs)``: ``{array name: numpy dtype string}`` and one BLOB per array, in
        the order of :data:`~topo_nav.nav.map.schema.ARRAYS`.
    """
    dtypes: dict[str, str] = {}
    blobs: list[bytes] = []
    for name in ARRAYS:
        arr = getattr(features, name)
        dt = np.dtype("<u1") if name == "descriptors" else _narrowest_float(arr)
        dtypes[name] = dt.str
        blobs.append(_encode(arr, dt))
    return dtypes, blobs


def decode_features(
    blobs: tuple[bytes, ...],
    dtypes: dict[str, str],
    n_features: int,
    descriptor_size: int,
    width: int,
    height: int,
    what: str,
) -> Features:
    """Features from their stored BLOBs (the inverse of :func:`encode_features`).

    Args:
        blobs: one BLOB per array, in the order of :data:`~topo_nav.nav.map.schema.ARRAYS`.
        dtypes: ``{array name: numpy dtype string}``.
        n_features: N, the feature count.
        descriptor_size: D, bytes per SIFT descriptor.
        width: panorama width W [px].
        height: panorama height H [px].
        what: the node, for error messages (``'<map>: node 3'``).

    Raises:
        MapFileError: a BLOB whose length does not match N (and D) and its dtype.
    """
    arrays = {}
    for name, blob in zip(ARRAYS, blobs, strict=True):
        count = n_features * descriptor_size if name == "descriptors" else n_features
        arr = _decode(blob, dtypes[name], count, f"{what} {name}")
        arrays[name] = arr.reshape(n_features, descriptor_size) if name == "descriptors" else arr
    return Features(**arrays, width=width, height=height)


# --------------------------------------------------------------------------- global descriptor


def encode_descriptor(descriptor: NDArray[np.floating]) -> tuple[str, bytes]:
    """``(dtype string, BLOB)`` of a global appearance descriptor (checked by the caller)."""
    return _DESCRIPTOR_DTYPE.str, _encode(descriptor, _DESCRIPTOR_DTYPE)


def decode_descriptor(blob: bytes, dtype: str, what: str) -> NDArray[np.float32]:
    """A stored global descriptor as a writable (G,) array.

    Raises:
        MapFileError: a BLOB whose length is not a whole number of values.
    """
    return _decode(blob, dtype, len(blob) // 4, f"{what} descriptor").copy()


# --------------------------------------------------------------------------- thumbnails


def _check_image(image: Any, name: str) -> NDArray[np.uint8]:
    if not isinstance(image, np.ndarray):
        raise InputError(
            f"expected a {name} as a uint8 array or PNG bytes, got {type(image).__name__}"
        )
    if (
        image.dtype != np.uint8
        or image.ndim not in (2, 3)
        or (image.ndim == 3 and image.shape[2] != 3)
    ):
        raise InputError(
            f"expected a {name} uint8 of shape (H, W) or (H, W, 3), got {image.dtype} {image.shape}"
        )
    if image.size == 0:
        raise InputError(f"expected a non-empty {name}, got shape {image.shape}")
    return image


def make_thumbnail(
    panorama: NDArray[np.uint8], width: int = 254, height: int = 43
) -> NDArray[np.uint8]:
    """A grey, area-averaged thumbnail of a panorama.

    Args:
        panorama: uint8 (H, W) grey or (H, W, 3) RGB.
        width: thumbnail width [px].
        height: thumbnail height [px].

    Returns:
        (height, width) uint8.
    """
    img = _check_image(panorama, "thumbnail")
    grey = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY) if img.ndim == 3 else img
    if grey.shape == (height, width):
        return np.ascontiguousarray(grey)
    return cv2.resize(grey, (width, height), interpolation=cv2.INTER_AREA)


def thumbnail_png(thumbnail: Any, width: int, height: int) -> bytes:
    """The PNG bytes stored for a thumbnail.

    Args:
        thumbnail: PNG bytes (stored as given), or a uint8 (H, W) or (H, W, 3) image resized to
            ``(height, width)`` [px] with :func:`make_thumbnail` and encoded as grey PNG.
        width: stored thumbnail width [px].
        height: stored thumbnail height [px].

    Raises:
        InputError: bytes without the PNG signature, or not an image.
    """
    if isinstance(thumbnail, bytes | bytearray | memoryview):
        data = bytes(thumbnail)
        if not data.startswith(_PNG_MAGIC):
            raise InputError("expected thumbnail bytes in PNG format (PNG signature missing)")
        return data
    small = make_thumbnail(_check_image(thumbnail, "thumbnail"), width, height)
    ok, buf = cv2.imencode(".png", small, [cv2.IMWRITE_PNG_COMPRESSION, 9])
    if not ok:  # pragma: no cover - OpenCV always encodes uint8 grey
        raise InputError("could not encode the thumbnail as PNG")
    return buf.tobytes()


def decode_png(png: bytes, what: str) -> NDArray[np.uint8]:
    """A stored thumbnail decoded: (h, w) uint8 grey.

    Raises:
        MapFileError: the bytes are not a decodable PNG (``what`` names the node).
    """
    img = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise MapFileError(f"{what}: thumbnail is not a decodable PNG")
    return img


# --------------------------------------------------------------------------- a keyframe's columns


def encode_keyframe(
    features: Features,
    thumbnail: Any,
    descriptor: NDArray[np.floating] | None,
    *,
    max_features: int,
    thumbnail_size: tuple[int, int],
) -> dict[str, Any]:
    """The stored columns of a keyframe: its feature arrays, thumbnail and global descriptor.

    Args:
        features: the keyframe's features; the strongest ``max_features`` are kept.
        thumbnail: an image or PNG bytes (see :func:`thumbnail_png`).
        descriptor: (G,) float global appearance descriptor, or None.
        max_features: features kept (0: all).
        thumbnail_size: ``(width, height)`` [px] of a thumbnail made from an image.

    Returns:
        ``{column: value}`` for the ``nodes`` columns ``width``, ``height``, ``n_features`` and
        :data:`~topo_nav.nav.map.schema.KEYFRAME_COLS`.

    Raises:
        InputError: features that are not :class:`Features`, a bad thumbnail or descriptor.
    """
    if not isinstance(features, Features):
        raise InputError(f"expected features as Features, got {type(features).__name__}")
    f = keep_strongest(features, max_features)
    png = thumbnail_png(thumbnail, *thumbnail_size)
    dtypes, blobs = encode_features(f)
    desc_blob = None
    if descriptor is not None:
        d = np.asarray(descriptor)
        if d.ndim != 1 or d.size == 0 or not np.issubdtype(d.dtype, np.floating):
            raise InputError(f"expected a descriptor float (G,), got {d.dtype} {d.shape}")
        if not np.all(np.isfinite(d)):
            raise InputError("expected a finite descriptor, got NaN/inf")
        dtypes["descriptor"], desc_blob = encode_descriptor(d)
    return {
        "width": f.width,
        "height": f.height,
        "n_features": len(f),
        "descriptor_size": int(f.descriptors.shape[1]),
        "dtypes": json.dumps(dtypes),
        **dict(zip(ARRAYS, blobs, strict=True)),
        "thumbnail": png,
        "descriptor": desc_blob,
    }


def decode_keyframe(
    row: tuple[Any, ...], n_features: int, width: int, height: int, what: str
) -> tuple[Features, bytes, NDArray[np.float32] | None]:
    """A keyframe from its stored columns (the inverse of :func:`encode_keyframe`).

    Args:
        row: the values of :data:`~topo_nav.nav.map.schema.KEYFRAME_COLS`.
        n_features: N, from the node's row.
        width: panorama width W [px], from the node's row.
        height: panorama height H [px], from the node's row.
        what: the node, for error messages (``'<map>: node 3'``).

    Returns:
        ``(features, thumbnail PNG bytes, global descriptor or None)``.
    """
    d_size, dtypes_text, *blobs, png, desc_blob = row
    dtypes = json.loads(dtypes_text)
    feats = decode_features(tuple(blobs), dtypes, n_features, int(d_size), width, height, what)
    desc = None if desc_blob is None else decode_descriptor(desc_blob, dtypes["descriptor"], what)
    return feats, bytes(png), desc
