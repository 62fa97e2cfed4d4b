"""Figures: one journal column (85 mm), no text below 7 pt, the right data, png/pdf/svg."""
import re
import struct

import numpy as np
import pytest

pytest.importorskip("matplotlib", reason="the figures need matplotlib (the plots extra, "
                    "which .ci/run installs)")

from railtrack.cli import main  # noqa: E402
from railtrack.plots import figure_builders, plot_study, save, style  # noqa: E402
from railtrack.frequency.receptance import rail_receptance  # noqa: E402
from railtrack.frequency.spectra import band_spectra  # noqa: E402

WIDTH_MM = 85.0


def texts(fig):
    """Text artists a drawing of the figure shows (tick labels of the ticks in view)."""
    from matplotlib.text import Text
    fig.canvas.draw()
    hidden = set()
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            drawn = set(axis._update_ticks())
            for tick in axis.get_major_ticks() + axis.get_minor_ticks():
                if tick not in drawn:
                    hidden.update((id(tick.label1), id(tick.label2)))
    return [t for t in fig.findobj(Text) if t.get_visible() and t.get_text().strip()
            and id(t) not in hidden]


def png_size_mm(path):
    """(width, height) in mm from the PNG's IHDR and pHYs chunks."""
    data = path.read_bytes()
    w, h = struct.unpack(">II", data[16:24])
    i = data.index(b"pHYs")
    ppx, ppy, unit = struct.unpack(">IIB", data[i + 4:i + 13])
    assert unit == 1  # pixels per metre
    return w / ppx * 1e3, h / ppy * 1e3


def pdf_size_mm(path):
    box = re.search(rb"/MediaBox\s*\[\s*0 0 ([\d.]+) ([\d.]+)", path.read_bytes())
    return float(box[1]) / 72 * 25.4, float(box[2]) / 72 * 25.4


def svg_size_mm(path):
    text = path.read_text()
    w = re.search(r'<svg[^>]*width="([\d.]+)pt"', text)[1]
    h = re.search(r'<svg[^>]*height="([\d.]+)pt"', text)[1]
    return float(w) / 72 * 25.4, float(h) / 72 * 25.4


@pytest.fixture(scope="module")
def drawn(params):
    """Every paper figure, built once: name -> (fig, smallest text pt, caption)."""
    out = {}
    with style():
        for name, build in figure_builders().items():
            fig = build(params)
            shown = texts(fig)
            r = fig.canvas.get_renderer()
            W, H = fig.bbox.width, fig.bbox.height
            outside = [t.get_text() for t in shown if not (
                (bb := t.get_window_extent(r)).x0 >= -1 and bb.x1 <= W + 1 and bb.y0 >= -1
                and bb.y1 <= H + 1)]
            out[name] = (fig, min(t.get_fontsize() for t in shown),
                         fig._suptitle.get_text() if fig._suptitle else "", outside)
    yield out
    import matplotlib.pyplot as plt
    plt.close("all")


def test_every_paper_figure_is_one_column_and_legible(drawn):
    assert len(drawn) == 11
    for name, (fig, smallest, caption, _) in drawn.items():
        w_mm = fig.get_figwidth() * 25.4
        assert w_mm == pytest.approx(WIDTH_MM, rel=1e-12), name
        assert 50 <= fig.get_figheight() * 25.4 <= 180, name
        assert smallest >= 7.0, f"{name}: smallest text {smallest} pt"
        assert caption, f"{name}: no caption"
        if name.startswith(("fig12", "fig14", "fig15", "fig16", "fig17", "fig18")):
            assert ("damping" in caption or "undamped" in caption) and "kN" in caption, \
                f"{name}: {caption!r}"
        if name.startswith(("fig17", "fig18")):
            assert "km/h" in caption and "roughness" in caption, f"{name}: {caption!r}"


def test_text_stays_inside_the_figure(drawn):
    for name, (_, _, _, outside) in drawn.items():
        assert not outside, f"{name}: text outside the figure: {outside}"


def line(ax, label):
    (ln,) = [ln for ln in ax.get_lines() if ln.get_label() == label]
    return ln


