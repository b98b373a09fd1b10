"""read_run loads a trio's folder: its summary, its trace (equal to simulate()'s in lockstep,
to the bit) and its MCAP channels."""

import subprocess

import numpy as np
import pytest

import puma_afc as pa
from conftest import REPO


@pytest.fixture(scope="module")
def trio(tmp_path_factory):
    out = tmp_path_factory.mktemp("trio")
    run = subprocess.run(
        [str(REPO / "run.sh"), "--lockstep", "--duration", "1", "--ns", f"pytest{out.name}", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert run.returncode == 0, run.stderr[-3000:]
    return out


def test_a_lockstep_trio_folder_reads_back_as_the_simulator_runs(trio):
    folder = pa.read_run(trio)
    assert folder.summary["mode"] == "lockstep"
    expected = pa.simulate("D", duration=1.0)
    assert list(folder.trace.columns) == expected.columns
    np.testing.assert_array_equal(folder.trace.to_numpy(np.float64), expected.data)
    channels = folder.channels
    assert {"/puma/state", "/puma/command", "/puma/telemetry"} <= set(channels)
    commands = channels["/puma/command"]
    assert len(commands) == 1000 and list(commands["seq"]) == sorted(commands["seq"])
    # The commands recorded are the trace's, element for element.
    effort = np.array(commands["effort"].tolist())
    np.testing.assert_array_equal(effort, expected.data[:, [expected.columns.index(f"command{j}") for j in (1, 2, 3)]])


def test_a_folder_without_a_summary_is_named(tmp_path):
    with pytest.raises(FileNotFoundError, match="no summary.json"):
        pa.read_run(tmp_path)
