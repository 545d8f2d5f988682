# shellcheck shell=bash
# tools/vcan/root.sh: the file system of a --root DIR --init systemd guest (uml and qemu),
# sourced by tools/vcan-run for its internal --with-root (see run_uml, run_qemu).

# On the host, in a private mount namespace: the guest's root, an overlay of DIR (which stays
# unchanged) plus the two units, tools/vcan-run with its parts (tools/vcan/) and (uml) the guest
# kernel's CAN modules; uml: as an ext4 image. Then execs the emulator.
with_root() {  # with_root RUN_DIR DIR BACKEND MODULES_DIR|"" EMULATOR ARGS...
  local run=$1 dir=$2 backend=$3 mods=$4; shift 4
  set -e
  mkdir -p "$run/upper" "$run/work" "$run/merged"
  mount -t overlay overlay -o "lowerdir=$dir,upperdir=$run/upper,workdir=$run/work" "$run/merged"
  local m=$run/merged ver unitdir=$run/merged/etc/systemd/system
  install -D -m 755 "$self" "$m/usr/local/lib/vcan-run/vcan-run"
  install -D -m 644 -t "$m/usr/local/lib/vcan-run/vcan" "$parts"/*
  mkdir -p "$m/vcan-run" "$unitdir/sysinit.target.wants" "$unitdir/multi-user.target.wants"
  cat >"$unitdir/vcan-run-interfaces.service" <<UNIT
[Unit]
Description=vcan-run: vcan interfaces $(cat "$run/interfaces") (and lo) up
DefaultDependencies=no
After=systemd-udevd.service systemd-modules-load.service
Before=network-pre.target
Wants=network-pre.target

[Service]
Type=oneshot
RemainAfterExit=yes
ExecStart=/usr/local/lib/vcan-run/vcan-run --guest-interfaces $(cat "$run/interfaces")
UNIT
  cat >"$unitdir/vcan-run.service" <<UNIT
[Unit]
Description=vcan-run: the command
After=multi-user.target

[Service]
Type=oneshot
TimeoutStartSec=infinity
ExecStart=/usr/local/lib/vcan-run/vcan-run --inside-systemd $backend $run
UNIT
  ln -sf ../vcan-run-interfaces.service "$unitdir/sysinit.target.wants/"
  ln -sf ../vcan-run.service "$unitdir/multi-user.target.wants/"
  if [ -n "$mods" ]; then  # uml: can, can-raw, can-bcm, can-dev, vcan where modprobe looks
    ver=${mods##*/}
    mkdir -p "$m/usr/lib/modules/$ver/kernel/net" "$m/usr/lib/modules/$ver/kernel/drivers/net"
    cp -a "$mods/kernel/net/can" "$m/usr/lib/modules/$ver/kernel/net/"
    cp -a "$mods/kernel/drivers/net/can" "$m/usr/lib/modules/$ver/kernel/drivers/net/"
    cp -a "$mods"/modules.builtin* "$mods/modules.order" "$m/usr/lib/modules/$ver/"
    depmod -b "$m" "$ver"
  fi
  if [ "$backend" = uml ]; then
    local mb
    mb=$(du -sm "$m" 2>/dev/null | awk '{print $1 + 512}')
    mkfs.ext4 -q -F -L tau-root -d "$m" "$run/root.img" "${mb}M"
  fi
  set +e
  exec "$@"
}
