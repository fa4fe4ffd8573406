"""The paper's section-3 claims judged flight by flight (pure: rows in, verdicts out).

sitl_iasmc/claims.py judges a run's claims on the mean over its seeds; a sweep asks for the share of
flights where each claim holds. The thresholds are claims.check's (a test holds the two to the same
verdict on single flights). A row is a flight's results.parquet row: metric columns named by their
metrics.json path, 3-lists split as .roll, .pitch, .yaw. A verdict is True, False, or None where the
claim does not apply (the adaptive-gain bound to a controller without the IASMC's adaptation); a
flight that lost control (flight.lost_control, sitl_iasmc/metrics.py) or diverged holds no claim.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from sitl_iasmc.metrics import ANGLE_BAND_DEG

AXES = ("roll", "pitch", "yaw")

SETTLE_BY_S = 1.5  # "within +-0.5 deg after 1-1.5 s"
ANGLE_RMS_BELOW_DEG = 1.0
RATE_RMS_BAND_DEG_S = (10.0, 15.0)
SLIDING_PEAK_BAND = (2.5, 5.0)  # "from ~3.6"
SLIDING_LATE_SHARE = 0.1  # "to ~0": the mean after 3 s below a tenth of the peak
EFFORT_BELOW_NM = 0.02
GAIN_SLACK = 1e-12
CHATTER_RATIO = 3.0  # "significant chattering reduction": SMC/IASMC torque TV at least 3x
ADAPTIVE = "iasmc"  # the controller whose gains adapt up to iasmc.k_max
CLASSICAL = "smc"  # the one the chattering claim compares it with


@dataclass(frozen=True)
class PerFlight:
    name: str  # short id: summary.csv's `claim:NAME`
    claim: str
    paper: str
    short: str  # a table header
    judge: Callable[[Mapping[str, Any], str, Sequence[float]], bool | None]


def _axes(row: Mapping[str, Any], column: str) -> list[float]:
    return [math.nan if row.get(f"{column}.{a}") is None else float(row[f"{column}.{a}"]) for a in AXES]


def _num(row: Mapping[str, Any], column: str) -> float:
    v = row.get(column)
    return math.nan if v is None else float(v)


def _settle(row, controller, k_max):  # noqa: ARG001
    return all(t <= SETTLE_BY_S for t in _axes(row, "angles.settle_0p5deg_s"))  # never settled: nan, False


def _angle_rms(row, controller, k_max):  # noqa: ARG001
    return all(v < ANGLE_RMS_BELOW_DEG for v in _axes(row, "angles.rmse_after_2s_deg"))


def _rate_rms(row, controller, k_max):  # noqa: ARG001
    lo, hi = RATE_RMS_BAND_DEG_S
    return all(lo <= v <= hi for v in _axes(row, "rates.rmse_deg_s"))


def _sliding(row, controller, k_max):  # noqa: ARG001
    peak, late = _num(row, "sliding.norm_peak"), _num(row, "sliding.norm_mean_after_3s")
    return SLIDING_PEAK_BAND[0] <= peak <= SLIDING_PEAK_BAND[1] and late < SLIDING_LATE_SHARE * peak


def _effort(row, controller, k_max):  # noqa: ARG001
    return _num(row, "torque.effort_mean_after_3s_nm") < EFFORT_BELOW_NM


def _gains(row, controller, k_max):
    if controller != ADAPTIVE:
        return None
    seen = _axes(row, "gains.k_max_seen")
    return all(math.isfinite(k) and k <= m + GAIN_SLACK for k, m in zip(seen, k_max))


CLAIMS = (
    PerFlight(
        "settle",
        f"angle errors within +-{ANGLE_BAND_DEG:g} deg after the transient",
        "after 1-1.5 s",
        f"|e| < {ANGLE_BAND_DEG:g} deg from 1.5 s",
        _settle,
    ),
    PerFlight("angle_rms", "angle RMS error", "below 1 deg", "angle RMS < 1 deg", _angle_rms),
    PerFlight("rate_rms", "body-rate RMS error", "10-15 deg/s", "rate RMS 10-15 deg/s", _rate_rms),
    PerFlight(
        "sliding", "sliding-surface norm ||s|| falls to ~0", "from ~3.6 to ~0 in 3-4 s", "||s|| ~3.6 -> ~0", _sliding
    ),
    PerFlight("effort", "control effort after convergence", "below 0.02 N m", "effort < 0.02 N m", _effort),
    PerFlight("gains", "adaptive gains k_i bounded", "no gain explosion", "k_i <= k_max", _gains),
)
CHATTER = (
    "chatter",
    "IASMC chatters less than classical SMC",
    "significant chattering reduction",
    "SMC/IASMC TV >= 3",
)


def diverged(row: Mapping[str, Any]) -> bool:
    return bool(row.get("flight.diverged"))


def lost_control(row: Mapping[str, Any]) -> bool:
    """Lost control, or diverged (which is lost control too; rows from before the rule have no column)."""
    return bool(row.get("flight.lost_control")) or diverged(row)


def judge(row: Mapping[str, Any], controller: str, k_max: Sequence[float]) -> dict[str, bool | None]:
    """Each per-flight claim's verdict for one flight (k_max: that flight's iasmc.k_max)."""
    out = {}
    for c in CLAIMS:
        verdict = c.judge(row, controller, k_max)
        out[c.name] = verdict if verdict is None or not lost_control(row) else False
    return out


def chatter(iasmc_row: Mapping[str, Any], smc_row: Mapping[str, Any] | None) -> bool | None:
    """The SMC/IASMC torque total variation ratio of one seed at one grid point, on every axis; None
    without that seed's SMC flight."""
    if smc_row is None:
        return None
    if lost_control(iasmc_row) or lost_control(smc_row):
        return False
    smc, ias = _axes(smc_row, "torque.tv_nm_s"), _axes(iasmc_row, "torque.tv_nm_s")
    ratios = [s / i if i else (math.inf if s > 0 else math.nan) for s, i in zip(smc, ias)]  # as numpy divides
    return all(r >= CHATTER_RATIO for r in ratios)
