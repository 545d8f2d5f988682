#!/usr/bin/env bash
# Installs the .deb into a throwaway copy-on-write overlay of this machine's / (a private
# mount namespace: nothing reaches the real system) and checks what the maintainer scripts
# and dpkg do:
#   package_install.sh tau-controller_*.deb
# - dpkg -i succeeds; postinst made the system user and group tau (no login shell);
# - the conffiles are /etc/tau/controller.toml and cyclonedds.xml, and a changed one survives a
#   reinstall (dpkg keeps the administrator's version);
# - the installed units pass systemd-analyze verify, the controller's exposure is <= 1.5;
# - tau-controller --check, run as tau, reads the installed configuration;
# - dpkg -r keeps /etc/tau, dpkg -P removes it (the user tau stays, by design).
# Needs root (unshare --mount, chroot). systemd is not PID 1 here, so the scripts' systemctl
# calls are skipped as on any system without systemd running.
set -uo pipefail
deb=$(readlink -f "${1:?the .deb}")
[ "$(id -u)" = 0 ] || { echo "package_install: needs root (mount namespace, chroot)"; exit 1; }
[ -f "$deb" ] || { echo "package_install: no such file $deb"; exit 1; }

if [ "${2:-}" != --inside ]; then
  exec unshare --mount --propagation private -- "$0" "$deb" --inside
fi

# ---- in the private mount namespace --------------------------------------------------------
base=$(mktemp -d)
mount -t tmpfs tmpfs "$base" || exit 1
mkdir "$base/upper" "$base/work" "$base/root"
mount -t overlay overlay -o "lowerdir=/,upperdir=$base/upper,workdir=$base/work" "$base/root" || {
  echo "package_install: cannot mount an overlay of /"; exit 1; }
r=$base/root
for fs in proc sys dev; do mount --rbind "/$fs" "$r/$fs"; done
mount -t tmpfs tmpfs "$r/tmp"
mount -t tmpfs tmpfs "$r/run"
cp "$deb" "$r/tmp/"
in_root() { chroot "$r" env -i PATH=/usr/sbin:/usr/bin:/sbin:/bin LANG=C.UTF-8 "$@"; }
failures=0
fail() { echo "FAIL: $*"; failures=$((failures + 1)); }
step() { echo "package_install: $*"; }
name=$(basename "$deb")

in_root dpkg-query -W tau-controller >/dev/null 2>&1 && in_root dpkg -P tau-controller >/dev/null
in_root getent passwd tau >/dev/null && step "(the user tau exists already on this machine)"
step "dpkg -i $name"
in_root dpkg -i "/tmp/$name" 2>&1 | sed 's/^/  /'
[ "${PIPESTATUS[0]}" = 0 ] || fail "dpkg -i failed"
user=$(in_root getent passwd tau); group=$(in_root getent group tau)
step "user: $user; group: $group"
[ -n "$user" ] && [ -n "$group" ] || fail "postinst did not make the user and group tau"
uid=$(echo "$user" | cut -d: -f3)
[ -n "$uid" ] && [ "$uid" -lt 1000 ] || fail "tau is not a system user (uid $uid)"
[ "$(echo "$user" | cut -d: -f7)" = /usr/sbin/nologin ] || fail "tau has a login shell"
conffiles=$(in_root dpkg-query -W -f='${Conffiles}\n' tau-controller | awk 'NF {print $1}' | tr '\n' ' ')
step "conffiles: $conffiles"
[ "$conffiles" = "/etc/tau/controller.toml /etc/tau/cyclonedds.xml " ] || fail "conffiles are not the two /etc/tau files"

for unit in tau-controller.service tau-fake-drive@vcan0.service; do
  out=$(in_root systemd-analyze verify --man=no "$unit" 2>&1 | grep -v 'sys-subsystem-net-devices-.*\.device')
  [ -z "$out" ] && step "systemd-analyze verify $unit: clean" || fail "verify $unit: $out"
done
exposure=$(in_root systemd-analyze security --offline=true --no-pager tau-controller.service 2>&1 |
           sed -nE 's/.*Overall exposure level for [^:]*: ([0-9.]+).*/\1/p')
step "installed tau-controller.service: exposure $exposure"
awk -v e="${exposure:-99}" 'BEGIN { exit !(e <= 1.5) }' || fail "exposure ${exposure:-?} above 1.5"

check=$(in_root setpriv --reuid=tau --regid=tau --init-groups -- /usr/bin/tau-controller --check 2>&1)
step "as tau: tau-controller --check: $(echo "$check" | tail -n 1)"
echo "$check" | grep -q 'configuration OK' || fail "tau-controller --check as tau: $check"
in_root man -w tau-controller >/dev/null 2>&1 || fail "no man page for tau-controller"

echo "# changed by the administrator" >>"$r/etc/tau/controller.toml"
in_root dpkg -i --force-confold "/tmp/$name" >/dev/null 2>&1 || fail "reinstall failed"
grep -q 'changed by the administrator' "$r/etc/tau/controller.toml" && step "reinstall: the changed conffile kept" ||
  fail "the administrator's change to controller.toml was lost on reinstall"

in_root dpkg -r tau-controller >/dev/null 2>&1 || fail "dpkg -r failed"
[ -f "$r/etc/tau/controller.toml" ] && [ ! -e "$r/usr/bin/tau-controller" ] &&
  step "dpkg -r: programs gone, /etc/tau kept" || fail "dpkg -r: unexpected files"
in_root dpkg -P tau-controller >/dev/null 2>&1 || fail "dpkg -P failed"
[ ! -e "$r/etc/tau/controller.toml" ] && step "dpkg -P: /etc/tau/controller.toml removed" ||
  fail "dpkg -P left /etc/tau/controller.toml"

if [ "$failures" -eq 0 ]; then echo "1 passed, 0 failed"; exit 0; fi
echo "0 passed, 1 failed"; exit 1
