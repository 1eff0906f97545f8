"""Study plots: the bounds are the Hashin-Shtrikman formulas, the y-range follows the data,
angles are shown in degrees, and a key with one value gets no plot."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from optiporous.study import plots

KS, KG = 0.3952, 0.0262


def test_hashin_shtrikman_bounds():
    lo, hi = plots.hashin_shtrikman(np.array([0.0, 0.6, 1.0]), KG, KS)
    assert lo[0] == pytest.approx(KS) and hi[0] == pytest.approx(KS)  # all solid
    assert lo[2] == pytest.approx(KG) and hi[2] == pytest.approx(KG)  # all gas
    assert 1e3 * lo[1] == pytest.approx(64.9, abs=0.05) and 1e3 * hi[1] == pytest.approx(
        142.3, abs=0.05
    )
    # the lower bound is the Maxwell-Eucken form with gas as the matrix: a second formula
    p = 0.6
    me = KG * (2 * KG + KS - 2 * (1 - p) * (KG - KS)) / (2 * KG + KS + (1 - p) * (KG - KS))
    assert lo[1] == pytest.approx(me, rel=1e-12)


def test_angles_in_degrees_lengths_in_micrometres():
    assert plots.axis_label("geometry.pores.orientation.polar") == (
        "geometry.pores.orientation.polar (deg)",
        pytest.approx(180 / np.pi),
    )
    assert plots.axis_label("solver.resolution") == ("solver.resolution (µm)", 1e6)
    assert plots.axis_label("geometry.pores.expansion") == ("geometry.pores.expansion", 1.0)


def _rows(keys: dict[str, list]) -> pd.DataFrame:
    n = len(next(iter(keys.values())))
    k = 0.06 + 0.01 * np.arange(n)
    return pd.DataFrame(
        {
            **keys,
            "replicate": 0,
            "k_eff_W_mK": k,
            "k_conduction_W_mK": 0.9 * k,
            "porosity": 0.75,
            "open_cell_fraction": 0.9,
            "status": "ok",
        }
    )


def test_a_single_valued_key_gets_no_plot(tmp_path):
    df = _rows(
        {
            "geometry.pores.asphericity": [1.5] * 3,
            "geometry.pores.orientation.polar": [0.0, 0.5, 1.0],
        }
    )
    written = plots.plot_results(df, list(df.columns[:2]), tmp_path, "t", KG, KS)
    assert [p.name for p in written] == ["polar.png"] and (tmp_path / "polar.png").exists()
    assert plots.plot_results(df.iloc[:1], list(df.columns[:2]), tmp_path / "one") == []


def test_the_k_axis_spans_the_data_and_names_the_lines_off_scale():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    ax.plot([0, 1], [60.0, 95.0])
    d = pd.DataFrame({"_x": [0.0, 1.0], "porosity": [0.75, 0.75]})
    plots._draw_bounds(ax, d, "geometry.pores.expansion", KG, KS)
    lo, hi = ax.get_ylim()
    assert 50 < lo < 60 and 95 < hi < 100  # a 60 -> 95 trend fills the axis
    assert "k_gas = 26.2, k_solid = 395.2 mW/m/K (off scale)" == ax.get_title()
    fig2, ax2 = plt.subplots()
    ax2.plot([0.3, 0.85], [240.0, 50.0])
    d2 = pd.DataFrame({"_x": [0.3, 0.85], "porosity": [0.3, 0.85]})
    plots._draw_bounds(ax2, d2, "geometry.pores.porosity", KG, KS)
    assert ax2.get_ylim()[1] >= 1e3 * plots.hashin_shtrikman(0.3, KG, KS)[1]  # the band is shown
    plt.close("all")
