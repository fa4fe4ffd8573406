"""The paper's section-3 claims, checked against measured metrics. Pure: runs in, rows out.

Each row says what the paper claims, what this run measured, and a verdict: `reproduced`,
`contradicted` or `n/a`, with the reason where the two disagree.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from sitl_iasmc.metrics import value
from sitl_iasmc.params import Params


@dataclass(frozen=True)
class Claim:
    claim: str
    paper: str
    measured: str
    verdict: str  # reproduced | contradicted | n/a
    why: str = ""


def _mean(runs: list[dict[str, Any]], group: str, key: str) -> np.ndarray:
    return np.mean([np.asarray(value(r, group, key), dtype=float) for r in runs], axis=0)


def _fmt(v: np.ndarray, digits: int = 2) -> str:
    return "[" + ", ".join("never" if math.isnan(x) else f"{x:.{digits}f}" for x in np.atleast_1d(v)) + "]"


def check(runs: list[dict[str, Any]], params: Params) -> list[Claim]:
    """Claims for the IASMC runs among `runs` (averaged over seeds)."""
    disturbance_sigma_nm, k_max = params.disturbance.sigma_nm, params.iasmc.k_max
    switch_nm = [j * k for j, k in zip(params.airframe.inertia_kg_m2, k_max)]
    ias = [r for r in runs if r["controller"] == "iasmc"]
    if not ias:
        return []
    n = f" (mean of {len(ias)} seeds)" if len(ias) > 1 else ""
    rows = []

    # a seed that never settles (null) counts as never for the mean
    settle = np.array(
        [np.nanmax(np.asarray([value(r, "angles", "settle_0p5deg_s")], dtype=float), axis=0) for r in ias]
    ).mean(axis=0)
    max_after = _mean(ias, "angles", "max_abs_after_2s_deg")
    ok = bool(np.all(settle <= 1.5))
    rows.append(
        Claim(
            "angle errors within +-0.5 deg after the transient",
            "after 1-1.5 s",
            f"stays within from t = {_fmt(settle)} s; max |e| after 2 s {_fmt(max_after)} deg{n}",
            "reproduced" if ok else "contradicted",
            ""
            if ok
            else (
                f"the switching torque J k is at most {_fmt(np.asarray(switch_nm), 3)} N m (J k_max), the order "
                f"of the paper's own disturbance (sigma {_fmt(np.asarray(disturbance_sigma_nm), 2)} N m): its bursts push "
                "the error past 0.5 deg"
            ),
        )
    )

    rms = _mean(ias, "angles", "rmse_after_2s_deg")
    ok = bool(np.all(rms < 1.0))
    rows.append(
        Claim(
            "angle RMS error", "below 1 deg", f"{_fmt(rms, 3)} deg after 2 s{n}", "reproduced" if ok else "contradicted"
        )
    )

    rate = _mean(ias, "rates", "rmse_deg_s")
    ok = bool(np.all((rate >= 10.0) & (rate <= 15.0)))
    why = ""
    if not ok:
        why = (
            (
                "ours is lower: our rate error is mostly the 1-2 s transient, and the paper's figure 6 "
                "level is not reproducible from its stated noise"
            )
            if np.all(rate < 10.0)
            else "outside the paper's band"
        )
    rows.append(
        Claim(
            "body-rate RMS error",
            "10-15 deg/s",
            f"{_fmt(rate)} deg/s over the run{n}",
            "reproduced" if ok else "contradicted",
            why,
        )
    )

    peak = float(_mean(ias, "sliding", "norm_peak"))
    late = float(_mean(ias, "sliding", "norm_mean_after_3s"))
    ok = 2.5 <= peak <= 5.0 and late < 0.1 * peak
    rows.append(
        Claim(
            "sliding-surface norm ||s|| falls to ~0",
            "from ~3.6 to ~0 in 3-4 s",
            f"peak {peak:.2f} rad/s, mean after 3 s {late:.3f} rad/s{n}",
            "reproduced" if ok else "contradicted",
            ""
            if ok
            else (
                "the peak depends on the initial yaw error and the rate limit; ours starts level at rest"
                if not 2.5 <= peak <= 5.0
                else "||s|| does not settle near zero"
            ),
        )
    )

    effort = float(_mean(ias, "torque", "effort_mean_after_3s_nm"))
    floor = math.sqrt(sum(s * s for s in disturbance_sigma_nm))
    ok = effort < 0.02
    rows.append(
        Claim(
            "control effort after convergence",
            "below 0.02 N m",
            f"mean ||tau|| {effort:.4f} N m after 3 s{n}",
            "reproduced" if ok else "contradicted",
            ""
            if ok
            else f"the paper's own disturbance torque has RMS norm {floor:.4f} N m; rejecting it takes torque of that order",
        )
    )

    kseen = _mean(ias, "gains", "k_max_seen")
    kfin = _mean(ias, "gains", "k_final")
    ok = bool(np.all(np.isfinite(kseen)) and np.all(kseen <= np.asarray(k_max) + 1e-12))
    rows.append(
        Claim(
            "adaptive gains k_i bounded",
            "no gain explosion",
            f"max {_fmt(kseen)}, final {_fmt(kfin)} (k_max {_fmt(np.asarray(k_max), 1)}){n}",
            "reproduced" if ok else "contradicted",
        )
    )

    smc = [r for r in runs if r["controller"] == "smc"]
    if smc:
        ratio = _mean(smc, "torque", "tv_nm_s") / _mean(ias, "torque", "tv_nm_s")
        ok = bool(np.all(ratio >= 3.0))
        rows.append(
            Claim(
                "IASMC chatters less than classical SMC",
                "significant chattering reduction",
                f"SMC/IASMC torque total variation {_fmt(ratio, 1)}x",
                "reproduced" if ok else "contradicted",
            )
        )
    return rows
