"""How a design value is shown to a person: angles in degrees, everywhere a person reads them.

The configs and the stored jobs hold SI numbers (angles in radians). The tables
(``results.csv``, ``summary.csv``, ``evaluations.csv``), ``plan``, the progress lines and the
plots show an angle key in degrees, its column named ``<key>_deg``. Which keys are angles is
read from the job spec (:func:`optiporous.config.reference.key_dimension`), not listed here.
"""

from __future__ import annotations

import functools
import math
from typing import Any

from optiporous.config.job import JOB
from optiporous.config.reference import key_dimension

__all__ = ["DEG_SUFFIX", "column", "format_value", "is_angle", "shown", "written"]

#: The suffix of a table column that holds an angle key in degrees.
DEG_SUFFIX = "_deg"


@functools.lru_cache(maxsize=1024)
def is_angle(key: str) -> bool:
    """Whether the dotted job key is an angle."""
    return key_dimension(JOB, key) == "angle"


def column(key: str) -> str:
    """The table column of a design key: ``<key>_deg`` for an angle, else the key."""
    return key + DEG_SUFFIX if is_angle(key) else key


def shown(key: str, value: Any) -> Any:
    """The value as the tables show it: an angle (radians) in degrees, rounded to 12
    significant digits (``0.7853981633974483`` -> ``45.0``); anything else unchanged."""
    if not is_angle(key) or isinstance(value, bool) or not isinstance(value, (int, float)):
        return value
    return float(f"{math.degrees(value):.12g}")


def format_value(key: str, value: Any) -> str:
    """A design value in a progress line or ``plan``: ``45 deg``, ``0.75``, ``random``."""
    v = shown(key, value)
    if is_angle(key) and isinstance(v, float):
        return f"{v:.6g} deg"
    return f"{v:.6g}" if isinstance(v, float) else str(v)


def written(key: str, value: Any) -> Any:
    """The value as a config file would write it: an angle as ``"45 deg"``, else unchanged."""
    v = shown(key, value)
    return f"{v:.12g} deg" if is_angle(key) and isinstance(v, float) else value
