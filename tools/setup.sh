#!/usr/bin/env bash
# Installs everything the project needs, idempotently: rustup targets and components, Debian
# packages, libtorch, Python packages. Safe to run again; fast when all is in place.
set -euo pipefail
cd "$(dirname "$0")/.."

log() { printf '[setup] %s\n' "$*" >&2; }

# Rust: the Cortex-M7 target (policy-core no_std build, firmware) and the lint tools.
installed_targets=$(rustup target list --installed)
if ! grep -qx thumbv7em-none-eabihf <<<"$installed_targets"; then
  log "adding rustup target thumbv7em-none-eabihf"
  rustup target add thumbv7em-none-eabihf
fi
installed_components=$(rustup component list --installed)
for component in rustfmt clippy; do
  if ! grep -q "^$component" <<<"$installed_components"; then
    log "adding rustup component $component"
    rustup component add "$component"
  fi
done

# Debian packages: one apt-get call for whatever is missing.
debian_packages=(pkg-config libfontconfig1-dev fonts-dejavu-core)
# The bus tests (tools/vcan/): a qemu guest with SocketCAN where the host kernel has none.
debian_packages+=(qemu-system-x86 busybox-static kmod)
# The Cortex-M7 firmware under QEMU (tools/qemu/): mps2-an500, and gcc for the TCG plugin.
debian_packages+=(qemu-system-arm gcc)
missing=()
for pkg in "${debian_packages[@]}"; do
  dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q 'install ok installed' || missing+=("$pkg")
done
if ((${#missing[@]})); then
  log "installing Debian packages: ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

# libtorch (from the PyPI torch wheel) for trainer-host.
if [[ -x tools/setup-libtorch.sh ]]; then
  tools/setup-libtorch.sh
fi
log "ready"
