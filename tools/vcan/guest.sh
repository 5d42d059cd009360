#!/usr/bin/env bash
# Runs one command inside a throw-away qemu guest that has SocketCAN and vcan0, for hosts whose
# kernel has no CAN (CONFIG_CAN unset, as on our dev machines and CI).
#
#   tools/vcan/guest.sh [--timeout SECONDS] -- COMMAND [ARGS...]
#
# The guest boots Debian's stock linux-image-amd64 kernel (can, can-raw, can-dev and vcan are
# modules there; linux-image-cloud-amd64 has no CAN at all) with a busybox-static initramfs
# (tools/vcan/init.sh): the host's root is mounted read-only over 9p under a tmpfs overlay, the
# current working directory read-write at the same path, vcan0 is up, and COMMAND runs there as
# root with this shell's PATH, HOME and CARGO_* / PYTHON* / RUST_* / TURTLENAV_* variables. The exit
# status of COMMAND is this script's exit status (124 when the guest ran past the timeout).
#
# Set-up is idempotent: missing Debian packages are installed, the kernel .deb is downloaded and
# extracted once into $TURTLENAV_CACHE/vcan (default ~/.cache/turtlenav/vcan), `depmod -b` run on
# it, and the initramfs rebuilt only when init.sh or the module list changes. Software emulation
# (TCG) unless the CPU has vmx/svm: /dev/kvm on our machines is nested virtualisation that a stock
# kernel hangs on. TURTLENAV_GUEST_CPUS sets the guest's CPU count (default: the host's, at most 4).
set -euo pipefail
# shellcheck source=../lib.sh
. "$(dirname "${BASH_SOURCE[0]}")/../lib.sh"
log_tag=vcan-guest

here=$TURTLENAV_ROOT/tools/vcan
cache=${TURTLENAV_CACHE:-$HOME/.cache/turtlenav}/vcan
timeout_s=600

while (($#)); do
  case $1 in
    --timeout) timeout_s=$2; shift 2 ;;
    --) shift; break ;;
    *) break ;;
  esac
