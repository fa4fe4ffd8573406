"""The margin search on analytic functions: it finds a threshold to within its resolution, says when the
cap was never lost, brackets in one round, and narrows a few points a round."""

import math

import pytest

from sitl_iasmc.margins.search import Search, grid_size, run


def threshold(t):
    """keeps control below t (inclusive), loses it above: a monotone verdict."""
    return lambda v: v <= t + 1e-12


def threshold_down(t):
    return lambda v: v >= t - 1e-12


@pytest.mark.parametrize("t", [0.0081, 0.0085, 0.0137, 0.02, 0.0333, 0.0612, 0.0999])
def test_finds_the_threshold_within_the_resolution(t):
    s = run(Search(0.008, 0.1, 0.0005), threshold(t))
    assert s.done and not s.capped
    assert s.margin <= t < s.margin + 0.0005 + 1e-12
    assert s.lost_at == pytest.approx(s.margin + 0.0005)
    assert s.rounds <= 5  # one bracketing round, then quartering 92 ms down to 0.5 ms


def test_a_threshold_below_the_first_step_leaves_the_nominal_as_the_margin():
    s = run(Search(0.008, 0.1, 0.0005), threshold(0.0082))
    assert s.margin == 0.008 and s.lost_at == 0.0085 and not s.capped


def test_reports_capped_when_never_lost():
    s = run(Search(0.0, 0.05, 1e-4), lambda _v: True)
    assert s.done and s.capped and s.margin == 0.05 and s.lost_at is None
    assert s.rounds == 1 and s.flown()[-1] == 0.05  # the ladder's last point is the cap


def test_searches_down():
    for t in (0.21, 0.37, 0.5, 0.93):
        s = run(Search(1.0, 0.2, 0.02, direction=-1), threshold_down(t))
        assert s.direction == -1 and not s.capped
        assert s.margin - 0.02 - 1e-12 < t <= s.margin
    s = run(Search(1.0, 0.2, 0.02, direction=-1), lambda _v: True)
    assert s.capped and s.margin == 0.2


def test_the_margin_is_monotone_in_the_threshold():
    ts = [0.008 + 0.0913 * i / 97 for i in range(98)]
    margins = [run(Search(0.008, 0.1, 0.0005), threshold(t)).margin for t in ts]
    assert margins == sorted(margins)
    assert all(abs(m - t) < 0.0005 + 1e-12 for m, t in zip(margins, ts))


def test_the_ladder_brackets_in_one_round_and_bisection_takes_three_points_a_round():
    s = Search(0.008, 0.1, 0.0005)
    assert s.steps == 184
    first = s.proposals()
    assert len(first) == 6 and first[-1] == 0.1 and first[0] == pytest.approx(0.011)
    s.record({v: v < 0.03 for v in first})
    assert (s.margin, s.lost_at) == (0.0195, 0.031)
    second = s.proposals()
    assert len(second) == 3 and all(0.0195 < v < 0.031 for v in second)
    flown = set(first)
    while not s.done:
        props = s.proposals()
        assert not flown & set(props), "a value is never flown twice"
        flown |= set(props)
        s.record({v: v < 0.03 for v in props})
    assert s.margin == 0.0295 and len(flown) <= 6 + 3 * 4


def test_a_nonmonotone_verdict_gives_the_first_loss_going_out():
    # lost in a band 0.025-0.05 only, kept again beyond (the ladder flies 0.031 and 0.054): the margin is
    # where the band starts, not beyond it
    s = run(Search(0.008, 0.1, 0.0005), lambda v: not (0.025 <= v <= 0.05))
    assert s.margin == 0.0245 and s.lost_at == 0.025 and not s.capped
    # a band narrower than the ladder's step there is not seen: the search says so in its docstring
    assert run(Search(0.008, 0.1, 0.0005), lambda v: not (0.02 <= v <= 0.025)).capped


def test_values_lie_on_the_grid_and_never_pass_the_cap():
    s = Search(0.0123, 0.1, 0.0005)
    assert s.steps == grid_size(0.0123, 0.1, 0.0005) == 175 and s.top <= 0.1
    run(s, threshold(0.05))
    assert all(math.isclose((v - 0.0123) / 0.0005, round((v - 0.0123) / 0.0005), abs_tol=1e-6) for v in s.flown())
    assert repr(Search(0.008, 0.1, 0.0005).value(11)) == "0.0135"


def test_a_nominal_at_or_past_the_cap_has_nothing_to_fly():
    s = Search(0.2, 0.1, 0.0005)  # (searching up)
    assert s.steps == 0 and s.done and s.capped and s.proposals() == []


def test_a_missing_verdict_is_an_error():
    s = Search(0.0, 0.1, 0.001)
    with pytest.raises(ValueError, match="no verdict"):
        s.record({})
    with pytest.raises(ValueError, match="direction"):
        Search(1.0, 0.2, 0.02, direction=0)
    with pytest.raises(ValueError, match="resolution"):
        Search(0.0, 0.1, 0.0)


@pytest.mark.parametrize("steps", [0, 1, 2, 3, 7, 32, 33, 100, 199, 1000])
def test_most_values_bounds_what_the_search_flies_whatever_the_threshold(steps):
    """What sizes a margins run before it flies (in this process or on a cluster): never less than the
    search then flies, and not far above it (a bound of 3x would send small runs to a cluster)."""
    most = Search(0.0, float(steps), 1.0).most_values()
    flown = []
    for t in range(-1, steps + 2):
        s = run(Search(0.0, float(steps), 1.0), threshold(t))
        assert len(s.tried) <= most, (steps, t, len(s.tried), most)
        flown.append(len(s.tried))
    assert most == 0 if steps == 0 else most <= 2 * max(flown), (most, flown)
