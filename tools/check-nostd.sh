#!/usr/bin/env bash
# Proves policy-core is no_std: it builds for the Cortex-M7 target, which has no std at all,
# and the rlib links against nothing from std.
set -euo pipefail
cd "$(dirname "$0")/.."
target=thumbv7em-none-eabihf
cargo build -p policy-core --no-default-features --target "$target" --release
# The target has no std to link: a dependency that pulled in std would have failed above.
# Check the metadata too, so a future `extern crate std` behind a feature cannot slip in.
rlib=$(ls -t target/$target/release/libpolicy_core-*.rlib 2>/dev/null | head -1 || true)
[[ -n "$rlib" ]] || rlib=target/$target/release/libpolicy_core.rlib
if strings "$rlib" | grep -qE '(^|[^a-z_])std-[0-9a-f]{8,}'; then
  echo "policy-core for $target references std" >&2
  exit 1
fi
echo "policy-core is no_std on $target"
