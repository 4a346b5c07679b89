"""Camera effects on the simulated panorama: gain, sensor noise, motion blur, dropped and frozen
frames (``goto --camera``, the sweep's ``camera`` condition).

:class:`CameraEffects` holds the figures (checked, with units); :class:`EffectsFilter` applies
them to each frame :class:`sim.robot.SimRobot` delivers, deterministically from a seed: the same
seed and the same frames give the same bytes. A frame is identified by the robot time it was
taken at, so asking for the same frame twice gives it twice, unchanged, and draws nothing.

Motion blur is a horizontal box blur whose length is the panorama's apparent motion during the
exposure: ``(|omega| + |v| / BLUR_DEPTH) * blur * W / (2 pi)`` pixels, with ``omega`` and ``v``
the robot's true turn rate and speed when the frame was taken (a rotation moves every column by
the same angle; a translation moves a point ``BLUR_DEPTH`` away by at most ``v / depth``
radians per second, taken for all columns: a simplification that blurs the front and back as
much as the sides).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated

import numpy as np
from numpy.typing import NDArray

from topo_nav.checks import FRACTION, Range, checked

#: Depth [m] at which a translation's blur is taken (a room's walls).
BLUR_DEPTH = 2.0

GAIN = Range(0.1, 10.0)
NOISE = Range(0.0, 64.0)
BLUR = Range(0.0, 0.5)
FREEZE_TIME = Range(0.0, 5.0)


@dataclass(frozen=True)
@checked
class CameraEffects:
    """What the camera does to a frame (defaults: nothing).

    Attributes:
        gain: exposure x gain factor the pixel values are multiplied by (then clipped to
            [0, 255]) [x], in [0.1, 10].
        noise: standard deviation of the Gaussian sensor noise added to each pixel and channel
            [grey levels of 255], in [0, 64].
        blur: exposure time of the motion blur [s], in [0, 0.5] (0: none).
        drop: probability that a frame is dropped (the previous frame is delivered again, once)
            [per frame], in [0, 1].
        freeze: probability that the camera freezes at a frame (it delivers that frame again
            for ``freeze_time``) [per frame], in [0, 1].
        freeze_time: how long a freeze lasts [s], in [0, 5].
    """

    gain: Annotated[float, GAIN, "x"] = 1.0
    noise: Annotated[float, NOISE, "grey levels"] = 0.0
    blur: Annotated[float, BLUR, "s"] = 0.0
    drop: Annotated[float, FRACTION, "per frame"] = 0.0
    freeze: Annotated[float, FRACTION, "per frame"] = 0.0
    freeze_time: Annotated[float, FREEZE_TIME, "s"] = 0.6

    @property
    def active(self) -> bool:
        """Whether any effect changes a frame."""
        return (self.gain != 1.0 or self.noise > 0 or self.blur > 0 or self.drop > 0
                or self.freeze > 0)  # fmt: skip



def motion_blur(image: NDArray[np.uint8], length: float) -> NDArray[np.uint8]:
    """A horizontal box blur ``length`` [px] long, centred, wrapping round the panorama's seam.

    Column k of the box [0, length] gets the weight of its overlap with pixel k; below one
    pixel (a still robot: 0) the image comes back unchanged.
    """
    if length <= 1.0:
        return image
    length = min(float(length), float(image.shape[1]))
    taps = math.ceil(length)
    src = image.astype(np.float32)
    acc = np.zeros(image.shape, dtype=np.float32)
    for k in range(taps):
        acc += min(1.0, length - k) * np.roll(src, k - taps // 2, axis=1)
    return np.clip(acc / length + 0.5, 0, 255).astype(np.uint8)


class EffectsFilter:
    """Applies :class:`CameraEffects` to a stream of frames.

    Args:
        effects: the figures.
        seed: seed of the noise, the drops and the freezes.
    """

    def __init__(self, effects: CameraEffects, seed: int = 0) -> None:
        self.effects = effects
        self._rng = np.random.default_rng([int(seed), 0xCA3E])
        self._last_time: float | None = None
        self._last_out: NDArray[np.uint8] | None = None
        self._frozen_until = -math.inf
        self.dropped = 0
        self.frozen = 0

    def apply(self, frame: NDArray[np.uint8], t: float, v: float = 0.0,
              omega: float = 0.0) -> NDArray[np.uint8]:  # fmt: skip
        """The frame the camera delivers for ``frame``, rendered at robot time ``t`` [s] while
        the robot moved at ``v`` [m/s] and turned at ``omega`` [rad/s]."""
        if self._last_time is not None and t == self._last_time:
            return self._last_out  # type: ignore[return-value]
        e = self.effects
        prev = self._last_out
        self._last_time = t
        # one draw each per frame, whatever happens, so the stream stays aligned
        u_drop, u_freeze = self._rng.random(2)
        if prev is not None and t < self._frozen_until:
            self.frozen += 1
            return prev
        if prev is not None and u_freeze < e.freeze:
            self._frozen_until = t + e.freeze_time
            self.frozen += 1
            return prev
        if prev is not None and u_drop < e.drop:
            self.dropped += 1
            # delivered once: the next frame is fresh (prev stays the last one delivered)
            self._last_time = t
            return prev
        out = self._process(frame, v, omega)
        self._last_out = out
        return out

    def _process(self, frame: NDArray[np.uint8], v: float, omega: float) -> NDArray[np.uint8]:
        e = self.effects
        img = frame
        if e.blur > 0:
            length = (abs(omega) + abs(v) / BLUR_DEPTH) * e.blur * frame.shape[1] / (2 * math.pi)
            img = motion_blur(img, length)
        if e.gain == 1.0 and e.noise == 0.0:
            return img if img is not frame else frame.copy()
        x = img.astype(np.float32) * np.float32(e.gain)
        if e.noise > 0:
            x += self._rng.normal(0.0, e.noise, size=x.shape).astype(np.float32)
        return np.clip(x + 0.5, 0, 255).astype(np.uint8)
