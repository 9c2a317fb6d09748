"""Every public function and method documents its inputs and output in numpydoc sections.

The public API is what ``stereo`` exports lazily, every subpackage's ``__all__`` and every name without a
leading underscore in a public module (one whose path has no ``_``-prefixed part). A function that takes
parameters needs a ``Parameters`` section naming each of them, one that returns a value a ``Returns`` (or
``Yields``) section; a class with a hand-written ``__init__`` documents its parameters in the class docstring
(numpydoc's rule).
Properties are attributes: a one-line docstring with shape and dtype is enough.
"""

from __future__ import annotations

import ast
import dataclasses
import importlib
import inspect
import pkgutil
import re
import textwrap

import pytest

import stereo


def _public_modules():
    yield stereo
    for info in pkgutil.walk_packages(stereo.__path__, "stereo."):
        if not any(part.startswith("_") for part in info.name.split(".")):
            yield importlib.import_module(info.name)


def _public_objects():
    """(qualified name, object) of every public function and class, each once."""
    seen = {}
    for name in stereo.__all__:
        obj = getattr(stereo, name)
        if inspect.isfunction(obj) or inspect.isclass(obj):
            seen.setdefault(id(obj), (f"{obj.__module__}.{obj.__qualname__}", obj))
    for mod in _public_modules():
        names = list(getattr(mod, "__all__", []))
        names += [n for n, v in vars(mod).items() if not n.startswith("_") and getattr(v, "__module__", None)
                  == mod.__name__]
        for n in names:
            obj = getattr(mod, n)
            if (inspect.isfunction(obj) or inspect.isclass(obj)) and obj.__module__.startswith("stereo"):
                seen.setdefault(id(obj), (f"{obj.__module__}.{obj.__qualname__}", obj))
    return sorted(seen.values(), key=lambda item: item[0])


def _callables():
    for qual, obj in _public_objects():
        if inspect.isfunction(obj):
            yield qual, obj, False
            continue
        if issubclass(obj, BaseException):
            continue
        init = obj.__dict__.get("__init__")
        if inspect.isfunction(init) and not dataclasses.is_dataclass(obj):  # dataclasses document fields
            yield qual, obj, True
        fields = {f.name for f in dataclasses.fields(obj)} if dataclasses.is_dataclass(obj) else set()
        for name, member in vars(obj).items():
            if name.startswith("_") or name in fields:   # a field's default (e.g. a lambda) is no method
                continue
            if isinstance(member, (staticmethod, classmethod)):
                member = member.__func__
            if inspect.isfunction(member) and member.__module__ == obj.__module__:
                yield f"{qual}.{name}", member, False


def _section(doc: str, title: str) -> bool:
    return re.search(rf"^\s*{title}\n\s*-{{3,}}\s*$", doc, re.MULTILINE) is not None


def _undocumented(fn, doc: str) -> list[str]:
    """Parameters of ``fn`` not named in a heading line of its Parameters section (``a, b : type`` lines,
    ``**kw`` included)."""
    m = re.search(r"^Parameters\n-{3,}\n(.*?)(?=^\w[\w ]*\n-{3,}$|\Z)", doc, re.S | re.M)
    heads = " ".join(line for line in m.group(1).splitlines() if line and not line.startswith(" "))
    names = [p for p in inspect.signature(fn).parameters if p not in ("self", "cls")]
    return [n for n in names if not re.search(rf"(?<!\w){re.escape(n)}(?!\w)", heads)]


def _takes_parameters(fn) -> bool:
    params = list(inspect.signature(fn).parameters)
    if params and params[0] in ("self", "cls"):
        params = params[1:]
    return bool(params)


def _returns_value(fn) -> bool:
    if fn.__name__ == "__init__":
        return False
    tree = ast.parse(textwrap.dedent(inspect.getsource(fn)))
    body = tree.body[0]
    nodes = [n for stmt in body.body for n in ast.walk(stmt)]
    # nested functions' returns do not count
    for inner in [n for n in nodes if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))]:
        for n in ast.walk(inner):
            if n is not inner and n in nodes:
                nodes.remove(n)
    for n in nodes:
        if isinstance(n, (ast.Yield, ast.YieldFrom)):
            return True
        if isinstance(n, ast.Return) and n.value is not None and not (
                isinstance(n.value, ast.Constant) and n.value.value is None):
            return True
    return False


CALLABLES = list(_callables())


def test_the_walk_finds_the_public_api():
    names = {q for q, _, _ in CALLABLES}
    for expected in ("stereo.pipelines.match.match", "stereo.io.images.read_image", "stereo.optimize._sgm.sgm",
                     "stereo.fusion.tsdf.TSDFVolume.integrate", "stereo.refine.fill.fill_holes"):
        assert expected in names
    assert len(names) > 150


def test_public_properties_have_docstrings():
    bare = [f"{q}.{n}" for q, obj in _public_objects() if inspect.isclass(obj) for n, m in vars(obj).items()
            if isinstance(m, property) and not n.startswith("_") and not (m.__doc__ or "").strip()]
    assert not bare, f"properties without a docstring: {', '.join(bare)}"


def test_the_checks_catch_missing_sections():
    def bare(a, *, b=1):
        """Does something."""
        return a + b

    def partial(a, b):
        """Does something.

        Parameters
        ----------
        a : int
            First.

        Returns
        -------
        int
        """
        return a + b

    def nothing():
        """Returns nothing."""
        print("x")

    doc = inspect.getdoc(bare)
    assert _takes_parameters(bare) and _returns_value(bare) and not _section(doc, "Parameters")
    assert not _section(doc, "Returns")
    assert _section(inspect.getdoc(partial), "Returns") and _undocumented(partial, inspect.getdoc(partial)) == ["b"]
    assert not _takes_parameters(nothing) and not _returns_value(nothing)


@pytest.mark.parametrize("qual,fn,is_init", CALLABLES, ids=[q for q, _, _ in CALLABLES])
def test_numpydoc_sections(qual, fn, is_init):
    if is_init:
        cls_doc = inspect.getdoc(fn) or ""
        if _takes_parameters(fn.__init__):
            assert _section(cls_doc, "Parameters"), f"class {qual} needs a Parameters section (its __init__)"
            missing = _undocumented(fn.__init__, cls_doc)
            assert not missing, f"class {qual}: the Parameters section does not name {', '.join(missing)}"
        return
    doc = inspect.getdoc(fn) or ""
    assert doc, f"{qual} has no docstring"
    if _takes_parameters(fn):
        assert _section(doc, "Parameters"), f"{qual} takes parameters but has no Parameters section"
        missing = _undocumented(fn, doc)
        assert not missing, f"{qual}: the Parameters section does not name {', '.join(missing)}"
    if _returns_value(fn):
        assert _section(doc, "Returns") or _section(doc, "Yields"), \
            f"{qual} returns a value but has no Returns section"
