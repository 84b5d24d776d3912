"""Testbed configuration: one TOML file describes one testbed and its controller.

Every section is a frozen dataclass below; the dataclasses are the schema. Every physical key is
in SI and names its unit in its name (``bore_m``, ``pressure_Pa``) or in its field ``spec``.
Loading rejects unknown, missing and mistyped keys and non-physical values with a
:class:`~pneucascade.errors.ConfigError` whose message is one line naming file, key and what is
allowed.

Conventions
-----------
* Pressures are absolute, in Pa.
* The cylinder position ``s`` [m] is zero at mid-stroke and positive towards chamber 2, so that
  chamber 1 grows: ``V1(s) = V1_0 + A1*s`` and ``V2(s) = V2_0 - A2*s`` with
  ``Vi_0 = dead_volume_i + Ai*stroke/2``.
* For a rotary arm the load coordinate is the arm angle ``theta = s / arm.pulley_radius_m``
  [rad]; for a linear axis it is ``s`` [m].
* Keys under ``[plant]`` change only the simulated plant, never the controller design.

Layout: the tables are split by what they describe -- :mod:`.testbed` (the hardware),
:mod:`.controller` (the design and its C), :mod:`.simulation` (co-simulation only) and
:mod:`.root` (the file's root table, :class:`Config`); :mod:`.loading` reads, overrides and
hashes. Every public name is re-exported here: import from ``pneucascade.config``.
"""

from .controller import MAX_SAMPLE_TIME_S, Codegen, Controller, Gpc, Hinf, Region
from .loading import (SHIPPED_CONFIGS, apply_overrides, config_hash, config_to_dict, configs_dir,
                      design_config, load_config, repo_root)
from .root import Config
from .simulation import Pid, Plant, Simulation, SlidingMode
from .testbed import (ATMOSPHERIC_RANGE_PA, BORE_RANGE_M, DEAD_VOLUME_RATIO, G_ACCEL, SONIC_CONDUCTANCE_RANGE,
                      STROKE_RANGE_M, SUPPLY_MAX_PA, TEMPERATURE_RANGE_K, Air, Arm, Cylinder, Friction, Load,
                      Sensors, Supply, Valve)

__all__ = [
    "ATMOSPHERIC_RANGE_PA", "BORE_RANGE_M", "DEAD_VOLUME_RATIO", "G_ACCEL", "MAX_SAMPLE_TIME_S",
    "SHIPPED_CONFIGS", "SONIC_CONDUCTANCE_RANGE", "STROKE_RANGE_M", "SUPPLY_MAX_PA", "TEMPERATURE_RANGE_K",
    "Air", "Arm", "Codegen", "Config", "Controller", "Cylinder", "Friction", "Gpc", "Hinf", "Load", "Pid",
    "Plant", "Region", "Sensors", "Simulation", "SlidingMode", "Supply", "Valve",
    "apply_overrides", "config_hash", "config_to_dict", "configs_dir", "design_config", "load_config",
    "repo_root",
]
