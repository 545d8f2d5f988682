#!/usr/bin/env bash
# Self-test of tools/vcan-run: it must carry exit status and output out, have vcan up inside,
# time out cleanly, and fail loudly (125) when no vcan can be had. Prints one line per check
# and "N passed, N failed".
set -u
run=${1:?usage: vcan_run_selftest.sh PATH/TO/vcan-run}
pass=0 fail=0
check() {  # check NAME CONDITION-RESULT(0/1) DETAIL
  if [ "$2" = 0 ]; then echo "ok   $1"; pass=$((pass + 1)); else echo "FAIL $1: $3"; fail=$((fail + 1)); fi
}

out=$("$run" -q -i vcan0,vcan7 -- sh -c 'ip -o link show vcan7 >/dev/null && echo marker-out; echo marker-err >&2; exit 7' 2>/tmp/vcan-selftest.err.$$)
rc=$?
check "exit status of the command comes out (7)" $([ $rc = 7 ]; echo $?) "got $rc"
check "stdout comes out" $([[ "$out" == *marker-out* ]]; echo $?) "stdout was '$out'"
check "stderr comes out" $(grep -q marker-err /tmp/vcan-selftest.err.$$; echo $?) "stderr: $(cat /tmp/vcan-selftest.err.$$)"
rm -f /tmp/vcan-selftest.err.$$

"$run" -q -- sh -c 'exit 0'
rc=$?
check "success is success" $([ $rc = 0 ]; echo $?) "got $rc"

"$run" -q -- false
rc=$?
check "a failing command fails the run" $([ $rc = 1 ]; echo $?) "got $rc"

# A test that fails inside makes the outer command fail: a gtest-like failure with output.
out=$("$run" -q -- sh -c 'cansend vcan0 123#11 && echo "[  FAILED  ] demo"; exit 1' 2>&1)
rc=$?
check "a failing test inside fails outside" $([ $rc = 1 ] && [[ "$out" == *FAILED* ]]; echo $?) "rc=$rc out=$out"

# candump/cansend across the interface inside.
out=$("$run" -q -- sh -c 'candump -n 1 -T 3000 vcan0 > /tmp/cd.$$ & sleep 0.5; cansend vcan0 1A5#DEADBEEF; wait; cat /tmp/cd.$$; rm -f /tmp/cd.$$' 2>&1)
check "cansend/candump exchange a frame" $([[ "$out" == *1A5*"DE AD BE EF"* ]]; echo $?) "out=$out"

start=$(date +%s)
"$run" -q -t 3 -- sleep 100
rc=$?
elapsed=$(( $(date +%s) - start ))
check "timeout gives 124 and stops" $([ $rc = 124 ] && [ $elapsed -lt 60 ]; echo $?) "rc=$rc after ${elapsed}s"

out=$(TAU_UML=/nonexistent/linux.uml "$run" -m uml -- true 2>&1)
rc=$?
check "no way to vcan fails loudly (125)" $([ $rc = 125 ] && [[ "$out" == *"no vcan"* ]]; echo $?) "rc=$rc out=$out"

"$run" --bogus -- true 2>/dev/null
rc=$?
check "bad option is refused" $([ $rc = 125 ]; echo $?) "rc=$rc"

echo "$pass passed, $fail failed"
[ "$fail" = 0 ]
