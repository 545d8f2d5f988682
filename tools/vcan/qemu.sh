# shellcheck shell=bash
# tools/vcan/qemu.sh: the qemu backend (KVM or TCG). Sourced by tools/vcan-run.

# qemu: Debian's PREEMPT_RT kernel, cached; a busybox initramfs; the host root over 9p/virtiofs.
qemu_bin() { echo "${TAU_QEMU:-qemu-system-x86_64}"; }
qemu_missing() {
  command -v "$(qemu_bin)" >/dev/null 2>&1 || { echo "'$(qemu_bin)' is not installed (apt-get install qemu-system-x86, or run tools/deps)"; return; }
  [ -x /bin/busybox ] || { echo "busybox-static is not installed (run tools/deps)"; return; }
  command -v cpio >/dev/null 2>&1 || { echo "cpio is not installed (run tools/deps)"; return; }
  if [ "$fs" = virtiofs ] && [ ! -x /usr/lib/qemu/virtiofsd ]; then echo "/usr/lib/qemu/virtiofsd is missing (package qemu-system-common)"; fi
}

kvm_dev=${TAU_VCAN_KVM_DEV:-/dev/kvm}  # (another device only for the self-test)
# How long a KVM probe boot may take (a KVM guest boots in a few seconds; one that hangs is
# given up after this). TAU_VCAN_KVM_PROBE_S, 5 to 600 s; the self-test waits 5 s.
kvm_probe_s=${TAU_VCAN_KVM_PROBE_S:-20}
kvm_usable() { [ -c "$kvm_dev" ] && [ -r "$kvm_dev" ] && [ -w "$kvm_dev" ]; }

run_qemu() {  # run_qemu ACCEL CMD... ; returns the command's status
  local acc=$1; shift
  local kdir
  kdir=$(qemu_kernel) || die "no vcan: cannot prepare the QEMU guest kernel"
  local m n
  m=${mem:-1536M}
  n=${cpus:-$(( $(nproc) < 2 ? $(nproc) : 2 ))}
  make_run_dir "$@"
  echo "$kdir/modules" >"$rundir/modules"
  # shellcheck disable=SC2054  # (commas: QEMU's option syntax, here and below)
  local accel_args=(-accel tcg,thread=multi,tb-size=256 -cpu max)
  [ "$acc" = kvm ] && accel_args=(-accel kvm -cpu host)
  local fs_args=() cache_mode
  if [ "$fs" = virtiofs ]; then
    cache_mode=${TAU_VCAN_FS_CACHE:-always}
    /usr/lib/qemu/virtiofsd --socket-path="$rundir/vfs.sock" -o source=/ -o "cache=$cache_mode" -o sandbox=chroot \
      >/dev/null 2>"$rundir/virtiofsd.log" &
    virtiofsd_pid=$!
    local i
    for i in $(seq 50); do [ -S "$rundir/vfs.sock" ] && break; sleep 0.1; done
    # shellcheck disable=SC2054
    fs_args=(-object "memory-backend-memfd,id=mem,size=$m,share=on" -numa node,memdev=mem
             -chardev "socket,id=vfs,path=$rundir/vfs.sock"
             -device vhost-user-fs-pci,chardev=vfs,tag=hostroot)
  else
    cache_mode=${TAU_VCAN_FS_CACHE:-loose}
    fs_args=(-virtfs "local,path=/,mount_tag=hostroot,security_model=passthrough,multidevs=remap")
  fi
  local wrap=() init_arg=""
  if [ -n "$root_dir" ]; then
    # systemd as PID 1 on an overlay of DIR over 9p (see with_root); the run directory as a
    # second 9p share (the command's exit status, its output when no virtio port).
    wrap=(unshare -m --propagation private -- "$self" --with-root "$rundir" "$root_dir" "qemu-$acc" "")
    fs_args=(-virtfs "local,path=$rundir/merged,mount_tag=hostroot,security_model=passthrough,multidevs=remap"
             -virtfs "local,path=$rundir,mount_tag=taurun,security_model=passthrough,multidevs=remap")
    init_arg="tau.init=/lib/systemd/systemd systemd.unit=multi-user.target"
  fi
  busy_kind=vcpu; plan_priority "$n"
  local t0
  t0=$(now_ns)
  setsid "${wrap[@]}" "${prio_cmd[@]}" "$(qemu_bin)" "${accel_args[@]}" -m "$m" -smp "$n" -nodefaults -no-user-config \
    -name tau-vcan-run,debug-threads=on \
    -display none -no-reboot -serial "file:$rundir/console" \
    -kernel "$kdir/vmlinuz" -initrd "$kdir/initramfs-$initramfs_format.cpio.gz" \
    -append "console=ttyS0 quiet panic=-1 no_timer_check tau.fs=$fs tau.cache=$cache_mode tau.dir=$rundir tau.self=$self tau.backend=qemu-$acc $init_arg" \
    -device virtio-serial-pci \
    -chardev "file,id=out,path=$rundir/stdout" -device virtserialport,chardev=out,name=tau.out \
    -chardev "file,id=err,path=$rundir/stderr" -device virtserialport,chardev=err,name=tau.err \
    -chardev "file,id=info,path=$rundir/info" -device virtserialport,chardev=info,name=tau.info \
    "${fs_args[@]}" </dev/null >"$rundir/qemu.log" 2>&1 &
  guest_pid=$!
  n_vcpus=$n
  if [ -n "$vcpu_rr" ]; then raise_vcpus "$guest_pid" "$vcpu_rr" "$vcpu_max" "$n" & fi
  local rc
  wait_guest "qemu ($acc, $fs cache=$cache_mode)" "$t0"
  rc=$?
  if [ "$rc" = 125 ]; then tail -n 5 "$rundir/qemu.log" "$rundir/virtiofsd.log" 2>/dev/null >&2; fi
  [ -n "${virtiofsd_pid:-}" ] && { kill "$virtiofsd_pid" 2>/dev/null; wait "$virtiofsd_pid" 2>/dev/null; virtiofsd_pid=""; }
  rm -rf "$rundir"; rundir=""
  return "$rc"
}

