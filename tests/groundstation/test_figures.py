"""The figures: legends off the data, the k_max line, the error sign stated, the rates legible, a PID's
"sliding" named for what it is, and a figure that cannot be written a one-line error."""

import errno
import os

import matplotlib
import numpy as np
import pytest

from groundstation import figures
from sitl_iasmc.cli.common import OutputDirError
from sitl_iasmc.control import registry
from sitl_iasmc.params import load_params
from sitl_iasmc.sim import simulate


@pytest.fixture(scope="module")
def drawn(tmp_path_factory):
    """Every figure of two 2 s flights, as drawn (the module closes each after saving it), by file
    name; and the paths the figure functions returned."""
    p = load_params("paper-attitude", overrides=["scenario.duration_s=2"])
    recs = [simulate(p, c)[0] for c in ("iasmc", "smc")]
    out = tmp_path_factory.mktemp("figures")
    kept = {}

    def keeper(into):
        def keep(fig, path):
            into[path.name] = fig
            fig.set_dpi(100)
            fig.canvas.draw()  # laid out as savefig lays it out (the PNGs: integration/test_cli_sim, test_station)
            return path

        return keep

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(figures, "_save", keeper(kept))
        mp.setitem(figures.matplotlib.rcParams, "figure.max_open_warning", 0)
        paths = figures.flight_figures(recs[0], out, "iasmc", k_max=p.iasmc.k_max)
        paths += figures.flight_figures(recs[1], out, "smc")  # no k_max given
        paths += figures.ekf_figures(recs[0], out) + figures.comparison_figures(recs, out)
        yield p, recs, kept, paths
    for fig in kept.values():
        figures.plt.close(fig)


def _overlaps(a, b) -> bool:
    return a.x0 < b.x1 and b.x0 < a.x1 and a.y0 < b.y1 and b.y0 < a.y1


def test_every_figure_has_its_legend_off_the_data(drawn):
    _, _, kept, paths = drawn
    assert len(paths) == len(kept) == 9 + 9 + 3 + 3
    legends = 0
    for name, fig in kept.items():
        renderer = fig.canvas.get_renderer()
        for ax in fig.axes:
            legend = ax.get_legend()
            if legend is None:
                continue
            legends += 1
            box = legend.get_window_extent(renderer)
            for other in fig.axes:  # not over any plotting area of the figure, nor over its title
                assert not _overlaps(box, other.get_window_extent(renderer)), (name, legend.texts[0].get_text())
            if fig.get_suptitle():
                assert not _overlaps(box, fig._suptitle.get_window_extent(renderer)), name
    assert legends >= 18


def test_the_gains_figure_shows_k_max_per_axis_dashed(drawn):
    p, _, kept, _ = drawn
    ax = kept["fig10_gains_iasmc.png"].axes[0]
    bounds = [line for line in ax.get_lines() if line.get_label().startswith("k_max") and line.get_linestyle() != "-"]
    assert [line.get_label() for line in bounds] == ["k_max,p", "k_max,q", "k_max,r"]
    assert [float(np.unique(line.get_ydata())[0]) for line in bounds] == list(p.iasmc.k_max)
    assert ax.get_ylim()[1] > max(p.iasmc.k_max)  # in view
    assert not [line for line in kept["fig10_gains_smc.png"].axes[0].get_lines() if "k_max" in line.get_label()]


def test_error_plots_say_which_sign_the_error_has(drawn):
    _, recs, kept, _ = drawn
    for name in ("fig3_angle_errors_iasmc.png", "fig5_rate_errors_smc.png", "compare_angle_errors.png"):
        assert "e = desired - actual" in kept[name].get_suptitle(), name
    assert "estimate - truth" in kept["ekf_errors.png"].get_suptitle()
    # and the plotted sign is that one: desired - actual, wrapped, in degrees
    ax = kept["fig3_angle_errors_iasmc.png"].axes[2]
    rec = recs[0]
    np.testing.assert_allclose(
        ax.get_lines()[0].get_ydata(), np.degrees(figures.wrap(rec.eta_d[:, 2] - rec.eta_true[:, 2]))
    )


def test_the_rates_figure_shows_the_measured_rate_and_the_desired_thin_on_top(drawn):
    _, recs, kept, _ = drawn
    for name in ("fig4_rates_iasmc.png", "fig4_rates_smc.png"):
        for i, ax in enumerate(kept[name].axes):
            lines = {line.get_label(): (n, line) for n, line in enumerate(ax.get_lines())}
            (nm, measured), (nd, desired), (_, actual) = (lines[k] for k in ("measured (gyro)", "desired", "actual"))
            colours = {tuple(matplotlib.colors.to_rgba(line.get_color())[:3]) for line in (measured, desired, actual)}
            assert len(colours) == 3, name  # three colours, none of them a pale grey
            r, g, b = matplotlib.colors.to_rgb(measured.get_color())
            assert not (r == g == b), name
            assert measured.get_linewidth() > desired.get_linewidth() and (measured.get_alpha() or 1.0) == 1.0
            assert nd > nm and desired.get_linestyle() == "-"  # thin and solid, drawn over the measured
            np.testing.assert_allclose(
                measured.get_ydata(), np.degrees(recs[0 if "iasmc" in name else 1].rate_meas[:, i])
            )


