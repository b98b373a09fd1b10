"""Ray sweeps on a two-node fake cluster, on 127.0.0.1 only: run by test_ray.py inside a
network namespace that has only loopback (never collected by itself: not a test_*.py file)."""

import json
import subprocess
import threading
import time

import pytest

import puma_afc as pa

SET = {"duration_s": 3.0}


@pytest.fixture(scope="module")
def cluster():
    import ray
    from ray.cluster_utils import Cluster

    c = Cluster(initialize_head=True, head_node_args={"num_cpus": 1, "include_dashboard": False})
    worker = c.add_node(num_cpus=1)
    ray.init(address=c.address)
    c.wait_for_nodes()
    yield c, worker
    ray.shutdown()
    c.shutdown()


def test_only_loopback_here():
    links = subprocess.run(["ip", "-o", "link"], capture_output=True, text=True, check=True).stdout
    assert [line.split(":")[1].strip() for line in links.splitlines()] == ["lo"]


def test_ray_equals_the_local_sweep(cluster):
    import ray

    assert len([n for n in ray.nodes() if n["Alive"]]) == 2
    local = pa.sweep("D", trials=60, seed=11, set=SET, summary=True, progress=False)
    on_ray = pa.sweep("D", trials=60, seed=11, set=SET, summary=True, progress=False, engine="ray", batch=7)
    assert json.dumps(on_ray["trial"]) == json.dumps(local["trial"])
    assert on_ray["success_rate"] == local["success_rate"]
    frame = pa.sweep("D", trials=60, seed=11, set=SET, progress=False, engine="ray", batch=25)
    assert list(frame["index"]) == list(range(60))


def test_a_worker_node_killed_mid_sweep_loses_no_trial(cluster):
    import ray

    c, worker = cluster
    local = pa.sweep("D", trials=240, seed=12, set=SET, summary=True, progress=False)
    result, under_way = {}, threading.Event()

    def seen(done):
        if done >= 40:
            under_way.set()

    def run():
        result["sweep"] = pa.sweep("D", trials=240, seed=12, set=SET, summary=True, progress=seen,
                                   engine="ray", batch=4)

    sweeping = threading.Thread(target=run)
    sweeping.start()
    assert under_way.wait(timeout=300), "the sweep did not get under way"
    assert sweeping.is_alive(), "the sweep ended before the node could be killed: make it longer"
    c.remove_node(worker, allow_graceful=False)
    sweeping.join(timeout=600)
    assert not sweeping.is_alive()
    # The cluster marks the node dead once its health checks fail.
    until = time.monotonic() + 120
    while len([n for n in ray.nodes() if n["Alive"]]) != 1:
        assert time.monotonic() < until, "the killed node is still alive to the cluster"
        time.sleep(0.5)
    indices = [t["index"] for t in result["sweep"]["trial"]]
    assert indices == list(range(240)), "every trial exactly once"
    assert json.dumps(result["sweep"]["trial"]) == json.dumps(local["trial"])
