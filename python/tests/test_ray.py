"""Sweeps on Ray (python/tests/ray_in_netns.py): the same trials as the local sweep on a
two-node fake cluster, and every trial exactly once when a worker node is killed mid-sweep.

Ray takes the machine's network address whatever it is told, so those tests run inside a
network namespace that has only loopback, which this test creates (as root) and removes."""

import os
import subprocess
import sys
import uuid
from pathlib import Path

INNER = Path(__file__).with_name("ray_in_netns.py")


def test_ray_sweeps_in_a_loopback_only_namespace():
    assert os.geteuid() == 0, "the Ray tests make a network namespace: run them as root"
    ns = f"puma-ray-{uuid.uuid4().hex[:8]}"
    subprocess.run(["ip", "netns", "add", ns], check=True)
    try:
        subprocess.run(["ip", "netns", "exec", ns, "ip", "link", "set", "lo", "up"], check=True)
        run = subprocess.run(
            ["ip", "netns", "exec", ns, sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(INNER)],
            capture_output=True,
            text=True,
            timeout=900,
        )
        assert run.returncode == 0, run.stdout[-6000:] + run.stderr[-2000:]
        assert "3 passed" in run.stdout, run.stdout[-2000:]
    finally:
        subprocess.run(["ip", "netns", "delete", ns], check=False)
