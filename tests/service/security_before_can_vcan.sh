#!/usr/bin/env bash
# Security before the drives (issue 25), on a real vcan bus: with DDS Security files that the
# start refuses (an identity certificate of another CA, permissions signed by another CA,
# tampered permissions), tau-controller exits non-zero naming the file and the master sends
# no CAN frame at all (candump on vcan0 sees nothing); with the cell's good files the same
# start does reach the bus (its first frames are NMT reset communication: the capture works).
#   security_before_can_vcan.sh TAU_CONTROLLER [VCAN-RUN OPTIONS...]
set -uo pipefail
lines() { local n; n=$(grep -c . "$1" 2>/dev/null); echo "${n:-0}"; }
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)

# ================================ inside the guest ============================================
if [ "${1:-}" = --inside ]; then
  shared=$2 ctl=$3
  failures=0
  fail() { echo "FAIL: $*"; failures=$((failures + 1)); }
  # One start of the controller with the files of DIR; the frames candump saw in $shared/NAME.log.
  start() {
    local name=$1 dir=$2 cfg="$shared/$1.toml"
    printf '[can]\ninterface = "vcan0"\nboot_timeout_ms = 1000\n[dds]\nsecurity = true\nsecurity_dir = "%s"\nidentity = "controller"\ntopic_prefix = "secvcan"\n' \
      "$dir" >"$cfg"
    # candump is listening once it holds its raw CAN socket: wait for that (a slow guest
    # takes its time), not for a fixed time.
    stdbuf -oL candump -L vcan0 >"$shared/$name.frames" 2>/dev/null &
    local dump=$! waited=0
    until find /proc/"$dump"/fd -lname 'socket:*' 2>/dev/null | grep -q .; do
      waited=$((waited + 1))
      [ "$waited" -lt 600 ] || { fail "candump did not open its socket"; break; }
      sleep 0.05
    done
    sleep 0.1  # from the socket to its bind
    timeout 60 "$ctl" -c "$cfg" >"$shared/$name.log" 2>&1
    echo $? >"$shared/$name.rc"
    # Whatever the master sent is in candump's socket by now; give it time to write it out.
    sleep 2
    kill "$dump" 2>/dev/null
    wait "$dump" 2>/dev/null
  }
  start good "$shared/good"
  for bad in other-ca-certificate other-ca-permissions tampered-permissions; do
    start "$bad" "$shared/$bad"
  done
  exit "$failures"
fi

# ================================ on the host =================================================
ctl=${1:?tau-controller}
shift
command -v candump >/dev/null || { echo "FAIL: candump (can-utils) is missing"; exit 1; }
shared=$(mktemp -d /var/tmp/tau-security-can.XXXXXX)
trap 'rm -rf "$shared"' EXIT
failures=0
fail() { echo "FAIL: $*"; failures=$((failures + 1)); }

"$root/tools/dds-certs" --prefix secvcan "$shared/good" >/dev/null || { echo "FAIL: dds-certs"; exit 1; }
"$root/tools/dds-certs" --prefix secvcan "$shared/other" >/dev/null || { echo "FAIL: dds-certs (other CA)"; exit 1; }
for bad in other-ca-certificate other-ca-permissions tampered-permissions; do
  cp -r "$shared/good" "$shared/$bad"
done
cp "$shared/other/controller.pem" "$shared/other/controller.key" "$shared/other-ca-certificate/"
cp "$shared/other/controller.permissions.p7s" "$shared/other-ca-permissions/"
# One byte of the signed permissions' content changed (the S/MIME signature no longer holds).
sed -i '0,/<allow_rule>/s//<allow_rule >/' "$shared/tampered-permissions/controller.permissions.p7s"
cmp -s "$shared/good/controller.permissions.p7s" "$shared/tampered-permissions/controller.permissions.p7s" &&
  { echo "FAIL: could not tamper with the permissions"; exit 1; }

"$root/tools/vcan-run" -t 600 "$@" -- "$0" --inside "$shared" "$ctl"
rc=$?
[ "$rc" = 0 ] || fail "the guest part ended with exit $rc"

# The good files: the start got past DDS to the bus (no drives here: it stops at the boot-up).
good_frames=$(lines "$shared/good.frames")
echo "good files: exit $(cat "$shared/good.rc" 2>/dev/null), $good_frames CAN frames from the master"
[ "$good_frames" -gt 0 ] || fail "with good files no CAN frame was seen: the capture proves nothing"
grep -q "no boot-up from drive" "$shared/good.log" || fail "with good files the start did not reach the drives: $(tail -n 3 "$shared/good.log")"
for bad in other-ca-certificate other-ca-permissions tampered-permissions; do
  frames=$(lines "$shared/$bad.frames")
  rc=$(cat "$shared/$bad.rc" 2>/dev/null || echo '?')
  why=$(grep -m1 -E 'controller\.(pem|permissions\.p7s)' "$shared/$bad.log")
  echo "$bad: exit $rc, $frames CAN frames; $why"
  [ "$rc" != 0 ] || fail "$bad: the controller started"
  [ "$frames" = 0 ] || fail "$bad: the master sent $frames CAN frames before the refusal: $(head -n 3 "$shared/$bad.frames")"
  case "$why" in
    *controller.pem*|*controller.permissions.p7s*) ;;
    *) fail "$bad: the refusal does not name the file: $(tail -n 3 "$shared/$bad.log")" ;;
  esac
done
if [ "$failures" -eq 0 ]; then echo "1 passed, 0 failed"; exit 0; fi
echo "0 passed, 1 failed"; exit 1
