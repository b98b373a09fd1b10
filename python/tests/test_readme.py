"""The README's Python example runs as written."""

import re

from conftest import REPO


def test_the_readme_example_runs():
    text = (REPO / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, re.S)
    assert len(blocks) == 1, "the README has one Python example"
    namespace: dict = {}
    exec(compile(blocks[0], "README.md", "exec"), namespace)
    assert namespace["run"].summary["stable"]
    assert len(namespace["trials"]) == 2000
    assert namespace["state"].time_s > 0
