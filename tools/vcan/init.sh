#!/bin/busybox sh
# shellcheck shell=dash
# /init of the throw-away vcan guest (see tools/vcan/guest.sh). Runs as PID 1 from the initramfs:
# loads the virtio, 9p, overlay and CAN modules, builds the root as the host's root (read-only, 9p)
# under a tmpfs overlay, mounts the working directory read-write at its host path, brings up vcan0,
# runs /run/vcan-guest/cmd in the working directory and writes its exit status to
# /run/vcan-guest/rc (a second read-write 9p share that the host reads back).
/bin/busybox --install -s /bin
export PATH=/bin
mount -t proc proc /proc
mount -t sysfs sys /sys
mount -t devtmpfs dev /dev

fail() {
  echo "vcan-guest: $*" >&2
  poweroff -f
}

while read -r module; do
  insmod "/modules/$module" || fail "insmod $module failed"
done </modules.order

p9="trans=virtio,version=9p2000.L,msize=512000"
mkdir -p /host /ovl /newroot /share
mount -t 9p -o "$p9,ro,cache=loose" hostroot /host || fail "mounting the host root failed"
mount -t 9p -o "$p9" share /share || fail "mounting the result share failed"
mount -t tmpfs -o size=512m tmpfs /ovl
mkdir -p /ovl/upper /ovl/work
mount -t overlay overlay -o lowerdir=/host,upperdir=/ovl/upper,workdir=/ovl/work /newroot ||
  fail "overlay mount failed"

# shellcheck source=/dev/null
. /share/env # WORKDIR and the exported environment, written by guest.sh
mount -t tmpfs tmpfs /newroot/tmp # before the working directory, which may lie under /tmp
mkdir -p "/newroot$WORKDIR" /newroot/run/vcan-guest
mount -t 9p -o "$p9" work "/newroot$WORKDIR" || fail "mounting the working directory failed"
mount --bind /share /newroot/run/vcan-guest
mount -t proc proc /newroot/proc
mount -t sysfs sys /newroot/sys
mount -t devtmpfs dev /newroot/dev
mkdir -p /newroot/dev/pts /newroot/dev/shm
mount -t devpts devpts /newroot/dev/pts
mount -t tmpfs tmpfs /newroot/dev/shm

# shellcheck disable=SC2016 # expanded by the chroot's sh, from the sourced environment
chroot /newroot /bin/sh -c '
  ip link set lo up &&
  ip link add dev vcan0 type vcan &&
  ip link set vcan0 mtu 16 &&
  ip link set up vcan0 &&
  cd "$WORKDIR" &&
  exec /bin/bash /run/vcan-guest/cmd'
echo "$?" >/share/rc
sync
umount /newroot/run/vcan-guest 2>/dev/null
umount /share 2>/dev/null
poweroff -f
