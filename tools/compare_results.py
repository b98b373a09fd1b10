#!/usr/bin/env python3
"""Compares two output folders of tools/reproduce.sh, run at two commits, run by run.

    tools/compare_results.py OLD_DIR NEW_DIR

For every run folder in both: trace.csv byte for byte, and every field of summary.json or
sweep.json that both have, exactly (wall-time and speed fields aside: they are the machine's,
not the result's). A field only the new one has is listed, not counted as a difference.
Exits 1 if anything differs or a run is missing from NEW_DIR.

How "every earlier result unchanged to the bit" was checked for the payload work: a worktree
of the commit before it (e9902ef), tools/reproduce.sh in each, then this.
"""

import filecmp
import json
import os
import sys

# The machine's, not the result's.
MACHINE = ("wall_time", "realtime_factor", "trials_per_second")


def flat(value, path=""):
    """(path, leaf) of every leaf of a JSON value."""
    if isinstance(value, dict):
        for k, v in value.items():
            yield from flat(v, f"{path}.{k}")
    elif isinstance(value, list):
        for i, v in enumerate(value):
            yield from flat(v, f"{path}[{i}]")
    else:
        yield path, value


def main(old, new):
    failures = 0
    for run in sorted(os.listdir(old)):
        a, b = os.path.join(old, run), os.path.join(new, run)
        if not os.path.isdir(a):
            continue
        if not os.path.isdir(b):
            print(f"{run}: missing from {new}")
            failures += 1
            continue
        notes = []
        trace = os.path.join(a, "trace.csv")
        if os.path.exists(trace):
            same = filecmp.cmp(trace, os.path.join(b, "trace.csv"), shallow=False)
            notes.append("trace.csv identical" if same else "trace.csv DIFFERS")
            failures += not same
        for name in ("summary.json", "sweep.json"):
            if not os.path.exists(os.path.join(a, name)):
                continue
            with open(os.path.join(a, name)) as f:
                before = dict(flat(json.load(f)))
            with open(os.path.join(b, name)) as f:
                after = dict(flat(json.load(f)))
            common = [k for k in before if k in after and not any(m in k for m in MACHINE)]
            differ = [k for k in common if before[k] != after[k]]
            added = sorted({k.split("[")[0] for k in after if k not in before})
            notes.append(f"{name}: {len(common)} fields, {len(differ)} differ" + (f" ({', '.join(differ[:5])})" if differ else ""))
            if added:
                notes.append(f"new: {', '.join(added)}")
            failures += len(differ)
        print(f"{run}: " + "; ".join(notes))
    print("unchanged" if failures == 0 else f"{failures} difference(s)")
    return 1 if failures else 0


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    sys.exit(main(sys.argv[1], sys.argv[2]))
