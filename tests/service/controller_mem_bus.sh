#!/usr/bin/env bash
# tau-controller natively on the in-memory CAN bus (issue 27): no VM, no kernel CAN.
#   controller_mem_bus.sh TAU_CONTROLLER TAU_CELL
# The real binary with [can] interface = "mem:test" starts its own fake drives in-process (the
# tau::fake code tau-fake-drive runs): start-up (identity, SDO, NMT), then over DDS on loopback
# (tau-cell) enable, a straight-line move, the move again 3 times back to back (--repeat --json:
# every one accepted, the client id and the last accepted seq), six moves in a tau-cell shell each
# followed by `wait holding` (each at its goal), disable, SIGTERM; exit 0, the
# log names the mem bus, no CAN frame dropped. "mem:" without a name is a configuration error (exit 1, --check).
set -uo pipefail
ctl=$(realpath "$1")
cell=$(realpath "$2")
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
work=$(mktemp -d)
pid=""
cleanup() {
  if [ -n "$pid" ] && kill -0 "$pid" 2>/dev/null; then kill -KILL "$pid"; fi
  rm -rf "$work"
}
trap cleanup EXIT
failures=0
fail() { echo "FAIL: $*"; failures=$((failures + 1)); }

# "mem:" with no name: refused with the fix, exit 1.
out=$("$ctl" --set can.interface=mem: --check 2>&1); rc=$?
[ "$rc" = 1 ] || fail "mem: without a name: exit $rc, not 1: $out"
grep -qF '[can] interface "mem:" needs a bus name after "mem:" (e.g. "mem:cell")' <<<"$out" ||
  fail "mem: without a name: no clear message: $out"

# The simulated cell's configuration (relaxed supervision for a shared machine), on mem:test,
# without SCHED_FIFO (this test needs no privileges), on a domain of its own.
domain=$((200 + $$ % 30))
"$ctl" -c "$root/tools/cell/sim-controller.toml" --set can.interface=mem:test \
  --set dds.domain=$domain --set rt.priority=0 --summary "$work/summary.json" \
  >"$work/controller.log" 2>&1 &
pid=$!
cellc() { "$cell" --domain "$domain" --timeout 60 "$@"; }
step() {
  local what=$1
  shift
  if ! out=$(cellc "$@" 2>&1); then
    fail "$what: $out"
    return 1
  fi
}
# tau-cell shell, a move without --wait, then `wait holding`, six times back and forth (0.1 m):
# each wait prints a state at that move's goal, not a sample from before the loop took the move
# (still holding where the robot was).
shell_moves() {
  local lines="" goals="" y i
  for i in 1 2 3 4 5 6; do
    y=$([ $((i % 2)) = 1 ] && echo -0.05 || echo 0.05)
    lines+="move 1.25 $y 0.02 --speed 0.5"$'\n'"wait holding --json"$'\n'
    goals+="$y "
  done
  step "shell: move, wait holding" shell <<<"$lines" || return 1
  GOALS=$goals python3 -c '
import json, os, sys
goals = [float(y) for y in os.environ["GOALS"].split()]
states = [json.loads(l) for l in sys.stdin.read().splitlines() if l.startswith("{\"cycle\"")]
bad = [(g, s["tcp_actual"]) for g, s in zip(goals, states)
       if sum((a - b) ** 2 for a, b in zip(s["tcp_actual"], [1.25, g, 0.02])) > (50e-6) ** 2]
sys.exit(len(states) != len(goals) or bool(bad))' <<<"$out" ||
    fail "shell: a wait holding after a move printed a state away from that move's goal: $out"
}

if step "controller up" state &&
  step "enable" enable --wait &&
  step "move" move 1.25 0.05 0.02 --speed 0.2 --wait &&
  { awk '$1 == "tcp" && $2 == "actual" {
           d = ($3 - 1.25)^2 + ($4 - 0.05)^2 + ($5 - 0.02)^2; ok = d < (1e-5)^2 }
         END { exit !ok }' <<<"$out" ||
    fail "move: the TCP is not within 10 um of the goal: $out"; } &&
  step "a repeated move" move 1.25 0.05 0.02 --repeat 3 --json &&
  { python3 -c '
import json, sys
r = json.loads(sys.stdin.read().splitlines()[-1])
sys.exit(not (r["sent"] == 3 and r["accepted"] == 3 and r["unanswered"] == 0 and
              r["client_id"] > 0 and r["last_accepted_seq"] > 0))' <<<"$out" ||
    fail "move --repeat 3 --json: not 3 accepted with the client id and last accepted seq: $out"; } &&
  shell_moves &&
  step "disable" disable --wait; then
  grep -q "mode disabled" <<<"$out" || fail "disable: not disabled: $out"
fi
kill -TERM "$pid"
wait "$pid"
rc=$?
pid=""
[ "$rc" = 0 ] || fail "tau-controller exit $rc, not 0"
log=$(cat "$work/controller.log")
grep -qF "CAN on in-memory CAN bus 'test' with in-process fake drives 1,2,3" <<<"$log" ||
  fail "the log does not name the mem bus"
grep -qF "drive node 1: TAU fake CiA 402 servo drive" <<<"$log" || fail "no identity read"
grep -qE "CAN [0-9]+ frames sent \(0 dropped\)" <<<"$log" || fail "frames dropped or no totals"
if [ "$failures" -ne 0 ]; then
  echo "--- controller log"
  echo "$log"
  exit 1
fi
echo "controller_mem_bus: enable, move, a repeated move, disable on mem:test natively: OK"
