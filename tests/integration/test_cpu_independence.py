"""The same seed gives the same bits on every CPU: a run compiled for the generic x86-64 target
(on x86-64: SSE2, 2-wide SIMD) equals the run compiled for this machine's CPU, for the cooling state and a
driven state.  Before, the snapshot moments were fastmath sums whose order followed the SIMD width."""

import json
import os
import subprocess
import sys

import sonine

CASES = [dict(restitution=0.5, dim=3, particles=2000, collisions_per_particle=30, seed=11, warmup_cpp=5),
         dict(restitution=0.3, dim=2, particles=1500, collisions_per_particle=30, seed=5, warmup_cpp=5),
         dict(restitution=0.5, dim=3, particles=2000, collisions_per_particle=20, seed=3, warmup_cpp=5,
              state="white-noise")]

#: One digest, defined once: run here and in the subprocess compiled for the generic CPU.
_DIGEST = """
import hashlib
import numpy as np


def digest(res):
    h = hashlib.sha256()
    for name in ("moments", "coefficients", "coefficient_errors", "batch_moments", "histogram_counts"):
        h.update(np.ascontiguousarray(getattr(res, name)).tobytes())
    return h.hexdigest()
"""
_SCRIPT = _DIGEST + """
import json, sys
import numba, sonine
print(json.dumps({"cpu": numba.config.CPU_NAME, "digests": [digest(sonine.simulate(**c)) for c in json.loads(sys.argv[1])]}))
"""
_namespace: dict = {}
exec(_DIGEST, _namespace)
_digest = _namespace["digest"]


def test_a_run_compiled_for_the_generic_cpu_is_bit_identical(tmp_path):
    here = [_digest(sonine.simulate(**c)) for c in CASES]
    env = {**os.environ, "NUMBA_CPU_NAME": "generic", "NUMBA_CACHE_DIR": str(tmp_path / "numba-generic")}
    out = subprocess.run([sys.executable, "-c", _SCRIPT, json.dumps(CASES)], env=env, capture_output=True,
                         text=True, timeout=600, check=True)
    there = json.loads(out.stdout.strip().splitlines()[-1])
    assert there["cpu"] == "generic"  # the subprocess really compiled for another target
    assert there["digests"] == here
