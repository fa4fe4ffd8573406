#!/usr/bin/env bash
# `make test`: the whole suite in three parts (tests/conftest.py says which test is in which), the first
# two at once. Usage: tests/suite.sh PYTHON
#   the rest     on every core (pytest-xdist), at the lowest CPU priority: it keeps the cores busy, and the
#                real-time tests beside it get a core whenever they ask (they mostly wait: measured 136 CPU-s
#                in 307 s of them);
#   serial       after the `alone` ones, side by side, a file to a worker; its output is printed when the
#                rest has finished;
#   alone        one at a time, before the serial ones (Betaflight's firmware, MAVProxy in real time).
# Any part failing, or running no test (pytest's exit 5), fails the suite.
set -u
py=${1:?usage: tests/suite.sh PYTHON}
log=$(mktemp "${TMPDIR:-/tmp}/sitl-iasmc-serial.XXXXXX")
trap 'rm -f "$log"' EXIT
(
  "$py" -m pytest -q --durations=5 -m alone && \
    "$py" -m pytest -q --durations=5 -n auto --dist loadgroup -m "serial and not alone"
) >"$log" 2>&1 &
serial=$!
nice -n 19 "$py" -m pytest -q --durations=10 -n auto --dist loadgroup -m "not serial"
rest=$?
if kill -0 "$serial" 2>/dev/null; then echo "(the serial and alone tests are still running)"; fi
wait "$serial"
timed=$?
echo "--- the alone and serial tests"
cat "$log"
if [ "$rest" -ne 0 ] || [ "$timed" -ne 0 ]; then
  echo "make test: failed (the rest: exit $rest; alone and serial: exit $timed)" >&2
  exit 1
fi