def test_a_pids_sliding_figure_says_it_is_the_rate_error(tmp_path):
    p = load_params("paper-attitude", overrides=["scenario.duration_s=1"])
    rec = simulate(p, "pid")[0]
    kept = {}
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(figures, "_save", lambda fig, path: kept.setdefault(path.name, fig) and path)
        figures.flight_figures(rec, tmp_path, "pid")
    title = kept["fig9_sliding_pid.png"].get_suptitle()
    assert title == f"Fig. 9 - PID: ||s(t)||_2, s = {registry.get('pid').sliding}"  # its spec's word for it:
    assert "rate error" in title and "no sliding surface" in title  # 'the rate error w_d - w (rad/s): a PID has no ...'
    assert figures.sliding_meaning("pid") == registry.get("pid").sliding and figures.sliding_meaning("iasmc") is None
    for fig in kept.values():
        figures.plt.close(fig)


def test_the_sliding_figure_of_a_sliding_mode_is_its_surface(drawn):
    _, _, kept, _ = drawn
    assert kept["fig9_sliding_iasmc.png"].get_suptitle() == "Fig. 9 - Sliding-surface norm ||s(t)||_2 (IASMC)"


def _a_figure():
    fig, ax = figures.plt.subplots()
    ax.plot([0, 1], [0, 1])
    return fig


def test_a_figure_that_cannot_be_written_is_one_line_naming_it(tmp_path):
    (tmp_path / "fig2_angles.png").mkdir()  # a folder in the way: a real OSError from the file system
    with pytest.raises(figures.FigureError) as err:
        figures.save(_a_figure(), tmp_path / "fig2_angles.png")
    assert str(err.value) == f"cannot write the figure {tmp_path / 'fig2_angles.png'}: Is a directory"
    assert isinstance(err.value, OutputDirError)  # main() prints it in one line: `sitl-iasmc: error: ...`
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fig2_angles.png"]  # nothing half-written beside it


def test_a_full_disk_leaves_the_earlier_figure_and_no_half_png(tmp_path, monkeypatch):
    path = figures.save(_a_figure(), tmp_path / "fig3_angle_errors.png")
    before = path.read_bytes()

    def full(self, fname, **kw):
        with open(fname, "wb") as fh:
            fh.write(b"\x89PNG half")
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(fname))

    monkeypatch.setattr(figures.matplotlib.figure.Figure, "savefig", full)
    open_before = figures.plt.get_fignums()
    fig = _a_figure()
    with pytest.raises(figures.FigureError, match=r"fig3_angle_errors\.png: No space left on device$"):
        figures.save(fig, path)
    assert path.read_bytes() == before and sorted(p.name for p in tmp_path.iterdir()) == [path.name]
    assert figures.plt.get_fignums() == open_before  # closed all the same


def test_box_plots_of_flights_too_short_for_a_metric_leave_that_figure_out(tmp_path, monkeypatch):
    """A 2.5 s flight has no torque metrics after 3 s (null in metrics.json): its box plots are the angle
    ones; before, the null values reached matplotlib and the command ended in a traceback."""
    from sitl_iasmc.metrics import run_metrics

    p = load_params("paper-attitude", overrides=["scenario.duration_s=2.5"])
    runs = [run_metrics(simulate(p, c, s)[0]) for c in ("iasmc", "pid") for s in (1, 2)]
    assert runs[0]["torque"]["tv_nm_s"] == [None, None, None]
    monkeypatch.setattr(figures, "_save", figures.save)  # written, whatever the module's fixture keeps
    paths = figures.distribution_figures(runs, tmp_path)
    assert sorted(x.name for x in paths) == ["dist_angle_max.png", "dist_angle_rmse.png"]
    assert all(x.stat().st_size > 1000 for x in paths)


def test_a_sweeps_figures_are_written_the_same_way(tmp_path):
    from groundstation import sweep_figures

    (tmp_path / "sweep_dist_angle_rmse.png").mkdir()
    with pytest.raises(figures.FigureError, match="sweep_dist_angle_rmse.png: Is a directory$"):
        sweep_figures._save(_a_figure(), tmp_path / "sweep_dist_angle_rmse.png")
