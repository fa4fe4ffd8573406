"""The paper's section-3 claims, checked against measured metrics. Pure: runs in, rows out.

Each row says what the paper claims, what these runs measured, and a verdict: `reproduced`,
`contradicted` or `n/a`, with the reason where the two disagree. Every reason is computed from the
runs and their parameters (is k_max binding, how much of the angle error is the EKF's own, the
disturbance against the switching torque, ...), so another run gives another reason. Values are
stacked into (runs, axes) arrays once, so hundreds of seeds cost what one does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from sitl_iasmc.metrics import stack
from sitl_iasmc.params import Params
from sitl_iasmc.reference import HarmonicReference

AXES = ("roll", "pitch", "yaw")


@dataclass(frozen=True)
class Claim:
    claim: str
    paper: str
    measured: str
    verdict: str  # reproduced | contradicted | n/a
    why: str = ""


def _fmt(v: np.ndarray, digits: int = 2) -> str:
    return "[" + ", ".join("never" if math.isnan(x) else f"{x:.{digits}f}" for x in np.atleast_1d(v)) + "]"


def _pct(v: np.ndarray) -> str:
    return "[" + ", ".join("-" if not math.isfinite(x) else f"{100 * x:.0f}" for x in np.atleast_1d(v)) + "] %"


def _axes(mask: np.ndarray) -> str:
    return ", ".join(a for a, m in zip(AXES, mask) if m)


def _seeds(n: int) -> str:
    return f" (mean of {n} seeds)" if n > 1 else ""


def settle_text(settle: np.ndarray) -> str:
    """Per axis: the mean settle time of the seeds that settle, and how many never do."""
    never = np.isnan(settle)
    n = len(settle)
    parts = []
    for i in range(settle.shape[1]):
        k = int(never[:, i].sum())
        if k == n:
            parts.append("never")
        else:
            mean = float(settle[~never[:, i], i].mean())
            parts.append(f"{mean:.2f}" + (f" ({k} of {n} seeds never)" if k else ""))
    return "[" + ", ".join(parts) + "]"


class _Runs:
    """The IASMC runs' metrics as arrays, and the parameters they flew with."""

    def __init__(self, runs: list[dict[str, Any]], params: Params):
        self.n = len(runs)
        self.params = params
        self.k_max = np.asarray(params.iasmc.k_max, dtype=float)
        inertia = np.asarray(params.airframe.inertia_kg_m2, dtype=float)
        self.k_scale = inertia if params.iasmc.k_unit == "rad_s2" else np.ones(3)  # switching torque per k
        dist = params.disturbance
        self.sigma_nm = np.asarray(dist.sigma_nm, dtype=float) * (dist.model != "none")
        self.settle = stack(runs, "angles", "settle_0p5deg_s")
        self.max_after = stack(runs, "angles", "max_abs_after_2s_deg")
        self.track_rms = stack(runs, "angles", "rmse_after_2s_deg")
        self.ekf_rms = stack(runs, "ekf", "rmse_deg")
        self.k_seen = stack(runs, "gains", "k_max_seen")
        self.k_final = stack(runs, "gains", "k_final")
        self.duration_s = np.array([r["duration_s"] for r in runs], dtype=float)

    def tracking_why(self) -> str:
        """Why the angle error is what it is: the gain bound, the disturbance, the estimator."""
        parts = []
        at_max = self.k_seen >= self.k_max * (1 - 1e-9)  # k is clamped at exactly k_max
        if at_max.any():
            counts = ", ".join(f"{a} in {int(c)} of {self.n} seeds" for a, c in zip(AXES, at_max.sum(axis=0)) if c)
            parts.append(f"k_max binds: k reaches it ({counts})")
        else:
            parts.append(
                f"k_max does not bind: k peaks at {_pct(self.k_seen.mean(axis=0) / self.k_max)} of it and ends at "
                f"{_pct(self.k_final.mean(axis=0) / self.k_max)}"
            )
        switch_end = self.k_scale * self.k_final.mean(axis=0)
        if self.sigma_nm.any():
            parts.append(
                f"the switching torque ends at {_fmt(switch_end, 3)} N m, {_pct(switch_end / self.sigma_nm)} of "
                f"the disturbance sigma (at k_max {_fmt(self.k_scale * self.k_max, 3)} N m)"
            )
        else:
            parts.append("no disturbance acts")
        track = self.track_rms.mean(axis=0)
        if self.params.scenario.attitude_feedback == "truth":
            parts.append("the true attitude is fed back: no estimator error in the loop")
        else:
            ekf = self.ekf_rms.mean(axis=0)
            parts.append(
                f"the EKF's own error (RMS {_fmt(ekf, 3)} deg) is {_pct(ekf / track)} of the tracking error after "
                "2 s: the loop tracks the estimate"
            )
        return "; ".join(parts)


