"""LMI regions of the complex plane (Chilali and Gahinet 1996; paper eqs. 13-14).

A region is ``D = {z : f_D(z) < 0}`` with the characteristic function
``f_D(z) = alpha + z beta + conj(z) beta^T`` (``alpha`` symmetric, ``beta`` square, both real
and m x m). Every region here is convex and symmetric about the real axis. Frequencies are in
rad/s (s-plane).

The regions are plain frozen data. :class:`Intersection` stacks its parts block-diagonally.
Each region also knows the interval it cuts from the real axis: a convex region symmetric about
the real axis is empty exactly when that interval is empty, which gives the exact emptiness test
used before any LMI is solved.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Union

import numpy as np
from scipy.linalg import block_diag

from pneucascade.config import Region as RegionSpec
from pneucascade.errors import ConfigError, InfeasibleError


def _hermitian_max_eig(alpha: np.ndarray, beta: np.ndarray, z: complex) -> float:
    f = alpha + z * beta + np.conj(z) * beta.T
    return float(np.linalg.eigvalsh(0.5 * (f + f.conj().T))[-1])


class _Base:
    """Shared behaviour: characteristic value, membership, scaling and plain data."""

    kind: str

    @property
    def alpha(self) -> np.ndarray:  # pragma: no cover - every region overrides it
        raise NotImplementedError

    @property
    def beta(self) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError

    def value(self, z: complex) -> float:
        """Largest eigenvalue of the Hermitian ``f_D(z)``: negative inside, in rad/s."""
        return _hermitian_max_eig(self.alpha, self.beta, complex(z))

    def contains(self, z: complex, margin: float = 0.0) -> bool:
        """True when ``f_D(z) < -margin I`` (``margin`` >= 0 in rad/s shrinks the region)."""
        return self.value(z) < -margin

    def to_json(self) -> dict:
        """The region as data: kind, its parameters and the alpha, beta matrices."""
        params = {k: v for k, v in self.__dict__.items()}
        return {"kind": self.kind, **params, "alpha": self.alpha.tolist(), "beta": self.beta.tolist()}


@dataclass(frozen=True)
class Disk(_Base):
    """Disk of centre ``center`` (real, rad/s) and radius ``radius`` [rad/s].

    ``f_D(z) = [[-r, z - c], [conj(z) - c, -r]]`` (paper eq. 14 with q = -c).
    """

    center: float
    radius: float
    kind = "disk"

    @property
    def alpha(self) -> np.ndarray:
        return np.array([[-self.radius, -self.center], [-self.center, -self.radius]])

    @property
    def beta(self) -> np.ndarray:
        return np.array([[0.0, 1.0], [0.0, 0.0]])

    def real_interval(self) -> tuple[float, float]:
        return self.center - self.radius, self.center + self.radius

    def describe(self) -> str:
        return f"disk centre {self.center:g} rad/s radius {self.radius:g} rad/s"


@dataclass(frozen=True)
class HalfPlane(_Base):
    """Half-plane ``Re z < -alpha_`` [rad/s] (``alpha_`` > 0: a minimum decay rate)."""

    alpha_: float
    kind = "halfplane"

    @property
    def alpha(self) -> np.ndarray:
        return np.array([[2.0 * self.alpha_]])

    @property
    def beta(self) -> np.ndarray:
        return np.array([[1.0]])

    def real_interval(self) -> tuple[float, float]:
        return -math.inf, -self.alpha_

    def describe(self) -> str:
        return f"half-plane Re z < {-self.alpha_ + 0.0:g} rad/s"

    def to_json(self) -> dict:
        return {"kind": self.kind, "alpha": self.alpha_, "alpha_matrix": self.alpha.tolist(),
                "beta": self.beta.tolist()}


@dataclass(frozen=True)
class Sector(_Base):
    """Conic sector of the left half-plane with damping ratio >= ``min_damping`` (in (0, 1)).

    With ``theta = arccos(min_damping)``:
    ``f_D(z) = [[sin(theta)(z + conj z), cos(theta)(z - conj z)], [cos(theta)(conj z - z), sin(theta)(z + conj z)]]``.
    """

    min_damping: float
    kind = "sector"

    @property
    def alpha(self) -> np.ndarray:
        return np.zeros((2, 2))

    @property
    def beta(self) -> np.ndarray:
        th = math.acos(self.min_damping)
        return np.array([[math.sin(th), math.cos(th)], [-math.cos(th), math.sin(th)]])

    def real_interval(self) -> tuple[float, float]:
        return -math.inf, 0.0

    def describe(self) -> str:
        return f"sector with damping >= {self.min_damping:g}"


@dataclass(frozen=True)
class VStrip(_Base):
    """Vertical strip ``left < Re z < right`` [rad/s]."""

    left: float
    right: float
    kind = "vstrip"

    @property
    def alpha(self) -> np.ndarray:
        return np.diag([-2.0 * self.right, 2.0 * self.left])

    @property
    def beta(self) -> np.ndarray:
        return np.diag([1.0, -1.0])

    def real_interval(self) -> tuple[float, float]:
        return self.left, self.right

    def describe(self) -> str:
        return f"vertical strip {self.left:g} < Re z < {self.right:g} rad/s"


@dataclass(frozen=True)
class HStrip(_Base):
    """Horizontal strip ``|Im z| < half_width`` [rad/s]."""

    half_width: float
    kind = "hstrip"

    @property
    def alpha(self) -> np.ndarray:
        return -2.0 * self.half_width * np.eye(2)

    @property
    def beta(self) -> np.ndarray:
        return np.array([[0.0, 1.0], [-1.0, 0.0]])

    def real_interval(self) -> tuple[float, float]:
        return -math.inf, math.inf

    def describe(self) -> str:
        return f"horizontal strip |Im z| < {self.half_width:g} rad/s"


Primitive = Union[Disk, HalfPlane, Sector, VStrip, HStrip]


@dataclass(frozen=True)
class Intersection(_Base):
    """Intersection of primitive regions: block-diagonal ``alpha`` and ``beta``."""

    parts: tuple[Primitive, ...]
    kind = "intersection"

    @property
    def alpha(self) -> np.ndarray:
        return block_diag(*(p.alpha for p in self.parts))

    @property
    def beta(self) -> np.ndarray:
        return block_diag(*(p.beta for p in self.parts))

    def real_interval(self) -> tuple[float, float]:
        lows, highs = zip(*(p.real_interval() for p in self.parts))
        return max(lows), min(highs)

    def describe(self) -> str:
        return " and ".join(p.describe() for p in self.parts)

    def to_json(self) -> dict:
        return {"kind": self.kind, "parts": [p.to_json() for p in self.parts],
                "alpha": self.alpha.tolist(), "beta": self.beta.tolist()}


LmiRegion = Union[Primitive, Intersection]


def primitives(region: LmiRegion) -> tuple[Primitive, ...]:
    """The primitive regions whose intersection is ``region``."""
    return region.parts if isinstance(region, Intersection) else (region,)


def region_frequency(region: LmiRegion) -> float | None:
    """A characteristic frequency of the region [rad/s]: the largest finite, non-zero
    |real-axis end| (or half-width) of its parts; None for a region without one (a pure sector)."""
    ends = []
    for p in primitives(region):
        if isinstance(p, HStrip):
            ends.append(p.half_width)
        else:
            ends += [abs(e) for e in p.real_interval() if math.isfinite(e) and e != 0.0]
    return max(ends) if ends else None


def frequency_scale(region: LmiRegion) -> float:
    """:func:`region_frequency`, or 1 rad/s for a region without one [rad/s]."""
    f = region_frequency(region)
    return 1.0 if f is None else f


def check_reachable(region: LmiRegion) -> None:
    """Raise InfeasibleError when no stable pole can lie in ``region``.

    Exact for these regions: each is convex and symmetric about the real axis, so the
    intersection with the open left half-plane is empty iff its real-axis interval is.
    """
    lo, hi = region.real_interval()
    if lo >= hi:
        raise InfeasibleError(f"pole region is empty ({region.describe()} do not overlap); "
                              "relax controller.hinf.region")
    if lo >= 0.0:
        raise InfeasibleError(f"pole region lies in the closed right half-plane ({region.describe()}): "
                              "no stable closed loop; move controller.hinf.region left of Re z = 0")


def from_dicts(items: object, source: str = "region") -> LmiRegion:
    """The region from a list of dicts in the config's format, e.g.
    ``[{"kind": "disk", "center": -300.0, "radius": 15.0}]`` (several: their intersection).

    Raises ConfigError (one line) for a malformed list, an unknown kind or a wrong key.
    """
    if not isinstance(items, (list, tuple)) or not items:
        raise ConfigError(source, "region", "must be a non-empty list of region tables, e.g. "
                          '[{"kind": "disk", "center": -300.0, "radius": 15.0}]')
    specs = []
    names = {f.name for f in fields(RegionSpec)}
    for i, item in enumerate(items):
        key = f"region[{i}]"
        if not isinstance(item, dict):
            raise ConfigError(source, key, f"must be a table with a 'kind' (got {item!r})")
        if item.get("kind") not in RegionSpec._NEEDS:
            raise ConfigError(source, f"{key}.kind", f"must be one of {', '.join(RegionSpec._NEEDS)} "
                              f"(got {item.get('kind')!r})")
        unknown = sorted(set(item) - names)
        if unknown:
            raise ConfigError(source, f"{key}.{unknown[0]}", f"unknown key for a {item['kind']} region "
                              f"(it takes {', '.join(RegionSpec._NEEDS[item['kind']])})")
        values = {k: v for k, v in item.items() if k != "kind"}
        for k, v in values.items():
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ConfigError(source, f"{key}.{k}", f"must be a finite number (got {v!r})")
        spec_i = RegionSpec(kind=item["kind"], **{k: float(v) for k, v in values.items()})
        bad = spec_i.validate()
        if bad is None and spec_i.kind == "disk" and not spec_i.radius > 0:
            bad = ("radius", f"must be > 0 rad/s (got {spec_i.radius:g})")
        if bad is None and spec_i.kind == "hstrip" and not spec_i.half_width > 0:
            bad = ("half_width", f"must be > 0 rad/s (got {spec_i.half_width:g})")
        if bad is None and spec_i.kind == "sector" and not 0.0 < spec_i.min_damping < 1.0:
            bad = ("min_damping", f"must be in (0, 1) (got {spec_i.min_damping:g})")
        if bad is not None:
            raise ConfigError(source, f"{key}.{bad[0]}", bad[1])
        specs.append(spec_i)
    return from_spec(tuple(specs), source)


def from_spec(specs: tuple[RegionSpec, ...], source: str = "config") -> LmiRegion:
    """Build the region (an intersection when several are listed) from ``controller.hinf.region``."""
    parts: list[Primitive] = []
    for i, s in enumerate(specs):
        if s.kind == "disk":
            parts.append(Disk(center=s.center, radius=s.radius))
        elif s.kind == "halfplane":
            parts.append(HalfPlane(alpha_=s.alpha))
        elif s.kind == "sector":
            parts.append(Sector(min_damping=s.min_damping))
        elif s.kind == "vstrip":
            parts.append(VStrip(left=s.left, right=s.right))
        elif s.kind == "hstrip":
            parts.append(HStrip(half_width=s.half_width))
        else:  # pragma: no cover - the config schema only admits the kinds above
            raise ConfigError(source, f"controller.hinf.region[{i}].kind", f"unknown region kind {s.kind!r}")
    if not parts:
        raise ConfigError(source, "controller.hinf.region", "must list at least one region")
    return parts[0] if len(parts) == 1 else Intersection(parts=tuple(parts))
