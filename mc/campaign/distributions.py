"""The distributions of a dispersion spec: what each draws and how unit-hypercube samples become Case values.

:class:`ScalarDistribution` is a one-dimensional distribution (fixed, truncated normal, uniform) with its inverse CDF;
:class:`ParamSpec` is the dispersion of one Case field (a scalar, a triple of components, a 3-D vector
as magnitude and direction uniform on a spherical cap, or a direction per satellite) with the design
columns it consumes and the columns it produces.  Parsing and validating the TOML is
:mod:`mc.campaign.spec`'s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import stats

from mc.model.case import Shape

__all__ = ["ScalarDistribution", "ParamSpec"]


_U_EPS = 2.0**-53


# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ScalarDistribution:
    """A one-dimensional distribution: fixed, (truncated) normal, or uniform."""

    kind: str
    mean: float = math.nan  # normal: mean; fixed: the value
    sigma: float = math.nan  # normal
    low: float = -math.inf  # normal: truncation bound; uniform: lower end
    high: float = math.inf

    @property
    def random(self) -> bool:
        return self.kind != "fixed" and not (self.kind == "normal" and self.sigma == 0.0)

    @property
    def support(self) -> tuple[float, float]:
        if not self.random:
            return self.mean, self.mean
        return self.low, self.high

    def ppf(self, u: np.ndarray) -> np.ndarray:
        """Inverse CDF of unit-interval values ``u`` (the sampling design's column)."""
        u = np.asarray(u, dtype=float)
        if not self.random:
            return np.full(u.shape, self.mean)
        u = np.clip(u, _U_EPS, 1.0 - _U_EPS)
        if self.kind == "uniform":
            return self.low + (self.high - self.low) * u
        if math.isinf(self.low) and math.isinf(self.high):
            return self.mean + self.sigma * stats.norm.ppf(u)
        a = (self.low - self.mean) / self.sigma
        b = (self.high - self.mean) / self.sigma
        x = stats.truncnorm.ppf(u, a, b, loc=self.mean, scale=self.sigma)
        bad = ~np.isfinite(x)
        if bad.any():  # a truncation window so narrow that truncnorm fails: the density is flat there
            x = np.where(bad, self.low + (self.high - self.low) * u, x)
        # guard round-off at the bounds: truncnorm.ppf is exact to a few ulp
        return np.minimum(np.maximum(x, self.low), self.high)

    def to_dict(self) -> dict:
        if self.kind == "fixed":
            return {"dist": "fixed", "value": self.mean}
        if self.kind == "uniform":
            return {"dist": "uniform", "low": self.low, "high": self.high}
        d = {"dist": "normal", "mean": self.mean, "sigma": self.sigma}
        if not math.isinf(self.low):
            d["low"] = self.low
        if not math.isinf(self.high):
            d["high"] = self.high
        return d


# ------------------------------------------------------------------------------------------------
def _unit(v) -> tuple[float, float, float]:
    a = np.asarray(v, dtype=float)
    n = float(np.linalg.norm(a))
    return tuple(float(x) for x in a / n)


def _basis(axis) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Right-handed orthonormal (e1, e2, axis)."""
    a = np.asarray(axis, dtype=float)
    helper = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(helper, a)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(a, e1)
    return e1, e2, a


def _cap_directions(axis, half_angle_deg: float, u_cos: np.ndarray, u_psi: np.ndarray) -> np.ndarray:
    """Directions uniform (by area) on the cap of half-angle around ``axis``; shape (n, 3)."""
    c_min = math.cos(math.radians(half_angle_deg))
    u_cos = np.clip(u_cos, 0.0, 1.0)
    cos_t = 1.0 - u_cos * (1.0 - c_min)
    sin_t = np.sqrt(np.maximum(0.0, 1.0 - cos_t * cos_t))
    psi = 2.0 * math.pi * u_psi
    e1, e2, a = _basis(axis)
    return (sin_t * np.cos(psi))[:, None] * e1 + (sin_t * np.sin(psi))[:, None] * e2 + cos_t[:, None] * a


@dataclass(frozen=True)
class ParamSpec:
    """The dispersion of one Case field."""

    name: str
    dist: str  # fixed | normal | uniform | cone | sphere
    shape: Shape  # of the Case field (metadata vec)
    comps: tuple[ScalarDistribution, ...] = ()  # normal/uniform: 1 (scalar field) or 3 (triple)
    shared: bool = False  # triples: one draw for all components
    value: Any = None  # fixed: the coerced Case value
    axes: tuple = ()  # cone/sphere: unit axis (TRIPLE) or 3 unit axes (DIRECTIONS)
    half_angle_deg: float = 180.0  # cone/sphere (sphere = 180)
    magnitude: ScalarDistribution | None = None  # cone/sphere on a vector field

    # -- bookkeeping of the unit-hypercube columns ---------------------------------------------
    def unit_columns(self) -> list[tuple[str, str]]:
        """(column name, sensitivity factor group) of the design columns this parameter consumes."""
        n = self.name
        if self.dist == "fixed":
            return []
        if self.dist in ("normal", "uniform"):
            if self.shape == Shape.SCALAR:
                return [(n, n)] if self.comps[0].random else []
            if self.shared:
                return [(n, n)] if any(c.random for c in self.comps) else []
            return [(f"{n}_{i + 1}", f"{n}_{i + 1}") for i, c in enumerate(self.comps) if c.random]
        if self.shape == Shape.TRIPLE:
            cols = [(f"{n}:mag", n)] if self.magnitude is not None and self.magnitude.random else []
            return cols + [(f"{n}:cos", n), (f"{n}:psi", n)]
        sats = [""] if self.shared else [f"_{i + 1}" for i in range(3)]
        return [(f"{n}{s}:{c}", f"{n}{s}") for s in sats for c in ("cos", "psi")]

    def out_columns(self) -> list[str]:
        """Names of the sampled-input columns (the Case values) this parameter produces."""
        if self.dist == "fixed":
            return []
        if self.shape == Shape.SCALAR:
            return [self.name]
        if self.shape == Shape.TRIPLE:
            return [f"{self.name}_{i + 1}" for i in range(3)]
        return [f"{self.name}_{s + 1}_{c}" for s in range(3) for c in "xyz"]

    def transform(self, U: np.ndarray) -> np.ndarray:
        """Map design columns U (n, len(unit_columns)) to the Case values (n, len(out_columns))."""
        n = U.shape[0]
        if self.dist in ("normal", "uniform"):
            if self.shape == Shape.SCALAR:
                return self.comps[0].ppf(U[:, 0] if U.shape[1] else np.full(n, 0.5))[:, None]
            out = np.empty((n, 3))
            j = 0
            for i, c in enumerate(self.comps):
                if self.shared:
                    u = U[:, 0] if U.shape[1] else np.full(n, 0.5)
                elif c.random:
                    u = U[:, j]
                    j += 1
                else:
                    u = np.full(n, 0.5)
                out[:, i] = c.ppf(u)
            return out
        if self.shape == Shape.TRIPLE:
            j = 0
            if self.magnitude is not None and self.magnitude.random:
                mag = self.magnitude.ppf(U[:, 0])
                j = 1
            else:
                mag = np.full(n, self.magnitude.mean if self.magnitude is not None else 1.0)
            d = _cap_directions(self.axes, self.half_angle_deg, U[:, j], U[:, j + 1])
            return mag[:, None] * d
        out = np.empty((n, 9))
        for s in range(3):
            j = 0 if self.shared else 2 * s
            out[:, 3 * s : 3 * s + 3] = _cap_directions(self.axes[s], self.half_angle_deg, U[:, j], U[:, j + 1])
        return out

    def support(self) -> list[tuple[float, float]]:
        """Per-component (min, max) of the drawable values (used for the range checks)."""
        if self.dist == "fixed":
            if self.shape == Shape.SCALAR:
                return [(float(self.value),) * 2]
            if self.shape == Shape.TRIPLE:
                return [(float(v), float(v)) for v in self.value]
            return []
        if self.dist in ("normal", "uniform"):
            return [c.support for c in self.comps]
        return []

    def to_dict(self) -> dict:
        d: dict[str, Any] = {"dist": self.dist}
        if self.dist == "fixed":
            d["value"] = self.value
        elif self.dist in ("normal", "uniform"):
            d["components"] = [c.to_dict() for c in self.comps]
            if self.shape != Shape.SCALAR:
                d["shared"] = self.shared
        else:
            d["axes"] = self.axes
            d["half_angle_deg"] = self.half_angle_deg
            if self.magnitude is not None:
                d["magnitude"] = self.magnitude.to_dict()
            if self.shape == Shape.DIRECTIONS:
                d["shared"] = self.shared
        return d