def check(runs: list[dict[str, Any]], params: Params) -> list[Claim]:
    """Claims for the IASMC runs among `runs` (each value the mean over their seeds), with the SMC's
    runs for the chattering claim (paired by seed)."""
    ias = [r for r in runs if r["controller"] == "iasmc"]
    if not ias:
        return []
    c = _Runs(ias, params)
    rows = [_band(c), _rms(c), _rates(ias, c), _sliding(ias, c), _effort(ias, c), _gains(c), _estimator(ias, params)]
    smc = [r for r in runs if r["controller"] == "smc"]
    if smc:
        rows.append(_chatter(ias, smc))
    return rows


def _verdict(ok: bool) -> str:
    return "reproduced" if ok else "contradicted"


def _band(c: _Runs) -> Claim:
    # every seed must settle, and on average by 1.5 s; a seed that never settles is counted as never
    never = np.isnan(c.settle)
    ok = bool(not never.any() and np.all(c.settle.mean(axis=0) <= 1.5))
    return Claim(
        "angle errors within +-0.5 deg after the transient",
        "after 1-1.5 s",
        f"stays within from t = {settle_text(c.settle)} s; max |e| after 2 s {_fmt(c.max_after.mean(axis=0))} deg"
        + _seeds(c.n),
        _verdict(ok),
        "" if ok else c.tracking_why(),
    )


def _rms(c: _Runs) -> Claim:
    rms = c.track_rms.mean(axis=0)
    ok = bool(np.all(rms < 1.0))
    return Claim(
        "angle RMS error",
        "below 1 deg",
        f"{_fmt(rms, 3)} deg after 2 s{_seeds(c.n)}",
        _verdict(ok),
        "" if ok else c.tracking_why(),
    )


def _rates(ias: list[dict[str, Any]], c: _Runs) -> Claim:
    rate_all, rate_after = stack(ias, "rates", "rmse_deg_s"), stack(ias, "rates", "rmse_after_2s_deg_s")
    rate = rate_all.mean(axis=0)
    ok = bool(np.all((rate >= 10.0) & (rate <= 15.0)))
    why = ""
    if not ok:
        # mean square over the run = (2 s x the first 2 s' + (T - 2 s) x the rest's) / T
        t = c.duration_s[:, None]
        first_share = 1.0 - (t - 2.0) * rate_after**2 / (t * rate_all**2)
        low, high = rate < 10.0, rate > 15.0
        side = "lower" if low.all() else "higher" if high.all() else f"outside the band on {_axes(low | high)}"
        why = (
            f"ours is {side}: {_pct(first_share.mean(axis=0))} of the rate error's energy is in the first 2 s "
            f"(the transient); after it the RMS is {_fmt(rate_after.mean(axis=0))} deg/s"
        )
    return Claim(
        "body-rate RMS error",
        "10-15 deg/s",
        f"{_fmt(rate)} deg/s over the run{_seeds(c.n)}",
        _verdict(ok),
        why,
    )


def _sliding(ias: list[dict[str, Any]], c: _Runs) -> Claim:
    peak = float(stack(ias, "sliding", "norm_peak", 1).mean())
    late = float(stack(ias, "sliding", "norm_mean_after_3s", 1).mean())
    peak_ok, late_ok = 2.5 <= peak <= 5.0, late < 0.1 * peak
    why = []
    if not peak_ok:
        p = c.params
        sp = HarmonicReference(p.reference).at(0.0)
        angle0 = np.degrees(sp.eta) - np.asarray(p.initial.attitude_deg)
        rate0 = np.degrees(sp.rates) - np.asarray(p.initial.rates_deg_s)
        why.append(
            f"the peak follows the initial error, which the paper does not state: this run starts "
            f"{_fmt(angle0, 1)} deg and {_fmt(rate0, 1)} deg/s off its reference"
        )
    if not late_ok:
        why.append(f"||s|| after 3 s is still {late / peak:.0%} of its peak")
    return Claim(
        "sliding-surface norm ||s|| falls to ~0",
        "from ~3.6 to ~0 in 3-4 s",
        f"peak {peak:.2f} rad/s, mean after 3 s {late:.3f} rad/s{_seeds(c.n)}",
        _verdict(peak_ok and late_ok),
        "; ".join(why),
    )


