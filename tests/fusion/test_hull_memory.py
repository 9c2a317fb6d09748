"""The visual hull's memory estimate bounds the measured peak, and the limit refuses before allocating."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from stereo.errors import ResourceError
from stereo.fusion.hull import estimate_hull_memory, visual_hull
from stereo.fusion.synthetic import orbit_cameras, scene_depth

BOX = ((-0.6, -0.5, -0.7), (0.6, 0.55, 0.55))

MEASURE = r"""
import json, resource, sys
def _kib(key):
    for ln in open('/proc/self/status'):
        if ln.startswith(key):
            return int(ln.split()[1]) * 1024
import numpy as np
from stereo.fusion.hull import estimate_hull_memory, visual_hull
from stereo.fusion.synthetic import orbit_cameras, scene_depth
res = int(sys.argv[1]); box = ((-0.6, -0.5, -0.7), (0.6, 0.55, 0.55))
cams = orbit_cameras(12, radius=2.5, width=320, height=240, elevation=0.4)
sil = [np.isfinite(scene_depth(c, spheres=[((0.05, -0.03, 0.02), 0.45)], boxes=[((-0.5, -0.2, -0.6), (0.3, 0.4, -0.1))]))
       for c in cams]
visual_hull(cams, sil, resolution=16, bbox=box)  # load the compiled kernels
open('/proc/self/clear_refs', 'w').write('5')  # reset the peak (VmHWM) after loading the kernels
rss0 = _kib('VmRSS')
est = estimate_hull_memory(cams, resolution=res, bbox=box)
visual_hull(cams, sil, resolution=res, bbox=box)
peak = _kib('VmHWM')
print(json.dumps({"peak": peak - rss0, "estimate": est}))
"""


@pytest.mark.parametrize("resolution", [160, 320])
def test_estimate_bounds_the_measured_peak(resolution, package_env):
    env, cwd = package_env
    r = subprocess.run([sys.executable, "-c", MEASURE, str(resolution)], capture_output=True, text=True,
                       cwd=cwd, env=env, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    m = json.loads(r.stdout.strip().splitlines()[-1])
    assert 0 < m["peak"] <= m["estimate"], m
    assert m["estimate"] < 4 * m["peak"] + 200 * 2**20, m  # and not absurdly loose


def test_limit_refuses_before_allocating(monkeypatch):
    import tracemalloc

    import stereo._validate as v

    cams = orbit_cameras(6, radius=2.5, width=96, height=72, elevation=0.4)
    sil = [np.isfinite(scene_depth(c, spheres=[((0.0, 0.0, 0.0), 0.5)])) for c in cams]
    need = estimate_hull_memory(cams, resolution=2048, bbox=BOX)
    monkeypatch.setattr(v, "available_memory", lambda: int(need / 2))
    tracemalloc.start()
    with pytest.raises(ResourceError, match="GiB"):
        visual_hull(cams, sil, resolution=2048, bbox=BOX)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert peak < 100 * 2**20  # the 2049^3 grid was never allocated
