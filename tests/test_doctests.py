"""The main entry points carry doctest Examples (run by pytest's --doctest-modules, see pyproject.toml)."""

from __future__ import annotations

import doctest
import importlib

import pytest

ENTRY_POINTS = [("stereo.pipelines.match", "match"), ("stereo.pipelines.sweep", "sweep"),
                ("stereo.pipelines.fuse", "fuse"), ("stereo.evaluate.metrics", "evaluate_disparity")]


@pytest.mark.parametrize("module,name", ENTRY_POINTS, ids=lambda v: v)
def test_entry_point_has_examples(module, name):
    fn = getattr(importlib.import_module(module), name)
    examples = doctest.DocTestFinder().find(fn, name)[0].examples
    assert len(examples) >= 2, f"{module}.{name} needs doctest Examples"
