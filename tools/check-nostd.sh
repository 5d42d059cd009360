#!/usr/bin/env bash
# Proves policy-core is no_std: it builds for the Cortex-M7 target, whose sysroot has no std at
# all (so any crate in the graph that needs std fails to compile), and its rlib references no
# std symbol.
set -euo pipefail
cd "$(dirname "$0")/.."
target=thumbv7em-none-eabihf

# 1. The build is only a proof if the target really has no std to link.
sysroot_lib="$(rustc --print sysroot)/lib/rustlib/$target/lib"
if compgen -G "$sysroot_lib/libstd-*" >/dev/null; then
  echo "the $target sysroot ships a std: building for it proves nothing" >&2
  exit 1
fi
cargo build -p policy-core --no-default-features --target "$target" --release

# 2. Belt and braces: no symbol of the std crate, defined or undefined, in the rlib (legacy
#    mangling `_ZN3std...`, v0 mangling `...C<hash>_3std...`). Checked against a host build that
#    calls std::time::Instant: it finds those symbols.
references_std() {
  nm --no-sort "$1" 2>/dev/null | grep -qE '_ZN3std[0-9]|C(s[0-9A-Za-z]*_)?3std[0-9]'
}
rlib=target/$target/release/libpolicy_core.rlib
[[ -f "$rlib" ]] || { echo "no $rlib after the build" >&2; exit 1; }
command -v nm >/dev/null || { echo "nm (binutils) is needed for the symbol check" >&2; exit 1; }
if references_std "$rlib"; then
  echo "policy-core for $target references std" >&2
  exit 1
fi
echo "policy-core is no_std on $target"