done
(($#)) || { echo "usage: $0 [--timeout SECONDS] -- COMMAND [ARGS...]" >&2; exit 2; }

# --- set-up (idempotent) -----------------------------------------------------------------------
need_debian_packages qemu-system-x86 busybox-static kmod

mkdir -p "$cache"
# The kernel package that linux-image-amd64 points at, pinned once per cache (re-resolved when
# the archive no longer has it and it is not extracted yet).
resolve_kernel() {
  # (awk reads to the end: an early exit could kill apt-cache with SIGPIPE, a failure under
  # pipefail.)
  apt-cache depends linux-image-amd64 2>/dev/null |
    awk '/Depends: linux-image-[0-9]/ && !found { print $2; found = 1 }'
}
# Called as a condition, where `set -e` is off: every step returns on failure itself.
fetch_kernel() { # $1: package; extracts it into $cache/$1 and runs depmod
  local pkg=$1 kroot=$cache/$1 debs
  rm -rf "$kroot" || return 1
  mkdir -p "$kroot" || return 1
  (cd "$cache" && apt-get download "$pkg" >/dev/null 2>&1) || return 1
  debs=("$cache/${pkg}"_*.deb)
  at_exit rm -f "${debs[@]}" # also when the extraction fails half-way (about 100 MB)
  [[ -f ${debs[0]} ]] || return 1
  dpkg-deb -x "${debs[0]}" "$kroot" || return 1
  depmod -b "$kroot" "${pkg#linux-image-}" || return 1 # the .deb ships no modules.dep
  rm -f "${debs[@]}"
  touch "$kroot/.done" # a half-extracted kernel has none and is fetched again
}
pkg=$(cat "$cache/kernel-package" 2>/dev/null || true)
if [[ -z $pkg || ! -f $cache/$pkg/.done ]]; then
  [[ -n $pkg ]] || pkg=$(resolve_kernel)
  log "fetching ${pkg:-linux-image-amd64}"
  if [[ -z $pkg ]] || ! fetch_kernel "$pkg"; then
    apt-get update -qq
    pkg=$(resolve_kernel)
    [[ -n $pkg ]] || die "cannot resolve linux-image-amd64"
    fetch_kernel "$pkg" || die "cannot download $pkg"
  fi
  echo "$pkg" >"$cache/kernel-package"
fi
kver=${pkg#linux-image-}
kroot=$cache/$pkg
kernel=$kroot/boot/vmlinuz-$kver
moddir=$kroot/lib/modules/$kver

# Modules for the guest, in load order (dependencies first, from modules.dep).
wanted=(virtio_pci 9pnet_virtio 9p overlay can can-raw can-dev vcan)
declare -A seen=()
order=()
add_module() { # $1: path relative to $moddir
  local rel=$1 dep
  [[ -n ${seen[$rel]:-} ]] && return
  seen[$rel]=1
  local -a deps
  read -ra deps < <(awk -v m="$rel:" '$1 == m { $1 = ""; print }' "$moddir/modules.dep") || true
  for dep in "${deps[@]}"; do
    add_module "$dep"
  done
  order+=("$rel")
}
for name in "${wanted[@]}"; do
  rel=$(awk -F: -v n="/${name//-/[-_]}.ko" '$1 ~ n"$" {print $1; exit}' "$moddir/modules.dep")
  [[ -n $rel ]] || die "module $name not in $pkg"
  add_module "$rel"
done

stamp=$(cat "$here/init.sh" /bin/busybox <(printf '%s\n' "$kver" "${order[@]}") | sha256sum | cut -c1-16)
initrd=$cache/initrd-$stamp.cpio.gz
if [[ ! -f $initrd ]]; then
  log "building initramfs"
  stage=$(mktemp -d)
  at_exit rm -rf "$stage"
  at_exit rm -f "$initrd.tmp"
  mkdir -p "$stage"/{bin,proc,sys,dev,modules}
  cp /bin/busybox "$stage/bin/busybox"
  cp "$here/init.sh" "$stage/init"
  chmod +x "$stage/init"
  : >"$stage/modules.order"
  for rel in "${order[@]}"; do
    cp "$moddir/$rel" "$stage/modules/"
    basename "$rel" >>"$stage/modules.order"
  done
  (cd "$stage" && find . | busybox cpio -o -H newc 2>/dev/null | gzip -1) >"$initrd.tmp"
  mv "$initrd.tmp" "$initrd"
  find "$cache" -maxdepth 1 -name 'initrd-*.cpio.gz' ! -name "$(basename "$initrd")" -delete
fi

# --- run -----------------------------------------------------------------------------------------
share=$(mktemp -d)
at_exit rm -rf "$share"
{
  printf 'export WORKDIR=%q\n' "$PWD"
  while IFS='=' read -r name _; do
    case $name in
      PATH | HOME | LANG | TERM | CARGO_* | RUST_* | RUSTUP_* | PYTHON* | PYENV* | TURTLENAV_* | CI)
        printf 'export %s=%q\n' "$name" "${!name}" ;;
    esac
  done < <(env)
} >"$share/env"
printf '%q ' "$@" >"$share/cmd"
echo >>"$share/cmd"

accel=tcg
cpu=max
if grep -qwE 'vmx|svm' /proc/cpuinfo && [[ -w /dev/kvm ]]; then
  accel=kvm
  cpu=host
fi
smp=${TURTLENAV_GUEST_CPUS:-$(nproc)}
((smp > 4)) && smp=4

log "booting $pkg ($accel, $smp cpus) for: $*"
set +e
timeout --foreground -k 5 "$timeout_s" qemu-system-x86_64 \
  -machine q35,accel=$accel -cpu $cpu -smp "$smp" -m 2048 \
  -kernel "$kernel" -initrd "$initrd" \
  -append "console=ttyS0 quiet loglevel=3 panic=-1 clocksource=tsc tsc=reliable rdinit=/init" \
  -virtfs local,path=/,mount_tag=hostroot,security_model=none,readonly=on,multidevs=remap \
  -virtfs "local,path=$PWD,mount_tag=work,security_model=none,multidevs=remap" \
  -virtfs "local,path=$share,mount_tag=share,security_model=none" \
  -nic none -display none -serial stdio -monitor none -no-reboot </dev/null
qemu_rc=$?
set -e
if ((qemu_rc == 124 || qemu_rc == 137)); then
  log "guest ran past ${timeout_s}s"
  exit 124
fi
if [[ ! -s $share/rc ]]; then
  log "guest stopped without an exit status (qemu exit $qemu_rc)"
  exit 1
fi
exit "$(cat "$share/rc")"
