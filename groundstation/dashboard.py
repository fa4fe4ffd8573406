"""The live terminal dashboard (rich): links, modes, attitude against setpoint, controller internals.

It reads the typed messages the ground station keeps (sitl_iasmc/messages.py). Each triple (roll pitch
yaw, p q r) stays on one line at any width from 80 columns: those cells never wrap, and below 100
columns the numbers take one decimal less.
"""

from __future__ import annotations

import math
import time

from rich.console import Group
from rich.markup import escape
from rich.table import Table
from rich.text import Text

from sitl_iasmc.frames import quat_to_euler, wrap_pi

DEG = 180.0 / math.pi


WIDE_COLUMNS = 100


def _deg3(v, wide: bool = True) -> str:
    return " ".join(f"{x * DEG:7.2f}" if wide else f"{x * DEG:6.1f}" for x in v)


def _triple(values, fmt: str) -> str:
    return " ".join(format(x, fmt) for x in values)


def render(gs, width: int = 120) -> Group:
    """The dashboard for a console `width` columns wide."""
    wide = width >= WIDE_COLUMNS
    now = time.monotonic()
    bad = gs.ep.parser.stats.bad_datagrams
    head = Text(
        f"sitl-iasmc ground station  up {now - gs.started:6.1f} s  messages {gs.messages}  bad datagrams {bad}"
        + (f"  tlog {gs.tlog.records} records" if gs.tlog else ""),
        style="bold",
    )

    links = Table(title="links", expand=False)
    for col in ("source", "kind", "mode", "armed", "failsafe", "heard", "rates [Hz]"):
        links.add_column(escape(col))
    vehicle = controller = None
    for (sysid, compid), s in sorted(gs.sources.items()):
        vehicle = s if s.name == "vehicle" else vehicle
        controller = s if s.name == "controller" else controller
        rates = sorted(((s.rate_hz(k, now), k) for k in s.arrivals), reverse=True)[:4]
        age = now - s.last_heard
        links.add_row(
            f"{sysid}:{compid}",
            s.name,
            s.mode,
            "yes" if s.armed else "no",
            Text("FAILSAFE", style="bold red") if s.failsafe else "-",
            Text(f"{age:4.1f} s ago" + (" LOST" if age > 3.0 else ""), style="bold red" if age > 3.0 else ""),
            ", ".join(f"{k} {r:.0f}" for r, k in rates),
        )

    att = Table(title=escape("attitude [deg] and rates [deg/s]: roll pitch yaw"), expand=False)
    att.add_column("", justify="right")
    for col in ("actual (truth)", "setpoint", "error"):
        att.add_column(col, justify="right", no_wrap=True)
    truth = vehicle.latest.get("HIL_STATE_QUATERNION") if vehicle else None
    target = controller.latest.get("ATTITUDE_TARGET") if controller else None
    if truth is not None:
        eta = quat_to_euler(truth.quaternion)
        rates = truth.rates_rad_s
        if target is not None:
            eta_d = quat_to_euler(target.quaternion)
            rates_d = target.body_rates_rad_s
            err = (eta_d[0] - eta[0], eta_d[1] - eta[1], wrap_pi(eta_d[2] - eta[2]))
            att.add_row("angles", _deg3(eta, wide), _deg3(eta_d, wide), _deg3(err, wide))
            rate_err = [a - b for a, b in zip(rates_d, rates)]
            att.add_row("rates", _deg3(rates, wide), _deg3(rates_d, wide), _deg3(rate_err, wide))
        else:
            att.add_row("angles", _deg3(eta, wide), "-", "-")
            att.add_row("rates", _deg3(rates, wide), "-", "-")

    inner = Table(title="controller", expand=False)
    for col in ("gains k", "sliding s [rad/s]", "torque [N m]"):
        inner.add_column(escape(col), justify="right", no_wrap=True)
    inner.add_column(escape("turnaround [us]"), justify="right")
    dbg = controller.latest.get("DEBUG_FLOAT_ARRAY") if controller else None
    if dbg is not None:
        d = dbg.data
        inner.add_row(
            _triple(d[3:6], ".2f"),
            _triple(d[0:3], "+.3f" if wide else "+.2f"),
            _triple(d[6:9], "+.4f" if wide else "+.3f"),
            f"{d[18]:.0f}",
        )

    health = Table(title="rejected / counted (vehicle SYS_STATUS)", expand=False)
    for col in ("undecodable", "bad setpoints", "bad commands", "retransmits", "ignored setpoints"):
        health.add_column(col, justify="right")
    st = vehicle.latest.get("SYS_STATUS") if vehicle else None
    if st is not None:
        health.add_row(*(str(v) for v in (st.errors_comm, *st.errors_count)))

    texts = Table(title="STATUSTEXT", expand=False, show_header=False)
    texts.add_column("t")
    texts.add_column("from")
    texts.add_column("text")
    for t, sysid, compid, text in list(gs.statustext)[-8:]:
        texts.add_row(f"{t:7.1f}", f"{sysid}:{compid}", Text(text, style="red" if "ail" in text else ""))
    return Group(head, links, att, inner, health, texts)
