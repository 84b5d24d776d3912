"""Sensor and actuator models between the simulated plant and the controller.

* Encoder: the load coordinate rounded to a whole number of counts (``sensors.encoder_resolution``,
  rad per count for an arm, m for a linear axis). Rounding (not truncation) keeps the error
  within +-half a count and unbiased.
* Pressure sensors: ``p + offset + std * n`` with ``n`` standard normal from a seeded generator
  (``numpy.random.default_rng(seed)``), so every run with the same seed is identical. The noise is
  drawn for the whole run up front: the draw does not depend on the controller.
* DAC: the valve voltage [V] clipped to ``[min_voltage_V, max_voltage_V]`` and rounded to one of
  ``2**dac_bits`` levels spanning that range.
* The one-sample computation delay is in :mod:`cosim.loop`: the voltage computed from the
  samples at ``t_k`` is applied from ``t_{k+1}`` to ``t_{k+2}``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pneucascade.config import Config


@dataclass(frozen=True)
class SensorModel:
    """The numbers of the sensor and actuator models, all SI."""

    encoder_resolution: float     # rad (arm) or m (linear axis) per count
    pressure_noise_std_Pa: float  # Pa, already scaled by plant.pressure_noise_scale
    pressure_offset_Pa: float     # Pa, added to both chambers' readings
    dac_min_V: float
    dac_max_V: float
    dac_levels: int               # 2**dac_bits

    @property
    def dac_lsb_V(self) -> float:
        """One DAC step [V]."""
        return (self.dac_max_V - self.dac_min_V) / (self.dac_levels - 1)

    def encoder(self, position: float) -> float:
        """The reading [rad or m] of the encoder at ``position``."""
        q = self.encoder_resolution
        return math.floor(position / q + 0.5) * q

    def dac(self, volts: float) -> float:
        """The voltage [V] the DAC puts out for the command ``volts`` (absolute)."""
        if not math.isfinite(volts):
            volts = 0.5 * (self.dac_min_V + self.dac_max_V)
        v = min(max(volts, self.dac_min_V), self.dac_max_V)
        lsb = self.dac_lsb_V
        return self.dac_min_V + math.floor((v - self.dac_min_V) / lsb + 0.5) * lsb

    def pressure_noise(self, n_samples: int, seed: int) -> np.ndarray:
        """Noise plus offset [Pa] of both sensors for a run, shape (n_samples, 2)."""
        rng = np.random.default_rng(seed)
        return self.pressure_offset_Pa + self.pressure_noise_std_Pa * rng.standard_normal((n_samples, 2))


def sensor_model(cfg: Config) -> SensorModel:
    """The sensor and actuator models of ``cfg`` (with the ``[plant]`` noise scale applied)."""
    s, v = cfg.sensors, cfg.valve
    return SensorModel(encoder_resolution=s.encoder_resolution,
                       pressure_noise_std_Pa=s.pressure_noise_std_Pa * cfg.plant.pressure_noise_scale,
                       pressure_offset_Pa=s.pressure_offset_Pa,
                       dac_min_V=v.min_voltage_V, dac_max_V=v.max_voltage_V, dac_levels=2**s.dac_bits)