def test_receptance_figure_data_magnitude_difference_phase(drawn, params):
    fig = drawn["fig15_receptance_hysteretic"][0]
    mag, diff, phase = fig.axes[:3]
    f = line(mag, "soft").get_xdata()
    a = {n: rail_receptance(params, n, f, "hysteretic").alpha for n in ("soft", "medium")}
    assert np.array_equal(line(mag, "soft").get_ydata(), np.abs(a["soft"]))
    want = 20 * np.log10(np.abs(a["soft"]) / np.abs(a["medium"]))
    np.testing.assert_allclose(line(diff, "soft - medium").get_ydata(), want, rtol=1e-12, atol=0)
    want = np.arctan2(a["soft"].imag, a["soft"].real) * 180 / np.pi
    np.testing.assert_allclose(line(phase, "soft").get_ydata(), want, rtol=1e-12, atol=0)


def test_band_spectra_figure_in_db_re_iso_1683(drawn, params):
    fig = drawn["fig17_band_spectra"][0]
    wheel, rail, force = fig.axes[:3]
    s = band_spectra(params, "stiff")
    x = line(wheel, "stiff").get_xdata()
    np.testing.assert_allclose(x, 1000 * 10 ** (np.arange(-20, 1) / 10), rtol=1e-12, atol=0)
    for ax, v, ref, unit in ((wheel, s.wheel_velocity_rms, 1e-9, "m/s"),
                             (rail, s.rail_velocity_rms, 1e-9, "m/s"),
                             (force, s.contact_force_rms, 1e-6, "N")):
        np.testing.assert_allclose(line(ax, "stiff").get_ydata(), 20 * np.log10(v / ref),
                                   rtol=1e-12, atol=0)
        assert f"dB re {ref:.0e}".replace("e-0", "e-") + f" {unit}" in ax.get_ylabel()
    labels = [t.get_text() for t in force.get_xticklabels()]
    assert labels == ["16", "31.5", "63", "125", "250", "500", "1000"]
    titles = [ax.get_title() for ax in fig.axes[:3]]
    assert len(set(titles)) == 3


@pytest.mark.parametrize("fmt,size", [("png", png_size_mm), ("pdf", pdf_size_mm),
                                      ("svg", svg_size_mm)])
def test_formats_have_the_physical_size(params, tmp_path, fmt, size):
    with style():
        fig = figure_builders()["fig09_equivalent_law"](params)
        h_mm = fig.get_figheight() * 25.4
        path = save(fig, tmp_path / f"f.{fmt}")
    w, h = size(path)
    assert w == pytest.approx(WIDTH_MM, rel=2e-3) and h == pytest.approx(h_mm, rel=2e-3), (w, h)
    assert list(tmp_path.iterdir()) == [path]


def test_study_plot_shows_the_percentile_band(tmp_path):
    c = 1000 * 10 ** (np.arange(-20, 1) / 10)
    one = np.ones_like(c)
    summary = {"band_centre": c}
    for q, ref in (("wheel_velocity_rms", 1e-9), ("rail_velocity_rms", 1e-9),
                   ("contact_force_rms", 1e-6)):
        summary.update({f"{q}_p5": 0.5e3 * ref * one, f"{q}_p50": 1e3 * ref * one,
                        f"{q}_p95": 2e3 * ref * one, f"{q}_sens_elastic_db": 0.1 * one,
                        f"{q}_sens_rigid_db": one, f"{q}_spread_db": 12.04 * one})
    import matplotlib.pyplot as plt
    captured = {}
    real_close = plt.close
    plt.close = lambda fig=None: captured.setdefault("fig", fig)
    try:
        path = plot_study(summary, tmp_path / "s.png", caption="2 pads; hysteretic damping")
    finally:
        plt.close = real_close
    fig = captured["fig"]
    assert min(t.get_fontsize() for t in texts(fig)) >= 7.0
    ax = fig.axes[0]
    band = ax.collections[0]
    verts = band.get_paths()[0].vertices
    assert band.get_alpha() >= 0.2
    lo, hi = verts[:, 1].min(), verts[:, 1].max()
    six = 20 * np.log10(2)
    assert lo == pytest.approx(-six, rel=1e-12) and hi == pytest.approx(six, rel=1e-12)
    assert png_size_mm(path)[0] == pytest.approx(WIDTH_MM, rel=2e-3)
    real_close(fig)


def test_figures_cli_rejects_an_unknown_format(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["figures", "--out", str(tmp_path / "f"), "--format", "bmp"])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and "--format" in err and "png" in err, err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "f").exists()
