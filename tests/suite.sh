#!/usr/bin/env bash
# `make test`: the whole suite in three parts (tests/conftest.py says which test is in which), the first
# two at once. Usage: tests/suite.sh PYTHON
#   the rest     on every core (pytest-xdist), at the lowest CPU priority: it keeps the cores busy, and the
#                real-time tests beside it get a core whenever they ask (they mostly wait: measured 136 CPU-s
#                in 307 s of them);
#   serial       meanwhile, side by side, a file to a worker; its output is printed when the rest is done;
#   alone        last, one at a time, on a machine with nothing else to do: Betaflight's firmware lost
#                control beside the rest even at its lowest priority (CI, 2026-12-25).
# Every part runs; any failing, or running no test (pytest's exit 5), fails the suite.
set -u
py=${1:?usage: tests/suite.sh PYTHON}
log=$(mktemp "${TMPDIR:-/tmp}/sitl-iasmc-serial.XXXXXX")
trap 'rm -f "$log"' EXIT
interrupted=0
rest="" serial=""
# Ctrl-C in a terminal reaches every part (the whole process group): note it, start nothing more. A
# SIGTERM (a CI job cancelled) reaches this script only: pass it on as a Ctrl-C.
trap 'interrupted=1' INT
trap 'interrupted=1; kill -INT $rest $serial 2>/dev/null' TERM
finished() {  # a part's exit status, waiting again while a signal interrupts the wait
  local rc
  while :; do
    wait "$1"
    rc=$?
    kill -0 "$1" 2>/dev/null || return "$rc"
  done
}
# each part in a subshell that becomes pytest (exec): bash makes a plain `command &` ignore SIGINT
(exec "$py" -m pytest -q --durations=5 -n auto --dist loadgroup -m "serial and not alone") >"$log" 2>&1 &
serial=$!
(exec nice -n 19 "$py" -m pytest -q --durations=10 -n auto --dist loadgroup -m "not serial") &
rest=$!
finished "$rest"
rest_rc=$?
if kill -0 "$serial" 2>/dev/null; then echo "(the serial tests are still running)"; fi
finished "$serial"
serial_rc=$?
echo "--- the serial tests (run beside the rest)"
cat "$log"
if [ "$interrupted" -ne 0 ]; then
  echo "make test: interrupted" >&2
  exit 130
fi
echo "--- the tests that run alone"
"$py" -m pytest -q --durations=5 -m alone
alone=$?
if [ "$rest_rc" -ne 0 ] || [ "$serial_rc" -ne 0 ] || [ "$alone" -ne 0 ]; then
  echo "make test: failed (the rest: exit $rest_rc; serial: exit $serial_rc; alone: exit $alone)" >&2
  exit 1
fi
