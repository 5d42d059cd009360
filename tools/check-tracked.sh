#!/usr/bin/env bash
# Fails when a tracked file is a build product: an ELF file (executable, shared object, object
# file), an ar archive (.a, .rlib), a Python wheel, a Windows or macOS binary. Build outputs go
# stale with the next build and bloat every clone; `.gitignore` keeps them out, this catches what
# slips past it (`git add -f`, a rule missing). Reads every tracked file's first bytes.
set -euo pipefail
# shellcheck source=lib.sh
. "$(dirname "${BASH_SOURCE[0]}")/lib.sh"
cd "$TURTLENAV_ROOT"
log_tag=check-tracked

python3 - <<'PY'
import subprocess
import sys

# Magic numbers of build products (first bytes of the file).
MAGIC = {
    b"\x7fELF": "ELF (executable, shared object or object file)",
    b"!<arch>\n": "ar archive (static library, .rlib)",
    b"MZ": "Windows executable or DLL",
    b"\xcf\xfa\xed\xfe": "Mach-O binary",
    b"\xfe\xed\xfa\xcf": "Mach-O binary",
    b"\xca\xfe\xba\xbe": "Mach-O universal binary or Java class",
}
SUFFIXES = {".so": "shared object", ".whl": "Python wheel", ".pyd": "Python extension",
            ".dylib": "shared library", ".dll": "DLL", ".rlib": "Rust library", ".o": "object file",
            ".a": "static library"}

listing = subprocess.run(["git", "ls-files", "-z"], check=True, capture_output=True).stdout
names = [n for n in listing.decode().split("\0") if n]
bad = []
for name in names:
    kind = next((k for s, k in SUFFIXES.items() if name.endswith(s)), None)
    if kind is None and ".so." in name.rsplit("/", 1)[-1]:
        kind = "versioned shared object"
    if kind is None:
        try:
            with open(name, "rb") as f:
                head = f.read(8)
        except (FileNotFoundError, IsADirectoryError):
            continue  # deleted in the work tree, or a submodule
        kind = next((k for m, k in MAGIC.items() if head.startswith(m)), None)
    if kind:
        bad.append(f"{name}: {kind}")
if bad:
    print("tracked build products (remove with `git rm --cached`, ignore in .gitignore):",
          *bad, sep="\n  ", file=sys.stderr)
    sys.exit(1)
print(f"{len(names)} tracked files, no build products")
PY
