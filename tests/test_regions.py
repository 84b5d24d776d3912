"""LMI regions: characteristic matrices (paper eqs. 13-14) against plain geometry."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pneucascade.config import Region as RegionSpec
from pneucascade.errors import InfeasibleError
from pneucascade.synthesis import regions as reg

# Each region with its membership written from its definition, not from alpha/beta.
GEOMETRY = [
    (reg.Disk(center=-300.0, radius=15.0), lambda z: abs(z - (-300.0)) < 15.0),
    (reg.HalfPlane(alpha_=50.0), lambda z: z.real < -50.0),
    (reg.Sector(min_damping=0.7), lambda z: z.real < 0 and -z.real / abs(z) > 0.7),
    (reg.VStrip(left=-460.0, right=-440.0), lambda z: -460.0 < z.real < -440.0),
    (reg.HStrip(half_width=10.0), lambda z: abs(z.imag) < 10.0),
]

points = st.complex_numbers(min_magnitude=0.0, max_magnitude=1000.0, allow_nan=False, allow_infinity=False)


def _away_from_boundary(region, z: complex) -> bool:
    # Membership by eigenvalue sign is only compared where the point is clearly in or out.
    return abs(region.value(z)) > 1e-6 * (1.0 + abs(z))


@pytest.mark.parametrize("region, inside", GEOMETRY, ids=[g[0].kind for g in GEOMETRY])
@settings(max_examples=300, deadline=None)
@given(z=points)
def test_membership_matches_geometry(region, inside, z):
    if _away_from_boundary(region, z):
        assert region.contains(z) == inside(z)


@pytest.mark.parametrize("region", [g[0] for g in GEOMETRY], ids=[g[0].kind for g in GEOMETRY])
def test_alpha_symmetric_and_f_hermitian(region):
    a, b = region.alpha, region.beta
    assert a.shape == b.shape and a.shape[0] == a.shape[1]
    np.testing.assert_array_equal(a, a.T)
    z = -123.0 + 45.0j
    f = a + z * b + np.conj(z) * b.T
    np.testing.assert_allclose(f, f.conj().T, atol=1e-12)


def test_disk_matrices_are_paper_eq_14():
    # paper eq. (14): f_D(z) = [[-r, q + z], [q + conj z, -r]], disk centred at -q
    q, r = 300.0, 15.0
    d = reg.Disk(center=-q, radius=r)
    z = -290.0 + 3.0j
    f = d.alpha + z * d.beta + np.conj(z) * d.beta.T
    np.testing.assert_allclose(f, [[-r, q + z], [q + np.conj(z), -r]])


def test_intersection_is_both():
    box = reg.Intersection(parts=(reg.VStrip(left=-460.0, right=-440.0), reg.HStrip(half_width=10.0)))
    assert box.alpha.shape == (4, 4)
    assert box.contains(-450.0 + 5.0j)
    assert not box.contains(-450.0 + 15.0j)   # outside the horizontal strip only
    assert not box.contains(-430.0 + 0.0j)    # outside the vertical strip only
    assert box.real_interval() == (-460.0, -440.0)


def test_margin_shrinks():
    d = reg.Disk(center=-300.0, radius=15.0)
    assert d.contains(-286.0)
    # f_D's largest eigenvalue at a real point is |z - c| - r = -1, so a margin of 2 excludes it
    assert not d.contains(-286.0, margin=2.0)


def test_from_spec_builds_intersection():
    specs = (RegionSpec(kind="disk", center=-300.0, radius=15.0), RegionSpec(kind="sector", min_damping=0.5))
    r = reg.from_spec(specs)
    assert isinstance(r, reg.Intersection) and [p.kind for p in r.parts] == ["disk", "sector"]
    single = reg.from_spec(specs[:1])
    assert single == reg.Disk(center=-300.0, radius=15.0)


def test_to_json_is_data():
    j = reg.from_spec((RegionSpec(kind="disk", center=-300.0, radius=15.0),)).to_json()
    assert j["kind"] == "disk" and j["center"] == -300.0 and j["radius"] == 15.0
    assert j["alpha"] == [[-15.0, 300.0], [300.0, -15.0]] and j["beta"] == [[0.0, 1.0], [0.0, 0.0]]
    h = reg.HalfPlane(alpha_=10.0).to_json()
    assert h["alpha"] == 10.0 and h["alpha_matrix"] == [[20.0]]


@pytest.mark.parametrize("region, words", [
    (reg.Disk(center=300.0, radius=15.0), "right half-plane"),
    (reg.HalfPlane(alpha_=-20.0), None),  # Re z < 20 contains stable points: reachable
    (reg.Intersection(parts=(reg.Disk(center=-300.0, radius=15.0), reg.VStrip(left=-100.0, right=-50.0))), "empty"),
    (reg.Intersection(parts=(reg.Sector(min_damping=0.5), reg.HalfPlane(alpha_=-1.0), reg.VStrip(left=1.0, right=2.0))),
     "empty"),
])
def test_check_reachable(region, words):
    if words is None:
        reg.check_reachable(region)
        return
    with pytest.raises(InfeasibleError) as err:
        reg.check_reachable(region)
    msg = str(err.value)
    assert words in msg and "\n" not in msg and ("relax" in msg or "move" in msg)


def test_frequency_scale():
    assert reg.frequency_scale(reg.Disk(center=-300.0, radius=15.0)) == 315.0
    assert reg.frequency_scale(reg.Sector(min_damping=0.5)) == 1.0
    assert math.isclose(reg.frequency_scale(reg.HStrip(half_width=7.0)), 7.0)
