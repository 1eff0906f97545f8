"""The ``image:`` block of the image configuration: :class:`ImageSource` (where the image is,
its voxel size, which phase is pore and the threshold, the layout of ``.raw`` volumes),
:class:`PoreValue`, the file types and ``.raw`` element types read, the parsers and checks of
the block and the :data:`IMAGE` section that :mod:`optiporous.analysis.config` reads it with.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from optiporous.config.fields import choice, integer, quantity, sequence
from optiporous.config.load import Check, Context, Field, Invalid, KeyPath, Section, Value, accepts
from optiporous.config.units import is_number

__all__ = ["DTYPES", "IMAGE", "IMAGE_SUFFIXES", "PORE_VALUE", "ImageSource", "PoreValue"]

#: File types read by :func:`optiporous.analysis.image.open_image` (a folder of 2-D TIFF
#: slices is accepted as well).
IMAGE_SUFFIXES = (".tif", ".tiff", ".npy", ".raw")
#: Element types of ``.raw`` volumes.
DTYPES = ("uint8", "uint16", "uint32", "int8", "int16", "int32", "float32", "float64")


# ---------------------------------------------------------------- dataclasses
@dataclass(frozen=True)
class PoreValue:
    """``pore: {value: v}``: the voxels equal to ``v`` are pore, all others solid."""

    value: float


@dataclass(frozen=True)
class ImageSource:
    """Where the image is and how to read and binarise it (lengths in m).

    Attributes
    ----------
    path
        A ``.tif``/``.tiff`` stack, a folder of 2-D TIFF slices (sorted by name: the z order),
        a ``.npy`` array or a ``.raw`` volume; arrays are ``[z, y, x]``.
    voxel_size
        Edge of the (cubic) voxels, m.
    pore
        ``"dark"`` (pore = grey value <= threshold, or the lower of two values),
        ``"bright"`` (pore = grey value > threshold, or the higher of two values), or a
        :class:`PoreValue`.
    threshold
        ``"otsu"``, a grey value, or ``None`` (only for binary images and ``pore: {value}``).
    shape, dtype, header_bytes, byte_order
        ``.raw`` only: ``[z, y, x]`` voxel counts, element type, bytes to skip at the start,
        ``little`` or ``big`` endian.
    """

    path: Path
    voxel_size: float
    pore: str | PoreValue = "dark"
    threshold: str | float | None = None
    shape: tuple[int, int, int] | None = None
    dtype: str | None = None
    header_bytes: int = 0
    byte_order: Literal["little", "big"] = "little"

    @property
    def kind(self) -> str:
        """``"tiff"``, ``"tiff-folder"``, ``"npy"`` or ``"raw"``."""
        if self.path.is_dir():
            return "tiff-folder"
        suffix = self.path.suffix.lower()
        return {".tif": "tiff", ".tiff": "tiff", ".npy": "npy", ".raw": "raw"}[suffix]


# ---------------------------------------------------------------- parsers
@accepts(
    Value(
        "path", allowed=f"an existing {', '.join(IMAGE_SUFFIXES)} file or a folder of .tif slices"
    )
)
def _image_path(ctx: Context, path: KeyPath, value: Any) -> Path:
    if not isinstance(value, str) or not value.strip():
        raise Invalid("expected a file path (.tif, .tiff, .npy, .raw or a folder of .tif slices)")
    p = Path(value).expanduser()
    if not p.is_absolute():
        p = (ctx.base_dir or Path.cwd()) / p
    p = p.resolve()
    if p.is_dir():
        if not any(q.suffix.lower() in (".tif", ".tiff") for q in p.iterdir()):
            raise Invalid(f"the folder holds no .tif/.tiff slices (looked in '{p}')")
        return p
    if p.suffix.lower() not in IMAGE_SUFFIXES:
        raise Invalid(f"must end in {', '.join(IMAGE_SUFFIXES)} (or name a folder of .tif slices)")
    if not p.is_file():
        raise Invalid(f"file not found (looked for '{p}')")
    return p


@accepts(Value("number", allowed="finite"))
def _number(ctx: Context, path: KeyPath, value: Any) -> float | int:
    if not is_number(value) or not math.isfinite(value):
        raise Invalid("expected a finite number (a grey value)")
    return value


PORE_VALUE = Section(
    PoreValue,
    (Field("value", _number, required=True, doc="The grey value of the pore voxels."),),
    doc="A labelled image: the voxels equal to `value` are pore, all others solid.",
)


@accepts(Value("`dark`, `bright` or a mapping", choices=("dark", "bright"), section=PORE_VALUE))
def _pore(ctx: Context, path: KeyPath, value: Any) -> Any:
    if isinstance(value, dict):
        return ctx.section(path, value, PORE_VALUE)
    if value not in ("dark", "bright"):
        raise Invalid("expected dark, bright or a mapping {value: <grey value>}")
    return value


@accepts(Value("`otsu` or a number", choices=("otsu",), allowed="a finite grey value"))
def _threshold(ctx: Context, path: KeyPath, value: Any) -> Any:
    if value == "otsu":
        return value
    if is_number(value) and math.isfinite(value):
        return value
    raise Invalid("expected otsu or a grey value (a number)")


def _raw_keys(v: dict[str, Any], given: Mapping[str, Any]) -> Iterator[tuple[str, str]]:
    p = v["path"]
    raw = not p.is_dir() and p.suffix.lower() == ".raw"
    if raw:
        for key in ("shape", "dtype"):
            if v.get(key) is None:
                yield (
                    key,
                    (
                        f"required for a .raw volume (give {key}: "
                        + (
                            "[z, y, x] voxel counts)"
                            if key == "shape"
                            else f"one of {', '.join(DTYPES)})"
                        )
                    ),
                )
    else:
        for key in ("shape", "dtype", "header_bytes", "byte_order"):
            if key in given:
                yield (
                    key,
                    (
                        "only for .raw volumes (TIFF and .npy files carry their own shape "
                        "and type); remove it"
                    ),
                )


def _pore_value_threshold(v: dict[str, Any], given: Mapping[str, Any]) -> Iterator[tuple[str, str]]:
    if isinstance(v["pore"], PoreValue) and v.get("threshold") is not None:
        yield (
            "threshold",
            (
                "cannot be used with pore: {value: ...} (the voxels equal to the "
                "value are pore); remove threshold or use pore: dark | bright"
            ),
        )


IMAGE = Section(
    ImageSource,
    (
        Field(
            "path",
            _image_path,
            required=True,
            doc="The 3-D image: a TIFF stack, a folder of 2-D TIFF slices (sorted by name: the "
            "z order), .npy or .raw; relative to the image config's folder.",
        ),
        Field(
            "voxel_size",
            quantity("length", gt=0.0),
            required=True,
            doc="Edge of the cubic voxels.",
        ),
        Field(
            "pore",
            _pore,
            doc="Which phase is pore: `dark` (grey value <= threshold), `bright` (> threshold), "
            "or the voxels of one `value`.",
        ),
        Field(
            "threshold",
            _threshold,
            nullable=True,
            doc="Grey value separating the phases, or `otsu`; `null`: only for binary images "
            "(two values) and `pore: {value}`.",
        ),
        Field(
            "shape",
            sequence(integer(ge=1), length=3, what="voxel counts [z, y, x]"),
            nullable=True,
            doc=".raw only (required there): the voxel counts of the file's axes.",
        ),
        Field(
            "dtype",
            choice(*DTYPES),
            nullable=True,
            doc=".raw only (required there): the element type.",
        ),
        Field(
            "header_bytes",
            integer(ge=0),
            doc=".raw only: bytes to skip at the start of the file.",
        ),
        Field("byte_order", choice("little", "big"), doc=".raw only: the byte order (endianness)."),
    ),
    checks=(
        Check(
            ("path",),
            _raw_keys,
            doc="a .raw volume needs `shape` and `dtype`; `shape`, `dtype`, `header_bytes` and "
            "`byte_order` are for .raw volumes only.",
        ),
        Check(
            ("pore",),
            _pore_value_threshold,
            doc="no `threshold` with `pore: {value}`.",
        ),
    ),
    doc="Where the image is, its voxel size and how it is binarised (file axes [z, y, x] are "
    "x = axis 2, y = axis 1, z = axis 0).",
)
