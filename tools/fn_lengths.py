#!/usr/bin/env python3
"""The longest functions of the workspace's Rust sources, tests left out (tests/, benches/,
fuzz/, examples/ and #[cfg(test)] modules): `tools/fn_lengths.py [N]` prints the N longest
(default 10) as `lines  file:line  name`. A function's length runs from its `fn` line to its
closing brace. A rough count by braces, for the goals of issue 30; comments and strings that
hold braces can mislead it, so read the function before you trust an outlier."""
import pathlib, re, sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
SKIP = {"target", "tests", "benches", "fuzz", "examples", ".git"}
FN = re.compile(r"^\s*(pub(\([^)]*\))?\s+)?(const\s+)?(async\s+)?(unsafe\s+)?(extern\s+\"C\"\s+)?fn\s+(\w+)")


def functions(path):
    lines = path.read_text(encoding="utf-8").splitlines()
    i = 0
    while i < len(lines):
        line = lines[i]
        if re.match(r"^\s*#\[cfg\(test\)\]", line):
            # The rest of the file from a test module on (they sit at the end by convention).
            return
        m = FN.match(line)
        if m and not line.rstrip().endswith(";"):
            depth, started, j = 0, False, i
            while j < len(lines):
                code = re.sub(r"'([^'\\]|\\.)'", "''", re.sub(r'"([^"\\]|\\.)*"', '""', lines[j])).split("//")[0]
                depth += code.count("{") - code.count("}")
                started = started or "{" in code
                if started and depth <= 0:
                    break
                j += 1
            yield j - i + 1, i + 1, m.group(7)
        i += 1


def main():
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 10
    found = []
    for path in sorted(ROOT.rglob("*.rs")):
        rel = path.relative_to(ROOT)
        if SKIP & set(rel.parts):
            continue
        for length, line, name in functions(path):
            found.append((length, f"{rel}:{line}", name))
    for length, where, name in sorted(found, reverse=True)[:n]:
        print(f"{length:5}  {where}  {name}")


main()