# /dev/kvm may exist without working (nested virtualisation off: the guest hangs after "Booting
# from ROM"): a probe boot must finish within a few seconds, else TCG. Asked once per machine.
kvm_works() {
  local v
  v=$(verdict_get kvm)
  if [ -z "$v" ] || [ "${1:-}" = fresh ]; then
    if ! kvm_usable; then
      v="no: $kvm_dev is missing or not accessible"
    else
      local t0 rc
      t0=$(now_ns)
      # The guest's own deadline ($kvm_probe_s s from its start) ends a hanging probe:
      # wait_guest kills the guest's whole process group. (A watchdog that killed this
      # subshell instead left the hanging QEMU running, a core spinning for the rest of the
      # run: a subshell does not keep the caller's traps.) From /, with a plain program, as
      # the UML probe (uml_works).
      ( cd / && root_dir="" quiet=1 timeout_s=$((kvm_probe_s / 2)) hard_s=$kvm_probe_s \
          run_qemu kvm /bin/true ) >/dev/null 2>&1
      rc=$?
      if [ "$rc" = 0 ]; then v="ok (probe $(secs_since "$t0") s)"; else v="no: a KVM probe boot did not finish within $kvm_probe_s s (exit $rc)"; fi
    fi
    verdict_set kvm "$v"
  fi
  echo "$v"
  [[ "$v" == ok* ]]
}

pick_accel() {
  case "$accel" in
    kvm) kvm_usable || die "--accel kvm: $kvm_dev is missing or not accessible"; echo kvm ;;
    tcg) echo tcg ;;
    auto) if kvm_works >/dev/null; then echo kvm; else echo tcg; fi ;;
  esac
}
