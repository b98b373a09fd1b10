#!/usr/bin/env python3
"""Opens a run's run.mcap with Foxglove's Python reader (pip's `mcap`), not the Rust crate the
tests use, and checks what a Foxglove user relies on: a summary section, JSON messages on the
three topics with a `jsonschema` schema each, every field the schema names present in every
message, and message counts equal to the counts in summary.json: over every file run.mcap was
split into (`monitor.recording.mcap_files`), and, for a run that recorded one tick in N
(`monitor.recording.every`), one in N of them.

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
recording = summary["monitor"].get("recording", {})
files = recording.get("mcap_files", ["run.mcap"])
every = recording.get("every", 1)
counts = {}
for name in files:
    with open(run / name, "rb") as f:
        reader = make_reader(f)
        info = reader.get_summary()
        assert info is not None and info.statistics is not None, f"{name} has no summary section"
        in_file = 0
        for schema, channel, message in reader.iter_messages():
            assert channel.message_encoding == "json", channel
            assert schema.encoding == "jsonschema", schema
            fields = json.loads(schema.data)["properties"].keys()
            value = json.loads(message.data)
            missing = [k for k in fields if k not in value]
            assert not missing, f"{name} {channel.topic}: message {message.sequence} lacks {missing}"
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            in_file += 1
        assert info.statistics.message_count == in_file, f"{name}: statistics against its messages"

received = {f"/puma/{k}": v["received"] for k, v in summary["monitor"]["channels"].items()}
if every == 1:
    assert counts == received, f"run.mcap holds {counts}, summary.json says {received}"
else:
    for topic, n in received.items():
        kept = counts.get(topic, 0)
        # Commands and telemetry go by the state they answer: a cycle that answered none, or
        # answered an old one again after a stall, shifts the count a little.
        assert abs(kept * every - n) <= n // 100 + 2 * every + 10, f"{topic}: {kept} recorded of {n}, one in {every} expected"
print(f"check_mcap: {run}: {', '.join(files)}: {counts} (one tick in {every}), schemas and summary sections as expected")
