"""Flex-sensor calibration and the range-of-motion record, as plain data.

A flex sensor's raw reading (ADC counts) maps to a bending angle by a
polynomial per finger, fitted from at least two (raw, angle) points: a
two-point calibration (straight and a known bend) is degree 1. Both this and
the measured range of motion are stored per patient by the backend, so they
are pydantic models that serialise to JSON.
"""

from __future__ import annotations

from typing import Annotated

import numpy as np
from numpy.polynomial import Polynomial
from pydantic import BaseModel, ConfigDict, Field, model_validator

from pamcore.model import FloatArray
from pamcore.parameters import FINGERS, N_FINGERS

_STRICT = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)


class FingerFlexCalibration(BaseModel):
    """angle_rad = Σ coefficients[k] · raw^k for one finger's flex sensor."""

    model_config = _STRICT

    coefficients: Annotated[list[float], Field(min_length=2, max_length=6)]
    raw_min: float
    raw_max: float
    """The raw range the fit was made on; readings outside it are implausible."""

    @model_validator(mode="after")
    def _monotonic(self) -> FingerFlexCalibration:
        if not self.raw_max > self.raw_min:
            raise ValueError("raw_max must be above raw_min")
        grid = np.linspace(self.raw_min, self.raw_max, 64)
        with np.errstate(over="ignore", invalid="ignore"):  # huge coefficients: not monotonic
            slope = Polynomial(self.coefficients).deriv()(grid)
        if not (np.all(slope > 0) or np.all(slope < 0)):
            raise ValueError("the calibration must be monotonic over [raw_min, raw_max]")
        return self

    @staticmethod
    def fit(raw: FloatArray, angle_rad: FloatArray, degree: int = 1) -> FingerFlexCalibration:
        """Least-squares fit through (raw, angle) points; two points give a two-point line."""
        r = np.asarray(raw, dtype=np.float64)
        a = np.asarray(angle_rad, dtype=np.float64)
        if r.shape != a.shape or r.size < degree + 1:
            raise ValueError(f"need at least {degree + 1} (raw, angle) points for degree {degree}")
        poly = Polynomial.fit(r, a, degree).convert()
        coef = [float(c) for c in poly.coef] + [0.0] * (degree + 1 - poly.coef.size)
        return FingerFlexCalibration(
            coefficients=coef, raw_min=float(r.min()), raw_max=float(r.max())
        )

    def angle(self, raw: FloatArray | float) -> FloatArray:
        return np.asarray(Polynomial(self.coefficients)(np.asarray(raw, dtype=np.float64)))

    def raw(self, angle_rad: float) -> float:
        """The raw reading of an angle (the inverse, within the fitted range)."""
        grid = np.linspace(self.raw_min, self.raw_max, 4097)
        values = self.angle(grid)
        order = np.argsort(values)
        return float(np.interp(angle_rad, values[order], grid[order]))


class FlexCalibration(BaseModel):
    """The five fingers' flex-sensor calibrations, in :data:`FINGERS` order."""

    model_config = _STRICT

    fingers: Annotated[list[FingerFlexCalibration], Field(min_length=5, max_length=5)]

    def angles(self, raw: FloatArray) -> FloatArray:
        """Raw readings ``(5,)`` → angles ``(5,)``, rad; NaN where a reading is off its range."""
        r = np.asarray(raw, dtype=np.float64)
        out = np.array([f.angle(r[i]) for i, f in enumerate(self.fingers)], dtype=np.float64)
        lo = np.array([f.raw_min for f in self.fingers])
        hi = np.array([f.raw_max for f in self.fingers])
        span = hi - lo
        off = (r < lo - 0.05 * span) | (r > hi + 0.05 * span)
        out[off] = np.nan
        return out

    @staticmethod
    def linear(
        counts_per_rad: float = 1000.0,
        zero_counts: float = 1000.0,
        span_rad: tuple[float, float] = (-1.0, 2.5),
    ) -> FlexCalibration:
        """A two-point line for every finger (the emulator's default sensor)."""
        raw = np.array([zero_counts + counts_per_rad * s for s in span_rad])
        f = FingerFlexCalibration.fit(raw, np.array(span_rad))
        return FlexCalibration(fingers=[f] * N_FINGERS)


class RangeOfMotion(BaseModel):
    """A patient's measured range per finger, rad, both positive (as Table 2)."""

    model_config = _STRICT

    flexion_rad: Annotated[
        list[Annotated[float, Field(ge=0.0, le=2.5)]], Field(min_length=5, max_length=5)
    ]
    extension_rad: Annotated[
        list[Annotated[float, Field(ge=0.0, le=1.0)]], Field(min_length=5, max_length=5)
    ]

    def as_dict(self) -> dict[str, dict[str, float]]:
        return {
            name: {"flexion_rad": f, "extension_rad": e}
            for name, f, e in zip(FINGERS, self.flexion_rad, self.extension_rad, strict=True)
        }
