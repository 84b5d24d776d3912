"""``pneucascade model CONFIG [--set k=v] [--json]``: validate a config, summarise the plant."""

from __future__ import annotations

from typing import Any

from .common import config_from_args, print_json


def summary_data(cfg: Any, plant: Any) -> dict:
    """The numbers the command prints, SI units, pressures absolute."""
    fit = plant.valve_fit
    return {
        "name": plant.name, "cylinder_type": plant.cylinder_type, "linearized_output": plant.linearized_output,
        "output_unit": plant.output_unit,
        "A1_m2": plant.A1, "A2_m2": plant.A2, "V1_0_m3": plant.V1_0, "V2_0_m3": plant.V2_0,
        "stroke_m": plant.stroke_m, "p_supply_Pa": plant.p_supply, "p_atm_Pa": plant.p_atm,
        "equivalent_mass_kg": plant.equivalent_mass_kg, "valve_fit": fit.to_json(),
        "f2_nominal": plant.f2_nominal, "f2_guard": plant.f2_guard,
        "min_linearizing_gain": cfg.controller.min_linearizing_gain,
        "sim_states": list(plant.sim_state_names), "sim_parameters": list(plant.sim_parameter_names),
        "sim_nominal_parameters": plant.sim_nominal_parameters.tolist(),
    }


def format_summary(d: dict) -> str:
    """Human-readable form of :func:`summary_data`."""
    fit = d["valve_fit"]
    unit = d["output_unit"]
    lines = [
        f"{d['name']}: {d['cylinder_type']} cylinder, linearized output {d['linearized_output']} [{unit}]",
        f"  areas       A1 = {d['A1_m2']:.6g} m^2, A2 = {d['A2_m2']:.6g} m^2",
        f"  volumes     V1_0 = {d['V1_0_m3']:.6g} m^3, V2_0 = {d['V2_0_m3']:.6g} m^3 (mid-stroke, dead volume included)",
        f"  supply      p_s = {d['p_supply_Pa']:.6g} Pa abs, p_atm = {d['p_atm_Pa']:.6g} Pa",
        f"  mass        M = {d['equivalent_mass_kg']:.6g} kg (eq. 5, at the cylinder)",
        f"  valve fit   order {fit['order']} in p/{fit['p_scale_Pa']:.6g} Pa, |u| <= {fit['u_span_V']:g} V, "
        f"p in [{fit['p_range_Pa'][0]:.6g}, {fit['p_range_Pa'][1]:.6g}] Pa",
        "    phi [kg/s], ascending:     " + " ".join(f"{c:.6g}" for c in fit["phi_ascending_kg_per_s"]),
        "    psi [kg/(s V)], ascending: " + " ".join(f"{c:.6g}" for c in fit["psi_ascending_kg_per_s_V"]),
        f"    error rms {fit['rms_error_kg_per_s']:.3g} kg/s ({100 * fit['rms_error_rel']:.2f} % of max flow "
        f"{fit['max_flow_kg_per_s']:.4g} kg/s), max {fit['max_error_kg_per_s']:.3g} kg/s "
        f"({100 * fit['max_error_rel']:.2f} %), cond {fit['condition_number']:.3g}",
        f"  f2 nominal  {d['f2_nominal']:.6g} {unit}/(s V) at s = 0, p1 = p2 = (p_s + p_atm)/2",
        f"  f2 guard    {d['f2_guard']:.6g} {unit}/(s V) ({d['min_linearizing_gain']:g} x nominal)",
    ]
    return "\n".join(lines)


def run(args: Any) -> int:
    cfg = config_from_args(args)
    from pneucascade.model import build_plant

    data = summary_data(cfg, build_plant(cfg))
    if args.json:
        print_json(data)
    else:
        print(format_summary(data))
    return 0
