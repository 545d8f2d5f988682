#!/usr/bin/env bash
# Checks a systemd unit with systemd-analyze verify (with ExecStart pointed at the built
# binary, since verify insists the executable exists) and fails on any complaint.
#   systemd_verify.sh UNIT_FILE BINARY [INSTANCE]
# BINARY replaces /usr/bin/<its name> in the unit. A template (NAME@.service) is verified as
# the instance NAME@INSTANCE.service (default vcan0). Then the unit's essentials are checked.
set -u
unit_src=${1:?unit file}; binary=${2:?binary}; instance=${3:-vcan0}
unit=$(basename "$unit_src")
dir=$(mktemp -d); trap 'rm -rf "$dir"' EXIT
sed "s|/usr/bin/$(basename "$binary")\b|$binary|g" "$unit_src" >"$dir/$unit"
target=$unit
case "$unit" in *@.service) target=${unit%@.service}@$instance.service ;; esac
out=$(systemd-analyze verify --man=no "$dir/$target" 2>&1)
rc=$?
# verify cannot resolve the device unit the service binds to on a machine without can0:
# that one line is expected; anything else is a defect.
complaints=$(printf '%s\n' "$out" | grep -v '^$' | grep -v 'sys-subsystem-net-devices-.*\.device' || true)
echo "systemd-analyze verify $target: rc=$rc"
[ -n "$out" ] && printf '%s\n' "$out" | sed 's/^/  /'
if [ -n "$complaints" ] || [ "$rc" -ne 0 ]; then echo "0 passed, 1 failed"; exit 1; fi
# The unit must keep its essentials.
case "$unit" in
  tau-controller.service)
    keys=('Type=notify' 'WatchdogSec=' 'LimitRTPRIO=' 'LimitMEMLOCK=infinity' 'Restart=on-failure'
          'ExecStart=/usr/bin/tau-controller --config /etc/tau/controller.toml$'
          'Environment=CYCLONEDDS_URI=file:///etc/tau/cyclonedds.xml$' 'User=tau$' 'Group=tau$'
          'CapabilityBoundingSet=$' 'AmbientCapabilities=$' 'NoNewPrivileges=yes$') ;;
  tau-fake-drive@.service)
    keys=('ExecStart=/usr/bin/tau-fake-drive --interface %I ' 'BindsTo=sys-subsystem-net-devices-%i.device$'
          'CapabilityBoundingSet=$' 'NoNewPrivileges=yes$') ;;
  *) keys=() ;;
esac
for key in "${keys[@]}"; do
  grep -q "^$key" "$unit_src" || { echo "missing $key"; echo "0 passed, 1 failed"; exit 1; }
done
echo "1 passed, 0 failed"
