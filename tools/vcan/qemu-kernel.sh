# shellcheck shell=bash
# tools/vcan/qemu-kernel.sh: the qemu guest's kernel and initramfs, fetched and made once into
# the cache. Sourced by tools/vcan-run.

# The modules the guest loads from its initramfs, dependencies first.
guest_modules=(
  drivers/virtio/virtio_ring.ko drivers/virtio/virtio.ko
  drivers/virtio/virtio_pci_legacy_dev.ko drivers/virtio/virtio_pci_modern_dev.ko
  drivers/virtio/virtio_pci.ko
  fs/netfs/netfs.ko fs/fscache/fscache.ko net/9p/9pnet.ko net/9p/9pnet_virtio.ko fs/9p/9p.ko
  fs/fuse/fuse.ko fs/fuse/virtiofs.ko
  net/can/can.ko net/can/can-raw.ko net/can/can-bcm.ko drivers/net/can/dev/can-dev.ko
  drivers/net/can/vcan.ko drivers/char/virtio_console.ko
)
initramfs_format=5  # bump when tools/vcan/initramfs-init changes

# Prints the cached kernel folder (vmlinuz, initramfs.cpio.gz), fetching it on first use.
# Offline after the first fetch: when apt cannot answer, the newest cached kernel is used.
qemu_kernel() {
  local pkg="" kdir
  pkg=$(apt-cache depends linux-image-rt-amd64 2>/dev/null | awk '/Depends: linux-image-[0-9]/ {print $2; exit}')
  if [ -z "$pkg" ]; then
    kdir=$(ls -d "$cache"/kernel-*/ 2>/dev/null | sort -V | tail -n 1)
    [ -n "$kdir" ] && [ -f "$kdir/initramfs-$initramfs_format.cpio.gz" ] && { echo "${kdir%/}"; return 0; }
    if [ "$(id -u)" -eq 0 ]; then
      apt-get update -qq >/dev/null 2>&1
      pkg=$(apt-cache depends linux-image-rt-amd64 2>/dev/null | awk '/Depends: linux-image-[0-9]/ {print $2; exit}')
    fi
    [ -n "$pkg" ] || { echo "no cached guest kernel and apt knows no linux-image-rt-amd64 (run apt-get update)" >&2; return 1; }
  fi
  local ver=${pkg#linux-image-}
  kdir="$cache/kernel-$ver"
  if [ ! -f "$kdir/initramfs-$initramfs_format.cpio.gz" ]; then
    (
      flock 9
      [ -f "$kdir/initramfs-$initramfs_format.cpio.gz" ] && exit 0
      set -e
      work=$(mktemp -d "$cache/.fetch.XXXXXX")
      trap 'rm -rf "$work"' EXIT
      if [ ! -f "$kdir/vmlinuz" ]; then
        echo "vcan-run: fetching the guest kernel $pkg (once; cached in $cache)" >&2
        ( cd "$work" && apt-get download "$pkg" >/dev/null 2>"$work/apt.err" ) || {
          cat "$work/apt.err" >&2; echo "vcan-run: apt-get download $pkg failed" >&2; exit 1; }
        rm -rf "$kdir.tmp"; mkdir -p "$kdir.tmp/lib"
        # The kernel, and the module folders a CAN test may load (can, vcan, qdiscs, virtio,
        # 9p/virtiofs; about 45 MB instead of 390), with their dependency index.
        dpkg-deb --fsys-tarfile "$work"/*.deb | tar -x -C "$kdir.tmp" \
          "./boot/vmlinuz-$ver" "./boot/config-$ver" "./lib/modules/$ver/modules.order" \
          "./lib/modules/$ver/modules.builtin" "./lib/modules/$ver/modules.builtin.modinfo" \
          "./lib/modules/$ver/kernel/net" "./lib/modules/$ver/kernel/drivers/net/can" \
          "./lib/modules/$ver/kernel/drivers/virtio" "./lib/modules/$ver/kernel/drivers/char" \
          "./lib/modules/$ver/kernel/fs/9p" "./lib/modules/$ver/kernel/fs/fuse" \
          "./lib/modules/$ver/kernel/fs/netfs" "./lib/modules/$ver/kernel/fs/fscache" \
          "./lib/modules/$ver/kernel/lib" "./lib/modules/$ver/kernel/crypto"
        depmod -b "$kdir.tmp" "$ver"
        mv "$kdir.tmp/boot/vmlinuz-$ver" "$kdir.tmp/vmlinuz"
        mv "$kdir.tmp/boot/config-$ver" "$kdir.tmp/config"
        mv "$kdir.tmp/lib/modules" "$kdir.tmp/modules"
        rmdir "$kdir.tmp/boot" "$kdir.tmp/lib"
        rm -rf "$kdir"; mv "$kdir.tmp" "$kdir"
      fi
      make_initramfs "$kdir" "$work/initramfs"
    ) 9>"$cache/.lock" || return 1
  fi
  echo "$kdir"
}

make_initramfs() {  # make_initramfs KERNEL_DIR WORK_DIR
  local kdir=$1 root=$2 m
  mkdir -p "$root"/{bin,dev,proc,sys,newroot,modules}
  cp /bin/busybox "$root/bin/busybox"
  local ver=${kdir##*/kernel-}
  for m in "${guest_modules[@]}"; do cp "$kdir/modules/$ver/kernel/$m" "$root/modules/"; done
  printf '%s\n' "${guest_modules[@]##*/}" >"$root/modules/order"
  cp "$parts/initramfs-init" "$root/init"
  chmod +x "$root/init"
  ( cd "$root" && find . | cpio -o -H newc --quiet | gzip -1 ) >"$kdir/initramfs-$initramfs_format.cpio.gz.tmp"
  mv "$kdir/initramfs-$initramfs_format.cpio.gz.tmp" "$kdir/initramfs-$initramfs_format.cpio.gz"
}
