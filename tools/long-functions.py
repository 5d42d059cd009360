"""Functions longer than a limit in the Rust code outside tests (every crate's src/, examples/,
benches/ and build.rs; not tests/ folders, not `#[cfg(test)]` modules).

    python3 tools/long-functions.py           # lists every function over 80 lines, longest first
    python3 tools/long-functions.py --check   # exits 1 when one is over 100 lines; prints counts

A function's length is the lines from its `fn` to its closing brace, its doc comment aside.
"""

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
LIMIT = 100
LISTED = 80
FN = re.compile(r"\bfn\s+(\w+)")


def blank(text):
    """`text` with comments and string contents blanked, newlines kept (lines stay put)."""
    keep_lines = lambda m: re.sub(r"[^\n]", " ", m.group(0))  # noqa: E731
    pattern = re.compile(r'//[^\n]*|/\*.*?\*/|r(#*)".*?"\1|"(?:\\.|[^"\\])*"|\'(?:\\.|[^\'\\])\'',
                         re.S)
    return pattern.sub(keep_lines, text)


def close(text, i):
    """Index of the brace closing the one at `i`."""
    depth = 0
    for j in range(i, len(text)):
        depth += {"{": 1, "}": -1}.get(text[j], 0)
        if depth == 0:
            return j
    return len(text) - 1


def functions(path):
    """(name, first line, lines) of each function with a body in `path`, test modules aside."""
    text = blank(path.read_text())
    skip = []
    for m in re.finditer(r"#\[cfg\(test\)\]\s*(?:#\[[^\]]*\]\s*)*mod \w+\s*\{", text):
        skip.append((m.start(), close(text, m.end() - 1)))
    out = []
    for m in FN.finditer(text):
        if any(a <= m.start() <= b for a, b in skip):
            continue
        # The body's brace: the first `{` outside the signature's brackets, unless a `;` there
        # ends it first (a trait method without a body; `[f32; 24]` is inside brackets).
        brace, depth = None, 0
        for j in range(m.end(), len(text)):
            ch = text[j]
            if ch in "([":
                depth += 1
            elif ch in ")]":
                depth -= 1
            elif depth == 0 and ch in "{;":
                brace = j if ch == "{" else None
                break
        if brace is None:
            continue
        end = close(text, brace)
        first = text.count("\n", 0, m.start()) + 1
        last = text.count("\n", 0, end) + 1
        out.append((m.group(1), first, last - first + 1))
    return out


def rust_files():
    listed = subprocess.run(["git", "ls-files", "*.rs"], cwd=ROOT, capture_output=True,
                            text=True, check=True).stdout.split()
    return [ROOT / p for p in listed
            if "/tests/" not in f"/{p}" and (ROOT / p).is_file()]


def main():
    found = sorted(((n, f.relative_to(ROOT), line, name) for f in rust_files()
                    for name, line, n in functions(f)), reverse=True)
    long = [x for x in found if x[0] > LISTED]
    over = [x for x in found if x[0] > LIMIT]
    for n, f, line, name in (over if "--check" in sys.argv else long):
        print(f"{f}:{line}: fn {name}: {n} lines")
    print(f"{len(found)} functions, {len(long)} over {LISTED} lines, {len(over)} over {LIMIT}")
    return 1 if "--check" in sys.argv and over else 0


if __name__ == "__main__":
    sys.exit(main())
