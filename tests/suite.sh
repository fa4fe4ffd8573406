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
trap 'interrupted=1' INT TERM  # the parts stop on their own (the signal reaches the whole group); no more start
# (in a subshell: bash makes a plain `command &` ignore SIGINT, and Ctrl-C would not stop it)
("$py" -m pytest -q --durations=5 -n auto --dist loadgroup -m "serial and not alone") >"$log" 2>&1 &
serial=$!
nice -n 19 "$py" -m pytest -q --durations=10 -n auto --dist loadgroup -m "not serial"
rest=$?
if kill -0 "$serial" 2>/dev/null; then echo "(the serial tests are still running)"; fi
wait "$serial"
timed=$?
echo "--- the serial tests (run beside the rest)"
cat "$log"
if [ "$interrupted" -ne 0 ]; then
  echo "make test: interrupted" >&2
  exit 130
fi
echo "--- the tests that run alone"
"$py" -m pytest -q --durations=5 -m alone
alone=$?
if [ "$rest" -ne 0 ] || [ "$timed" -ne 0 ] || [ "$alone" -ne 0 ]; then
  echo "make test: failed (the rest: exit $rest; serial: exit $timed; alone: exit $alone)" >&2
  exit 1
fi
