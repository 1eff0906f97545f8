"""Material conductivities that depend on temperature, evaluated at the mean plate temperature.

``solver.k_gas`` and ``solver.k_solid`` take a conductivity (``26.2 mW/m/K``) or one of

* ``air``: dry air at atmospheric pressure, the U.S. Standard Atmosphere 1976 (NOAA/NASA/
  USAF, eq. 53): ``k(T) = 2.64638e-3 T^1.5 / (T + 245.4 * 10^(-12 / T))`` W/m/K, T in K
  (24.9 mW/m/K at 283 K, 26.3 at 300 K, 46.6 at 600 K, 67.6 at 1000 K: within 1.3 % of
  Incropera & DeWitt, *Fundamentals of Heat and Mass Transfer*, Table A.4, from 200 to
  1000 K; refused outside 100-1200 K, where it departs from the tables);
* ``{table: [[T, k], ...]}``: linear interpolation in T between the listed points (at least
  two, temperatures increasing), refused outside them;
* ``{power_law: {k_ref: k0, T_ref: T0, exponent: n}}``: ``k(T) = k0 (T / T0)^n``.

The job uses ``k(T_mean)``, ``T_mean = (T_hot + T_cold) / 2``: the plates of a conductivity
measurement are a few kelvin apart, so the conductivity varies little across the sample, and
the radiation is linearised at the same temperature (``4 eps sigma T_mean^3``). The value
used is what the job's resolved config (``config.json``) holds. A high-temperature radiation
study with a room-temperature gas conductivity (air's 26.2 mW/m/K at 1000 K, where air
conducts 67.6) underestimates the gas conduction by a factor of ~2.6: give ``k_gas: air``.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

from optiporous import fixedmath as fm

__all__ = [
    "AIR",
    "POWER_LAW",
    "AirConductivity",
    "PowerLawConductivity",
    "TableConductivity",
    "at_mean",
    "conductivity_of_temperature",
    "covers_mean_temperature",
]


@dataclass(frozen=True)
class AirConductivity:
    """Dry air, U.S. Standard Atmosphere 1976 eq. 53 (W/m/K; T in K)."""

    name: str = "air"
    low: float = 100.0
    high: float = 1200.0

    def __call__(self, T: float) -> float:
        # T^1.5 as T sqrt(T) and 10^x as exp(x ln 10) through fixedmath: libm's pow picks its
        # code by CPU, and the value lands in the job's config (its id) and its k
        return 2.64638e-3 * T * math.sqrt(T) / (T + 245.4 * fm.exp_scalar(-12.0 / T * _LN10))


_LN10 = 2.302585092994046  # ln 10, the double nearest

AIR = AirConductivity()


@dataclass(frozen=True)
class TableConductivity:
    """Linear interpolation between ``(T, k)`` points (K, W/m/K), temperatures increasing."""

    temperatures: tuple[float, ...]
    values: tuple[float, ...]

    @property
    def low(self) -> float:
        return self.temperatures[0]

    @property
    def high(self) -> float:
        return self.temperatures[-1]

    def __call__(self, T: float) -> float:
        ts, ks = self.temperatures, self.values
        for i in range(1, len(ts)):
            if T == ts[i]:
                return ks[i]  # a knot gives its value exactly
            if T < ts[i]:
                w = (T - ts[i - 1]) / (ts[i] - ts[i - 1])
                return ks[i - 1] + w * (ks[i] - ks[i - 1])
        return ks[-1]


@dataclass(frozen=True)
class PowerLawConductivity:
    """``k_ref (T / T_ref)^exponent`` (W/m/K; T in K)."""

    k_ref: float
    T_ref: float
    exponent: float
    low: float = 0.0
    high: float = math.inf

    def __call__(self, T: float) -> float:
        return self.k_ref * fm.exp_scalar(self.exponent * fm.log_scalar(T / self.T_ref))


Curve = AirConductivity | TableConductivity | PowerLawConductivity


def at_mean(k: float | Curve, T_hot: float, T_cold: float) -> float:
    """The conductivity ``k`` at the mean plate temperature (a number is returned as is).

    Raises
    ------
    ValueError
        Where the curve is not defined at that temperature.
    """
    if isinstance(k, numbers.Real):
        return float(k)
    if k == "air":
        k = AIR
    Tm = 0.5 * (T_hot + T_cold)
    if not k.low <= Tm <= k.high:
        raise ValueError(
            f"the conductivity is given for {k.low:g} K <= T <= {k.high:g} K, but the mean "
            f"plate temperature is {Tm:g} K"
        )
    return float(k(Tm))


# ---------------------------------------------------------------- the config's parser
def _spec():
    from optiporous.config.fields import quantity
    from optiporous.config.load import Field, Section

    return Section(
        PowerLawConductivity,
        (
            Field(
                "k_ref",
                quantity("conductivity", gt=0.0),
                required=True,
                doc="Conductivity at `T_ref`.",
            ),
            Field(
                "T_ref",
                quantity("temperature", gt=0.0),
                required=True,
                doc="Reference temperature.",
            ),
            Field(
                "exponent",
                quantity("dimensionless"),
                required=True,
                doc="n of k(T) = k_ref (T / T_ref)^n (air: ~0.8 near room temperature).",
            ),
        ),
        doc="A conductivity that follows a power of the temperature.",
    )


POWER_LAW = _spec()


def _table(ctx, path, value, k_ge: float | None, k_gt: float | None):
    from optiporous.config.fields import quantity
    from optiporous.config.load import FAILED, Invalid

    if not (isinstance(value, list) and len(value) >= 2):
        raise Invalid("expected a table [[T, k], ...] of at least two points")
    T_of = quantity("temperature", gt=0.0, rule="a temperature must be > 0 K")
    bound = f"> {k_gt:g}" if k_gt is not None else f">= {k_ge:g}"
    k_of = quantity("conductivity", ge=k_ge, gt=k_gt, rule=f"a conductivity must be {bound} W/m/K")
    ts, ks = [], []
    for i, row in enumerate(value):
        if not (isinstance(row, list) and len(row) == 2):
            ctx.problem((*path, i), "expected a point [T, k] such as [300 K, 26.3 mW/m/K]", row)
            return FAILED
        ts.append(ctx.run(T_of, (*path, i, 0), row[0]))
        ks.append(ctx.run(k_of, (*path, i, 1), row[1]))
    if any(v is FAILED for v in ts + ks):
        return FAILED
    if any(b <= a for a, b in zip(ts, ts[1:])):
        ctx.problem(path, "the temperatures must increase from point to point", value)
        return FAILED
    return TableConductivity(tuple(ts), tuple(ks))


def conductivity_of_temperature(*, ge: float | None = None, gt: float | None = None):
    """The parser of ``k_gas`` / ``k_solid``: a conductivity (a float in W/m/K), ``air``, a
    ``{table: ...}`` or a ``{power_law: ...}`` (a curve, evaluated by
    :class:`~optiporous.config.schema.SolverConfig` at the mean plate temperature)."""
    from optiporous.config.fields import quantity
    from optiporous.config.load import Invalid, Value, accepts

    plain = quantity("conductivity", ge=ge, gt=gt)
    rule = (
        "expected a conductivity such as 26.2 mW/m/K, `air`, {table: [[T, k], ...]} or "
        "{power_law: {k_ref, T_ref, exponent}}"
    )

    def parse(ctx, path, value):
        if value == "air":
            return AIR
        if isinstance(value, dict):
            if list(value) == ["table"]:
                return _table(ctx, (*path, "table"), value["table"], ge, gt)
            if list(value) == ["power_law"]:
                return ctx.section((*path, "power_law"), value["power_law"], POWER_LAW)
            raise Invalid(rule)
        if isinstance(value, str) and not any(c.isdigit() for c in value):
            raise Invalid(rule)
        return plain(ctx, path, value)

    return accepts(
        Value(
            "conductivity, `air`, {table} or {power_law}",
            "conductivity",
            bounds=(gt, ge, None, None),
            choices=("air",),
            allowed="a table [[T, k], ...] (linear in T) or {power_law: {k_ref, T_ref, "
            "exponent}}; evaluated at (T_hot + T_cold) / 2",
        )
    )(parse)


def covers_mean_temperature(values, given):
    """The cross-key rule of the solver: a curve is defined at the mean plate temperature."""
    Tm = 0.5 * (values["T_hot"] + values["T_cold"])
    for key in ("k_gas", "k_solid"):
        k = values[key]
        if not isinstance(k, numbers.Real) and not k.low <= Tm <= k.high:
            yield (
                key,
                f"is given for {k.low:g} K <= T <= {k.high:g} K, but the mean plate "
                f"temperature (T_hot + T_cold) / 2 is {Tm:g} K; extend it to that temperature",
            )
