r"""The synthetic camera's sensor: photons to digital numbers (DN), with the usual noise sources.

For pixel ``p`` of frame ``i`` with noiseless light ``mu_ip`` [DN] (the scene's light integrated
over the exposure, in DN at unit pixel response; the background glow included), the recorded value is

.. math::

    D_{ip} = \mathrm{clip}\Big(\mathrm{round}\big(o_p + g\,N_{ip} + \epsilon_{ip}\big),\ 0,\ 2^b - 1\Big),
    \qquad N_{ip} \sim \mathrm{Poisson}\big(\mu_{ip}(1 + f_p)/g\big),
    \qquad \epsilon_{ip} \sim \mathcal{N}(0, \sigma_r^2)

with

* ``g`` the conversion gain [DN per photo-electron]: shot noise has variance ``g * mu`` [DN^2];
* ``f_p ~ N(0, prnu^2)`` the photo-response non-uniformity (fixed pattern, one draw per pixel);
* ``o_p = black + N(0, dsnu^2)`` the offset: black level plus dark-signal non-uniformity (fixed);
* ``sigma_r`` the read noise [DN rms], ``b`` the bit depth: values clip at ``2**b - 1`` (saturation);
* hot pixels: a fraction ``hot_fraction`` of pixels gets an extra constant dark level drawn
  uniformly in ``hot_level`` x full scale (the brightest saturate in every frame); dead pixels: a
  fraction ``dead_fraction`` reads ``o_p`` whatever the light.

``noiseless=True`` keeps only the black level, the rounding and the clipping (no shot, read noise,
fixed pattern, hot or dead pixels): the extraction's exactness test.

The fixed pattern (``f_p``, ``o_p``, hot and dead pixels) is drawn once from the seed; the temporal
noise (``N``, ``epsilon``) from the same generator frame by frame, so a render is reproducible.
"""
from __future__ import annotations

import dataclasses

import numpy as np

__all__ = ["Sensor", "SensorPattern"]


@dataclasses.dataclass(frozen=True)
class Sensor:
    """Camera sensor settings (the ``diffsph render`` flags of the same names)."""

    bit_depth: int = 12
    gain: float = 0.25           # DN per photo-electron (12-bit, ~16 000 e- full well)
    read_noise: float = 2.5      # DN rms
    black: float = 100.0         # DN black level (offset)
    prnu: float = 0.01           # relative rms pixel-response non-uniformity
    dsnu: float = 1.5            # DN rms offset non-uniformity
    hot_fraction: float = 1e-3   # share of hot pixels
    hot_level: tuple = (0.05, 1.2)  # hot-pixel dark level, as a fraction of full scale (uniform)
    dead_fraction: float = 2e-4  # share of dead pixels
    noiseless: bool = False

    @property
    def full_scale(self) -> float:
        return float(2 ** self.bit_depth - 1)

    @property
    def dtype(self):
        return np.uint8 if self.bit_depth <= 8 else np.uint16

    def pattern(self, shape, rng) -> "SensorPattern":
        """The fixed pattern of one sensor (drawn once per render)."""
        H, W = shape
        if self.noiseless:
            z = np.zeros(shape)
            return SensorPattern(response=np.ones(shape), offset=z + self.black, dead=np.zeros(shape, bool),
                                 hot=np.zeros(shape, bool))
        response = 1.0 + self.prnu * rng.standard_normal(shape)
        offset = self.black + self.dsnu * rng.standard_normal(shape)
        hot = rng.random(shape) < self.hot_fraction
        offset = offset + hot * rng.uniform(self.hot_level[0], self.hot_level[1], shape) * self.full_scale
        dead = (rng.random(shape) < self.dead_fraction) & ~hot
        return SensorPattern(response=np.clip(response, 0.0, None), offset=offset, dead=dead, hot=hot)

    def expose(self, mu, pattern: "SensorPattern", rng) -> np.ndarray:
        """Digitise one frame of noiseless light ``mu`` (H, W) [DN] -> integer frame (H, W)."""
        mu = np.clip(np.asarray(mu, float), 0.0, None)
        if self.noiseless:
            v = pattern.offset + mu
        else:
            electrons = rng.poisson(mu * pattern.response / self.gain)
            v = pattern.offset + self.gain * electrons * (~pattern.dead) \
                + self.read_noise * rng.standard_normal(mu.shape)
        return np.clip(np.rint(v), 0, self.full_scale).astype(self.dtype)


@dataclasses.dataclass(frozen=True)
class SensorPattern:
    response: np.ndarray  # (H, W) relative pixel response (1 + f_p)
    offset: np.ndarray    # (H, W) DN offset (black + DSNU + hot dark level)
    dead: np.ndarray      # (H, W) bool
    hot: np.ndarray       # (H, W) bool
