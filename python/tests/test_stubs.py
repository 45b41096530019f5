"""The type stubs (bimanual.pyi) describe the module as it is: the same names, the same
parameters and defaults; and the keyword defaults are the CLI's."""

import ast
import inspect
import re
from pathlib import Path

import bimanual
from conftest import run_cli

STUB = Path(__file__).resolve().parents[1] / "bimanual.pyi"


def stub_tree():
    return ast.parse(STUB.read_text())


def stub_signature(fn):
    """Parameter names and literal defaults (None where a default is not a literal)."""
    a = fn.args
    names = [x.arg for x in a.posonlyargs + a.args + a.kwonlyargs]
    positional = a.posonlyargs + a.args
    defaults = {}
    for arg, d in zip(positional[len(positional) - len(a.defaults):], a.defaults):
        defaults[arg.arg] = ast.literal_eval(d)
    for arg, d in zip(a.kwonlyargs, a.kw_defaults):
        if d is not None:
            defaults[arg.arg] = ast.literal_eval(d)
    return [n for n in names if n != "self"], defaults


def runtime_signature(obj):
    sig = inspect.signature(obj)
    names = [n for n in sig.parameters if n != "self"]
    defaults = {n: p.default for n, p in sig.parameters.items() if p.default is not inspect.Parameter.empty}
    return names, defaults


def test_the_stub_names_what_the_module_has():
    tree = stub_tree()
    stubbed = {n.name for n in tree.body if isinstance(n, (ast.ClassDef, ast.FunctionDef))}
    public = {n for n in dir(bimanual) if not n.startswith("_") and n != "bimanual"}
    assert stubbed == public


def test_the_stub_s_signatures_are_the_module_s():
    checked = 0
    for node in stub_tree().body:
        if isinstance(node, ast.FunctionDef):
            assert stub_signature(node) == runtime_signature(getattr(bimanual, node.name)), node.name
            checked += 1
        elif isinstance(node, ast.ClassDef):
            cls = getattr(bimanual, node.name)
            for item in node.body:
                if not isinstance(item, ast.FunctionDef) or item.name.startswith("__") and item.name != "__init__":
                    continue
                if any(isinstance(d, ast.Name) and d.id == "property" for d in item.decorator_list):
                    assert isinstance(inspect.getattr_static(cls, item.name), type(bimanual.Robot.name)), item.name
                    continue
                target = cls if item.name == "__init__" else getattr(cls, item.name)
                assert stub_signature(item) == runtime_signature(target), f"{node.name}.{item.name}"
                checked += 1
    assert checked >= 20


def test_the_keyword_defaults_are_the_cli_s():
    _, help_text, _ = run_cli("retarget", "--help")

    def cli_default(flag):
        m = re.search(rf"--{flag} <[^>]+>\n(?:.*\n)*?.*\[default: ([^\]]+)\]", help_text)
        assert m, flag
        return float(m.group(1))

    for fn in (bimanual.retarget, bimanual.correct, bimanual.learn):
        _, defaults = runtime_signature(fn)
        assert defaults["box_width"] == cli_default("box-width")
        assert defaults["margin"] == cli_default("margin")
