"""Issue 13: the pieces under the identification, each checked a second way.

* identify/model.py's coupled ODE at theta = 1 against the testbed's own ``sim_ode``
  (model/cylinder.py), and its two decoupled halves against the coupled one;
* ``simulate --open-loop`` with the piston blocked: the position stays at the clamp, and the
  logged pressures follow eq. (3) with dV/dt = 0 (checked by finite differences here);
* identifiability (item 6): one blocked position and no motion log leave the conductance, the
  dead volumes and the whole motion group undetermined, kept at the config's values, named;
* the NEW.toml writer keeps every other line and adds a key the text lacks.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from pneucascade.config import load_config
from pneucascade.cosim.openloop import open_loop_run, read_plan
from pneucascade.cosim.trace import read_trace, write_trace
from pneucascade.identify.experiments import plan_text
from pneucascade.identify.model import N_PARAMS, build_ode, mechanical_ode, pneumatic_ode
from pneucascade.model.cylinder import build_sim_ode, nominal_sim_parameters

from conftest import CONFIGS


@pytest.mark.parametrize("config", ["paper_rodless", "paper_double_acting"])
def test_identification_model_is_the_testbeds(config):
    cfg = load_config(CONFIGS / f"{config}.toml")
    f, g = build_ode(cfg), build_sim_ode(cfg)
    pn, me = pneumatic_ode(cfg), mechanical_ode(cfg)
    rng = np.random.default_rng(3)
    th = np.ones(N_PARAMS)
    for _ in range(20):
        x = np.array([rng.uniform(-0.14, 0.14), rng.uniform(-0.3, 0.3), rng.uniform(1.2e5, 6.8e5),
                      rng.uniform(1.2e5, 6.8e5), rng.uniform(-4, 4), rng.uniform(-200, 200), 0.0])
        u = rng.uniform(-4, 4)
        ref = np.asarray(g(x, u, nominal_sim_parameters(cfg))).ravel()[:6]     # model/cylinder.py
        got = np.asarray(f(x[:6], u, th)).ravel()
        assert np.allclose(got, ref, rtol=1e-12, atol=1e-9)
        n_sp = got.size - 4
        assert np.allclose(np.asarray(pn(x[2:4 + n_sp], [u, x[0], x[1]], th)).ravel(), ref[2:4 + n_sp],
                           rtol=1e-12, atol=1e-9)
        assert np.allclose(np.asarray(me(x[:2], x[2:4], th)).ravel(), ref[:2], rtol=1e-12, atol=1e-9)


def test_blocked_open_loop_run_follows_eq3(tmp_path):
    cfg = load_config(CONFIGS / "paper_rodless.toml", ["plant.blocked_position_m=-0.105",
                                                        "sensors.pressure_noise_std_Pa=0"])
    (tmp_path / "v.csv").write_text(plan_text(cfg, "valve"))
    plan = read_plan(tmp_path / "v.csv", cfg)
    run = open_loop_run(cfg, plan, "v.csv")
    tr = read_trace(write_trace(run, tmp_path / "log.csv", 1.0, "rad"))
    c = tr.columns
    assert tr.meta["controller"] == "open-loop" and "blocked at -0.105 m" in tr.meta["scenario"]
    assert np.ptp(c["true_position"]) == 0.0 and c["true_position"][0] == pytest.approx(-0.105 / 0.2)
    assert np.array_equal(c["valve_V"], plan.voltage_at(c["t_s"]))
    # eq. (3), dV/dt = 0: dp1/dt V1 / (gamma r T) is the chamber's mass flow, which the valve's
    # static ISO 6358 flow at the spool gives; compare where the valve has been still for 50 ms
    a = cfg.air
    grt = a.polytropic_index * a.gas_constant_J_per_kg_K * a.temperature_K
    v1 = cfg.cylinder.dead_volume_1_m3 + cfg.cylinder.area_1_m2 * (0.15 - 0.105)
    dp = np.gradient(c["true_p1_Pa"], 1e-3)
    u, p = ca.SX.sym("u"), ca.SX.sym("p")
    from pneucascade.model import valve
    q = ca.Function("q", [u, p], [valve.chamber_mass_flows(cfg, u, p, c["true_p2_Pa"][0])[0]])
    still = [k for k in range(60, c["t_s"].size - 1) if np.ptp(c["valve_V"][k - 50:k + 1]) == 0
             and abs(c["valve_V"][k] - 5.0) >= 0.6 and abs(dp[k]) > 1e5]
    assert len(still) > 100
    for k in still[::25]:
        flow = float(q(c["valve_V"][k] - 5.0, c["true_p1_Pa"][k]))
        assert dp[k] * v1 / grt == pytest.approx(flow, rel=0.02)


def test_one_blocked_position_and_no_motion_is_reported_not_hidden(tmp_path):
    from pneucascade.identify.estimate import identify
    from pneucascade.identify.logs import read_log

    path = CONFIGS / "paper_rodless.toml"
    cfg = load_config(path)
    # the rig's spool is slower than the config says (60 Hz, told 90 Hz): its lag shows at one position
    # (with the flow right: at one position the conductance stays the config's, and a flow error there,
    # x0.85, pulls the bandwidth to 43 Hz; docs/identification.md)
    c = load_config(path, ["plant.blocked_position_m=0.105", "valve.spool_bandwidth_Hz=60"])
    (tmp_path / "v.csv").write_text(plan_text(cfg, "valve"))
    log = write_trace(open_loop_run(c, read_plan(tmp_path / "v.csv", c), "v.csv"), tmp_path / "log.csv", 1.0, "rad")
    ident = identify(cfg, [read_log(log, cfg)])
    est = {e.key: e for e in ident.estimates}
    kept = {"valve.sonic_conductance_m3_per_s_Pa": cfg.valve.sonic_conductance_m3_per_s_Pa,
            "cylinder.dead_volume_1_m3": cfg.cylinder.dead_volume_1_m3,
            "cylinder.dead_volume_2_m3": cfg.cylinder.dead_volume_2_m3}
    for key, value in kept.items():
        assert not est[key].determined and "second position" in est[key].note
        assert est[key].value == pytest.approx(value)                   # the config's value kept
    for key in ("equivalent_mass_kg", "friction.coulomb_N", "friction.stribeck_velocity_m_per_s"):
        assert not est[key].determined and "--kind motion" in est[key].note
    assert est["valve.critical_pressure_ratio"].determined    # the shape of the flow map still shows
    assert est["valve.spool_bandwidth_Hz"].value == pytest.approx(60.0, rel=0.05)     # and the spool's lag
    assert est["valve.spool_bandwidth_Hz"].determined
    from pneucascade.identify.writer import new_config_text, replacements
    text = path.read_text()
    new = new_config_text(text, replacements(cfg, ident))
    changed = [n for o, n in zip(text.splitlines(), new.splitlines()) if o != n]
    assert [n.split("=")[0].strip() for n in changed] == ["critical_pressure_ratio", "spool_bandwidth_Hz"]


def test_writer_keeps_comments_and_adds_missing_keys():
    from pneucascade.identify.writer import new_config_text

    text = "# head\n[a]\nx = 1.0   # old comment\ny = 2\n\n[b]\n# only a comment\nz = 3\n"
    out = new_config_text(text, {"a.x": (1.5, "identified from l.csv: std 0.1"), "b.w": (4.0, "new"),
                                 "c.v": (5.0, "table")})
    assert out.splitlines() == ["# head", "[a]", "x = 1.5  # identified from l.csv: std 0.1", "y = 2", "", "[b]",
                                "# only a comment", "z = 3", "w = 4.0  # new", "", "[c]", "v = 5.0  # table"]


def test_closed_loop_plan_holds_the_arm_and_its_log_identifies_the_load(tmp_path):
    """Item 1's closed-loop kind, end to end on the deviated testbed (friction x1.4, 1.2 kg at the
    tip): ``simulate --open-loop`` runs the plan's P term, so the logged voltage is the plan's minus
    ``gain * position``, clipped (recomputed here from the plan and the logged position); the P term
    keeps the arm closer to mid-stroke than the same plan open loop; and the identifier takes the
    closed-loop log as a motion log: mass, Coulomb and viscous friction within issue 13's 5 % and
    10 % of the truth (the config's values times the deviations), the held-out free run <= 0.5 deg."""
    import math

    from pneucascade.cosim.openloop import closed_loop_gain
    from pneucascade.identify.estimate import identify
    from pneucascade.identify.logs import read_log

    path = CONFIGS / "paper_double_acting.toml"
    cfg = load_config(path)
    true = load_config(path, ["plant.friction_scale=1.4", "plant.added_tip_mass_kg=1.2"])
    (tmp_path / "cl.csv").write_text(plan_text(cfg, "closed-loop", 4.0))
    (tmp_path / "ol.csv").write_text(plan_text(cfg, "motion", 4.0))
    plan = read_plan(tmp_path / "cl.csv", true)
    gain = closed_loop_gain(plan)
    assert gain > 0
    log = read_log(write_trace(open_loop_run(true, plan, "cl.csv"), tmp_path / "cl_log.csv", 1.0, "rad"), cfg)
    assert log.kind == "motion" and log.delay_samples == 0
    want = np.clip(plan.voltage_at(log.t_s) - gain * log.position, cfg.valve.min_voltage_V, cfg.valve.max_voltage_V)
    assert np.max(np.abs(log.valve_V - want)) <= 1e-9
    ol = read_log(write_trace(open_loop_run(true, read_plan(tmp_path / "ol.csv", true), "ol.csv"),
                              tmp_path / "ol_log.csv", 1.0, "rad"), cfg)
    assert np.ptp(log.position) < np.ptp(ol.position)
    ident = identify(cfg, [log])
    est = {e.key: e for e in ident.estimates}
    f, a = cfg.friction, cfg.arm
    tip = cfg.load.tip_mass_kg + 1.2
    mass = cfg.cylinder.moving_mass_kg + (a.inertia_kg_m2 + tip * a.tip_distance_m**2) / a.pulley_radius_m**2
    for key, truth, rel in (("equivalent_mass_kg", mass, 0.05), ("friction.coulomb_N", 1.4 * f.coulomb_N, 0.10),
                            ("friction.viscous_N_s_per_m", 1.4 * f.viscous_N_s_per_m, 0.10)):
        assert est[key].determined and est[key].value == pytest.approx(truth, rel=rel), key
    assert not est["valve.sonic_conductance_m3_per_s_Pa"].determined        # no blocked log: kept, named
    assert math.degrees(ident.validation["rms_position"]) <= 0.5


def test_fit_windows_never_leave_the_load_fit_without_data():
    """identify.estimate._fit_windows: a long piece is cut into FIT_WINDOW_SAMPLES windows within the
    FIT_BUDGET_SAMPLES budget; pieces that are all shorter than a window (several short motion logs
    over the budget together) are kept whole, not dropped (the fit then had no segment: IndexError)."""
    from pneucascade.identify.estimate import FIT_BUDGET_SAMPLES, FIT_WINDOW_SAMPLES, _fit_windows

    short = FIT_WINDOW_SAMPLES - 100
    pieces = [(name, slice(0, short)) for name in "abcde"]
    assert 5 * short > FIT_BUDGET_SAMPLES                     # premise: over the budget together
    assert _fit_windows(pieces) == pieces
    long = [("a", slice(100, 100 + 3 * FIT_BUDGET_SAMPLES))]
    got = _fit_windows(long)
    assert len(got) == FIT_BUDGET_SAMPLES // FIT_WINDOW_SAMPLES
    assert all(r.stop - r.start == FIT_WINDOW_SAMPLES and 100 <= r.start and r.stop <= long[0][1].stop for _, r in got)
    assert _fit_windows(pieces[:2]) == pieces[:2]               # within the budget: as they are
