"""The ASW memory estimate bounds the measured peak, the limit refuses before allocating, and long runs
report progress."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from stereo.costs import build_volume
from stereo.costs.asw import asw_aggregate, estimate_asw_memory
from stereo.errors import ResourceError


MEASURE = r"""
import json, resource, sys
def _kib(key):
    for ln in open('/proc/self/status'):
        if ln.startswith(key):
            return int(ln.split()[1]) * 1024
import numpy as np
from stereo.costs import build_volume
from stereo.costs.asw import estimate_asw_memory
w, h, nd, win = 960, 720, 48, 9
g = np.random.default_rng(0)
left = g.uniform(0, 255, (h, w, 3)).astype(np.float32)
right = np.roll(left, -4, axis=1)
build_volume(left[:8, :40], right[:8, :40], cost="asw", ndisp=4, window=5)
open('/proc/self/clear_refs', 'w').write('5')  # reset the peak (VmHWM) after loading the kernels
rss0 = _kib('VmRSS')
est = estimate_asw_memory(h, w, nd, window=win)
build_volume(left, right, cost="asw", ndisp=nd, window=win)
peak = _kib('VmHWM')
print(json.dumps({"peak": peak - rss0, "estimate": est}))
"""


def test_estimate_bounds_the_measured_peak(package_env):
    env, cwd = package_env
    r = subprocess.run([sys.executable, "-c", MEASURE], capture_output=True, text=True, cwd=cwd, env=env, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    m = json.loads(r.stdout.strip().splitlines()[-1])
    vol = 960 * 720 * 48 * 4
    assert 2 * vol <= m["peak"] <= m["estimate"], m  # the measurement saw both volumes


def test_limit_refuses_before_allocating(monkeypatch):
    import tracemalloc

    import stereo._validate as v

    g = np.random.default_rng(1)
    left = g.uniform(0, 255, (400, 600, 3)).astype(np.float32)
    need = estimate_asw_memory(400, 600, 200, window=35)
    monkeypatch.setattr(v, "available_memory", lambda: int(need / 3))
    tracemalloc.start()
    with pytest.raises(ResourceError, match="ASW"):
        build_volume(left, left, cost="asw", ndisp=200)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert peak < 0.1 * 400 * 600 * 200 * 4  # not even the input volume was allocated


def test_progress_reports_rows():
    g = np.random.default_rng(2)
    left = g.uniform(0, 255, (40, 50)).astype(np.float32)
    right = np.roll(left, -2, axis=1)
    vol = build_volume(left, right, cost="ad", ndisp=8)
    calls = []
    out = asw_aggregate(vol, left, right, window=5, progress=lambda d, t, label: calls.append((d, t)))
    ref = asw_aggregate(vol, left, right, window=5)
    np.testing.assert_array_equal(out, ref)
    assert calls[0] == (0, 40) and calls[-1] == (40, 40)
    assert len(calls) > 2 and all(a[0] <= b[0] for a, b in zip(calls, calls[1:]))

