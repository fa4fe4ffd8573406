"""The figures: legends off the data, the k_max line, the error sign stated."""

import numpy as np
import pytest

from groundstation import figures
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
