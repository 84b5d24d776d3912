"""Chamber eq. (3) against finite differences of the gas laws it comes from."""

from __future__ import annotations

import pytest

from pneucascade.config import load_config
from pneucascade.model import chamber

from conftest import CONFIGS

R, T = 287.05, 293.15


def test_closed_chamber_follows_the_polytropic_law():
    # independent: p V^gamma = const (paper eq. 1) with no flow; central difference in time
    gamma, p0, v0, vdot = 1.2, 4.0e5, 1.0e-4, 2.0e-4  # Pa, m^3, m^3/s
    p_of_t = lambda t: p0 * (v0 / (v0 + vdot * t)) ** gamma  # noqa: E731
    h = 1e-6
    fd = (p_of_t(h) - p_of_t(-h)) / (2 * h)
    rate = chamber.pressure_rate(p0, v0, vdot, 0.0, polytropic_index=gamma, gas_constant=R, temperature_K=T)
    assert rate == pytest.approx(fd, rel=1e-8)


def test_isothermal_chamber_follows_the_ideal_gas_law():
    # independent: p = m r T / V (paper eq. 2) with mass m0 + q t and volume V0 + Vdot t, gamma = 1
    m0, q, v0, vdot = 4.0e-4, 3.0e-3, 1.0e-4, -5.0e-5  # kg, kg/s, m^3, m^3/s
    p_of_t = lambda t: (m0 + q * t) * R * T / (v0 + vdot * t)  # noqa: E731
    h = 1e-6
    fd = (p_of_t(h) - p_of_t(-h)) / (2 * h)
    rate = chamber.pressure_rate(p_of_t(0.0), v0, vdot, q, polytropic_index=1.0, gas_constant=R, temperature_K=T)
    assert rate == pytest.approx(fd, rel=1e-8)


def test_adiabatic_filling_follows_the_energy_balance():
    # independent: rigid chamber, inflow at T: d(cv m T_c)/dt = cp T q and p V = m r T_c give
    # dp/dt = (r / cv) cp T q / V = gamma r T q / V; finite difference of p(U(t))
    gamma, q, v = 1.4, 2.0e-3, 1.0e-4
    cv = R / (gamma - 1.0)
    cp = gamma * cv
    u0 = 3.0e5 * v / R * cv  # J: internal energy cv m T_c = cv p V / r
    p_of_t = lambda t: (u0 + cp * T * q * t) * R / (cv * v)  # noqa: E731
    h = 1e-6
    fd = (p_of_t(h) - p_of_t(-h)) / (2 * h)
    rate = chamber.pressure_rate(3.0e5, v, 0.0, q, polytropic_index=gamma, gas_constant=R, temperature_K=T)
    assert rate == pytest.approx(fd, rel=1e-8)


@pytest.mark.parametrize("name", ["paper_rodless", "paper_double_acting"])
def test_volumes_at_the_ends_of_stroke_are_the_dead_volumes(name):
    cfg = load_config(CONFIGS / f"{name}.toml")
    a1, a2 = chamber.piston_areas(cfg)
    v10, v20 = chamber.mid_stroke_volumes(cfg)
    half = cfg.cylinder.stroke_m / 2
    v1, _ = chamber.chamber_volumes(-half, a1, a2, v10, v20)
    _, v2 = chamber.chamber_volumes(half, a1, a2, v10, v20)
    assert v1 == pytest.approx(cfg.cylinder.dead_volume_1_m3, rel=1e-12)
    assert v2 == pytest.approx(cfg.cylinder.dead_volume_2_m3, rel=1e-12)
    # areas from the bore and rod: pi/4 * 0.032^2 = 8.0425e-4 m^2; with a 12 mm rod 6.9115e-4 m^2
    assert a1 == pytest.approx(8.0425e-4, rel=1e-4)
    assert a2 == pytest.approx(8.0425e-4 if name == "paper_rodless" else 6.9115e-4, rel=1e-4)
