"""Betaflight's configuration for our flight: CLI lines over its TCP serial port, saved as eeprom.bin.

The firmware keeps its configuration in eeprom.bin in its working folder and loads it at boot. Entering
the CLI blocks arming until the process restarts and `save` ends the process (SITL's reset is exit(0)),
so the configuration is made once per set of lines with a firmware of its own and kept beside the build
(one eeprom.bin per hash of the lines); each flight starts the firmware on a copy.
"""

from __future__ import annotations

import hashlib
import shutil
import socket
import subprocess
import tempfile
import time
from pathlib import Path

from sitl_iasmc.stacks import StackError
from sitl_iasmc.stacks.betaflight.protocol import CLI_PORT

EEPROM_BYTES = 32768
PROMPT = b"\r\n# "
ERRORS = (b"Invalid", b"ERROR", b"Parse error", b"Unknown command")


class ConfigError(StackError):
    """The firmware did not take its configuration (one line: which line, what it said)."""


def eeprom(exe: Path, lines: list[str]) -> Path:
    """eeprom.bin of the firmware `exe` configured with `lines` (made now if not kept yet)."""
    key = hashlib.sha256("\n".join(lines).encode()).hexdigest()[:12]
    kept = exe.parent / f"eeprom-{key}.bin"
    if kept.is_file() and kept.stat().st_size == EEPROM_BYTES:
        return kept
    with tempfile.TemporaryDirectory(prefix="sitl-iasmc-bf-config-") as tmp:
        work = Path(tmp)
        with open(work / "firmware.log", "wb") as log:
            proc = subprocess.Popen([str(exe), "127.0.0.1"], cwd=work, stdout=log, stderr=subprocess.STDOUT)
            try:
                _configure(lines, proc)
                proc.wait(timeout=10)  # `save` ends the process once eeprom.bin is written
            except (OSError, subprocess.TimeoutExpired) as exc:
                raise ConfigError(f"Betaflight's CLI on TCP {CLI_PORT}: {exc}") from None
            finally:
                if proc.poll() is None:
                    proc.kill()
                    proc.wait()
        made = work / "eeprom.bin"
        if not made.is_file() or made.stat().st_size != EEPROM_BYTES:
            raise ConfigError("Betaflight saved no eeprom.bin of 32768 bytes after `save`")
        shutil.copyfile(made, kept.with_suffix(".tmp"))
        kept.with_suffix(".tmp").replace(kept)
    return kept


def connect(port: int = CLI_PORT, timeout_s: float = 15.0, proc: subprocess.Popen | None = None) -> socket.socket:
    """A connection to the firmware's UART1 once it accepts one (its sign that start-up is done)."""
    deadline = time.monotonic() + timeout_s
    while True:
        if proc is not None and proc.poll() is not None:
            raise ConfigError(f"the Betaflight firmware exited at start (code {proc.returncode})")
        try:
            return socket.create_connection(("127.0.0.1", port), timeout=1.0)
        except OSError:
            if time.monotonic() > deadline:
                raise ConfigError(f"Betaflight's serial port TCP {port} did not open within {timeout_s:g} s") from None
            time.sleep(0.1)


def arming_flags(port: int = CLI_PORT) -> str:
    """What the firmware's CLI `status` says blocks arming (entering the CLI blocks it too: for a report
    after a failed arming only)."""
    try:
        with connect(port, timeout_s=2.0) as s:
            time.sleep(0.3)
            s.sendall(b"#")
            _until_prompt(s, "#")
            s.sendall(b"status\n")
            reply = _until_prompt(s, "status").decode(errors="replace")
    except (StackError, OSError):
        return "unknown (its CLI did not answer)"
    for line in reply.splitlines():
        if line.startswith("Arming disable flags:"):
            return " ".join(f for f in line.split(":", 1)[1].split() if f != "CLI") or "none"
    return "unknown"


def _configure(lines: list[str], proc: subprocess.Popen) -> None:
    with connect(proc=proc) as s:
        time.sleep(0.3)
        s.sendall(b"#")  # then nothing for 100 ms: the firmware enters its CLI
        _until_prompt(s, "#")
        for line in lines:
            s.sendall(line.encode() + b"\n")
            reply = _until_prompt(s, line)
            if any(e in reply for e in ERRORS):
                said = reply.decode(errors="replace").replace("\r", "").strip().splitlines()
                raise ConfigError(f"Betaflight refused {line!r}: {said[-1] if said else 'no reply'}")
        s.sendall(b"save\n")
        _until_closed(s)  # the firmware writes eeprom.bin, then exits


def _until_closed(s: socket.socket, timeout_s: float = 10.0) -> None:
    s.settimeout(0.5)
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            if not s.recv(4096):
                return
        except TimeoutError:
            continue
        except OSError:
            return


def _until_prompt(s: socket.socket, what: str, timeout_s: float = 5.0) -> bytes:
    s.settimeout(0.5)
    out = b""
    deadline = time.monotonic() + timeout_s
    while not out.endswith(PROMPT):
        if time.monotonic() > deadline:
            raise ConfigError(f"Betaflight's CLI gave no prompt after {what!r}")
        try:
            chunk = s.recv(4096)
        except TimeoutError:
            continue
        if not chunk:
            raise ConfigError(f"Betaflight closed its CLI after {what!r}")
        out += chunk
    return out
