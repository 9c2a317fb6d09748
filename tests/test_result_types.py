"""The result convention of docs/conventions.md: every ``*Result`` dataclass of the library has a docstring,
an ``options`` dict and a ``timings`` dict, and no separate ``*_seconds`` fields."""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import pkgutil

import stereo


def _result_types():
    seen = {}
    for info in pkgutil.walk_packages(stereo.__path__, "stereo."):
        if any(part.startswith("_") for part in info.name.split(".")):
            continue
        mod = importlib.import_module(info.name)
        for name, obj in vars(mod).items():
            if inspect.isclass(obj) and name.endswith("Result") and obj.__module__ == mod.__name__:
                seen[f"{obj.__module__}.{name}"] = obj
    return seen


def test_result_dataclasses_follow_the_convention():
    types = _result_types()
    for expected in ("MatchResult", "SweepResult", "FuseResult", "HullResult", "CarveResult"):
        assert any(q.endswith("." + expected) for q in types), expected
    for qual, cls in types.items():
        assert dataclasses.is_dataclass(cls), f"{qual} is not a dataclass"
        assert (cls.__doc__ or "").strip() and not cls.__doc__.startswith(cls.__name__ + "("), \
            f"{qual} has no docstring"
        fields = {f.name: f for f in dataclasses.fields(cls)}
        assert "options" in fields and "timings" in fields, f"{qual} lacks options / timings"
        assert not [n for n in fields if n.endswith("_seconds")], f"{qual} has *_seconds fields"
