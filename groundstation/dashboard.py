"""The live terminal dashboard (rich): links, modes, attitude against setpoint, controller internals.

It reads the typed messages the ground station keeps (sitl_iasmc/messages.py). Each triple (roll pitch
yaw, p q r) stays on one line at any width from 80 columns: those cells never wrap, and below 100
columns the numbers take one decimal less. The links table is one line per source at any width: below
100 columns the failsafe is shown in the mode cell, message names are abbreviated (HIL_STATE_Q for
HIL_STATE_QUATERNION) and the rates that do not fit end in an ellipsis. A STATUSTEXT repeated by its
source is one line with a count (station.py).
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
SHORT_NAMES = {  # message names in the links table below WIDE_COLUMNS
    "HIL_STATE_QUATERNION": "HIL_STATE_Q",
    "ATTITUDE_QUATERNION": "ATT_Q",
    "ATTITUDE_TARGET": "ATT_TARGET",
    "DEBUG_FLOAT_ARRAY": "DEBUG_ARR",
    "LOCAL_POSITION_NED": "LOCAL_POS",
    "HIGHRES_IMU": "IMU",
    "HEARTBEAT": "HB",
    "STATUSTEXT": "TEXT",
    "SYS_STATUS": "SYS_ST",
    "COMMAND_ACK": "CMD_ACK",
    "TIMESYNC": "TSYNC",
}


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

    head_cols = (
        ("source", "kind", "mode", "armed", "failsafe", "heard")
        if wide
        else ("source", "kind", "mode", "armed", "heard")
    )
    rows = []
    vehicle = controller = None
    for (sysid, compid), s in sorted(gs.sources.items()):
        vehicle = s if s.name == "vehicle" else vehicle
        controller = s if s.name == "controller" else controller
        rates = sorted(((s.rate_hz(k, now), k) for k in s.arrivals), reverse=True)[:4]
        age, lost = now - s.last_heard, now - s.last_heard > 3.0
        cells: list = [f"{sysid}:{compid}", s.name]
        if wide:
            cells += [s.mode, "yes" if s.armed else "no", Text("FAILSAFE", style="bold red") if s.failsafe else "-"]
            cells.append(Text(f"{age:4.1f} s ago" + (" LOST" if lost else ""), style="bold red" if lost else ""))
        else:
            mode = Text(s.mode)
            if s.failsafe:
                mode.append(" FAILSAFE", style="bold red")
            cells += [mode, "yes" if s.armed else "no"]
            cells.append(Text(f"{age:.1f}s" + (" LOST" if lost else ""), style="bold red" if lost else ""))
        cells.append(", ".join(f"{k if wide else SHORT_NAMES.get(k, k)} {r:.0f}" for r, k in rates))
        rows.append(cells)
    # every column but the rates as wide as its widest cell; the rates get what is left, and cut (...)
    widths = [max([len(h), *(len(str(r[i])) for r in rows)]) for i, h in enumerate(head_cols)]
    left = width - sum(widths) - 3 * len(widths) - 4  # "| x " per column and the last "|"
    links = Table(title="links", expand=False)
    for col, w in zip(head_cols, widths):
        links.add_column(escape(col), no_wrap=True, min_width=w)
    links.add_column(escape("rates [Hz]"), no_wrap=True, overflow="ellipsis", max_width=max(10, left))
    for cells in rows:
        links.add_row(*cells)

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
    for t, sysid, compid, text, count in list(gs.statustext)[-8:]:
        times = f" (x{count})" if count > 1 else ""
        texts.add_row(f"{t:7.1f}", f"{sysid}:{compid}", Text(text + times, style="red" if "ail" in text else ""))
    return Group(head, links, att, inner, health, texts)
