#!/usr/bin/env bash
# tau-latency's smoke run (issue 27): 50 commands and round trips natively, on the in-memory
# bus and DDS on loopback, with the simulated cell's configuration (250 Hz, supervision for a
# shared machine) and without SCHED_FIFO; checks the report's lines and that every command
# moved the drives. No timing is asserted: the figures are a benchmark's (README
# "Command-to-motion latency").
#   tau_latency_smoke.sh TAU_LATENCY
set -uo pipefail
tool=$1
domain=$((170 + $$ % 25))
root=$(cd "$(dirname "$0")/../.." && pwd)
out=$("$tool" --count 50 --domain "$domain" -c "$root/tools/cell/sim-controller.toml" \
  --set rt.priority=0 2>&1)
rc=$?
failures=0
fail() { echo "FAIL: $*"; failures=$((failures + 1)); }
[ "$rc" = 0 ] || fail "exit $rc, not 0"
grep -qE "^  commands 50, moved 50, not at rest 0, no motion 0, rejected 0$" <<<"$out" ||
  fail "not every command moved the drives"
grep -qE "^  latency: p50 [0-9.]+ us, p99 [0-9.]+ us, max [0-9.]+ us \(50 values\)$" <<<"$out" ||
  fail "no latency line"
grep -qE "^  round trips 50, lost 0$" <<<"$out" || fail "round trips lost"
grep -qE "^  round trip: p50 [0-9.]+ us, p99 [0-9.]+ us, max [0-9.]+ us \(50 values\)$" <<<"$out" ||
  fail "no round trip line"
grep -qE "^goal: command-to-motion p99 [0-9.]+ us <= loop period [0-9.]+ us \+ DDS one-way p99 \(round trip p99 / 2\) [0-9.]+ us = [0-9.]+ us: (met|NOT met)$" <<<"$out" ||
  fail "no goal line"
grep -qE "^tau-latency: moved 50/50, p99 [0-9.]+ us, goal [0-9.]+ us, (met|not met)$" <<<"$out" ||
  fail "no summary line"
if [ "$failures" -ne 0 ]; then
  echo "--- tau-latency output"
  echo "$out"
  exit 1
fi
echo "$out"
echo "tau_latency_smoke: 50 commands moved, report complete: OK"
