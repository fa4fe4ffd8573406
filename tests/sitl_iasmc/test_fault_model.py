"""The fault model (link/faults.py): the spec grammar and what each fault does to datagrams."""

import numpy as np
import pytest

from sitl_iasmc.link.faults import REORDER_MAX_S, FaultPlan, FaultSpec, FaultSpecError, models, parse_plan


def test_a_spec_sets_both_directions_and_a_prefix_one():
    plan = parse_plan("loss=0.2,dup=0.01,reorder=0.01,delay_ms=10,jitter_ms=5,seed=1,back.loss=0.3")
    assert plan.seed == 1
    assert plan.fwd == FaultSpec(loss=0.2, dup=0.01, reorder=0.01, delay_ms=10, jitter_ms=5)
    assert plan.back.loss == 0.3 and plan.back.delay_ms == 10
    assert parse_plan("") == FaultPlan()


@pytest.mark.parametrize(
    "spec, words",
    [
        ("los=0.2", "key 'los' is unknown"),
        ("loss=1.5", "loss=1.5: a probability must be within 0..1"),
        ("loss", "expected KEY=VALUE"),
        ("delay_ms=abc", "delay_ms='abc': expected a number"),
        ("side.loss=0.1", "key 'side.loss' is unknown"),
        ("seed=x", "seed='x': expected an integer"),
    ],
)
def test_a_bad_spec_names_what_is_wrong(spec, words):
    with pytest.raises(FaultSpecError) as exc:
        parse_plan(spec)
    assert words in str(exc.value)


def _run(spec: FaultSpec, n: int = 20_000, seed: int = 3, gap_s: float = 0.001):
    model = models(FaultPlan(spec, spec, seed))["fwd"]
    out = []
    for i in range(n):
        out += model.admit(i.to_bytes(4, "big") + b"payload", i * gap_s)
    out += model.release_held(n * gap_s)
    return model, out


def test_loss_dup_and_corruption_happen_at_their_rates_and_are_counted():
    model, out = _run(FaultSpec(loss=0.2, dup=0.05, corrupt=0.1))
    c = model.counts
    assert c.received == 20_000
    assert abs(c.dropped / c.received - 0.2) < 0.015
    assert abs(c.duplicated / (c.received - c.dropped) - 0.05) < 0.01
    assert abs(c.corrupted / (c.received - c.dropped) - 0.1) < 0.015
    assert len(out) == c.received - c.dropped + c.duplicated
    # a corrupted datagram differs from its original in exactly one byte
    originals = {i.to_bytes(4, "big") + b"payload" for i in range(20_000)}
    damaged = [d for _, d in out if d not in originals]
    assert 0 < len(damaged) <= c.corrupted + c.duplicated
    for d in damaged[:200]:
        i = int.from_bytes(d[:4], "big")
        diffs = sum(a != b for a, b in zip(d, i.to_bytes(4, "big") + b"payload"))
        assert diffs == 1 or i >= 20_000  # (a corrupted index byte names another datagram)


def test_the_same_seed_gives_the_same_faults_and_another_seed_other_ones():
    a = _run(FaultSpec(loss=0.2, dup=0.01, reorder=0.02, corrupt=0.01, jitter_ms=2), seed=5)[1]
    b = _run(FaultSpec(loss=0.2, dup=0.01, reorder=0.02, corrupt=0.01, jitter_ms=2), seed=5)[1]
    c = _run(FaultSpec(loss=0.2, dup=0.01, reorder=0.02, corrupt=0.01, jitter_ms=2), seed=6)[1]
    assert a == b and a != c


def test_a_reordered_datagram_leaves_right_after_the_next_one():
    model, out = _run(FaultSpec(reorder=0.05), n=2000)
    order = [int.from_bytes(d[:4], "big") for _, d in sorted(out, key=lambda x: x[0])]
    assert sorted(order) == list(range(2000))  # nothing lost
    swaps = [(i, j) for i, j in zip(order, order[1:]) if j < i]
    assert len(swaps) == model.counts.reordered > 50
    assert all(i - j == 1 for i, j in swaps)


def test_a_held_datagram_goes_out_after_at_most_reorder_max_s_when_nothing_follows():
    model = models(FaultPlan(FaultSpec(reorder=1.0), FaultSpec(), 0))["fwd"]
    assert model.admit(b"x", 0.0) == []
    assert model.release_held(REORDER_MAX_S / 2, force=False) == []
    assert model.release_held(REORDER_MAX_S, force=False) == [(REORDER_MAX_S, b"x")]


def test_delay_and_jitter_stay_within_their_bounds():
    model, out = _run(FaultSpec(delay_ms=10, jitter_ms=5), n=5000)
    lags = np.array([at - int.from_bytes(d[:4], "big") * 0.001 for at, d in out])
    assert lags.min() >= 0.005 - 1e-9 and lags.max() <= 0.015 + 1e-9
    assert abs(lags.mean() - 0.010) < 0.0003
    assert model.counts.delayed == 5000
