"""Tests of slabtrack.report.plots: files written, images non-empty, units on every axis."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from slabtrack.report import plots

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _check_png(path):
    import matplotlib.image as mpimg

    assert path.is_file() and path.stat().st_size > 1000
    assert path.read_bytes()[:8] == PNG_SIGNATURE
    img = mpimg.imread(path)
    assert img.ndim == 3 and img.shape[0] > 100 and img.shape[1] > 100
    assert np.ptp(img[..., :3]) > 0  # not a blank canvas


def _labels(fig):
    return [(ax.get_xlabel(), ax.get_ylabel()) for ax in fig.axes]


def test_plot_histogram_writes_png_with_units(tmp_path):
    x = np.random.default_rng(0).normal(1.2e-3, 1e-4, 500)
    x[3] = np.nan
    path = tmp_path / "h" / "rail.png"
    fig = plots.plot_histogram(x, name="max rail deflection", units="m", path=path)
    _check_png(path)
    ax = fig.axes[0]
    assert "[m]" in ax.get_xlabel() and "max rail deflection" in ax.get_xlabel()
    assert "[1/m]" in ax.get_ylabel()
    texts = [t.get_text() for t in ax.get_legend().get_texts()]
    assert any(t.startswith("normal") and "p =" in t for t in texts)
    assert any("lognormal" in t for t in texts)
    assert "1 failed" in ax.get_title()
    # the histogram is a density: bar areas sum to one
    bars = ax.patches
    area = sum(b.get_width() * b.get_height() for b in bars)
    assert area == pytest.approx(1.0, rel=1e-6)


def test_plot_histogram_without_path_and_degenerate_inputs(tmp_path):
    fig = plots.plot_histogram([np.nan, np.nan], name="x", units="N")
    assert fig.axes[0].get_xlabel() == "x [N]"
    fig = plots.plot_histogram(np.full(20, 3.0), name="const", units="", path=tmp_path / "c.png")
    assert "[1]" in fig.axes[0].get_xlabel()
    assert (tmp_path / "c.png").stat().st_size > 0
    # mixed-sign data: no lognormal curve, compound unit in parentheses
    fig = plots.plot_histogram(np.random.default_rng(1).normal(0, 1, 100), name="M", units="N m")
    assert fig.axes[0].get_ylabel().endswith("[1/(N m)]")
    assert not any("lognormal" in t.get_text() for t in fig.axes[0].get_legend().get_texts())


def test_plot_convergence_two_panels_with_units(tmp_path):
    x = np.random.default_rng(2).normal(4.5e4, 3e3, 800)
    path = tmp_path / "conv.png"
    fig = plots.plot_convergence(x, name="max rail moment", units="N m", path=path)
    _check_png(path)
    assert len(fig.axes) == 2
    (xm, ym), (xc, yc) = _labels(fig)
    assert "[N m]" in ym and "mean" in ym
    assert "CoV" in yc and "[1]" in yc
    assert "[1]" in xm and "[1]" in xc and "N" in xc
    # the plotted running CoV ends at the full-sample CoV
    line = [ln for ln in fig.axes[1].get_lines() if ln.get_label() == "running CoV"][0]
    assert line.get_ydata()[-1] == pytest.approx(np.std(x, ddof=1) / np.mean(x), rel=1e-10)


def test_plot_all_writes_two_figures_per_variable(tmp_path):
    rng = np.random.default_rng(3)
    n = 300
    failed = np.zeros(n, dtype=bool)
    failed[0] = True
    ds = xr.Dataset(
        {"carbody acc/peak": ("sample", rng.lognormal(0, 0.3, n), {"units": "m/s^2"}),
         "all_nan": ("sample", np.full(n, np.nan), {"units": "N"}),
         "failed": ("sample", failed),
         "time_grid": ("t", np.arange(5.0))},
    )
    out = plots.plot_all(ds, tmp_path / "figs")
    names = [p.name for p in out]
    assert names == ["carbody_acc_peak_hist.png", "carbody_acc_peak_convergence.png",
                     "all_nan_hist.png", "all_nan_convergence.png"]
    for p in out:
        _check_png(p)
    sub = plots.plot_all(ds, tmp_path / "one", variables=["all_nan"])
    assert len(sub) == 2


def test_no_pyplot_figures_are_left_open():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    before = len(plt.get_fignums())
    for _ in range(3):
        plots.plot_histogram(np.arange(50.0) + 1, name="x", units="m")
        plots.plot_convergence(np.arange(50.0) + 1, name="x", units="m")
    assert len(plt.get_fignums()) == before


def test_run_figures_irregularity_psd_and_contact_force(tmp_path):
    import slabtrack
    from slabtrack.report.plots import plot_contact_force, plot_irregularity

    cfg = {"track": {"length": 10.0, "extension": 15.0}, "solver": {"dt": 2e-4},
           "irregularity": {"spectrum": "german_low", "wavelength_min": 1.0, "wavelength_max": 20.0}}
    ds = slabtrack.simulate(cfg)
    fig = plot_irregularity(ds, tmp_path / "irr.png", spectrum="german_low", band=(1.0, 20.0))
    assert "[m²/(rad/m)]" in fig.axes[1].get_ylabel() and len(fig.axes[1].lines) == 2
    fig = plot_contact_force(ds, tmp_path / "f.png")
    assert "[kN]" in fig.axes[0].get_ylabel() and len(fig.axes[0].lines) == 5
    assert (tmp_path / "irr.png").stat().st_size > 1000 and (tmp_path / "f.png").stat().st_size > 1000
