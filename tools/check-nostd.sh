#!/usr/bin/env bash
# Proves policy-core is no_std: it builds for the Cortex-M7 target, whose sysroot has no std at
# all (so any crate in the graph that needs std fails to compile), and its rlib references no
# std symbol.
set -euo pipefail
# shellcheck source=lib.sh
. "$(dirname "${BASH_SOURCE[0]}")/lib.sh"
cd "$TURTLENAV_ROOT"
target=thumbv7em-none-eabihf

# 1. The build is only a proof if the target really has no std to link.
sysroot_lib="$(rustc --print sysroot)/lib/rustlib/$target/lib"
if compgen -G "$sysroot_lib/libstd-*" >/dev/null; then
  die "the $target sysroot ships a std: building for it proves nothing"
fi
cargo build -p policy-core --no-default-features --target "$target" --release

# 2. Belt and braces: no symbol of the std crate, defined or undefined, in the rlib (legacy
#    mangling `_ZN3std...`, v0 mangling `...C<hash>_3std...`). Checked against a host build that
#    calls std::time::Instant: it finds those symbols. (grep reads all of nm's output: with
#    `grep -q` under pipefail, nm killed by SIGPIPE after an early match would read as "none".)
references_std() {
  nm --no-sort "$1" 2>/dev/null | grep -E '_ZN3std[0-9]|C(s[0-9A-Za-z]*_)?3std[0-9]' >/dev/null
}
rlib=target/$target/release/libpolicy_core.rlib
[[ -f "$rlib" ]] || die "no $rlib after the build"
command -v nm >/dev/null || die "nm (binutils) is needed for the symbol check"
if references_std "$rlib"; then
  die "policy-core for $target references std"
fi
log "policy-core is no_std on $target"
