#!/usr/bin/env python3
"""Counts the pairs of `duplicates` rows that are not the C ABI's mirrors.

Issue 30's goal counts repeated code "excluding the C ABI's #[repr(C)] mirrors, which are
checked on purpose": `capi` restates the Rust types as `#[repr(C)]` structs and `#[repr(u32)]`
enums (tested field by field against the originals), and cbindgen writes them again into
`capi/include/afc.h`. A pair is a mirror's when either side is in `afc.h` or overlaps such an
item in `capi/src`.

Usage, from the repository's root:
    duplicates --most 200 | python3 tools/dup_mirrors.py [--list]
"""

import re
import sys
from pathlib import Path

ROW = re.compile(r"^D\d+ (\S+):(\d+)-(\d+) ~ (\S+):(\d+)-(\d+)")


def mirror_ranges(path):
    """The line ranges (1-based, inclusive) of the #[repr(...)] items of a Rust file."""
    lines = Path(path).read_text().splitlines()
    ranges, start = [], None
    for i, line in enumerate(lines, 1):
        if start is None and line.startswith("#[repr("):
            start = i
        elif start is not None and line == "}":
            ranges.append((start, i))
            start = None
    return ranges


def is_mirror(path, first, last, cache):
    if path.endswith("capi/include/afc.h"):
        return True
    if not (path.startswith("capi/src/") and path.endswith(".rs")):
        return False
    if path not in cache:
        cache[path] = mirror_ranges(path)
    return any(a <= last and first <= b for a, b in cache[path])


def main():
    cache, kept, mirrors = {}, 0, 0
    for line in sys.stdin:
        m = ROW.match(line)
        if not m:
            if line.startswith("(+"):
                sys.exit(f"dup_mirrors: the list was cut ({line.strip()}): give duplicates a larger --most")
            continue
        a, a1, a2, b, b1, b2 = m.groups()
        if is_mirror(a, int(a1), int(a2), cache) or is_mirror(b, int(b1), int(b2), cache):
            mirrors += 1
        else:
            kept += 1
            if "--list" in sys.argv:
                print(line.rstrip())
    print(f"{kept} pairs outside the C ABI's mirrors ({mirrors} mirror pairs left out)")


if __name__ == "__main__":
    main()
