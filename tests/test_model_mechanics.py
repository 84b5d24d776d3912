"""Mechanics: the eq. (5) equivalent mass and the testbed load terms."""

from __future__ import annotations

import math

import pytest

from pneucascade.config import G_ACCEL, load_config
from pneucascade.model import design_equivalent_mass_kg, mechanics

from conftest import CONFIGS

RODLESS = CONFIGS / "paper_rodless.toml"


def test_equivalent_mass_rotary_arm():
    # by hand from configs/paper_rodless.toml: 0.85 kg + 0.32 kg m^2 / (0.2 m)^2 = 8.85 kg
    assert design_equivalent_mass_kg(load_config(RODLESS)) == pytest.approx(8.85, rel=1e-12)
    # 1 kg at the 0.3 m tip adds 1 * 0.3^2 / 0.2^2 = 2.25 kg
    heavy = load_config(RODLESS, ["load.tip_mass_kg=1.0"])
    assert design_equivalent_mass_kg(heavy) == pytest.approx(11.10, rel=1e-12)


def test_equivalent_mass_linear_axis():
    cfg = load_config(RODLESS, ["arm.type=linear", "load.tip_mass_kg=0.5"])
    assert design_equivalent_mass_kg(cfg) == pytest.approx(0.85 + 3.0 + 0.5, rel=1e-12)


def test_gravity_is_minus_the_gradient_of_the_potential_energy():
    # independent: U(theta) = -(m_arm l_com + m_tip L) g sin(incl) cos(phi0 + theta), theta = s / r;
    # F = -dU/ds by central difference
    cfg = load_config(RODLESS, ["load.tip_mass_kg=0.7", "arm.plane_inclination_rad=1.0"])
    a = cfg.arm
    moment = a.mass_kg * a.com_distance_m + 0.7 * a.tip_distance_m

    def energy(s):
        return -moment * G_ACCEL * math.sin(1.0) * math.cos(a.zero_angle_from_down_rad + s / a.pulley_radius_m)

    for s in (-0.1, 0.0, 0.05):
        h = 1e-6
        assert float(mechanics.gravity_force(cfg, s, 0.7)) == pytest.approx(
            -(energy(s + h) - energy(s - h)) / (2 * h), rel=1e-6)
    flat = load_config(RODLESS, ["arm.plane_inclination_rad=0.0"])
    assert float(mechanics.gravity_force(flat, 0.05, 0.7)) == 0.0


def test_friction_opposes_motion_with_the_stribeck_shape():
    cfg = load_config(RODLESS)
    f = cfg.friction
    for v in (1e-3, 0.02, 0.5):
        assert float(mechanics.friction_force(cfg, v)) < 0
        assert float(mechanics.friction_force(cfg, -v)) == pytest.approx(-float(mechanics.friction_force(cfg, v)))
    # just above the smoothing scale the force is near the static level (tanh(10) = 1 - 4e-9)
    v = 10 * f.smoothing_velocity_m_per_s
    expected = f.coulomb_N + (f.static_N - f.coulomb_N) * math.exp(-((v / f.stribeck_velocity_m_per_s) ** 2)) \
        + f.viscous_N_s_per_m * v
    assert -float(mechanics.friction_force(cfg, v)) == pytest.approx(expected, rel=1e-6)
    # far above the Stribeck velocity: Coulomb + viscous
    assert -float(mechanics.friction_force(cfg, 1.0)) == pytest.approx(f.coulomb_N + f.viscous_N_s_per_m, rel=1e-9)
    assert float(mechanics.friction_force(cfg, 0.3, scale=0.0)) == 0.0


def test_end_stops_act_only_beyond_the_stroke():
    cfg = load_config(RODLESS)
    half, k = cfg.cylinder.stroke_m / 2, cfg.cylinder.end_stop_stiffness_N_per_m
    assert float(mechanics.end_stop_force(cfg, 0.9 * half, 0.3)) == 0.0
    assert float(mechanics.end_stop_force(cfg, half + 1e-3, 0.0)) == pytest.approx(-k * 1e-3)
    assert float(mechanics.end_stop_force(cfg, -half - 1e-3, 0.0)) == pytest.approx(k * 1e-3)
    # the damper opposes the motion into the stop
    assert float(mechanics.end_stop_force(cfg, half + 1e-3, 0.1)) < -k * 1e-3
