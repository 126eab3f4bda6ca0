"""The API's documentation is complete and true: every parameter of every public callable is in
its numpydoc docstring and in the type stub (with the same kind and default), every public
attribute is in the stub, the stub and py.typed ship in the package, the module docstring's
example runs (doctest), and the signatures in docs/python.md are the real ones."""

import ast
import doctest
import inspect
import pathlib
import re

import pytest

import phs_obsf
from conftest import ROOT

STUB = pathlib.Path(phs_obsf.__file__).parent / "__init__.pyi"


def public_callables():
    """(qualified name, object, kind) of every public function, class and method."""
    out = []
    for name in phs_obsf.__all__:
        obj = getattr(phs_obsf, name)
        if inspect.isclass(obj) and issubclass(obj, BaseException):
            continue
        if inspect.isclass(obj):
            out.append((name, obj, "class"))
            for attr, member in vars(obj).items():
                if attr.startswith("_") or not callable(member):
                    continue
                member = getattr(obj, attr)
                out.append((f"{name}.{attr}", member, "method"))
        elif callable(obj):
            out.append((name, obj, "function"))
    return out


def signature(obj):
    sig = inspect.signature(obj)
    return [p for p in sig.parameters.values() if p.name not in ("self", "cls")]


def section(doc, title):
    """The lines of a numpydoc section (title underlined by dashes), or None."""
    lines = inspect.cleandoc(doc or "").splitlines()
    for i, line in enumerate(lines[:-1]):
        if line.strip() == title and re.fullmatch(r"-{3,}", lines[i + 1].strip()):
            body = []
            for l in lines[i + 2:]:
                if re.fullmatch(r"-{3,}", l.strip()) and body and body[-1].strip():
                    body.pop()  # the next section's title
                    break
                body.append(l)
            return body
    return None


def documented_parameters(doc):
    names = set()
    for line in section(doc, "Parameters") or []:
        m = re.match(r"^([A-Za-z_][\w]*(?:, [A-Za-z_][\w]*)*)(?: :|$)", line)
        if m and not line.startswith(" "):
            names.update(m.group(1).split(", "))
    return names


CALLABLES = public_callables()


def test_the_public_api_is_what_the_docs_list():
    names = {n for n, _, _ in CALLABLES}
    for expected in ["LinearPhs", "LinearPhs.from_config", "Config", "Config.from_dict", "observer_lmi",
                     "feedback_constructive", "simulate", "Controller.closed_loop", "ClosedLoop.poles"]:
        assert expected in names


@pytest.mark.parametrize("name, obj, kind", CALLABLES, ids=[n for n, _, _ in CALLABLES])
def test_every_parameter_is_documented(name, obj, kind):
    doc = obj.__doc__
    assert doc and len(doc.strip()) > 20, f"{name} has no docstring"
    params = constructor(obj) if kind == "class" else signature(obj)
    missing = {p.name for p in params} - documented_parameters(doc)
    assert not missing, f"{name}: parameters not in the docstring's Parameters section: {missing}"
    if kind != "class":
        assert section(doc, "Returns") is not None, f"{name}: no Returns section"
    if kind == "class" and params:
        assert section(doc, "Raises") is not None, f"{name}: no Raises section"


def constructor(cls):
    """The parameters of `cls(...)`, [] for a class only the functions return."""
    if cls.__text_signature__ is None:
        return []
    return signature(cls)


def stub_tree():
    return ast.parse(STUB.read_text())


def stub_defs():
    """{qualified name: ast node} of the stub's functions, classes and methods."""
    out = {}
    for node in stub_tree().body:
        if isinstance(node, ast.FunctionDef):
            out[node.name] = node
        elif isinstance(node, ast.ClassDef):
            out[node.name] = node
            for item in node.body:
                if isinstance(item, ast.FunctionDef):
                    out[f"{node.name}.{item.name}"] = item
    return out


def stub_params(fn):
    """[(name, kind, default)] of a stub function, without self."""
    a = fn.args
    out = []
    positional = a.posonlyargs + a.args
    defaults = [None] * (len(positional) - len(a.defaults)) + list(a.defaults)
    for arg, d in zip(positional, defaults):
        if arg.arg != "self":
            out.append((arg.arg, "POSITIONAL_OR_KEYWORD", d))
    for arg, d in zip(a.kwonlyargs, a.kw_defaults):
        out.append((arg.arg, "KEYWORD_ONLY", d))
    return out


