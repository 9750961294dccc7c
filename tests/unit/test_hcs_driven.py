"""The exact solver for the driven states (white noise, Fokker-Planck bath): identities it was not built from.

The solver collocates (lambda A + B) h = exp(W) I[f, f] with the state's scaling term
(sonine.theory.boltzmann.scaling_terms).  The checks use the independent weak-kernel quadrature of the
collisional moments, the state's moment closure (S8) and the limits of SPEC section 8.
"""

import json

import numpy as np
import pytest

from sonine.cli import main
from sonine.theory import tail_constant
from sonine.theory.boltzmann import Resolution, solve_hcs, weak_collisional_moments
from sonine.theory.predictions import a2_a3_linear, cooling_rate
from sonine.theory.states import as_state, moment_closure

D3 = Resolution.default(3)


def _solve(eps, state, friction=None, refine=False):
    return solve_hcs(eps, 3, resolution=D3, refine=refine, max_step=1.0, state=state, friction=friction)[0]


@pytest.fixture(scope="module")
def white_noise():
    """The converged white-noise state at eps = 0.5 (with its refinement check)."""
    return solve_hcs(0.5, 3, state="white-noise")[0]


@pytest.mark.parametrize("state, friction, eps", [("white-noise", None, 0.5), ("white-noise", None, 0.8),
                                                   ("fokker-planck", 1.0, 0.5)])
def test_the_state_moment_closure_holds_on_the_solution(state, friction, eps):
    """mu_p (weak kernel, not the solver's gain tensor) = the closure (S8) of the state, p = 4..12."""
    sol = _solve(eps, state, friction)
    assert sol.newton_converged
    powers = np.arange(2, 14, 2)
    mu = weak_collisional_moments(sol, eps, 3, powers, length=sol.length, radial=12, panel=0.5, angular=10)
    assert abs(mu[0] - sol.mu2) <= 1e-12 * sol.mu2
    assert abs(sol.lam * 3 - sol.mu2) <= 1e-7 * sol.mu2  # lambda of the scaling term against the weak mu_2
    assert abs(sol.moments[0] - 1) < 1e-12 and abs(sol.moments[2] - 1.5) < 1e-12
    st = as_state(state, friction)
    for p, mup in zip(powers[1:], mu[1:]):
        want = moment_closure(st, int(p), 3, sol.mu2, sol.moments[p - 2], sol.moments[p])
        assert abs(mup - want) <= 1e-7 * abs(want), p
    if state == "white-noise":  # mu_4 = (d + 2) mu_2 (SPEC section 8)
        assert abs(mu[1] / (5 * mu[0]) - 1) < 1e-7


def test_white_noise_converges_and_stands_near_the_a2_a3_theory(white_noise):
    sol = white_noise
    assert sol.converged and sol.refinement_change <= 1e-7
    assert sol.state == "white-noise" and sol.friction is None
    # the a2-a3 theory is an approximation: within 2e-4 at eps = 0.5, and not equal to it
    th2, th3 = (float(x) for x in a2_a3_linear(0.5, 3, "white-noise"))
    assert 1e-5 < abs(sol.a(2) - th2) < 2e-4
    assert abs(sol.a(3) - th3) < 5e-4
    # not the cooling state's a2 (0.0476 at eps = 0.5)
    assert abs(sol.a(2) - _solve(0.5, "hcs").a(2)) > 0.02


def test_white_noise_tail_follows_c_to_the_three_halves(white_noise):
    """The fitted A of f ~ exp(-A c^(3/2)) is near A(eps) of SPEC section 8 (with the solution's mu_2)."""
    sol = white_noise
    c_lo, c_hi = sol.tail_window
    assert c_lo >= 3 and c_hi - c_lo == pytest.approx(3.0)
    assert sol.tail_b is None and sol.tail_prefactor is None
    predicted = float(tail_constant(0.5, 3, mu2=sol.mu2))
    assert abs(sol.tail_A / predicted - 1) < 0.02
    # an exponential tail (the cooling state's) would give no straight line in c^(3/2)
    c = np.linspace(c_lo, c_hi, 9)
    resid = np.log(sol(c)) - np.polyval(np.polyfit(c**1.5, np.log(sol(c)), 1), c**1.5)
    assert np.max(np.abs(resid)) < 0.05


