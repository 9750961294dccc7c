"""The summary's numbers come from the data: agreement ranges, growth of |a_p|, flags, hierarchy, tail."""

from dataclasses import dataclass

import numpy as np
import pytest

from sonine.report.claims import high_order_growth, inconsistent_eps, summary_numbers
from sonine.report.compare import agreement, eps_runs, hierarchy_convergence, tail_comparison
from sonine.report.render import render_summary

EPS = np.round(np.arange(0.10, 1.0001, 0.05), 2)


def test_runs_of_consecutive_eps():
    eps = np.array([0.3, 0.1, 0.2, 0.5, 0.4])
    mask = np.array([True, True, False, True, True])
    assert eps_runs(eps, mask) == [(0.1, 0.1), (0.3, 0.5)]
    assert eps_runs(eps, np.zeros(5, bool)) == []


def test_agreement_finds_the_range_and_the_worst_deviation():
    rng = np.random.default_rng(0)
    err = np.full(EPS.size, 1e-3)
    offset = np.where(EPS >= 0.6, 0.0, 10.0 * (0.6 - EPS) / 0.05 * err)  # 10, 20, ... sigma below 0.6
    noise = np.clip(rng.normal(size=EPS.size), -2, 2) * err
    model = 0.05 * (1 - EPS)
    out = agreement(EPS, model + offset + noise, err, model)
    assert out["eps_agree"] == pytest.approx(0.6)
    assert out["first_deviation"] == pytest.approx(0.55)
    assert out["max_z_agree"] <= 2.0
    assert out["eps_max_z"] == pytest.approx(0.1)
    assert out["max_z"] == pytest.approx(np.max(np.abs(offset + noise) / err))
    assert out["max_z_above"] <= 2.0 and out["max_z_below"] >= 8.0
    assert out["n_agree"] == int(np.sum(EPS >= 0.6))


def test_agreement_when_the_most_elastic_point_deviates():
    out = agreement([0.5, 0.9], [1.0, 1.0], [0.1, 0.1], [0.0, 0.0])
    assert out["eps_agree"] is None and out["first_deviation"] == pytest.approx(0.9)


def _rows(eps, **columns):
    rows = []
    for i, e in enumerate(eps):
        row = {"eps": float(e), "dim": 3, "particles": 1000, "collisions_per_particle": 100.0, "replicas": 4}
        for key, values in columns.items():
            row[key] = values[i] if np.ndim(values) else values
        rows.append(row)
    return rows


def test_high_order_growth_below_a_threshold():
    small = EPS < 0.45
    a2 = np.full(EPS.size, 0.1)
    a3 = np.full(EPS.size, -0.05)
    a4 = np.where(small, 0.2, 0.001)
    a5 = np.where(small, -0.4, -0.0005)
    a6 = np.where(small, 0.8, 0.0002)
    err = 1e-4
    rows = _rows(EPS, a2=a2, a3=a3, a4=a4, a5=a5, a6=a6, a2_err=err, a3_err=err, a4_err=err, a5_err=err, a6_err=err)
    out = high_order_growth(rows)
    assert out["grows_from_smallest_up_to"] == pytest.approx(0.40)
    assert out["grows_runs"] == [(0.1, 0.4)]
    assert out["large_runs"] == [(0.1, 0.4)] and out["small_runs"] == [(0.45, 1.0)]


def test_inconsistent_flags_from_the_table_or_the_p_values():
    rows = _rows([0.2, 0.5, 0.8], inconsistent=[False, True, False], inconsistent_coefficients=["", "a4", ""],
                 chi2_p_min=[0.5, 1e-5, 0.3])
    assert [b["eps"] for b in inconsistent_eps(rows)] == [0.5]
    old = _rows([0.2, 0.5], chi2_p_a2=[0.5, 0.4], chi2_p_a3=[1e-4, 0.2])
    assert [b["eps"] for b in inconsistent_eps(old)] == [0.2]


@dataclass
class _FakeSolution:
    eps: np.ndarray
    coefficients: np.ndarray
    valid: np.ndarray
    order: int
    eps_break: float | None = None
    reason: str | None = None

    def coefficient(self, k):
        return self.coefficients[:, k - 2]


