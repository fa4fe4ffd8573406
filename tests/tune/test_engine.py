"""The tuning loop on a Dask cluster inside this process (threads, in-process transport: no sockets):
it improves on a deliberately bad start, is deterministic (two runs; one worker or two), a diverged
candidate is scored and counted, and a run continued from its history ends as an uninterrupted one."""

import numpy as np
import pytest

from sitl_iasmc.tune import engine, history
from sitl_iasmc.tune import spec as S

SHORT = ["scenario.duration_s=4"]


@pytest.fixture(scope="module", params=[1, 2], ids=["1 worker", "2 workers"])
def flyer(request):
    from distributed import Client, LocalCluster

    lc = LocalCluster(n_workers=request.param, threads_per_worker=1, processes=False, dashboard_address="127.0.0.1:0")
    c = Client(lc, set_as_default=False)
    assert c.scheduler.address.startswith("inproc://")
    yield lambda token: engine.dask_flyer(c, token, request.param)
    c.close()
    lc.close()


def bad_start(tmp_path):
    """A slow outer loop and a soft surface: the IASMC tracks to about a degree."""
    bad = tmp_path / "bad.toml"
    bad.write_text("[outer_loop]\nkp = [1.0, 1.0, 1.0]\nkd = [0.5, 0.5, 0.5]\n[iasmc]\nlambda_per_s = 2.0\n")
    return str(bad)


def spec(tmp_path, budget=96, optimiser="de", gains="lambda,kp,kd", **kw):
    return S.resolve(
        "iasmc", "paper-attitude", bad_start(tmp_path), SHORT, 1, 4, 101, 4, None, budget, gains, optimiser, 6, 1, **kw
    )


def rows_of(cands, sp):
    return [history.row(c, sp.space) for c in cands]


def test_a_small_budget_improves_on_a_bad_start_and_validates(tmp_path, flyer):
    sp = spec(tmp_path)
    t = engine.Tuner(sp, flyer("improve"))
    result = t.run()
    t.validate(result)
    assert [c.role for c in result.history[:2]] == ["start", "defaults"]
    assert len([c for c in result.history if c.role == "search"]) == 4 * 6  # 96 flights / (6 x 4)
    assert result.best.score.feasible
    assert result.best.score.objective < 0.5 * result.start.score.objective
    v = result.validation
    assert set(v) == {"best", "start", "defaults"} and all(s.flights == 4 for s in v.values())
    assert v["best"].objective < 0.5 * v["start"].objective  # on seeds the search never saw
    assert result.record["name"] == "de" and result.record["iterations"] == 4
    assert t.flown == 2 * 4 + 96 + 3 * 4


def test_two_runs_and_one_or_two_workers_give_the_same_history(tmp_path, flyer):
    a = engine.Tuner(spec(tmp_path, budget=48), flyer("det-a")).run()
    b = engine.Tuner(spec(tmp_path, budget=48), flyer("det-b")).run()
    ra, rb = rows_of(a.history, spec(tmp_path)), rows_of(b.history, spec(tmp_path))
    assert ra == rb
    # the same as the other worker count's (kept from that parametrisation's run)
    key = "one-or-two-workers"
    seen = pytest.tune_histories = getattr(pytest, "tune_histories", {})
    if key in seen:
        assert seen[key] == ra
    seen[key] = ra


def test_continuing_from_the_history_ends_as_an_uninterrupted_run(tmp_path, flyer):
    full = engine.Tuner(spec(tmp_path, budget=96), flyer("full")).run()
    # the first two generations, written as the CLI writes them, then a larger budget continues
    saved = []
    engine.Tuner(spec(tmp_path, budget=48), flyer("part"), on_generation=lambda h: saved.append(list(h))).run()
    history.write(tmp_path, saved[-1], spec(tmp_path).space)
    flown = []

    def counting(token):
        fly = flyer(token)

        def f(params, seeds, controller, tag):
            flown.append(tag)
            return fly(params, seeds, controller, tag)

        return f

    resumed = engine.Tuner(spec(tmp_path, budget=96), counting("resumed"), history.read(tmp_path)).run()
    assert flown == ["g3", "g4"]  # the references and generations 1-2 came from the history
    assert rows_of(resumed.history, spec(tmp_path)) == rows_of(full.history, spec(tmp_path))
    assert resumed.best.values == full.best.values


