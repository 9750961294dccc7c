#!/usr/bin/env bash
# The checks that need a GPU machine, as one command: the cuda backend (agreement with parallel after one batch,
# accepted collisions per second; the laws of one collision on the GPU: the exactness suite of
# tests/statistical/test_cuda_laws.py with SONINE_CUDA_DEVICE=1) and the host's cores (the rounds and the parts
# schedulers measured, not extrapolated).  For a lent machine whose image already has numpy, scipy, numba, numba-cuda, matplotlib, click,
# tqdm and pandas: nothing is installed, the package runs from src/.  From the repository's root:
#
#     bash benchmarks/device_check.sh [OUT]      # OUT: the folder for the logs and JSON (default: $OUT, else device-out)
#
# Each step has its own time limit and writes its output as it goes, so a slow step leaves the others' results.
set -u
out=${1:-${OUT:-device-out}}
mkdir -p "$out"
export PYTHONPATH="$PWD/src${PYTHONPATH:+:$PYTHONPATH}" PYTHONUNBUFFERED=1
py=${PYTHON:-python3}
{
    date -u
    nvidia-smi -L || true
    echo "cores: $(nproc)"
    "$py" -c 'import sys, numba, numpy, numba_cuda; print(sys.version.split()[0], "numpy", numpy.__version__, "numba", numba.__version__, "numba-cuda", numba_cuda.__version__)'
} 2>&1 | tee "$out/env.txt"
# first, the one thing the simulator cannot try: a kernel with a grid synchronisation links the device runtime
# (cudadevrt) and launches cooperatively; a toolkit that does not match the driver fails here, in seconds
timeout 120 "$py" - <<'PY' 2>&1 | tee "$out/grid_sync.txt"
import os

import numpy as np
from numba import cuda


@cuda.jit
def _after_sync(a, out):
    i = cuda.grid(1)
    a[i] = i
    cuda.cg.this_grid().sync()
    if i == 0:
        s = 0
        for k in range(a.shape[0]):
            s += a[k]
        out[0] = s


blocks, threads = (1, 8) if os.environ.get("NUMBA_ENABLE_CUDASIM") == "1" else (4, 128)  # the simulator: one block
a = cuda.device_array(blocks * threads, np.int64)
out = cuda.to_device(np.zeros(1, np.int64))
_after_sync[blocks, threads](a, out)
got, want = int(out.copy_to_host()[0]), blocks * threads * (blocks * threads - 1) // 2
print(f"grid sync: {'ok' if got == want else 'WRONG'} (sum {got}, expected {want}); {getattr(cuda.get_current_device(), 'name', 'simulator')}")
PY
echo "grid sync: exit ${PIPESTATUS[0]}"
timeout 300 "$py" benchmarks/gpu_check.py --json-out "$out/gpu_check.json" 2>&1 | tee "$out/gpu_check.txt"
echo "gpu_check: exit ${PIPESTATUS[0]}"
SONINE_CUDA_DEVICE=1 timeout 120 "$py" -m pytest -q -p no:cacheprovider tests/statistical/test_cuda_laws.py 2>&1 \
    | tee "$out/cuda_laws.txt"
echo "cuda laws on the GPU: exit ${PIPESTATUS[0]}"
timeout 120 "$py" benchmarks/bench_parallel.py --schedulers --threads "$(nproc)" --parts "$(nproc)" 2>&1 | tee "$out/schedulers.txt"
echo "schedulers: exit ${PIPESTATUS[0]}"
