"""The search space: scales and their round trip, how a candidate becomes parameters, --gains."""

import math

import pytest

from sitl_iasmc.params import ParamError, load_params
from sitl_iasmc.tune import space


@pytest.mark.parametrize("controller", list(space.GAINS))
def test_unit_cube_round_trips_and_ends_at_the_bounds(controller):
    for g in space.GAINS[controller]:
        for v in (g.lo, g.hi, math.sqrt(max(g.lo, 1e-6) * g.hi)):
            assert g.from_unit(g.to_unit(v)) == pytest.approx(v, rel=1e-12, abs=1e-15)
        assert g.from_unit(0.0) == g.lo and g.from_unit(1.0) == g.hi
        assert g.from_unit(-3.0) == g.lo and g.from_unit(7.0) == g.hi  # clipped, never past a bound


def test_log0_reaches_zero_and_is_logarithmic_above_its_knee():
    phi = next(g for g in space.GAINS["smc"] if g.name == "phi")
    assert phi.scale == "log0" and phi.from_unit(0.0) == 0.0
    # well above the knee, equal steps in u are (nearly) equal ratios
    u = [phi.to_unit(v) for v in (0.01, 0.1, 1.0)]
    assert u[1] - u[0] == pytest.approx(u[2] - u[1], rel=0.05)


def test_a_candidate_ties_pitch_to_roll_and_keeps_k_init_below_k_max(paper):
    sp = space.resolve("iasmc", None)
    values = sp.values_of(paper)
    assert values["lambda.rp"] == 8.0 and values["lambda.y"] == 10.0 and values["k_init.rp"] == pytest.approx(0.1)
    values.update({"lambda.rp": 30.0, "k_max.rp": 0.5, "k_init.rp": 1.0, "kp.y": 20.0})
    p = sp.apply(paper, values)
    assert p.iasmc.lambda_per_s == (30.0, 30.0, 10.0)
    assert p.iasmc.k_init[:2] == (0.5, 0.5) and p.iasmc.k_max[:2] == (0.5, 0.5)
    assert p.outer_loop.kp == (6.0, 6.0, 20.0)
    assert p.smc == paper.smc and p.pid == paper.pid  # other sections untouched


def test_esmc_k_sets_k_init_and_k_max_together(paper):
    sp = space.resolve("esmc", "k")
    p = sp.apply(paper, {"k.rp": 0.1, "k.y": 0.2})
    assert p.esmc.k_init == p.esmc.k_max == (0.1, 0.1, 0.2)


def test_pid_d_cutoff_is_one_scalar(paper):
    sp = space.resolve("pid", "D_cutoff")
    assert sp.dims == ("D_cutoff",)
    assert sp.apply(paper, {"D_cutoff": 12.5}).pid.d_cutoff_hz == 12.5


def test_gains_narrow_the_space_in_the_table_order_and_take_bounds():
    sp = space.resolve("iasmc", "kd,lambda=1:50")
    assert [g.name for g in sp.gains] == ["lambda", "kd"]
    lam = sp.gains[0]
    assert (lam.lo, lam.hi, lam.scale) == (1.0, 50.0, "log")
    assert space.resolve("smc", "phi=0:0.2").gains[0].scale == "log0"  # a bound at 0 keeps the log0 scale


@pytest.mark.parametrize(
    ("controller", "flag", "needle"),
    [
        ("iasmc", "lamda", "unknown gain 'lamda' of the iasmc tuner (did you mean lambda?"),
        ("pid", "d", "did you mean D?"),
        ("pid", "D_cutof", "did you mean D_cutoff?"),
        ("smc", "gamma", "known: lambda, phi, k"),
        ("iasmc", "kp,kp", "kp is given twice"),
        ("iasmc", "kp=5", "expected kp=LO:HI"),
        ("iasmc", "kp=5:1", "0 <= LO < HI"),
        ("iasmc", "kp=-1:5", "0 <= LO < HI"),
        ("iasmc", "k_init=0.1:2", "HI must be <= 1"),
        ("iasmc", "kp,", "an empty name"),
        ("nope", None, "unknown controller 'nope' (known: iasmc, smc, pid, esmc"),
    ],
)
def test_bad_gains_are_one_line(controller, flag, needle):
    with pytest.raises(ParamError) as err:
        space.resolve(controller, flag)
    assert needle in str(err.value) and "\n" not in str(err.value)


def test_bounds_that_exclude_the_start_are_refused(paper):
    with pytest.raises(ParamError) as err:
        space.check_start(space.resolve("iasmc", "lambda=10:50"), paper)
    msg = str(err.value)
    assert "the bounds of lambda, [10, 50] 1/s (log), exclude the start iasmc.lambda_per_s (roll) = 8" in msg
    assert "--gains lambda=LO:HI" in msg and "\n" not in msg
    wild = load_params("paper-attitude", None, ["outer_loop.kd=[2,2,50]"])
    with pytest.raises(ParamError, match=r"exclude the start outer_loop.kd \(yaw\) = 50"):
        space.check_start(space.resolve("iasmc", None), wild)


def test_start_notes_when_pitch_differs_from_roll():
    p = load_params("paper-attitude", None, ["iasmc.lambda_per_s=[8,9,10]"])
    notes = space.check_start(space.resolve("iasmc", "lambda"), p)
    assert notes == [
        "iasmc.lambda_per_s: pitch (9) differs from roll (8); the tuner gives them one value, starting from roll's"
    ]
