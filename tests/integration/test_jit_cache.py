"""No edit can leave Numba's disk cache serving stale kernels (sonine._jit).

A copy of the package gets a probe kernel in its own file that inlines
``sonine.dsmc.rng.to_unit``, as the collision kernels do.  Fresh processes
show: the second run loads the probe from the disk cache; after an edit to
rng.py alone the next run recompiles and computes with the edited code; an
edit to a module the probe does not import keeps the cache.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import sonine
from sonine._jit import source_closure

PROBE = '''
from sonine._jit import njit
from sonine.dsmc.rng import to_unit


@njit
def probe(w):
    return to_unit(w)
'''

RUN = '''
import json, numpy as np
from sonine.dsmc._probe import probe
value = probe(np.uint64(2**63))
print(json.dumps({"value": value, "file": probe.py_func.__code__.co_filename,
                  "hits": sum(probe.stats.cache_hits.values()), "misses": sum(probe.stats.cache_misses.values())}))
'''


def _run(root: Path) -> dict:
    env = {**os.environ, "PYTHONPATH": str(root), "NUMBA_CACHE_DIR": ""}
    env.pop("NUMBA_DISABLE_JIT", None)
    proc = subprocess.run([sys.executable, "-c", RUN], cwd=root, env=env, capture_output=True, text=True,
                          timeout=240)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_an_edit_to_an_inlined_module_alone_recompiles(tmp_path):
    package = Path(sonine.__file__).resolve().parent
    shutil.copytree(package, tmp_path / "sonine", ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    (tmp_path / "sonine" / "dsmc" / "_probe.py").write_text(PROBE)

    first = _run(tmp_path)
    assert first["file"].startswith(str(tmp_path))  # the copy runs, not the installed package
    assert first["value"] == 0.5 and first["misses"] == 1 and first["hits"] == 0
    again = _run(tmp_path)
    assert again["value"] == 0.5 and again["hits"] == 1 and again["misses"] == 0  # from the disk cache

    rng = tmp_path / "sonine" / "dsmc" / "rng.py"
    text = rng.read_text()
    assert "return np.float64(w >> _S11) * _INV53" in text
    rng.write_text(text.replace("return np.float64(w >> _S11) * _INV53", "return 0.5 * np.float64(w >> _S11) * _INV53"))
    edited = _run(tmp_path)
    assert edited["value"] == 0.25 and edited["misses"] == 1  # recompiled with the edited rng.py

    unrelated = tmp_path / "sonine" / "cli" / "report.py"
    unrelated.write_text(unrelated.read_text() + "\n# an edit the probe cannot see\n")
    after = _run(tmp_path)
    assert after["value"] == 0.25 and after["hits"] == 1  # the cache stays valid


def test_the_collision_kernels_are_keyed_on_rng():
    import sonine.dsmc.kernels as kernels

    names = {path.name for path in source_closure(kernels.__file__)}
    assert {"kernels.py", "rng.py", "_jit.py"} <= names
    assert type(kernels.collide_fast._cache).__name__ == "_SourceClosureCache"
