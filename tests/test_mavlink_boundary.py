"""Only sitl_iasmc/link/ knows MAVLink messages: no other source file builds one, sends through
pymavlink's own senders, or asks a message its type. Everything else speaks the typed dataclasses of
sitl_iasmc/messages.py."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("sitl_iasmc", "vehicle", "groundstation")
PATTERNS = {
    "a MAVLink message class": re.compile(r"MAVLink_\w+_message"),
    "a pymavlink sender": re.compile(r"\.mav\.\w+_(send|encode)\("),
    "a message's get_type()": re.compile(r"get_type\(\)"),
}


def offenders() -> dict[str, list[str]]:
    found: dict[str, list[str]] = {}
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            rel = path.relative_to(ROOT).as_posix()
            if rel.startswith("sitl_iasmc/link/"):
                continue
            text = path.read_text()
            hits = [what for what, pattern in PATTERNS.items() if pattern.search(text)]
            if hits:
                found[rel] = hits
    return found


def test_no_file_outside_link_knows_mavlink_messages():
    found = offenders()
    assert not found, found


def test_the_patterns_find_what_they_look_for():
    sample = 'MAV.MAVLink_heartbeat_message(2, 12)\nconn.mav.heartbeat_send(1)\nif m.get_type() == "X":'
    assert all(p.search(sample) for p in PATTERNS.values())
