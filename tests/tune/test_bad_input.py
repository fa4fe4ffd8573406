"""Bad input to `sitl-iasmc tune`: one line each, exit status 2, before any flight (no cluster starts:
these run in-process and would otherwise start Dask workers)."""

import pytest

from sitl_iasmc.cli import main
from sitl_iasmc.params import ParamError
from sitl_iasmc.tune import spec as S

SHORT = ["--set", "scenario.duration_s=4"]


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (
            ["--controller", "iasmc", "--gains", "lamda"],
            "unknown gain 'lamda' of the iasmc tuner (did you mean lambda?",
        ),
        (
            ["--controller", "iasmc", "--gains", "lambda=20:50"],
            "the bounds of lambda, [20, 50] 1/s (log), exclude the start",
        ),
        (
            ["--controller", "iasmc", "--set", "iasmc.gamma=5000"],
            "the bounds of gamma, [0.01, 1000] 1/s^2 (log), exclude the start",
        ),
        (
            ["--controller", "iasmc", "--max-tv", "0.6,0.6"],
            "--max-tv 0.6,0.6: expected three numbers R,P,Y (roll, pitch, yaw), got 2",
        ),
        (
            ["--controller", "iasmc", "--max-tv", "0.6,-0.6,1.2"],
            "the pitch limit must be a number > 0 N m/s (got -0.6)",
        ),
        (["--controller", "iasmc", "--max-tv", "a,b,c"], "expected three numbers R,P,Y in N m/s"),
        (
            ["--controller", "iasmc", "--budget", "100", "--seeds", "10"],
            "--budget 100 is below one generation: 12 candidates x 10 seeds = 120 flights",
        ),
        (["--controller", "smc", "--seeds", "0"], "--seeds must be >= 1 (got 0)"),
        (
            ["--controller", "smc", "--validate-seed", "15"],
            "the validation seeds 15-514 overlap the training seeds 1-20",
        ),
        (
            ["--controller", "smc", "--optimiser", "cma", "--population", "1"],
            "--population must be >= 2 for cma (got 1)",
        ),
        (["--controller", "smc", "--optimiser", "de", "--population", "4"], "--population must be >= 5 for de (got 4)"),
        (["--controller", "nope"], "unknown controller 'nope' (known: iasmc, smc, pid, esmc"),
        (["--controller", "smc", "--workers", "0"], "--workers must be >= 1 (got 0)"),
        (["--controller", "smc", "--set", "smc.kk=1"], "unknown key smc.kk"),
        (
            ["--controller", "smc", "--uncertainty", "paper-attitude"],
            "paper-attitude.toml has no [uncertainty] section",
        ),
        (["--controller", "smc", "--uncertainty", "nowhere.toml"], "neither a scenario"),
        (
            ["--controller", "smc", "--uncertainty", "paper-attitude-robust", "--budget", "98", "--seeds", "1"],
            "9 candidates x 1 seeds + 10 extremes of the uncertainty set = 99 flights",
        ),
    ],
)
def test_one_line_before_any_flight(argv, needle, capsys, tmp_path):
    code = main(["tune", *argv, "--out", str(tmp_path / "t")])
    err = capsys.readouterr().err.strip().splitlines()
    errors = [line for line in err if not line.startswith("sitl-iasmc: warning:")]
    assert code == 2 and len(errors) == 1 and errors[0].startswith("sitl-iasmc tune: error: ")
    assert needle in errors[0]
    assert not (tmp_path / "t" / "history.parquet").exists()


def test_flights_too_short_for_the_torque_metrics_are_refused():
    with pytest.raises(ParamError, match=r"scenario.duration_s = 3 s: the tuner's torque metrics start at 3 s"):
        S.resolve("smc", "paper-attitude", None, ["scenario.duration_s=3"], None, 2, None, 2, None, 100, None)


def test_a_budget_of_exactly_one_generation_is_enough():
    s = S.resolve("smc", "paper-attitude", None, SHORT[1:], None, 2, None, 2, None, 18, None)
    assert s.population == 9 and s.generations == 1 and s.per_generation == 18


def test_resume_names_the_first_difference():
    a = S.resolve("smc", "paper-attitude", None, SHORT[1:], None, 2, None, 2, None, 100, None)
    b = S.resolve("smc", "paper-attitude", None, SHORT[1:], None, 3, None, 2, None, 100, None)
    c = S.resolve(
        "smc", "paper-attitude", None, [*SHORT[1:], "actuator.delay_s=0.01"], None, 2, None, 2, None, 100, None
    )
    d = S.resolve("smc", "paper-attitude", None, SHORT[1:], None, 2, None, 2, "0.5,0.6,1.2", 100, None)
    assert S.difference(a.identity(), a.identity()) is None
    assert S.difference(a.identity(), b.identity()) == "seeds.count: 2 there, 3 here"
    assert S.difference(a.identity(), c.identity()) == "params.actuator.delay_s: 0.008 there, 0.01 here"
    assert S.difference(a.identity(), d.identity()) == "max_tv_nm_s: [0.6, 0.6, 1.2] there, [0.5, 0.6, 1.2] here"
    # the budget is not part of a run's identity: a resume may give more
    e = S.resolve("smc", "paper-attitude", None, SHORT[1:], None, 2, None, 2, None, 1000, None)
    assert S.difference(a.identity(), e.identity()) is None


def test_the_defaults_reference_takes_the_scenarios_gains(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[iasmc]\nlambda_per_s = 1.0\nk_max = 0.5\nk_init = 0.05\n[outer_loop]\nkp = 1.0\n")
    s = S.resolve("iasmc", "paper-attitude", str(bad), SHORT[1:], None, 2, None, 2, None, 1000, None)
    assert s.start.iasmc.lambda_per_s == (1.0, 1.0, 1.0) and s.start.outer_loop.kp == (1.0, 1.0, 1.0)
    assert s.defaults.iasmc.lambda_per_s == (8.0, 8.0, 10.0) and s.defaults.iasmc.k_max == (2.0, 2.0, 3.0)
    assert s.defaults.outer_loop.kp == (6.0, 6.0, 8.0)
    assert s.defaults.scenario.duration_s == 4.0  # what is not tuned stays the run's