def _effort(ias: list[dict[str, Any]], c: _Runs) -> Claim:
    effort = float(stack(ias, "torque", "effort_mean_after_3s_nm", 1).mean())
    floor = float(np.sqrt(np.sum(c.sigma_nm**2)))
    ok = effort < 0.02
    why = ""
    if not ok:
        why = (
            f"the disturbance torque has RMS norm {floor:.4f} N m (sigma {_fmt(c.sigma_nm, 3)} N m) and the "
            f"effort is {effort / floor:.0%} of it: rejecting it takes torque of that order"
            if floor > 0
            else "no disturbance acts: the effort is what tracking the reference takes"
        )
    return Claim(
        "control effort after convergence",
        "below 0.02 N m",
        f"mean ||tau|| {effort:.4f} N m after 3 s{_seeds(c.n)}",
        _verdict(ok),
        why,
    )


def _gains(c: _Runs) -> Claim:
    over = ~(c.k_seen <= c.k_max + 1e-12)  # NaN (a diverged run) counts as over
    ok = not over.any()
    return Claim(
        "adaptive gains k_i bounded",
        "no gain explosion",
        f"max {_fmt(c.k_seen.mean(axis=0))}, final {_fmt(c.k_final.mean(axis=0))} (k_max {_fmt(c.k_max, 1)})"
        + _seeds(c.n),
        _verdict(ok),
        "" if ok else f"k exceeds k_max on {_axes(over.any(axis=0))} in {int(over.any(axis=1).sum())} of {c.n} seeds",
    )


def _estimator(ias: list[dict[str, Any]], params: Params) -> Claim:
    """The paper's EKF study is of a gyro with bias and drift; without either, integrating the gyro alone
    only accumulates white noise and may well beat an EKF that pulls it toward noisy measurements."""
    n = len(ias)
    s = params.sensors
    if not any(b != 0.0 for b in (*s.gyro_bias_rad_s, *s.gyro_bias_walk_rad_s_sqrt_s)):
        return Claim(
            "the EKF estimates attitude better than gyro-only integration",
            "EKF errors well below gyro-only",
            "this scenario's gyro has no bias and no drift",
            "n/a",
            "the paper's EKF claim is for a biased, drifting gyro: compare the EKF and gyro-only RMSE rows of"
            " sitl-iasmc sim --scenario paper-ekf",
        )
    ekf, gyro = stack(ias, "ekf", "rmse_deg"), stack(ias, "gyro_only", "rmse_deg")
    ratio = gyro / ekf
    worse = ~(ekf < gyro)
    return Claim(
        "the EKF estimates attitude better than gyro-only integration",
        "EKF errors well below gyro-only",
        f"gyro-only/EKF RMSE {_fmt(ratio.mean(axis=0), 1)}x"
        + (f"; lowest seed {_fmt(ratio.min(axis=0), 1)}x (of {n} seeds)" if n > 1 else ""),
        _verdict(not worse.any()),
        ""
        if not worse.any()
        else f"the EKF's RMSE is not below gyro-only's on {_axes(worse.any(axis=0))} in "
        f"{int(worse.any(axis=1).sum())} of {n} seeds",
    )


def _chatter(ias: list[dict[str, Any]], smc: list[dict[str, Any]]) -> Claim:
    smc_by_seed = {r["seed"]: r for r in smc}
    paired = [r for r in ias if r["seed"] in smc_by_seed]
    tv_ias = stack(ias, "torque", "tv_nm_s")
    with np.errstate(divide="ignore", invalid="ignore"):  # an IASMC that never switched: an infinite ratio
        ratio_of_means = stack(smc, "torque", "tv_nm_s").mean(axis=0) / tv_ias.mean(axis=0)
        per_seed = stack([smc_by_seed[r["seed"]] for r in paired], "torque", "tv_nm_s") / stack(
            paired, "torque", "tv_nm_s"
        )
    below = ~(per_seed >= 3.0)
    ok = bool(paired) and not below.any() and bool(np.all(ratio_of_means >= 3.0))
    n = len(paired)
    return Claim(
        "IASMC chatters less than classical SMC",
        "significant chattering reduction",
        f"SMC/IASMC torque total variation {_fmt(ratio_of_means, 1)}x"
        + (f"; lowest seed {_fmt(per_seed.min(axis=0), 1)}x (of {n} seeds)" if n > 1 else ""),
        _verdict(ok),
        ""
        if ok
        else (
            f"the ratio is below 3x on {_axes(below.any(axis=0))} in {int(below.any(axis=1).sum())} of {n} seeds"
            if paired
            else "no SMC run shares a seed with an IASMC run"
        ),
    )
