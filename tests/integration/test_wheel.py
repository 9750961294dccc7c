"""The package installs clean from its wheel: built with `python -m build`, installed into a fresh
virtual environment outside the checkout, and run from a directory that is not the checkout.

Nothing in the installed package may reach back into the source tree (data files, the Numba
cache, paths): the copy the wheel is built from is deleted before anything runs.

The wheel itself is installed with ``--no-deps``: its dependencies are the test environment's
already-installed ones, made visible by a path entry (not a site directory, so the checkout's
editable ``sonine`` stays invisible), and the wheel's declared requirements are checked against
pyproject.toml instead.  Resolving numpy, numba, scipy ... again would only test pip and cost
minutes of a 15-minute CI budget.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import tarfile
import tomllib
import zipfile
from pathlib import Path

import pytest

import sonine

ROOT = Path(__file__).resolve().parents[2]
SKIP = shutil.ignore_patterns(".git", ".venv", "site", "build", "dist", "*.egg-info", "__pycache__", "*.pyc",
                              "*.sqlite*", "paper-output", ".pytest_cache", ".hypothesis", "out*")

pytestmark = pytest.mark.slow


def _run(argv, cwd, env, timeout=600):
    proc = subprocess.run(argv, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0, f"{argv} exited {proc.returncode}:\n{proc.stdout[-2000:]}\n{proc.stderr[-4000:]}"
    return proc


def _clean_env(**extra) -> dict:
    env = {k: v for k, v in os.environ.items()
           if k not in {"PYTHONPATH", "VIRTUAL_ENV", "NUMBA_CACHE_DIR", "PYTHONHOME"}}
    env.update(MPLBACKEND="Agg", **extra)
    return env


def test_wheel_installs_and_runs_outside_the_checkout(tmp_path):
    source = tmp_path / "source"
    shutil.copytree(ROOT, source, ignore=SKIP)
    dist = tmp_path / "dist"
    env = _clean_env()
    _run([sys.executable, "-m", "build", "--outdir", str(dist), str(source)], tmp_path, env)  # sdist, wheel from it
    wheels, sdists = list(dist.glob("sonine-*.whl")), list(dist.glob("sonine-*.tar.gz"))
    assert len(wheels) == 1 and len(sdists) == 1
    with zipfile.ZipFile(wheels[0]) as whl:
        names = whl.namelist()
        metadata = whl.read(next(n for n in names if n.endswith(".dist-info/METADATA"))).decode()
    assert "sonine/dsmc/kernels.py" in names and not any(n.startswith(("tests/", "docs/")) for n in names)
    assert {"sonine/data/exact_hcs.json", "sonine/data/finite_n_offsets.json"} <= set(names)  # package data
    assert "License-Expression: MIT" in metadata  # the SPDX string, not the deprecated table
    declared = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    required = {line.split(":", 1)[1].strip().replace(" ", "") for line in metadata.splitlines()
                if line.startswith("Requires-Dist:") and "extra ==" not in line}
    assert {d.split("#")[0].strip().replace(" ", "") for d in declared} == required
    with tarfile.open(sdists[0]) as sdist:
        assert any(n.endswith("/pyproject.toml") for n in sdist.getnames())
    shutil.rmtree(source)  # nothing below may depend on the tree the wheel came from

    venv = tmp_path / "venv"
    _run([sys.executable, "-m", "venv", "--without-pip", str(venv)], tmp_path, env)  # this pip installs into it
    bin_dir = venv / "bin"
    venv_site = Path(_run([str(bin_dir / "python"), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                          tmp_path, env).stdout.strip())
    (venv_site / "test-dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    _run([sys.executable, "-m", "pip", "--python", str(bin_dir / "python"), "install", "--quiet",
          "--disable-pip-version-check", "--no-compile", "--no-deps", str(wheels[0])],
         tmp_path, env)
    work = tmp_path / "work"
    work.mkdir()
    env = _clean_env(PATH=f"{bin_dir}{os.pathsep}{os.environ.get('PATH', '')}")
    sonine_cmd = str(bin_dir / "sonine")

    where = _run([str(bin_dir / "python"), "-c", "import sonine; print(sonine.__file__)"], work, env).stdout.strip()
    assert where.startswith(str(venv)) and not where.startswith(str(ROOT))

    version = _run([sonine_cmd, "--version"], work, env).stdout
    assert version.strip() == f"sonine, version {sonine.__version__}"

    theory = _run([sonine_cmd, "theory", "--eps", "0.5", "--json"], work, env).stdout
    expected = _run([sys.executable, "-c", "from sonine.cli import main; main(['theory', '--eps', '0.5', '--json'])"],
                    work, _clean_env()).stdout
    assert json.loads(theory) == json.loads(expected)  # the installed theory is the checkout's, number for number

    run = json.loads(_run([sonine_cmd, "run", "--eps", "0.5", "--particles", "1000", "--collisions", "50",
                           "--warmup", "10", "--seed", "3", "--json"], work, env).stdout)
    assert run["eps"] == 0.5 and run["samples"] == 50 and run["majorant_exceedances"] == 0
    assert abs(run["a2"]) < 0.2 and run["a2_err"] > 0

    _run([sonine_cmd, "sweep", "--eps", "0.5,0.9", "--particles", "500", "--collisions", "30", "--warmup", "10",
          "--replicas", "2", "--seed", "1", "--workers", "1", "--store", "tiny.sqlite", "--quiet"], work, env)
    report = json.loads(_run([sonine_cmd, "report", "--store", "tiny.sqlite", "--out", "report", "--json"],
                             work, env).stdout)
    assert report["summary"]["n_eps"] == 2
    written = {Path(f).name for f in report["files"]}
    assert {"fig1_a2.png", "fig1_a2.pdf", "results.csv", "tail.csv", "summary.md"} <= written
    assert all((work / "report" / name).stat().st_size > 0 for name in written)
    # the compiled kernels were cached inside the environment, not in a source tree
    assert list((venv / "lib").glob("python*/site-packages/sonine/dsmc/__pycache__/kernels.*.nbi"))