def test_stub_and_py_typed_ship_in_the_package():
    assert STUB.is_file(), STUB
    assert (STUB.parent / "py.typed").is_file()


@pytest.mark.parametrize("name, obj, kind", CALLABLES, ids=[n for n, _, _ in CALLABLES])
def test_every_parameter_is_in_the_stub(name, obj, kind):
    defs = stub_defs()
    assert name in defs, f"{name} is not in the stub"
    node = defs[name]
    params = signature(obj) if kind != "class" else None
    if kind == "class":
        init = defs.get(f"{name}.__init__")
        params = constructor(obj)
        if not params:
            assert init is None, f"{name}: the stub has an __init__ the class does not"
            return
        node = init
        assert node is not None, f"{name}: no __init__ in the stub"
    got = stub_params(node)
    want = [(p.name, p.kind.name, p.default) for p in params]
    assert [(n, k) for n, k, _ in got] == [(n, k) for n, k, _ in want], name
    for (n, _, d_stub), (_, _, d_real) in zip(got, want):
        if d_real is inspect.Parameter.empty:
            assert d_stub is None, f"{name}({n}): the stub has a default, the function none"
        else:
            assert d_stub is not None and ast.literal_eval(d_stub) == d_real, f"{name}({n})"


@pytest.mark.parametrize("name", [n for n in phs_obsf.__all__ if inspect.isclass(getattr(phs_obsf, n))
                                  and not issubclass(getattr(phs_obsf, n), BaseException)])
def test_every_public_attribute_is_in_the_stub(name):
    cls = getattr(phs_obsf, name)
    stub = next(n for n in stub_tree().body if isinstance(n, ast.ClassDef) and n.name == name)
    in_stub = {i.name for i in stub.body if isinstance(i, ast.FunctionDef)}
    public = {a for a in dir(cls) if not a.startswith("_")}
    assert public - in_stub == set(), f"{name}: attributes missing from the stub"
    assert in_stub - public - {"__init__"} == set(), f"{name}: stub members the class lacks"


def test_every_exception_is_in_the_stub():
    classes = {n.name for n in stub_tree().body if isinstance(n, ast.ClassDef)}
    for name in phs_obsf.__all__:
        obj = getattr(phs_obsf, name)
        if inspect.isclass(obj) and issubclass(obj, BaseException):
            assert name in classes and issubclass(obj, phs_obsf.Error)


def test_the_module_docstring_example_runs():
    doc = phs_obsf.__doc__
    test = doctest.DocTestParser().get_doctest(doc, {}, "phs_obsf", None, 0)
    runner = doctest.DocTestRunner(optionflags=doctest.NORMALIZE_WHITESPACE)
    runner.run(test)
    assert runner.failures == 0
    assert runner.tries >= 10


def doc_signatures():
    text = (ROOT / "docs" / "python.md").read_text()
    return re.findall(r"^\| `((?:[A-Za-z_.]+)\((?:[^`]*)\))` \|", text, flags=re.M)


@pytest.mark.parametrize("written", doc_signatures())
def test_the_signatures_in_docs_python_md_are_the_real_ones(written):
    name = written[: written.index("(")]
    obj = phs_obsf
    for part in name.split("."):
        obj = getattr(obj, part)
    params = signature(obj)
    parts, star = [], False
    for p in params:
        if p.kind is p.KEYWORD_ONLY and not star:
            parts.append("*")
            star = True
        parts.append(str(p))
    real = f"{name}({', '.join(parts)})"
    assert written.replace('"', "'") == real


def test_docs_python_md_lists_every_function():
    listed = {s[: s.index("(")] for s in doc_signatures()}
    for name, _, kind in CALLABLES:
        if kind == "function" or name in ("LinearPhs", "Config") or name.endswith((".from_config", ".from_toml", ".from_dict")):
            assert name in listed, f"{name} is not in the API table of docs/python.md"
