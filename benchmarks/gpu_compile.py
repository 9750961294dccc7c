"""The cuda backend's kernels compiled for a GPU on a machine without one: PTX, then registers and spills.

    python3 -m venv /tmp/nvvm && /tmp/nvvm/bin/pip install 'nvidia-cuda-nvcc==13.0.*' 'nvidia-nvvm==13.0.*' \\
        'nvidia-cuda-nvrtc==13.0.*' 'nvidia-cuda-crt==13.0.*'          # NVVM, NVRTC and ptxas, about 500 MB
    .venv/bin/python benchmarks/gpu_compile.py --cuda-home /tmp/nvvm/lib/python3.11/site-packages/nvidia/cu13 \\
        [--cc 9.0] [--json]

numba-cuda compiles each kernel (the engine's functions retargeted to the device, the model's rule) through NVVM
as a launch on a GPU would, so a typing or lowering error that the CUDA simulator cannot see (it runs the kernels
as Python) shows here, before any device time is spent.  ptxas then assembles the PTX (relocatable: the grid
synchronisation calls the device runtime, linked at load time) and reports each kernel's registers per thread and
spills; the registers bound how many blocks of the cooperative launch a multiprocessor holds.  The interval
kernel is compiled for each built-in collision model's rule (smooth, viscoelastic, rough), the close's kernels
once (they have no rule).  numba-cuda asks
the driver for the current device's compute capability when it compiles a device function: without a driver,
this script answers ``--cc`` for it.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
import types


def _args_of(kc, params, n: int = 1000, batch: int = 64, d: int = 3) -> dict:
    """Arguments of each kernel, of the types a launch gives them (the interval's with the rule's ``params``)."""
    import numpy as np

    i64 = np.zeros(batch, np.int64)
    f64 = np.zeros(batch)
    v = np.zeros((n, d))
    return {
        "interval": (v, np.int64(5), np.float64(0.02), params, np.zeros(4, np.uint64),
                     np.zeros(5, np.int64), np.zeros(3, np.int64), np.zeros(kc.N_TALLY, np.int64),
                     np.zeros(kc.N_REAL), i64, i64, f64, f64, np.zeros(batch, np.bool_), np.zeros((batch, 2, d)),
                     np.zeros((batch, d)), np.zeros(n, np.int64), i64, i64, np.zeros(1, np.int64)),
        "row_sums": (v, np.zeros((4, 4))),
        "power_rows": (np.zeros(n), 0.5, 10.0, np.zeros((4, 11)), np.zeros(41, np.int64)),
        "fold": (np.zeros((4, 11)), np.zeros((1, 11))),
        "rescale": (v, np.zeros(3), 1.0, np.zeros(n), np.zeros(1)),
    }


def _ptxas(ptxas: str, ptx: str, cc: tuple[int, int]) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        src = os.path.join(tmp, "k.ptx")
        with open(src, "w") as f:
            f.write(ptx)
        done = subprocess.run([ptxas, f"-arch=sm_{cc[0]}{cc[1]}", "-c", "-v", "-o", os.path.join(tmp, "k.o"), src],
                              capture_output=True, text=True)
    if done.returncode:
        return dict(ptxas_error=done.stderr.strip().splitlines()[-1])
    text = done.stderr
    regs = re.search(r"Used (\d+) registers", text)
    spill = re.search(r"(\d+) bytes spill stores, (\d+) bytes spill loads", text)
    return dict(registers=int(regs.group(1)) if regs else None,
                spill_stores=int(spill.group(1)) if spill else None, spill_loads=int(spill.group(2)) if spill else None)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cuda-home", help="the folder with nvvm/ and bin/ptxas (default: $CUDA_HOME)")
    ap.add_argument("--cc", default="9.0", help="compute capability (9.0: the H100)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    if args.cuda_home:
        os.environ["CUDA_HOME"] = args.cuda_home
    if "CUDA_HOME" not in os.environ:
        print("gpu_compile: error: --cuda-home (or CUDA_HOME) must name a folder with nvvm/ and bin/ptxas",
              file=sys.stderr)
        return 2
    cc = tuple(int(x) for x in args.cc.split("."))

    import warnings

    warnings.filterwarnings("ignore", "Cannot determine the NVRTC version", RuntimeWarning)
    import numba
    from numba import cuda
    from numba.cuda import dispatcher

    dispatcher.get_current_device = lambda: types.SimpleNamespace(compute_capability=cc)

    from sonine.dsmc import kernels_cuda as kc
    from sonine.models import Rough, Smooth, Viscoelastic

    ptxas = os.path.join(os.environ["CUDA_HOME"], "bin", "ptxas")
    report = dict(cc=args.cc, numba_cuda=_version("numba-cuda"), kernels={})
    for i, model in enumerate((Smooth(0.5), Viscoelastic(0.1), Rough(0.5, 0.0).for_dim(3))):
        kern = kc.device_kernels(model.along, simulator=False)
        for name, sample in _args_of(kc, model.params()).items():
            if i and name != "interval":
                continue
            sig = tuple(numba.typeof(a) for a in sample)
            t0 = time.perf_counter()
            ptx, _ = cuda.compile_ptx(getattr(kern, name).py_func, sig, cc=cc, fastmath=False)
            row = dict(seconds=time.perf_counter() - t0, ptx_chars=len(ptx))
            if os.path.exists(ptxas):
                row.update(_ptxas(ptxas, ptx, cc))
            report["kernels"][name if name != "interval" else f"interval ({model.name})"] = row
    if args.json:
        print(json.dumps(report, indent=1))
        return 0
    print(f"# the cuda backend's kernels for sm_{cc[0]}{cc[1]}, numba-cuda {report['numba_cuda']}")
    print(f"{'kernel':>23} {'compile s':>9} {'PTX chars':>10} {'registers':>9} {'spills (B)':>10}")
    for name, row in report["kernels"].items():
        regs = row.get("registers", row.get("ptxas_error", "-"))
        spills = f"{row['spill_stores']}+{row['spill_loads']}" if row.get("spill_stores") is not None else "-"
        print(f"{name:>23} {row['seconds']:9.1f} {row['ptx_chars']:10d} {regs!s:>9} {spills:>10}")
    return 0


def _version(dist: str) -> str:
    from importlib.metadata import version

    return version(dist)


if __name__ == "__main__":
    sys.exit(main())
