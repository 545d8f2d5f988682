#!/usr/bin/env bash
# tools/rt-check --native still works (issue 27): its parsing and its output format, never a
# timing goal (a benchmark on a shared machine is no test).
#   rt_check_native.sh BUILD_DIR
# Runs `tools/rt-check --native --no-rt --no-build --seconds 2` (SCHED_OTHER, which the test
# environment may have without privileges; the script must say so loudly) on the built
# tau-controller and tau-cell: exit 0, both distributions of both runs, the ratios, the goals
# and, last, `rt-check: loop/cyclictest p99 ratio R` with two decimals. Then the refusals: a bad
# --seconds, --no-rt without --native, and SCHED_FIFO not permitted (exit 3 with the reason,
# nothing measured), the last checked where capabilities can be dropped (setpriv) or are absent.
set -uo pipefail
build=$(realpath "$1")
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
rt_check="$root/tools/rt-check"
failures=0
fail() { echo "FAIL: $*"; failures=$((failures + 1)); }
num='>?=?[0-9]+'

out=$(TAU_BUILD_DIR="$build" "$rt_check" --native --no-rt --no-build --seconds 2 2>&1)
rc=$?
main_out=$out
[ "$rc" = 0 ] || fail "--native --no-rt: exit $rc, not 0"
grep -qF -- '*** --no-rt: FOR TESTS OF THIS SCRIPT ONLY; THE FIGURES MEAN NOTHING' <<<"$out" ||
  fail "--no-rt is not said loudly"
grep -qE '^rt-check: native on this host, no VM; kernel .+ \((.*, )?(not )?PREEMPT_RT\), [0-9]+ CPU\(s\) ' <<<"$out" ||
  fail "no kernel and CPU line"
grep -qE '^rt-check: load before: .*load average' <<<"$out" || fail "no load before"
grep -qE '^rt-check: load after: .*load average' <<<"$out" || fail "no load after"
for run in alone beside; do
  for what in "cyclictest wake-up" "loop wake-up" "loop compute"; do
    grep -qE "^  $what \($run\) +$num +$num +$num +[0-9]+ +[1-9][0-9]*$" <<<"$out" ||
      fail "no '$what ($run)' row with p50 p99 p99.9 max samples"
  done
  grep -qE "^rt-check: $run: loop/cyclictest wake-up ratio p50 ~?[0-9.]+, p99 ~?[0-9.]+, p99.9 ~?[0-9.]+, max [0-9.]+$" <<<"$out" ||
    fail "no $run ratio line"
  grep -qE "^rt-check: $run: loop [1-9][0-9]* cycles at 250 Hz, [0-9]+ overrun\(s\), 0 fault\(s\); CAN " <<<"$out" ||
    fail "no $run cycles/overruns/faults line"
  [ "$(grep -cE "^rt-check: goal (MET    |NOT MET) \($run\) " <<<"$out")" = 3 ] ||
    fail "not 3 goal lines for $run"
  grep -qE "^rt-check: $run: the controller held its simulated cell's relaxed supervision \(no fault\)$" <<<"$out" ||
    fail "no $run verdict"
done
grep -qE '^rt-check: beside cyclictest, loop p99 / cyclictest p99 = ~?[0-9]+\.[0-9]{2}$' <<<"$out" ||
  fail "no beside ratio line"
last=$(tail -n 1 <<<"$out")
grep -qE '^rt-check: loop/cyclictest p99 ratio ~?[0-9]+\.[0-9]{2}$' <<<"$last" ||
  fail "the last line is not the ratio: '$last'"

out=$("$rt_check" --native --seconds 0 2>&1)
rc=$?
{ [ "$rc" = 2 ] && grep -qF -- "--seconds is 1 .. 3600, not '0'" <<<"$out"; } ||
  fail "--seconds 0: exit $rc: $out"
out=$("$rt_check" --no-rt 2>&1)
rc=$?
{ [ "$rc" = 2 ] && grep -qF -- "--no-rt and --no-build are for --native only" <<<"$out"; } ||
  fail "--no-rt without --native: exit $rc: $out"

# SCHED_FIFO refused: without CAP_SYS_NICE and with RLIMIT_RTPRIO 0 (or as we are, when we
# have neither), exit 3 and the reason, before anything runs.
refuse=()
if ! chrt -f 80 true 2>/dev/null; then
  refuse=(env)
elif [ "$(id -u)" = 0 ] && command -v setpriv >/dev/null && command -v prlimit >/dev/null &&
  setpriv --bounding-set -sys_nice true 2>/dev/null; then
  refuse=(prlimit --rtprio=0 setpriv --bounding-set -sys_nice)
fi
if [ ${#refuse[@]} -gt 0 ]; then
  out=$(TAU_BUILD_DIR="$build" "${refuse[@]}" "$rt_check" --native --no-build --seconds 2 2>&1)
  rc=$?
  { [ "$rc" = 3 ] && grep -qF "rt-check: SCHED_FIFO 80 is not permitted here" <<<"$out"; } ||
    fail "SCHED_FIFO not permitted: exit $rc, not 3: $out"
  ! grep -q "== 1. cyclictest" <<<"$out" || fail "SCHED_FIFO not permitted, yet it measured"
else
  echo "rt_check_native: SCHED_FIFO permitted and capabilities cannot be dropped here: refusal not checked"
fi

if [ "$failures" -ne 0 ]; then
  echo "--- rt-check --native --no-rt output"
  echo "$main_out"
  exit 1
fi
echo "rt_check_native: --native --no-rt output format and refusals: OK"
