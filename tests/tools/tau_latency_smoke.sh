#!/usr/bin/env bash
# tau-latency's smoke runs (issue 27). Natively: 50 commands and round trips on the in-memory
# bus and DDS on loopback, with the simulated cell's configuration (250 Hz, supervision for a
# shared machine) and without SCHED_FIFO. With --vcan: 20 of each in a vcan guest through
# tools/tau-latency/run-vcan (tau-fake-drive on vcan0, the master on SocketCAN). Checks the
# report's lines and that every command moved the drives. No timing is asserted: the figures
# are a benchmark's (README "Command-to-motion latency").
#   tau_latency_smoke.sh TAU_LATENCY
#   tau_latency_smoke.sh --vcan BUILD_DIR
set -uo pipefail
[ $# -ge 1 ] || { echo "usage: tau_latency_smoke.sh TAU_LATENCY | --vcan BUILD_DIR" >&2; exit 2; }
root=$(cd "$(dirname "$0")/../.." && pwd)
domain=$((170 + $$ % 25))
if [ "$1" = --vcan ]; then
  n=20
  out=$("$root/tools/tau-latency/run-vcan" "${2:?--vcan needs the build directory}" --count $n \
    --rest-periods 5 --domain "$domain" 2>&1)
else
  n=50
  out=$("$1" --count $n --domain "$domain" -c "$root/tools/cell/sim-controller.toml" \
    --set rt.priority=0 2>&1)
fi
rc=$?
failures=0
fail() { echo "FAIL: $*"; failures=$((failures + 1)); }
[ "$rc" = 0 ] || fail "exit $rc, not 0"
grep -qE "^  commands $n, moved $n, not at rest 0, no motion 0, rejected 0$" <<<"$out" ||
  fail "not every command moved the drives"
grep -qE "^  latency: p50 [0-9.]+ us, p99 [0-9.]+ us, max [0-9.]+ us \($n values\)$" <<<"$out" ||
  fail "no latency line"
grep -qE "^  round trips $n, lost 0$" <<<"$out" || fail "round trips lost"
grep -qE "^  round trip: p50 [0-9.]+ us, p99 [0-9.]+ us, max [0-9.]+ us \($n values\)$" <<<"$out" ||
  fail "no round trip line"
grep -qE "^goal: command-to-motion p99 [0-9.]+ us <= loop period [0-9.]+ us \+ DDS one-way p99 \(round trip p99 / 2\) [0-9.]+ us = [0-9.]+ us: (met|NOT met)$" <<<"$out" ||
  fail "no goal line"
grep -qE "^tau-latency: moved $n/$n, p99 [0-9.]+ us, goal [0-9.]+ us, (met|not met)$" <<<"$out" ||
  fail "no summary line"
if [ "$failures" -ne 0 ]; then
  echo "--- tau-latency output"
  echo "$out"
  exit 1
fi
echo "$out"
echo "tau_latency_smoke: $n commands moved, report complete: OK"
