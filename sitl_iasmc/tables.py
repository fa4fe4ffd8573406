"""Rich tables for the terminal: results per controller, and the paper's claims beside ours."""

from __future__ import annotations

from typing import Any

import numpy as np
from rich.markup import escape
from rich.table import Table

from sitl_iasmc.claims import Claim
from sitl_iasmc.control import registry
from sitl_iasmc.metrics import stack, value

VERDICT_STYLE = {"reproduced": "green", "contradicted": "red", "n/a": "dim"}


def _v(x: Any, digits: int = 2) -> str:
    a = np.atleast_1d(np.asarray(x, dtype=float))
    return " ".join("-" if np.isnan(v) else f"{v:.{digits}f}" for v in a)


ROWS = (  # (label, group, key, digits)
    ("angle RMSE after 2 s [deg]", "angles", "rmse_after_2s_deg", 3),
    ("max |angle error| after 2 s [deg]", "angles", "max_abs_after_2s_deg", 2),
    ("within 0.5 deg from [s], - never", "angles", "settle_0p5deg_s", 1),
    ("rate RMSE [deg/s]", "rates", "rmse_deg_s", 1),
    ("rate RMSE after 2 s [deg/s]", "rates", "rmse_after_2s_deg_s", 2),
    ("torque total variation [N m/s]", "torque", "tv_nm_s", 3),
    ("torque power share above 20 Hz [0-1]", "torque", "hf_share_20hz", 3),
    ("effort after 3 s [N m]", "torque", "effort_mean_after_3s_nm", 4),
    ("saturated fraction", "torque", "saturated_fraction", 3),
    ("||s|| peak [rad/s]", "sliding", "norm_peak", 2),
    ("||s|| mean after 3 s [rad/s]", "sliding", "norm_mean_after_3s", 3),
    ("k final", "gains", "k_final", 2),
    ("estimator RMSE [deg]", "ekf", "rmse_deg", 3),  # the EKF unless --estimator
    ("gyro-only RMSE [deg]", "gyro_only", "rmse_deg", 2),
)


def results_table(runs: list[dict[str, Any]], scenario: str) -> Table:
    """One column per controller, one row per metric (the mean over that controller's seeds);
    3-lists read [roll pitch yaw] or [p q r]."""
    controllers = list(dict.fromkeys(r["controller"] for r in runs))
    groups = {c: [r for r in runs if r["controller"] == c] for c in controllers}
    n = len(groups[controllers[0]])
    seeds = f", mean of {n} seeds" if n > 1 else f", seed {runs[0]['seed']}"
    table = Table(title=escape(f"{scenario}{seeds}; 3-lists are [roll pitch yaw] or [p q r]"))
    table.add_column("metric")
    for c in controllers:
        table.add_column(c.upper(), justify="right")
    for label, group, key, digits in ROWS:
        width = next((len(v) for r in runs if isinstance(v := value(r, group, key), list)), 1)
        cells = [
            "n/a"
            if group == "gains" and not registry.shows_gain(c)
            else _v(stack(groups[c], group, key, width).mean(axis=0), digits)
            for c in controllers  # a PID has no adaptive gain
        ]
        table.add_row(escape(label), *cells)  # a label's [deg] is text, not rich markup
    # what ||s|| is, for a controller whose s is not the sliding variable of the paper's surface
    meanings = [f"{c.upper()}: {registry.get(c).sliding}" for c in controllers if _own_sliding(c)]
    if meanings:
        table.caption = escape("||s|| rows: " + "; ".join(meanings))
    if any("timing" in r for r in runs):
        rtf = [
            np.mean([r["timing"]["realtime_factor"] for r in groups[c] if "timing" in r] or [np.nan])
            for c in controllers
        ]
        table.add_row("real-time factor", *(f"{v:.1f}x" for v in rtf))
    return table


def _own_sliding(controller: str) -> bool:
    from sitl_iasmc.control.spec import Controller

    try:
        return registry.get(controller).sliding != Controller.sliding
    except Exception:  # noqa: BLE001 (a controller not registered here: a label, not worth an error)
        return False


def claims_table(rows: list[Claim]) -> Table:
    table = Table(title="The paper's claims (section 3) against this run (IASMC)", expand=True)
    for col, ratio in (("claim", 2), ("paper", 2), ("measured here", 3), ("verdict", None), ("why", 4)):
        table.add_column(col, overflow="fold", ratio=ratio, no_wrap=col == "verdict")
    for row in rows:
        style = VERDICT_STYLE.get(row.verdict, "")
        table.add_row(
            escape(row.claim),
            escape(row.paper),
            escape(row.measured),  # "[never, 1.2, ...]" would read as a markup tag
            f"[{style}]{escape(row.verdict)}[/{style}]",
            escape(row.why),
        )
    return table
