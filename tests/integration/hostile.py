"""Hostile datagrams by kind, for the flood tests (issue 6, item 5): deterministic from a seed.

Each datagram comes with the counter that must count it in the receiving process (its "link
counters" log line at exit): undecodable bytes -> bad_datagrams, unknown ids -> unknown_messages, ...
"""

from __future__ import annotations

import random

from sitl_iasmc.link import signing
from sitl_iasmc.link.mavlink import MAV
from tests.integration.peers import udp_sockets

NAN, INF = float("nan"), float("inf")
BAD_FLOATS = (NAN, INF, -INF, 1e30, -1e30, 3.4e38)


class Forge:
    """Frames from a given source (sysid, compid): unsigned, or signed with some key (right or wrong)."""

    def __init__(self, sysid: int, compid: int, key: bytes | None = None, link_id: int = 7):
        self.mav = MAV.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        if key is not None:
            self.mav.signing.secret_key, self.mav.signing.sign_outgoing, self.mav.signing.link_id = key, True, link_id

    def frame(self, msg) -> bytes:
        if self.mav.signing.sign_outgoing:
            signing.catch_up(self.mav)
        data = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) % 256
        return data


def unknown_frame(rng: random.Random, sysid: int, compid: int) -> bytes:
    """A well-formed MAVLink 2 frame whose message id the common dialect does not define."""
    payload = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 40)))
    msgid = rng.choice((60000, 65000, 0xFFFFF0, 42001))
    header = bytes(
        [0xFD, len(payload), 0, 0, rng.randrange(256), sysid, compid, msgid & 0xFF, (msgid >> 8) & 0xFF, msgid >> 16]
    )
    return header + payload + bytes([rng.randrange(256), rng.randrange(256)])


def junk(rng: random.Random, valid: list[bytes], kind: str) -> bytes:
    """Undecodable: random bytes (no MAVLink 2 start byte), a truncated frame, a frame with one bit flipped."""
    if kind == "random":
        return bytes(rng.choice([b for b in range(256) if b not in (0xFD, 0xFE)]) for _ in range(rng.randrange(1, 300)))
    frame = rng.choice(valid)
    if kind == "truncated":
        return frame[: rng.randrange(1, len(frame) - 1)]
    buf = bytearray(frame)
    i = rng.randrange(1, len(buf))  # not the start byte: that would make it plain garbage, not a damaged frame
    buf[i] ^= 1 << rng.randrange(8)
    return bytes(buf)


def _adder(out: list[bytes], kinds: list[str]):
    """add(counter, *frames): frames onto the pool, each with the counter that must count it."""

    def add(counter: str, *frames: bytes) -> None:
        out.extend(frames)
        kinds.extend([counter] * len(frames))

    return add


