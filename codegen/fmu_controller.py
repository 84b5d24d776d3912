"""The controller FMU: the generated C of one config, unchanged, behind the FMI 2.0 glue.

Inputs ``position`` [load unit], ``p1``, ``p2`` [Pa abs], the preview ``ref[1]`` ... ``ref[N]``
(``ref[i]`` is the C ``in.ref[i-1]``: the position reference at ``t + i * OUTER_TS``) and
``payload_kg``; outputs ``valve_voltage`` [V abs], ``dp_ref`` (the inner reference, Pa or N),
``u_aux`` (Pa/s or N/s) and ``status`` (the NAME_STATUS_* bits). The communication step is the
controller period (``NAME_TS``); see ``templates/fmu_controller.c.j2`` for the timing.
"""

from __future__ import annotations

from pathlib import Path

from .build import controller_name
from .fmu_package import FmuModel, Variable, c_macro
from .render import Precision, render
from .spec import ControllerSpec


def controller_variables(spec: ControllerSpec) -> tuple[Variable, ...]:
    """The variable table of the controller FMU (value references follow this order per type)."""
    lu = spec.load_unit
    y_unit, rate_unit = ("Pa", "Pa/s") if spec.linearized_output == "pressure_difference" else ("N", "N/s")
    rows = [Variable("position", "Real", "input", "continuous",
                     f"measured load position, zero at mid-stroke (encoder reading) [{lu}]", 0.0, lu),
            Variable("p1", "Real", "input", "continuous", "measured absolute pressure of chamber 1",
                     spec.pressure_min_Pa + 0.5 * (spec.pressure_max_Pa - spec.pressure_min_Pa), "Pa"),
            Variable("p2", "Real", "input", "continuous", "measured absolute pressure of chamber 2",
                     spec.pressure_min_Pa + 0.5 * (spec.pressure_max_Pa - spec.pressure_min_Pa), "Pa")]
    rows += [Variable(f"ref[{i}]", "Real", "input", "continuous",
                      f"position reference at t + {i} outer periods ({i} x {spec.outer_period_s:g} s)", 0.0, lu)
             for i in range(1, spec.horizon + 1)]
    rows += [Variable("payload_kg", "Real", "input", "continuous",
                      f"payload at the tip told to the controller, 0 .. {spec.max_payload_kg:g} kg", 0.0, "kg"),
             Variable("valve_voltage", "Real", "output", "discrete",
                      f"valve command, absolute, within [{spec.neutral_V + spec.u_min_V:g}, "
                      f"{spec.neutral_V + spec.u_max_V:g}] V", spec.neutral_V, "V"),
             Variable("dp_ref", "Real", "output", "discrete", "inner-loop reference (linearized output)", 0.0, y_unit),
             Variable("u_aux", "Real", "output", "discrete", "H-infinity output, demanded rate of the linearized output",
                      0.0, rate_unit),
             Variable("status", "Integer", "output", "discrete",
                      "status bits: 1 saturated, 2 bad input, 4 singular gain, 8 reference limited", 0)]
    return tuple(rows)


def controller_model(spec: ControllerSpec, gen_dir: Path, precision: Precision) -> FmuModel:
    """The controller FMU of ``spec`` built from the generated sources in ``gen_dir``."""
    name = controller_name(gen_dir)
    variables = controller_variables(spec)
    ident = f"{name}_controller"
    reals = [(i, v) for i, v in enumerate(x for x in variables if x.type == "Real")]
    src = {p.name: p.read_text() for p in sorted(Path(gen_dir).iterdir()) if p.suffix in (".c", ".h")}
    src["model.c"] = render("fmu_controller.c.j2", "double", identifier=ident, name=name, version=spec.tool_version,
                            ts=repr(spec.step_period_s), reals=reals, macro=c_macro)
    # the precision travels in the sources: each unit sets NAME_USE_DOUBLE, then includes a file unchanged
    define = f"#define {name.upper()}_USE_DOUBLE {1 if precision == 'double' else 0}\n"
    for unit, inc in ((f"{name}_unit.c", f"{name}.c"), (f"{name}_fl_unit.c", f"{name}_fl.c")):
        src[unit] = f"/* {precision} build of the unchanged {inc} */\n{define}#include \"{inc}\"\n"
    src["model.c"] = define + src["model.c"]
    return FmuModel(identifier=ident, variables=variables, sources=src, step_size_s=spec.step_period_s,
                    stop_time_s=1.0, units=("model.c", f"{name}_unit.c", f"{name}_fl_unit.c"),
                    description=f"pneucascade cascade controller of config {spec.name} ({precision} build): "
                                f"GPC outer loop, H-infinity inner loop, feedback linearization")
