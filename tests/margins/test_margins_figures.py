"""What the margins figure draws, from a made-up margins.json document (no flights, no pixels): each
value's RMSE over its nominal on the worst axis, the lost values, the margin, and y ticks that read apart."""

import math

import pytest

from groundstation import margins_figures as mf


def rmse(r, p, y):
    return {"roll": r, "pitch": p, "yaw": y}


def flown(value, r, p, y, lost=0):
    return {"value": value, "rmse_deg": rmse(r, p, y), "lost_control": lost}


DOC = {
    "scenario": "made-up",
    "seeds": {"count": 2},
    "bound": 2.0,
    "controllers": ["iasmc", "pid"],
    "perturbations": {"delay": {"label": "actuator delay", "key": "truth.actuator.delay_s", "unit": "s"}},
    "margins": {
        "iasmc": {
            # yaw's RMSE is the largest, but roll passes the bound first: the worst ratio is roll's
            "nominal": {"rmse_deg": rmse(0.1, 0.1, 1.0), "lost_control": 0},
            "perturbations": {
                "delay": {
                    "nominal": 0.008,
                    "margin": 0.010,
                    "limited_by": "rmse_bound",
                    "flown": [
                        flown(0.012, None, None, None, lost=2),  # diverged: no RMSE
                        flown(0.010, 0.15, 0.1, 1.1),
                        flown(0.011, 0.25, 0.12, 1.2),
                    ],
                }
            },
        },
        "pid": {
            "nominal": {"rmse_deg": rmse(0.2, 0.2, 0.3), "lost_control": 0},
            "perturbations": {
                "delay": {
                    "nominal": 0.008,
                    "margin": 0.009,
                    "limited_by": "lost_control",
                    "flown": [flown(0.009, 0.2, 0.2, 0.3), flown(0.010, 0.3, 0.9, 0.3, lost=1)],
                }
            },
        },
    },
}


def test_each_value_is_its_worst_axis_ratio_to_the_nominal():
    iasmc, pid = mf.series(DOC, "delay")
    assert [x for x, _, _ in iasmc.points] == [0.008, 0.010, 0.011, 0.012]
    ratios = [y for _, y, _ in iasmc.points]
    assert ratios[:3] == pytest.approx([1.0, 1.5, 2.5]) and math.isnan(ratios[3])  # roll's, not yaw's 1.2
    assert [bad for *_, bad in iasmc.points] == [False, False, False, True]
    assert (iasmc.margin, iasmc.margin_ratio, iasmc.limited_by) == (0.010, pytest.approx(1.5), "rmse_bound")
    assert [y for _, y, _ in pid.points] == pytest.approx([1.0, 1.0, 4.5])  # pitch 0.9 / 0.2
    assert [bad for *_, bad in pid.points] == [False, False, True]


@pytest.mark.parametrize("ratios", [[1.0, 1.0001, 1.0002], [1.0, 2.5], [0.5, 1.0, 30.0], [1.0, 5e3]])
def test_the_range_holds_one_and_the_bound_and_the_tick_labels_read_apart(ratios):
    lo, hi = mf.ratio_limits([*ratios, math.nan], 2.0)
    assert lo < min(1.0, *ratios) and hi > max(2.0, *ratios)
    ticks, labels = mf.ratio_ticks(lo, hi, 2.0)
    assert 1.0 in ticks and 2.0 in ticks and all(lo <= t <= hi for t in ticks)
    assert len(set(labels)) == len(labels) == len(ticks) and 3 <= len(ticks) <= 12
    assert all(float(label) == pytest.approx(t, rel=0.01) and "e" not in label for t, label in zip(ticks, labels))


def test_labels_take_the_digits_they_need():
    assert mf._labels([0.1675, 0.168, 0.1685]) == ["0.1675", "0.168", "0.1685"]
    assert mf._labels([1.0, 1.5, 2.0]) == ["1", "1.5", "2"]
    assert mf._labels([1.0, 2.0, 10.0, 100.0, 500.0]) == ["1", "2", "10", "100", "500"]  # not 1e+02


def test_the_figure_draws(tmp_path):
    path = mf.figure(DOC, tmp_path / "m.png")
    assert path.stat().st_size > 5_000
