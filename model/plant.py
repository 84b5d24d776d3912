"""``build_plant(cfg) -> PlantModel``: the model stage's single product (docs/architecture.md).

The PlantModel carries the numbers every later stage needs and four CasADi SX functions:
the design ODE (fitted valve, eq. 5 mechanics), the feedback-linearization law (10) with its
gain f2 and drift f1, and the nonlinear testbed ODE. State and parameter orders of the testbed
are in :mod:`pneucascade.model.cylinder` (``sim_state_names``, ``SIM_PARAMETERS``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import casadi as ca
import numpy as np

from pneucascade.config import Config
from . import chamber, cylinder, linearization, mechanics, valve


@dataclass(frozen=True)
class PlantModel:
    """The plant, SI units, pressures absolute.

    ``law(s, sdot, p1, p2, u_aux) -> u`` [V rel. neutral], unsaturated, from the eq. (4) fit or
    the piecewise physics inversion (``controller.linearization``); ``law_gain(s, sdot, p1, p2,
    u_aux) -> f2``, the gain the law divides by. ``gain(s, p1, p2) -> f2`` and
    ``drift(s, sdot, p1, p2) -> f1`` of the eq. (4) fit (what the sliding-mode baseline uses),
    with ``dy/dt = f1 + f2 u`` and y in Pa
    ("pressure_difference") or N ("force"). ``f2_guard`` [y-unit/(s V)]: ``|f2|`` below this is
    singular; so is a negative f2 (the generated code then outputs the neutral voltage and flags
    UNAME_STATUS_SINGULAR). ``f2_nominal`` is f2 at mid-stroke
    with ``p1 = p2 = (p_supply + p_atm) / 2``. ``design_ode(x, u)``, x = [s, sdot, p1, p2];
    ``sim_ode(x, u, p)`` with ``sim_state_names`` and ``sim_parameter_names``;
    ``sim_nominal_parameters`` from the config's [plant] table.
    """

    name: str
    cylinder_type: Literal["rodless", "double_acting"]
    linearized_output: Literal["pressure_difference", "force"]
    polytropic_index: float
    gas_constant: float
    temperature_K: float
    A1: float
    A2: float
    V1_0: float
    V2_0: float
    stroke_m: float
    p_supply: float
    p_atm: float
    equivalent_mass_kg: float
    pulley_radius_m: float
    load_type: Literal["rotary", "linear"]
    valve_fit: valve.ValveFit
    law: ca.Function
    gain: ca.Function
    drift: ca.Function
    law_gain: ca.Function
    f2_nominal: float
    f2_guard: float
    design_ode: ca.Function
    sim_ode: ca.Function
    sim_state_names: tuple[str, ...]
    sim_parameter_names: tuple[str, ...]
    sim_nominal_parameters: np.ndarray

    @property
    def output_unit(self) -> str:
        """Unit of the linearized output y."""
        return "Pa" if self.linearized_output == "pressure_difference" else "N"

    def sim_rest_state(self, cfg: Config, s: float = 0.0, p_vector: np.ndarray | None = None) -> np.ndarray:
        """A testbed state at rest at ``s`` [m] (see :func:`cylinder.sim_rest_state`)."""
        return cylinder.sim_rest_state(cfg, s, p_vector)


def build_plant(cfg: Config) -> PlantModel:
    """Build the plant model for ``cfg``: fit the valve, assemble the ODEs, derive the law."""
    fit = valve.fit_valve(cfg)
    design_ode = cylinder.build_design_ode(cfg, fit)
    a1, a2 = chamber.piston_areas(cfg)
    v10, v20 = chamber.mid_stroke_volumes(cfg)
    output = "pressure_difference" if cfg.cylinder.type == "rodless" else "force"
    lin = linearization.derive(design_ode, output, a1, a2)
    law, law_gain = lin.law, ca.Function("law_gain", lin.law.sx_in(),
                                         [lin.gain(lin.law.sx_in()[0], lin.law.sx_in()[2], lin.law.sx_in()[3])],
                                         lin.law.name_in(), ["f2"])
    if cfg.controller.linearization == "piecewise":
        pw = linearization.derive_piecewise(*cylinder.build_branch_design_odes(cfg), output, a1, a2)
        law, law_gain = pw.law, pw.law_gain
    p_mid = 0.5 * (cfg.supply.pressure_Pa + cfg.supply.atmospheric_Pa)
    f2_nom = float(lin.gain(0.0, p_mid, p_mid))
    return PlantModel(
        name=cfg.name, cylinder_type=cfg.cylinder.type, linearized_output=output,
        polytropic_index=cfg.air.polytropic_index, gas_constant=cfg.air.gas_constant_J_per_kg_K,
        temperature_K=cfg.air.temperature_K, A1=a1, A2=a2, V1_0=float(v10), V2_0=float(v20),
        stroke_m=cfg.cylinder.stroke_m, p_supply=cfg.supply.pressure_Pa, p_atm=cfg.supply.atmospheric_Pa,
        equivalent_mass_kg=mechanics.design_equivalent_mass_kg(cfg), pulley_radius_m=cfg.arm.pulley_radius_m,
        load_type=cfg.arm.type, valve_fit=fit, law=law, gain=lin.gain, drift=lin.drift, law_gain=law_gain,
        f2_nominal=f2_nom, f2_guard=cfg.controller.min_linearizing_gain * abs(f2_nom),
        design_ode=design_ode, sim_ode=cylinder.build_sim_ode(cfg),
        sim_state_names=cylinder.sim_state_names(cfg), sim_parameter_names=cylinder.SIM_PARAMETERS,
        sim_nominal_parameters=cylinder.nominal_sim_parameters(cfg))
