#!/usr/bin/env bash
# The unit's exposure (systemd-analyze security --offline=true) is at most MAX, and the
# hardening keeps what the service needs.
#   systemd_security.sh UNIT_FILE MAX [CONTROLLER_TOML]
# For tau-controller.service also: real time from the limits (LimitRTPRIO >= [rt] priority of
# CONTROLLER_TOML, LimitMEMLOCK=infinity), no capabilities, and none of the settings that would
# break its needs (PrivateNetwork=yes hides can0, RestrictRealtime=yes refuses SCHED_FIFO,
# ~@resources / ~@memlock refuse sched_setscheduler / mlockall); the syscall filter lets through
# the calls of SCHED_FIFO, CPU pinning, mlockall and CAN; AF_CAN is allowed; IP is an allow list.
set -u
here=$(cd "$(dirname "$0")" && pwd)
unit_src=${1:?unit file}; max=${2:?maximum exposure}; config=${3:-}
unit=$(basename "$unit_src")
failures=0
fail() { echo "FAIL: $*"; failures=$((failures + 1)); }
value() { sed -nE "s/^$1=(.*)$/\1/p" "$unit_src" | tail -n 1; }

dir=$(mktemp -d); trap 'rm -rf "$dir"' EXIT
cp "$unit_src" "$dir/$unit"
out=$(cd "$dir" && systemd-analyze security --offline=true --no-pager "$unit" 2>&1)
rc=$?
echo "$(systemd-analyze --version | head -n 1); systemd-analyze security --offline=true $unit: rc=$rc"
printf '%s\n' "$out" | grep -E '^✗|Overall exposure' | sed 's/^/  /'
exposure=$(printf '%s\n' "$out" | sed -nE 's/.*Overall exposure level for [^:]*: ([0-9]+(\.[0-9]+)?).*/\1/p')
if [ -z "$exposure" ]; then
  fail "no 'Overall exposure level' in the output"
elif awk -v e="$exposure" -v m="$max" 'BEGIN { exit !(e > m) }'; then
  fail "exposure $exposure is above $max"
else
  echo "exposure $exposure <= $max"
fi

if [ "$unit" = tau-controller.service ]; then
  priority=80
  if [ -n "$config" ]; then
    priority=$(sed -n '/^\[rt\]/,/^\[/s/^priority *= *\([0-9]*\).*/\1/p' "$config")
  fi
  rtprio=$(value LimitRTPRIO)
  [ -n "$rtprio" ] && [ "$rtprio" -ge "${priority:-0}" ] ||
    fail "LimitRTPRIO=$rtprio is below the SCHED_FIFO priority $priority of [rt] priority"
  [ "$(value LimitMEMLOCK)" = infinity ] || fail "LimitMEMLOCK is not infinity (mlockall)"
  [ "$(value CapabilityBoundingSet)" = "" ] && grep -q '^CapabilityBoundingSet=$' "$unit_src" ||
    fail "CapabilityBoundingSet= is not empty"
  [ -z "$(value AmbientCapabilities)" ] || fail "AmbientCapabilities= is not empty"
  [ "$(value PrivateNetwork)" != yes ] || fail "PrivateNetwork=yes: can0 would not be there"
  [ "$(value RestrictRealtime)" != yes ] || fail "RestrictRealtime=yes: SCHED_FIFO would be refused"
  if grep -E '^SystemCallFilter=~' "$unit_src" | grep -qE '@resources|@memlock'; then
    fail "the syscall filter denies @resources or @memlock"
  fi
  if allowed=$("$here/unit_syscalls.sh" "$unit_src" 2>&1); then
    for call in sched_setscheduler sched_setaffinity mlockall socket bind setsockopt ioctl \
                clock_nanosleep recvmsg sendmsg; do
      printf '%s\n' "$allowed" | grep -qx "$call" || fail "the syscall filter refuses $call"
    done
    for call in setuid setresuid capset chown mount reboot init_module; do
      printf '%s\n' "$allowed" | grep -qx "$call" && fail "the syscall filter allows $call"
    done
  else
    fail "$allowed"
  fi
  families=$(value RestrictAddressFamilies)
  [[ " $families " == *" AF_CAN "* ]] || fail "RestrictAddressFamilies= lacks AF_CAN"
  [ "$(value IPAddressDeny)" = any ] || fail "IPAddressDeny= is not any"
  [[ " $(value IPAddressAllow) " == *" localhost "* ]] || fail "IPAddressAllow= lacks localhost"
  [ "$(value User)" = tau ] || fail "User= is not tau"
fi

if [ "$failures" -eq 0 ]; then echo "1 passed, 0 failed"; exit 0; fi
echo "0 passed, 1 failed"; exit 1
