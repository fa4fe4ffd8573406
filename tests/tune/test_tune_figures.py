"""The tuning figures from a made-up history: every candidate kind (feasible, over the limit, diverged),
with and without a separate defaults reference, and a history where nothing is feasible."""

import math

from groundstation import tune_figures
from sitl_iasmc.tune import spec as S
from sitl_iasmc.tune.engine import Candidate, Result
from sitl_iasmc.tune.objective import Score


def score(obj, tv, diverged=0):
    if diverged:
        nan3 = (math.nan,) * 3
        return Score(1e9, math.nan, False, diverged, 4, nan3, nan3, nan3, math.nan)
    feasible = all(t <= lim for t, lim in zip(tv, S.MAX_TV))
    return Score(obj if feasible else 100 + obj, obj, feasible, 0, 4, (obj,) * 3, (3 * obj,) * 3, tv, 0.02)


def result(spec, scores, defaults=True):
    cands = [Candidate(0, 0, "start", {}, [], spec.start, score(0.4, (0.2, 0.2, 0.6)))]
    if defaults:
        cands.append(Candidate(0, 1, "defaults", {}, [], spec.start, score(0.35, (0.3, 0.3, 0.7))))
    cands += [
        Candidate(1 + i // spec.population, i % spec.population, "search", {}, [], spec.start, s)
        for i, s in enumerate(scores)
    ]
    best = min(cands, key=lambda c: c.score.score)
    return Result(best, cands[0], cands[1] if defaults else None, cands, {"name": "de"})


def test_figures_are_drawn_for_every_kind_of_candidate(tmp_path):
    spec = S.resolve("smc", "paper-attitude", None, ["scenario.duration_s=4"], None, 4, None, 2, None, 72, None)
    scores = [score(0.1 + 0.01 * i, (0.1 * (i % 9), 0.5, 1.0)) for i in range(16)] + [
        score(0, (0, 0, 0), diverged=2)
    ] * 2
    for defaults in (True, False):
        paths = tune_figures.figures(spec, result(spec, scores, defaults), tmp_path)
        assert [p.name for p in paths] == ["tune_convergence.png", "tune_front.png"]
        assert all(p.stat().st_size > 10_000 for p in paths)
    over = [score(0.2, (1.0, 1.0, 2.0))] * 18  # nothing feasible: no best-so-far line, still drawn
    assert all(p.stat().st_size > 10_000 for p in tune_figures.figures(spec, result(spec, over), tmp_path))