def test_bath_limits():
    """G = 0 is white noise; a2 falls with G and tends to 0 (the bath's Maxwellian) as G grows."""
    wn = _solve(0.5, "white-noise")
    zero = _solve(0.5, "fokker-planck", 0.0)
    assert zero.a(2) == pytest.approx(wn.a(2), abs=1e-12)
    a2 = [_solve(0.5, "fokker-planck", g).a(2) for g in (1.0, 10.0, 1000.0)]
    assert wn.a(2) > a2[0] > a2[1] > a2[2] > 0
    assert a2[2] < 1e-4


#: a2..a6 and lambda at eps = 0.6, d = 3, 40 nodes, no refinement, from the solver before the driven
#: states were added (commit c05a057; float.hex, the same on this code on an AMD EPYC with AVX2)
BEFORE_DRIVEN = (["0x1.5b7bd19ea08e9p-6", "-0x1.da26aad327caep-8", "0x1.3993e6094dbd4p-9",
                  "-0x1.4aa08a1013dcdp-9", "0x1.5203fdadba381p-10"], "0x1.12da59ceeb26cp-1")


def test_the_cooling_state_is_unchanged():
    """state="hcs" (and None) takes the cooling state's code path: the same numbers, bit for bit, and
    the numbers of the solver before the driven states (to 1e-13: LAPACK's last bits may follow the CPU)."""
    a = solve_hcs(0.6, 3, resolution=Resolution(nodes=40), refine=False, max_step=1.0)[0]
    b = solve_hcs(0.6, 3, resolution=Resolution(nodes=40), refine=False, max_step=1.0, state="hcs")[0]
    assert a.coefficients == b.coefficients and np.array_equal(a.h, b.h) and a.state == b.state == "hcs"
    assert "state" not in a.as_dict() and a.tail_b is not None
    coefficients, lam = BEFORE_DRIVEN
    for p, value in zip(range(2, 7), coefficients):
        assert abs(a.coefficients[p] - float.fromhex(value)) <= 1e-13, p
    assert abs(a.lam - float.fromhex(lam)) <= 1e-13


def test_solve_cli_driven_json_cache_and_bad_input(capsys, tmp_path, monkeypatch):
    monkeypatch.setenv("SONINE_CACHE_DIR", str(tmp_path / "cache"))
    assert main(["solve", "--eps", "0.8", "--state", "white-noise", "--json", "--quiet"]) == 0
    (row,) = json.loads(capsys.readouterr().out)
    assert row["state"] == "white-noise" and row["friction"] is None and row["tail_A"] > 0
    assert row["tail_b"] is None and row["converged"]
    assert main(["solve", "--eps", "0.8", "--state", "fokker-planck", "--friction", "2", "--json",
                 "--quiet"]) == 0
    (bath,) = json.loads(capsys.readouterr().out)
    assert bath["state"] == "fokker-planck" and bath["friction"] == 2.0 and bath["tail_A"] is None
    assert abs(bath["a2"]) < abs(row["a2"])
    names = sorted(p.name for p in (tmp_path / "cache").iterdir())
    assert [n.split("-d3-")[0] for n in names] == ["fokker-planck-g2.0", "white-noise"]
    # the table names the state; the cached solution gives the same numbers
    assert main(["solve", "--eps", "0.8", "--state", "white-noise", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "state white-noise" in out and "tail_A" in out and f"{row['a2']:+.9f}" in out
    for args, word in [(["--state", "bath"], "state"), (["--friction", "1"], "friction"),
                       (["--state", "fokker-planck"], "friction"),
                       (["--state", "fokker-planck", "--friction", "-1"], "friction"),
                       (["--state", "fokker-planck", "--friction", "nan"], "friction")]:
        assert main(["solve", "--eps", "0.8", "--quiet", *args]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and word in err
    assert sorted(p.name for p in (tmp_path / "cache").iterdir()) == names  # nothing written


def test_white_noise_mu2_is_near_the_linear_theory():
    """The collisional moment mu_2 of the exact state against mu_2(a2, a3) of the a2-a3 theory: close, not
    equal (-2.1e-5 relative at eps = 0.8, d = 3)."""
    sol = _solve(0.8, "white-noise")
    th2, th3 = a2_a3_linear(0.8, 3, "white-noise")
    approx = float(cooling_rate(0.8, 3, th2, th3))
    assert 1e-6 < abs(sol.mu2 / approx - 1) < 1e-4
