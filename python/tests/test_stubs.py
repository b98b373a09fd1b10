"""The type stubs (_core.pyi) name what the native module has: every class, method, property
and function, and nothing it lacks."""

import ast
import inspect
from pathlib import Path

import puma_afc
import puma_afc._core as core

STUB = Path(puma_afc.__file__).with_name("_core.pyi")


def public(names):
    return {n for n in names if not n.startswith("_")}


def test_the_stubs_name_what_the_module_has():
    tree = ast.parse(STUB.read_text())
    stub = {}
    for node in tree.body:
        if isinstance(node, ast.ClassDef):
            members = {n.name for n in node.body if isinstance(n, ast.FunctionDef)}
            members |= {n.target.id for n in node.body if isinstance(n, ast.AnnAssign)}
            stub[node.name] = public(members)
        elif isinstance(node, ast.FunctionDef):
            stub[node.name] = None
    module = public(n for n in dir(core) if not inspect.ismodule(getattr(core, n)))
    assert set(stub) == module, f"stub only: {set(stub) - module}; module only: {module - set(stub)}"
    for name, members in stub.items():
        obj = getattr(core, name)
        if members is None or issubclass(obj, Exception):
            continue
        have = public(dir(obj)) - public(dir(object))
        assert members == have, f"{name}: stub only {members - have}; module only {have - members}"
