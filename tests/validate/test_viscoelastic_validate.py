"""Validation tier of viscoelastic particles (opt-in: ``pytest -m validate``; about a minute on 2 cores).

Free cooling from a Maxwellian at reduced dissipation delta0 = 0.1, d = 3, to s = 20 collisions
per particle: N = 1e6, 12 replicas, so that the standard error of a2 is at most 3e-4 at every
sampled s.  DSMC against the first-Sonine ODEs of :func:`sonine.theory.viscoelastic.evolve_viscoelastic`
(products of a2 dropped; expected a few % off), the exact Maxwellian initial slopes and the exact
transient of :func:`sonine.theory.boltzmann.solve_transient_viscoelastic` (no truncation: DSMC must
agree with it within its errors).

``python tests/validate/test_viscoelastic_validate.py`` prints the numbers as JSON.
"""

import json
import sys

import numpy as np
import pytest

from sonine.dsmc.transient import evolve
from sonine.models import Viscoelastic
from sonine.theory.boltzmann import solve_transient_viscoelastic
from sonine.theory.viscoelastic import evolve_viscoelastic, viscoelastic_initial_slopes

pytestmark = pytest.mark.validate

DELTA0, D = 0.1, 3
TIMES = np.array([0.0, 0.25, 0.5, 1.0, 2.0, 3.0, 5.0, 7.5, 10.0, 12.5, 15.0, 17.5, 20.0])


def _mean_err(x):
    return x.mean(axis=0), x.std(axis=0, ddof=1) / np.sqrt(x.shape[0])


def transient(particles=1_000_000, replicas=12, seed=71) -> dict:
    r = evolve(model=Viscoelastic(DELTA0), dim=D, particles=particles, times=TIMES, replicas=replicas, seed=seed)
    theory = evolve_viscoelastic(DELTA0, D, TIMES)
    a2, a2_err = _mean_err(r.values["a2"])
    ln_t, ln_t_err = _mean_err(r.values["lnT"])
    # d a2/ds at 0: each replica's a2(s) - a2(0) = b s + c s^2 on s in (0, 1]
    early = (TIMES > 0) & (TIMES <= 1.0)
    basis = np.stack([TIMES[early], TIMES[early] ** 2], axis=1)
    change = r.values["a2"][:, early] - r.values["a2"][:, :1]
    slope, slope_err = _mean_err(np.linalg.lstsq(basis, change.T, rcond=None)[0][0])
    exact = solve_transient_viscoelastic(DELTA0, D, TIMES)
    k = int(np.argmin(a2))
    return {"s": TIMES.tolist(), "a2": a2.tolist(), "a2_err": a2_err.tolist(), "a2_theory": theory["a2"].tolist(),
            "lnT": ln_t.tolist(), "lnT_err": ln_t_err.tolist(), "lnT_theory": theory["lnT"].tolist(),
            "a2_exact": np.asarray(exact["a2"]).tolist(), "lnT_exact": np.asarray(exact["lnT"]).tolist(),
            "da2_ds_0": float(slope), "da2_ds_0_err": float(slope_err),
            "da2_ds_0_exact": float(viscoelastic_initial_slopes(DELTA0, D)["a2"]),
            "a2_min_s": float(TIMES[k]), "a2_min": float(a2[k]), "a2_min_err": float(a2_err[k]),
            "particles": particles, "replicas": replicas, "seed": seed, "wall_seconds": r.wall_seconds}


@pytest.fixture(scope="module")
def run():
    return transient()


def test_the_error_of_a2_is_at_most_3e_4_at_every_time(run):
    assert max(run["a2_err"]) <= 3e-4, run["a2_err"]


def test_the_initial_slope_is_the_exact_maxwellian_value(run):
    assert abs(run["da2_ds_0"] - run["da2_ds_0_exact"]) < 3 * run["da2_ds_0_err"], run


def test_a2_and_the_temperature_follow_the_exact_transient_within_the_errors(run):
    z = [(np.array(run[k][1:]) - np.array(run[f"{k}_exact"][1:])) / np.array(run[f"{k}_err"][1:])
         for k in ("a2", "lnT")]
    z = np.concatenate(z)
    # 24 comparisons: each within 3.5 sigma (a chance failure has odds of about 1 %), and chi^2/dof of order 1
    assert np.all(np.abs(z) < 3.5), z
    assert np.mean(z * z) < 2.0, z


def test_a2_follows_the_first_sonine_ode_within_ten_percent(run):
    a2, err, theory = (np.array(run[k][1:]) for k in ("a2", "a2_err", "a2_theory"))
    # the ODE drops the products of a2 and the higher coefficients: a few % off, not more than 10 %
    assert np.all(np.abs(a2 - theory) <= 3 * err + 0.10 * np.abs(theory)), (a2 - theory) / theory
    # past its extremum a2 changes slowly (the ODE's minimum is at s = 10, its a2(20) 2 % above it):
    # the run reaches the plateau, a2(20) is no deeper than the plateau's average over s >= 10
    late = np.array(run["s"]) >= 10.0
    assert a2[-1] - a2[late[1:]].mean() > -3 * err[-1]


def test_the_temperature_follows_the_ode_within_3_sigma_and_a_tenth_of_a_percent(run):
    ln_t, err, theory = (np.array(run[k][1:]) for k in ("lnT", "lnT_err", "lnT_theory"))
    # the ODE's cooling rate carries the truncated a2 (m22 a2 with a2 some 8 % off): a few 1e-4 in lnT by s = 20
    assert np.all(np.abs(ln_t - theory) <= 3 * err + 1e-3), ln_t - theory


if __name__ == "__main__":
    json.dump(transient(), sys.stdout, indent=1)
    print()
