#!/usr/bin/env bash
# Checks the systemd unit with systemd-analyze verify (with ExecStart pointed at the built
# binary, since verify insists the executable exists) and fails on any complaint.
set -u
unit_src=${1:?unit file}; binary=${2:?tau-controller binary}
dir=$(mktemp -d); trap 'rm -rf "$dir"' EXIT
sed "s|/usr/bin/tau-controller|$binary|g" "$unit_src" >"$dir/tau-controller.service"
out=$(systemd-analyze verify --man=no "$dir/tau-controller.service" 2>&1)
rc=$?
# verify cannot resolve the device unit the service binds to on a machine without can0:
# that one line is expected; anything else is a defect.
complaints=$(printf '%s\n' "$out" | grep -v '^$' | grep -v 'sys-subsystem-net-devices-can0.device' || true)
echo "systemd-analyze verify: rc=$rc"
[ -n "$out" ] && printf '%s\n' "$out" | sed 's/^/  /'
if [ -n "$complaints" ]; then echo "0 passed, 1 failed"; exit 1; fi
# The unit must keep its essentials.
for key in 'Type=notify' 'WatchdogSec=' 'LimitRTPRIO=' 'LimitMEMLOCK=infinity' 'Restart=on-failure'; do
  grep -q "^$key" "$unit_src" || { echo "missing $key"; echo "0 passed, 1 failed"; exit 1; }
done
echo "1 passed, 0 failed"
