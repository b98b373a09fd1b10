"""sweep() is `puma-sim sweep`: the same trials; shards merge into the whole sweep."""

import json
import subprocess

import pandas as pd
import pytest

import puma_afc as pa
from conftest import read_json

SET = {"duration_s": 3.0}


def test_sweep_equals_puma_sim_sweep(puma_sim, tmp_path):
    subprocess.run(
        [str(puma_sim), "sweep", "D", "--trials", "12", "--seed", "3", "--set", "duration_s=3.0", "--out", str(tmp_path)],
        check=True,
        capture_output=True,
    )
    expected = read_json(tmp_path / "sweep.json")
    got = pa.sweep("D", trials=12, seed=3, set=SET, summary=True, progress=False)
    assert json.dumps(got["trial"]) == json.dumps(expected["trial"])
    for key in ("success_rate", "stable_rate", "steady_error_percentiles_m", "trials", "seed", "factor_range"):
        assert got[key] == expected[key], key
    frame = pa.sweep("D", trials=12, seed=3, set=SET, progress=False)
    pd.testing.assert_frame_equal(frame, pd.json_normalize(expected["trial"]).set_index("index", drop=False))
    assert list(frame.index) == list(range(12))
    assert {"dh_factors", "stable", "success", "steady_max_m", "steering.gain_margin"} <= set(frame.columns)


def test_shards_merge_into_the_whole_sweep(tmp_path):
    whole = pa.sweep("D", trials=10, seed=5, set=SET, summary=True, progress=False)
    shards = [pa.sweep("D", trials=10, seed=5, set=SET, shard=f"{i}/3", summary=True, progress=False) for i in (3, 1, 2)]
    assert sum(len(s["trial"]) for s in shards) == 10
    merged = pa.merge_shards(shards)
    assert json.dumps(merged["trial"]) == json.dumps(whole["trial"])
    (tmp_path / "s1").mkdir()
    (tmp_path / "s1" / "sweep.json").write_text(json.dumps(shards[1]))
    with pytest.raises(ValueError, match="shards missing: 2/3"):
        pa.merge_shards([shards[0], tmp_path / "s1"])


def test_progress_reaches_the_total():
    seen = []
    pa.sweep("D", trials=6, seed=1, set=SET, progress=seen.append)
    assert seen and seen[-1] == 6 and seen == sorted(seen)