def test_an_interrupted_generation_is_flown_again_on_resume(tmp_path, flyer):
    full = engine.Tuner(spec(tmp_path, budget=72), flyer("int-full")).run()
    saved = []
    fly = flyer("int-a")

    def dies_in_generation_2(params, seeds, controller, tag):
        if tag == "g2":
            raise KeyboardInterrupt
        return fly(params, seeds, controller, tag)

    with pytest.raises(KeyboardInterrupt):
        engine.Tuner(
            spec(tmp_path, budget=72), dies_in_generation_2, on_generation=lambda h: saved.append(list(h))
        ).run()
    assert [c.generation for c in saved[-1]][-1] == 1
    history.write(tmp_path, saved[-1], spec(tmp_path).space)
    resumed = engine.Tuner(spec(tmp_path, budget=72), flyer("int-b"), history.read(tmp_path)).run()
    assert rows_of(resumed.history, spec(tmp_path)) == rows_of(full.history, spec(tmp_path))


def test_a_history_of_another_run_is_refused(tmp_path, flyer):
    engine.Tuner(
        spec(tmp_path, budget=24),
        flyer("other-a"),
        on_generation=lambda h: history.write(tmp_path, h, spec(tmp_path).space),
    ).run()
    rows = history.read(tmp_path)
    for r in rows:
        if r["generation"] == 1:
            r["u.kp.rp"] = 0.123  # not what the optimiser asks
    with pytest.raises(engine.TuneError, match="generation 1 asks other candidates than the history holds"):
        engine.Tuner(spec(tmp_path, budget=24), flyer("other-b"), rows).run()


def test_a_diverging_candidate_is_scored_and_counted(tmp_path, flyer):
    # a heavy vehicle with a long delay and the authority to spin: a PID rate P above ~300 /s tumbles
    wild = ["actuator.delay_s=0.02", "airframe.mass_kg=10", "actuator.torque_limit_nm=20", "rotor.speed_max_rad_s=5000"]
    sp = S.resolve("pid", "paper-attitude", None, [*SHORT, *wild], 1, 2, 101, 0, None, 24, "P=1:3000", "de", 6, 3)
    result = engine.Tuner(sp, flyer("div")).run()
    diverged = [c for c in result.history if c.score.diverged]
    assert diverged, "no candidate diverged: the test no longer covers divergence"
    assert all(not c.score.feasible and c.score.score == 1.0e9 for c in diverged)
    assert result.best.score.diverged == 0 and np.isfinite(result.best.score.objective)


def test_over_an_uncertainty_set_each_candidate_also_flies_its_extremes(tmp_path, flyer):
    """tune over an [uncertainty] set: the candidates fly a drawn vehicle per seed and the set's extremes
    (each key at each end). The nominal-tuned IASMC keeps control on its draw (seed 6: 2.2 ms of motor lag)
    but not at the set's slow end (30 ms): it ranks as a candidate that lost control."""
    from sitl_iasmc.params import uncertainty_items

    robust = uncertainty_items("paper-attitude-robust")
    assert len(robust) == 6 and robust[0] == "uncertainty.enabled=true"
    sp = S.resolve("iasmc", "paper-attitude", None, [*SHORT, *robust], 1, 2, 101, 2, None, 72, "lambda", "de", 6, 1)
    assert len(sp.extremes) == 10 and sp.per_generation == 6 * (2 + 10)
    assert ("rotor.motor_time_constant_s", "high", 0.025) in sp.extremes

    lag = ["uncertainty.rotor.motor_time_constant_s=uniform(0, 0.03)"]
    sp = S.resolve("iasmc", "paper-attitude-tuned", None, [*SHORT, *lag], 6, 1, 101, 1, None, 18, "lambda", "de", 6, 1)
    assert [e[:2] for e in sp.extremes] == [
        ("rotor.motor_time_constant_s", "low"),
        ("rotor.motor_time_constant_s", "high"),
    ]
    t = engine.Tuner(sp, flyer("extremes"))
    start, _ = t.references()
    assert t.flown == 1 + 2  # the start on its seed and the two extremes
    assert (
        start.score.lost_control == 1 and not start.score.feasible and start.score.score > engine.objective.LOST_CONTROL
    )
    assert start.score.flights == 3 and start.score.objective < 0.3  # its draw alone flies well (the means)