def test_hierarchy_convergence_reports_where_and_why():
    eps = EPS[EPS < 1]
    truth = np.stack([0.1 * (1 - eps) ** (p - 1) for p in range(2, 7)], axis=1)
    err = 1e-3
    rows = _rows(eps, **{f"a{p}": truth[:, p - 2] for p in range(2, 7)}, **{f"a{p}_err": err for p in range(2, 7)})
    hierarchy = {}
    for k in (3, 9, 10):
        coeffs = np.zeros((eps.size, k - 1))
        m = min(k, 6) - 1
        coeffs[:, :m] = truth[:, :m]
        coeffs[eps < 0.5, 0] += 10 * err  # a2 off by 10 sigma below 0.5 at every order
        valid = np.ones(eps.size, bool)
        if k == 10:
            valid &= eps >= 0.3  # the k0 = 10 branch ends at 0.3
        hierarchy[k] = _FakeSolution(eps, coeffs, valid, k, eps_break=0.3 if k == 10 else None,
                                     reason="fold" if k == 10 else None)
    out = hierarchy_convergence(rows, hierarchy, orders=(3, 9, 10))
    assert out["top_orders"] == [9, 10]
    assert out["converged_runs"] == [(0.5, 0.95)]
    assert out["deviates_runs"] == [(0.3, 0.45)]
    assert out["missing_runs"] == [(0.1, 0.25)]
    per = {o["order"]: o for o in out["per_order"]}
    assert per[10]["eps_break"] == 0.3 and per[10]["reason"] == "fold"
    assert per[3]["eps_agree"] == pytest.approx(0.5)


def test_tail_comparison_ratios():
    tails = [
        {"eps": 0.1, "b": 3.6, "b_err": 0.05, "b_maxwell": 3.8, "b_a2a3": 3.7, "c_star": 3.5, "c_hi": 5.8},
        {"eps": 0.5, "b": 4.9, "b_err": 0.05, "b_maxwell": 5.0, "b_a2a3": 4.95, "c_star": 3.5, "c_hi": 5.2},
        {"eps": 0.9, "b": np.nan, "b_err": np.nan, "b_maxwell": 19.8, "b_a2a3": 19.8, "c_star": np.nan, "c_hi": 4.2},
    ]
    out = tail_comparison(tails)
    assert out["n_resolved"] == 2 and out["resolved_runs"] == [(0.1, 0.5)]
    assert out["b_maxwell"]["ratio_min"] == pytest.approx(3.6 / 3.8)
    assert out["b_maxwell"]["z_min"] == pytest.approx(-4.0)
    assert out["b_maxwell"]["n_within"] == 1
    assert out["c_star_runs"] == [(0.1, 0.5)]


def test_rendering_survives_an_empty_or_partial_table():
    text = render_summary([], summary_numbers([], None, None, []), [], ["fig1_a2: not drawn (no a2)"])
    assert "no finished task" in text and "fig1_a2: not drawn" in text
    rows = _rows([0.5], a2=0.05, a2_err=0.001, a3=-0.02, a3_err=0.001)  # no a4..a6
    theory = {"eps": np.array([0.5, 1.0]), "a2_vne": np.array([0.0525, 0.0])}
    numbers = summary_numbers(rows, theory, None, [])
    text = render_summary(rows, numbers, [], [])
    assert "no a4..a6" in text
    assert "agrees with DSMC at every ε" in text  # |0.05 - 0.0525| / 0.001 = 2.5 <= 3


def test_old_import_paths_warn_and_give_the_new_objects():
    import importlib

    from sonine.report import claims, exact

    for old, name, new in (("sonine.report.summary", "summary_numbers", claims.summary_numbers),
                           ("sonine.report.summary", "tail_delta", exact.tail_delta),
                           ("sonine.report.compute", "ExactSettings", exact.ExactSettings)):
        module = importlib.import_module(old)
        module.__dict__.pop(name, None)
        with pytest.warns(DeprecationWarning, match=name):
            assert getattr(module, name) is new
