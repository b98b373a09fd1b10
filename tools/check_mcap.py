#!/usr/bin/env python3
"""Opens a run's run.mcap with Foxglove's Python reader (pip's `mcap`), not the Rust crate the
tests use, and checks what a Foxglove user relies on: a summary section, JSON messages on the
three topics with a `jsonschema` schema each, every field the schema names present in every
message, and message counts equal to the counts in summary.json.

    python3 tools/check_mcap.py [RUN_DIR]

Without RUN_DIR it first runs a 2 s lockstep trio into target/mcap-check (the binaries must be
built: cargo build --release -p emulator -p controller -p monitor).
"""
import json
import subprocess
import sys
from pathlib import Path

from mcap.reader import make_reader

root = Path(__file__).resolve().parent.parent
if len(sys.argv) > 1:
    run = Path(sys.argv[1])
else:
    run = root / "target" / "mcap-check"
    subprocess.run([str(root / "run.sh"), "--lockstep", "--duration", "2", "--out", str(run)], check=True)

summary = json.loads((run / "summary.json").read_text())
with open(run / "run.mcap", "rb") as f:
    reader = make_reader(f)
    info = reader.get_summary()
    assert info is not None and info.statistics is not None, "run.mcap has no summary section"
    counts = {}
    for schema, channel, message in reader.iter_messages():
        assert channel.message_encoding == "json", channel
        assert schema.encoding == "jsonschema", schema
        fields = json.loads(schema.data)["properties"].keys()
        value = json.loads(message.data)
        missing = [k for k in fields if k not in value]
        assert not missing, f"{channel.topic}: message {message.sequence} lacks {missing}"
        counts[channel.topic] = counts.get(channel.topic, 0) + 1

expected = {f"/puma/{k}": v["received"] for k, v in summary["monitor"]["channels"].items()}
assert counts == expected, f"run.mcap holds {counts}, summary.json says {expected}"
assert info.statistics.message_count == sum(counts.values())
print(f"check_mcap: {run / 'run.mcap'}: {counts}, schemas and summary section as expected")
