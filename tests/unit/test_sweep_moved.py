"""Names that moved (statistics to sonine.stats, the solution cache to sonine.cache, adaptive rounds to
sonine.sweep.adaptive): the old paths give the same objects and warn once; the layers point one way."""

import importlib
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

MOVED = [
    ("sonine.dsmc.estimators", "speed_edges", "sonine.stats.estimators"),
    ("sonine.dsmc.estimators", "coefficient_errors", "sonine.stats.estimators"),
    ("sonine.dsmc.uncertainty", "pooled_variance", "sonine.stats.uncertainty"),
    ("sonine.dsmc.uncertainty", "MIN_POOLED_DOF", "sonine.stats.uncertainty"),
    ("sonine.dsmc.finite_n", "infinite_n_estimate", "sonine.stats.finite_n"),
    ("sonine.dsmc._finite_n_table", "FINITE_N_OFFSETS", "sonine.stats._finite_n_table"),
    ("sonine.paper", "paper_power", "sonine.stats.power"),
    ("sonine.paper", "paper_equivalent_errors", "sonine.stats.power"),
    ("sonine.paper", "influence_polynomial", "sonine.stats.power"),
    ("sonine.sweep.hcs_cache", "solve_cached", "sonine.cache"),
    ("sonine.sweep.hcs_cache", "cache_dir", "sonine.cache"),
    ("sonine.sweep.runner", "evaluate_targets", "sonine.sweep.adaptive"),
    ("sonine.sweep.runner", "plan_adaptive", "sonine.sweep.adaptive"),
    ("sonine.sweep.runner", "next_replicas", "sonine.sweep.adaptive"),
    ("sonine.sweep.runner", "check_targets", "sonine.sweep.adaptive"),
]


@pytest.mark.parametrize("old, name, new", MOVED)
def test_an_old_path_gives_the_same_object_and_warns_once(old, name, new, monkeypatch):
    module = importlib.import_module(old)
    monkeypatch.delitem(vars(module), name, raising=False)  # as if never read through the old path
    with pytest.warns(DeprecationWarning, match=f"{old}.{name} has moved to {new}.{name}"):
        value = getattr(module, name)
    assert value is getattr(importlib.import_module(new), name)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert getattr(module, name) is value  # the second read is plain


def test_from_import_of_an_old_path_warns_and_unknown_names_do_not_exist(monkeypatch):
    import sonine.sweep.runner

    monkeypatch.delitem(vars(sonine.sweep.runner), "evaluate_targets", raising=False)
    with pytest.warns(DeprecationWarning, match="sonine.sweep.adaptive.evaluate_targets"):
        exec("from sonine.sweep.runner import evaluate_targets", {})
    for old in ("sonine.sweep.runner", "sonine.paper", "sonine.dsmc.estimators", "sonine.sweep.hcs_cache"):
        with pytest.raises(AttributeError):
            getattr(importlib.import_module(old), "no_such_name")


def test_the_layers_point_one_way():
    """paper -> sweep -> stats, never back: the statistics import no sweep, paper, report or CLI, and the
    sweep (its adaptive rounds included) and the solution cache import no paper, report or CLI."""
    code = ("import sys\n"
            "def above(*names):\n"
            "    return [m for m in sys.modules if any(m == n or m.startswith(n + '.') for n in names)]\n"
            "import sonine.stats.estimators, sonine.stats.uncertainty, sonine.stats.finite_n, sonine.stats.power\n"
            "assert not above('sonine.sweep', 'sonine.paper', 'sonine.report', 'sonine.cli'), above('sonine.sweep')\n"
            "import sonine.sweep, sonine.sweep.adaptive, sonine.cache\n"
            "assert not above('sonine.paper', 'sonine.report', 'sonine.cli'), above('sonine.paper', 'sonine.report')\n")
    subprocess.run([sys.executable, "-W", "error", "-c", code], check=True)
    # the imports inside functions too
    src = Path(__file__).resolve().parents[2] / "src" / "sonine"
    for layer, above in (("stats", ("sweep", "paper", "report", "cli")), ("sweep", ("paper", "report", "cli"))):
        for path in (src / layer).rglob("*.py"):
            text = path.read_text()
            for name in above:
                assert f"from sonine.{name}" not in text and f"import sonine.{name}" not in text, (path, name)
