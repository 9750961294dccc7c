"""The same seed gives the same bits on every CPU: a run compiled for the generic x86-64 target
(on x86-64: SSE2, 2-wide SIMD) equals the run compiled for this machine's CPU, for the cooling state and a
driven state.  Before, the snapshot moments were fastmath sums whose order followed the SIMD width."""

import hashlib
import json
import os
import subprocess
import sys

import numpy as np
import sonine

CASES = [dict(restitution=0.5, dim=3, particles=2000, collisions_per_particle=30, seed=11, warmup_cpp=5),
         dict(restitution=0.3, dim=2, particles=1500, collisions_per_particle=30, seed=5, warmup_cpp=5),
         dict(restitution=0.5, dim=3, particles=2000, collisions_per_particle=20, seed=3, warmup_cpp=5,
              state="white-noise")]

_SCRIPT = """
import hashlib, json, sys
import numpy as np, sonine
def digest(res):
    h = hashlib.sha256()
    for name in ("moments", "coefficients", "coefficient_errors", "batch_moments", "histogram_counts"):
        h.update(np.ascontiguousarray(getattr(res, name)).tobytes())
    return h.hexdigest()
print(json.dumps([digest(sonine.simulate(**c)) for c in json.loads(sys.argv[1])]))
"""


def _digest(res) -> str:
    h = hashlib.sha256()
    for name in ("moments", "coefficients", "coefficient_errors", "batch_moments", "histogram_counts"):
        h.update(np.ascontiguousarray(getattr(res, name)).tobytes())
    return h.hexdigest()


def test_a_run_compiled_for_the_generic_cpu_is_bit_identical(tmp_path):
    here = [_digest(sonine.simulate(**c)) for c in CASES]
    env = {**os.environ, "NUMBA_CPU_NAME": "generic", "NUMBA_CACHE_DIR": str(tmp_path / "numba-generic")}
    out = subprocess.run([sys.executable, "-c", _SCRIPT, json.dumps(CASES)], env=env, capture_output=True,
                         text=True, timeout=600, check=True)
    assert json.loads(out.stdout.strip().splitlines()[-1]) == here