def vehicle_flood(seed: int, per_kind: int) -> tuple[list[bytes], list[str]]:
    """What a compromised or broken peer might send a vehicle, and how many of each the vehicle must count."""
    rng = random.Random(seed)
    f = Forge(1, 191)
    valid = [
        f.frame(MAV.MAVLink_heartbeat_message(18, 8, 0, 0, 4, 3)),
        f.frame(MAV.MAVLink_set_actuator_control_target_message(1000, 0, 1, 1, [0.5] * 8)),
        f.frame(MAV.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)),
    ]
    out, kinds = [], []
    add = _adder(out, kinds)

    for _ in range(per_kind):
        for kind in ("random", "truncated", "bitflip"):
            add("bad_datagrams", junk(rng, valid, kind))
        bad = [rng.choice(BAD_FLOATS)] + [rng.random() for _ in range(3)]
        rng.shuffle(bad)
        add(
            "rejected_setpoints",
            f.frame(MAV.MAVLink_set_actuator_control_target_message(rng.randrange(1 << 40), 0, 1, 1, bad + [0.0] * 4)),
            f.frame(
                MAV.MAVLink_set_attitude_target_message(
                    rng.randrange(1 << 31), 1, 1, 128, [1, 0, 0, 0], rng.choice(BAD_FLOATS), 0.0, 0.0, 0.5
                )
            ),
        )
        cmd = rng.choice((MAV.MAV_CMD_DO_SET_MODE, MAV.MAV_CMD_SET_MESSAGE_INTERVAL, MAV.MAV_CMD_REQUEST_MESSAGE))
        add(
            "rejected_commands",
            f.frame(
                MAV.MAVLink_command_long_message(
                    1, 1, cmd, 0, rng.choice(BAD_FLOATS), rng.choice(BAD_FLOATS), 0, 0, 0, 0, 0
                )
            ),
        )
        add(
            "rejected_params", f.frame(MAV.MAVLink_param_set_message(1, 1, b"COM_OF_LOSS_T", rng.choice(BAD_FLOATS), 9))
        )
        add("unknown_messages", unknown_frame(rng, 1, 191))
        # well-formed and in range, but for somebody else: never answered, never applied
        add(
            "not_for_us",
            f.frame(MAV.MAVLink_command_long_message(9, 9, MAV.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)),
            f.frame(MAV.MAVLink_param_set_message(9, 1, b"COM_OF_LOSS_T", 5.0, 9)),
        )
        add("ignored_setpoints", f.frame(MAV.MAVLink_set_actuator_control_target_message(0, 0, 9, 9, [0.9] * 8)))
    return out, kinds


def controller_flood(seed: int, per_kind: int) -> tuple[list[bytes], list[str]]:
    """What a broken or hostile autopilot-side peer might send a controller."""
    rng = random.Random(seed)
    f = Forge(1, 1)
    valid = [
        f.frame(MAV.MAVLink_heartbeat_message(2, 12, 0, 0, 4, 3)),
        f.frame(MAV.MAVLink_highres_imu_message(5000, 0, 0, -9.8, 0, 0, 0, 0.2, 0, 0.4, 0, 0, 0, 0, 0x1FF, 0)),
    ]
    out, kinds = [], []
    add = _adder(out, kinds)

    for _ in range(per_kind):
        for kind in ("random", "truncated", "bitflip"):
            add("bad_datagrams", junk(rng, valid, kind))
        g = [rng.uniform(-1, 1) for _ in range(9)]
        g[rng.randrange(9)] = rng.choice(BAD_FLOATS)
        add(
            "rejected_samples",
            f.frame(MAV.MAVLink_highres_imu_message(rng.randrange(1 << 40), *g, 0, 0, 0, 0, 0x1FF, 0)),
            f.frame(MAV.MAVLink_attitude_message(rng.randrange(1 << 31), rng.choice(BAD_FLOATS), 0.0, 0.0, 0, 0, 0)),
        )
        add("rejected_params", f.frame(MAV.MAVLink_param_set_message(1, 191, b"SM_GAM_P", rng.choice(BAD_FLOATS), 9)))
        add("unknown_messages", unknown_frame(rng, 1, 1))
        add(
            "not_for_us",
            f.frame(MAV.MAVLink_param_set_message(1, 77, b"SM_GAM_P", 3.0, 9)),
            f.frame(MAV.MAVLink_param_request_list_message(4, 191)),
        )
    return out, kinds


def expected(kinds: list[str], n: int) -> dict[str, int]:
    """How many of each counter n datagrams, cycled from a pool with these kinds, must add."""
    counts: dict[str, int] = {}
    for i in range(n):
        counts[kinds[i % len(kinds)]] = counts.get(kinds[i % len(kinds)], 0) + 1
    return counts


def link_counters(log_text: str) -> dict[str, int]:
    """The 'link counters: a 1, b 2' line a vehicle or controller logs when it stops."""
    line = next(ln for ln in reversed(log_text.splitlines()) if "link counters:" in ln)
    return {k: int(v) for k, v in (item.rsplit(" ", 1) for item in line.split("link counters: ", 1)[1].split(", "))}


def udp_drops(port: int) -> int:
    """Datagrams the kernel dropped for the socket bound to this local port (receive buffer full)."""
    return sum(int(fields[-1]) for fields in udp_sockets(port))
