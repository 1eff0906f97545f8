"""``pores.csv``: read user pores (``geometry.pores_file``) and write generated ones.

Columns ``x_m, y_m, z_m, a_m, b_m, c_m`` (centre in the box, semi-axes along the pore's local
x, y, z axes) and optionally ``qw, qx, qy, qz``: the unit quaternion (scalar first) of the
local-to-global rotation; without them the pores are axis-aligned.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from optiporous.errors import OptiporousError
from optiporous.geometry.pores import PoreSet
from optiporous.io import atomic_write_text

REQUIRED = ("x_m", "y_m", "z_m", "a_m", "b_m", "c_m")
QUAT = ("qw", "qx", "qy", "qz")


def read_pores_file(path, box, *, phase="void") -> PoreSet:
    """Read a pores_file into a PoreSet in the periodic cell ``box``; every problem names
    file:line, the column, the rule and the value (OptiporousError)."""
    path = Path(path)
    rows = _read_rows(path)
    header, has_q = _check_header(path, rows[0])
    cols = list(REQUIRED + (QUAT if has_q else ()))
    idx = [header.index(c) for c in cols]
    data = []
    problems: list[str] = []
    box = np.asarray(box, float)
    for ln, row in enumerate(rows[1:], start=2):
        if not row or all(not x.strip() for x in row):
            continue
        if len(row) != len(header):
            problems.append(f"{path}:{ln}: expected {len(header)} values, but got {len(row)}")
            continue
        data.append(_row_values(path, ln, row, cols, idx, box, has_q, problems))
        if len(problems) > 50:
            break
    if problems:
        raise OptiporousError(
            f"{len(problems)} problem(s) in the pores file:\n  " + "\n  ".join(problems)
        )
    if not data:
        raise OptiporousError(f"{path}: the pores file has a header but no pores")
    a = np.array(data)
    return PoreSet(
        cell=box.copy(),
        box=box.copy(),
        centres=np.mod(a[:, :3], box),
        semi_axes=a[:, 3:6].copy(),
        rotations=_rotations(a, has_q),
        phase=phase,
        meta={"source": str(path)},
    )


def _read_rows(path: Path) -> list[list[str]]:
    """The CSV rows of the pores file ``path``, raising when it cannot be read or is empty."""
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as e:
        raise OptiporousError(f"{path}: cannot read the pores file ({e})") from None
    rows = list(csv.reader(io.StringIO(text)))
    if not rows:
        raise OptiporousError(
            f"{path}:1: the pores file is empty; expected a header "
            f"{','.join(REQUIRED)}[,{','.join(QUAT)}]"
        )
    return rows


def _check_header(path: Path, first: list[str]) -> tuple[list[str], bool]:
    """The stripped header and whether it has the quaternion columns; raise on a bad one."""
    header = [h.strip() for h in first]
    missing = [c for c in REQUIRED if c not in header]
    unknown = [c for c in header if c not in REQUIRED + QUAT]
    has_q = any(c in header for c in QUAT)
    problems = []
    if missing:
        problems.append(
            f"{path}:1: header: missing column(s) {', '.join(missing)} "
            f"(required: {', '.join(REQUIRED)}), but got {header}"
        )
    if unknown:
        problems.append(f"{path}:1: header: unknown column(s) {', '.join(unknown)}")
    if has_q and not all(c in header for c in QUAT):
        problems.append(f"{path}:1: header: give all of qw, qx, qy, qz or none")
    if problems:
        raise OptiporousError("\n".join(problems))
    return header, has_q


def _row_values(path, ln, row, cols, idx, box, has_q, problems) -> list[float]:
    """The values of data row ``ln`` (NaN where unreadable); its problems go to ``problems``."""
    vals = []
    for c, k in zip(cols, idx):
        try:
            v = float(row[k])
            if not np.isfinite(v):
                raise ValueError
        except ValueError:
            problems.append(f"{path}:{ln}: {c}: must be a finite number, but got {row[k]!r}")
            v = np.nan
        vals.append(v)
    for c, v in zip(cols[3:6], vals[3:6]):
        if v <= 0:
            problems.append(f"{path}:{ln}: {c}: semi-axis must be > 0, but got {v}")
    for k, (c, v) in enumerate(zip(cols[:3], vals[:3])):
        if not (0.0 <= v <= box[k]):
            problems.append(
                f"{path}:{ln}: {c}: centre must lie in the box [0, {box[k]:g}] m, but got {v}"
            )
    if has_q and np.isfinite(vals[6:]).all() and np.linalg.norm(vals[6:]) == 0:
        problems.append(f"{path}:{ln}: qw..qz: quaternion must be non-zero")
    return vals


def _rotations(a: np.ndarray, has_q: bool) -> np.ndarray:
    """The rotation matrices of the pores: from the quaternion columns, else identities."""
    if has_q:
        q = a[:, 6:10]
        return Rotation.from_quat(q[:, [1, 2, 3, 0]]).as_matrix()  # scipy: scalar last
    return np.repeat(np.eye(3)[None], a.shape[0], axis=0)


def pores_csv(p: PoreSet) -> str:
    """CSV text of a PoreSet (17 significant digits; quaternion scalar first, qw >= 0)."""
    q = Rotation.from_matrix(p.rotations).as_quat()[:, [3, 0, 1, 2]] if p.n else np.zeros((0, 4))
    q[q[:, 0] < 0] *= -1.0
    buf = io.StringIO()
    buf.write(",".join(REQUIRED + QUAT) + "\n")
    np.savetxt(buf, np.column_stack([p.centres, p.semi_axes, q]), fmt="%.17g", delimiter=",")
    return buf.getvalue()


def write_pores_csv(p: PoreSet, path) -> None:
    atomic_write_text(path, pores_csv(p))
