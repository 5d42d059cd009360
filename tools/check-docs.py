"""Docs that cannot drift: every `docs/SPEC.md section N` named anywhere in the tracked text
files is a section of docs/SPEC.md, and every repository path the Markdown files name exists.

    python3 tools/check-docs.py        # prints the counts; exits 1 listing what is wrong

A path is a token that starts with one of the repository's top-level folders (`sim-host/...`,
`docs/...`) or a top-level file; tokens with a placeholder (`*`, `{`, `<`, `...`, upper-case
words such as `RUN` or `NAME`) are examples, not paths, and are skipped, as are paths under
folders that commands create (`runs/`, `target/`).
"""

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TEXT = (".md", ".rs", ".py", ".sh", ".toml")
SECTION_REF = re.compile(r"SPEC(?:\.md)?,? sections? ((?:\d+(?:\s*(?:-|,|and|to)\s*)?)+)")
# A citation of the tracker: the word issue or stop followed by a number (with or without `#`),
# or "the issue", "this issue", "issue's".
TRACKER = re.compile(r"\b(?:[Ii]ssues? #?\d+|[Ss]tops? \d+\b|[Tt]he issue\b|[Tt]his issue\b|issue's)")
PATH_TOKEN = re.compile(r"[A-Za-z0-9_.\-]+(?:/[A-Za-z0-9_.\-]+)+/?")


def tracked():
    out = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True,
                         check=True).stdout
    return [p for p in out.splitlines() if (ROOT / p).is_file()]


def spec_sections():
    text = (ROOT / "docs/SPEC.md").read_text()
    return {int(m) for m in re.findall(r"^## (\d+)\.", text, re.M)}


def numbers(group):
    out = set()
    for a, b in re.findall(r"(\d+)(?:\s*-\s*(\d+))?", group):
        out.update(range(int(a), int(b or a) + 1))
    return out


def check(texts, known, sections):
    """Errors, section references and paths of `texts` (path -> text), against the tracked
    files `known` and the SPEC's `sections`."""
    dirs = {str(d) for p in known for d in Path(p).parents}
    tops = {p.split("/")[0] for p in known}
    errors, refs, paths = [], 0, 0
    for f, text in texts.items():
        for line_no, line in enumerate(text.splitlines(), 1):
            for m in TRACKER.finditer(line):
                errors.append(f"{f}:{line_no}: cites the issue tracker: {m.group(0)!r}")
            for m in SECTION_REF.finditer(line):
                for n in numbers(m.group(1)):
                    refs += 1
                    if n not in sections:
                        errors.append(f"{f}:{line_no}: docs/SPEC.md has no section {n}")
            if not f.endswith(".md"):
                continue
            for m in PATH_TOKEN.finditer(line):
                token = m.group(0).rstrip(".,;:)/")
                first = token.split("/")[0]
                if first not in tops | {"tests", "src"} or first in ("runs", "target"):
                    continue
                before = line[max(0, m.start() - 1):m.start()]
                after = line[m.end():m.end() + 1]
                if (before and before in "*{<$~@") or (after and after in "*{<"):
                    continue
                if re.search(r"\.\.\.|[A-Z]{3,}|[_-][A-Z]\b", token):
                    continue
                paths += 1
                # From the root, from the file's folder (a README's or a Markdown link's), or
                # from a top-level folder (`tests/format.rs` in a crate's prose).
                here = str(Path(f).parent)
                candidates = [token, f"{here}/{token}"] + [f"{t}/{token}" for t in tops]
                if not any(c in known or c in dirs for c in candidates):
                    errors.append(f"{f}:{line_no}: no such path: {token}")
    return errors, refs, paths


# The self-test's citation, put together so that this file does not hold one itself.
CITATION = "issue" + " " + str(7 * 3)


def self_test():
    known = {"docs/SPEC.md", "sim-host/src/env.rs", "sim-host/tests/env.rs", "README.md"}
    texts = {
        "README.md": "see docs/SPEC.md section 3 and `sim-host/src/env.rs`, `tests/env.rs`;\n"
                     "docs/SPEC.md sections 2-4, runs/RUN/x.csv, sim-host/src/NAME.rs\n"
                     "wrong: docs/SPEC.md section 9, `sim-host/src/gone.rs`",
        "sim-host/src/env.rs": "// docs/SPEC.md section 7 (not a Markdown file: no paths)\n"
                               f"// the target of {CITATION}",
    }
    errors, refs, paths = check(texts, known, {1, 2, 3, 4, 7})
    assert refs == 6 and paths == 3, (refs, paths, errors)
    assert errors == ["README.md:3: docs/SPEC.md has no section 9",
                      "README.md:3: no such path: sim-host/src/gone.rs",
                      f"sim-host/src/env.rs:2: cites the issue tracker: '{CITATION}'"], errors


def main():
    self_test()
    files = tracked()
    texts = {f: (ROOT / f).read_text(errors="replace") for f in files
             if f.endswith(TEXT) and f != "tools/check-docs.py"}
    errors, refs, paths = check(texts, set(files), spec_sections())
    print(f"{refs} section references, {paths} paths checked, {len(errors)} wrong")
    for e in errors:
        print(e)
    sys.exit(1 if errors else 0)


if __name__ == "__main__":
    main()
