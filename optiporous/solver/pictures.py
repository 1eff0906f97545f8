"""Pictures of a solve: the temperature field on the mid slice along the heat flow."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from optiporous.io import atomic_write_bytes

__all__ = ["plot_temperature"]


def plot_temperature(field: np.ndarray, axis: str, path: Path, title: str = "") -> None:
    """PNG of the temperature (K) on the mid slice containing the heat-flow axis."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    a = "xyz".index(axis)
    other = [b for b in range(3) if b != a]
    cut = other[0]  # slice normal to the first side axis
    sl = np.take(field, field.shape[cut] // 2, axis=cut)  # axes: the two remaining, in order
    rem = [b for b in range(3) if b != cut]
    img = sl if rem[0] == a else sl.T  # rows = heat-flow axis
    fig, ax = plt.subplots(figsize=(5.2, 4.4))
    im = ax.imshow(
        img - 273.15, origin="lower", cmap="inferno", aspect="equal", interpolation="nearest"
    )
    side = "xyz"[rem[1] if rem[0] == a else rem[0]]
    ax.set_xlabel(f"{side} (particles)")
    ax.set_ylabel(f"{axis} (particles): hot plate at 0")
    ax.set_title(title or f"temperature, mid {'xyz'[cut]} slice", fontsize=9)
    fig.colorbar(im, ax=ax, label="T (°C)")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    atomic_write_bytes(Path(path), buf.getvalue())
