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
timeout 300 "$py" benchmarks/gpu_check.py --json-out "$out/gpu_check.json" 2>&1 | tee "$out/gpu_check.txt"
echo "gpu_check: exit ${PIPESTATUS[0]}"
SONINE_CUDA_DEVICE=1 timeout 120 "$py" -m pytest -q -p no:cacheprovider tests/statistical/test_cuda_laws.py 2>&1 \
    | tee "$out/cuda_laws.txt"
echo "cuda laws on the GPU: exit ${PIPESTATUS[0]}"
timeout 120 "$py" benchmarks/bench_parallel.py --schedulers --threads "$(nproc)" --parts "$(nproc)" 2>&1 | tee "$out/schedulers.txt"
echo "schedulers: exit ${PIPESTATUS[0]}"
