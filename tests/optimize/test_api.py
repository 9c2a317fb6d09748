"""The public names of stereo.optimize are the functions, whatever was imported first."""

from __future__ import annotations

import subprocess
import sys
import types

import pytest

NAMES = ["wta", "wta_right", "wta_confidence", "sgm", "sgm_disparities", "dp", "optimize", "quantize_volume", "default_penalties"]


@pytest.mark.parametrize("first", ["stereo.optimize._wta", "stereo.optimize._sgm", "stereo.optimize._dp", "stereo"])
def test_public_names_are_functions(first):
    # a fresh process per import order: the package attribute must never turn into a module
    code = (f"import importlib, types; importlib.import_module({first!r}); import stereo.optimize as o; "
            f"bad = [n for n in {NAMES!r} if not callable(getattr(o, n)) or isinstance(getattr(o, n), "
            "types.ModuleType)]; assert not bad, bad; assert o.P2_GAMMA > 0; "
            "assert set(o.OPTIMIZERS) == {'wta', 'dp', 'sgm'}")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_in_process_names():
    import stereo.optimize as o

    for n in NAMES:
        assert isinstance(getattr(o, n), types.FunctionType), n
    assert not hasattr(o, "_callable")
    assert sorted(o.__all__) == sorted(set(o.__all__))
    with pytest.raises(AttributeError):
        o.no_such_name
