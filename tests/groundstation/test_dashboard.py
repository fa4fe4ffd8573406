"""The dashboard at the widths a terminal has: every triple (roll pitch yaw, p q r) stays on one line."""

import collections
import re
import time
from types import SimpleNamespace

import pytest
from rich.console import Console

from groundstation.dashboard import render
from groundstation.station import Source
from sitl_iasmc import messages as msg
from sitl_iasmc.frames import euler_to_quat
from sitl_iasmc.mavconst import (
    MAV_AUTOPILOT_INVALID,
    MAV_AUTOPILOT_PX4,
    MAV_TYPE_ONBOARD_CONTROLLER,
    MAV_TYPE_QUADROTOR,
)

ETA = (0.0108, -0.1581, 2.9)  # rad: the yaw near +-180 deg makes the widest numbers
ETA_D = (-0.0145, -0.163, -3.1)
RATES = (-1.2345, -0.0695, 0.88)
RATES_D = (1.5867, -0.038, -1.2)


def _station():
    now = time.monotonic()
    vehicle, controller = Source(1, 1), Source(1, 191)
    vehicle.heard(msg.Heartbeat(MAV_TYPE_QUADROTOR, MAV_AUTOPILOT_PX4, 129, 6 << 16, 4, (1, 1)), now)
    vehicle.heard(msg.HilStateQuaternion(5000, euler_to_quat(*ETA), RATES, source=(1, 1)), now)
    vehicle.heard(msg.SysStatus(errors_comm=12, errors_count=(1, 2, 3, 60), source=(1, 1)), now)
    controller.heard(msg.Heartbeat(MAV_TYPE_ONBOARD_CONTROLLER, MAV_AUTOPILOT_INVALID, source=(1, 191)), now)
    controller.heard(msg.AttitudeTarget(5, euler_to_quat(*ETA_D), RATES_D, 0.5, source=(1, 191)), now)
    data = (-0.092, 0.035, -0.398, 1.65, 0.37, 2.61, -0.0016, 0.0094, -0.3821) + (0.0,) * 9 + (171.0,)
    controller.heard(msg.DebugFloatArray(5000, "IASMC", 1, data, (1, 191)), now)
    return SimpleNamespace(
        ep=SimpleNamespace(parser=SimpleNamespace(stats=SimpleNamespace(bad_datagrams=0))),
        started=now - 8.5,
        messages=3267,
        tlog=None,
        sources={(1, 1): vehicle, (1, 191): controller},
        statustext=collections.deque([[3.4, 1, 1, "Mode OFFBOARD", 1]]),
    )


def _screen(width: int) -> list[str]:
    console = Console(width=width, record=True, file=open("/dev/null", "w"))
    console.print(render(_station(), width))
    return console.export_text().splitlines()


@pytest.mark.parametrize("width", [80, 90, 100, 120])
def test_each_triple_stays_on_one_line(width):
    lines = _screen(width)
    assert all(len(line) <= width for line in lines)
    triple = re.compile(r"[+-]?\d+\.\d+ +[+-]?\d+\.\d+ +[+-]?\d+\.\d+")
    for label in ("angles", "rates"):
        row = next(line for line in lines if re.search(rf"│ *{label} *│", line))
        assert len(triple.findall(row)) == 3, (width, row)  # actual, setpoint, error: whole on this line
    gains = next(i for i, line in enumerate(lines) if "gains k" in line)
    values = next(line for line in lines[gains + 1 :] if re.search(r"\d", line))
    assert len(triple.findall(values)) == 3, (width, values)  # k, s, torque
    assert "1.65 0.37 2.61" in values
    angles = next(line for line in lines if "angles" in line)
    assert re.search(r" 16\.2\d? +│$", angles), angles  # the yaw error wrapped: -3.1 - 2.9 + 2 pi rad


def _links(lines: list[str]) -> list[str]:
    """The links table's lines: its title to its bottom border."""
    start = next(i for i, line in enumerate(lines) if line.strip() == "links")
    end = next(i for i in range(start, len(lines)) if lines[i].lstrip().startswith("└"))
    return lines[start : end + 1]


@pytest.mark.parametrize("width", [80, 90, 100, 120])
def test_the_links_table_is_one_line_per_source_at_any_width(width):
    """On an 80x24 terminal the links table wrapped each source's rates into 17 lines: now title, header
    (3 lines), one line per source, bottom border, whatever the width."""
    gs = _station()
    now = time.monotonic()
    vehicle, controller = gs.sources[(1, 1)], gs.sources[(1, 191)]
    for kind in ("ATTITUDE_QUATERNION", "LOCAL_POSITION_NED", "DEBUG_FLOAT_ARRAY", "STATUSTEXT"):
        vehicle.arrivals[kind] = collections.deque([now] * 100)
    controller.arrivals["STATUSTEXT"] = collections.deque([now])
    vehicle.system_status = 5  # MAV_STATE_CRITICAL: the failsafe must still show at 80 columns
    console = Console(width=width, record=True, file=open("/dev/null", "w"))
    console.print(render(gs, width))
    lines = console.export_text().splitlines()
    links = _links(lines)
    assert len(links) == 1 + 3 + 2 + 1, "\n".join(links)
    assert all(len(line) <= width for line in lines)
    row = next(line for line in links if "│ 1:1 " in line)
    assert "FAILSAFE" in row and "vehicle" in row and "OFFBOARD" in row and "yes" in row, row
    assert re.search(r"│ \w+ \d+, ", row), row  # the rates: cut at the end, never gone


def test_a_repeated_statustext_is_one_line_with_a_count_and_real_events_stay_in_view(caplog):
    """A source repeating its text (an older controller's scenario line once a second) is one entry,
    counted, logged once; the events between stay on the dashboard."""
    import logging

    from groundstation.station import GroundStation, StationOptions
    from sitl_iasmc.orchestra import free_udp_port

    gs = GroundStation(StationOptions(listen_url=f"udpin:127.0.0.1:{free_udp_port()}", clients_url=None))
    try:
        now = time.monotonic()
        scenario = "sitl-iasmc controller=iasmc output=motors"
        with caplog.at_level(logging.INFO, logger="gcs"):
            gs.on_message(msg.StatusText("Mode OFFBOARD", source=(1, 1)), now)
            gs.on_message(msg.StatusText("Armed", source=(1, 1)), now)
            for i in range(20):
                gs.on_message(msg.StatusText(scenario, source=(1, 191)), now + i)
            gs.on_message(msg.StatusText("Armed", source=(1, 191)), now + 21)  # another source: its own line
        assert [e[3:] for e in gs.statustext] == [["Mode OFFBOARD", 1], ["Armed", 1], [scenario, 20], ["Armed", 1]]
        assert sum(scenario in r.getMessage() for r in caplog.records) == 1
        console = Console(width=80, record=True, file=open("/dev/null", "w"))
        console.print(render(gs, 80))
        text = console.export_text()
        assert f"{scenario} (x20)" in text and "Mode OFFBOARD" in text
    finally:
        gs.ep.close()
