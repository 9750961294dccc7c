"""Validation tier of rough spheres (opt-in: ``pytest -m validate``; about a minute on 2 cores).

The cooling state of rough spheres (d = 3, kappa = 2/5) at (eps, beta) = (0.9, 0), (0.9, 0.5),
(0.7, 0.5), (0.5, 0): DSMC free cooling on the physical clock from T_rot/T_tr at the Maxwellian
theory's cooling-state ratio, to s = 60, averaged over s >= 30 in each replica (theta relaxes at
about 0.16 per collision, the cumulants within a few).  theta agrees with the two-temperature
(Maxwellian) theory within 10 %: the theory leaves out the cumulants a20, a02, a11, which DSMC
measures here.  The first-Sonine cumulant theory (:func:`sonine.theory.rough_cumulants.rough_cumulants`)
brings theta closer to DSMC at every point (within 2 % for eps >= 0.7, 5 % at eps = 0.5) and gets the
sign of every cumulant; for eps >= 0.7 its a02 and a11 are within 15 % and a20 within 0.002, while at
eps = 0.5 (a02 about 0.6) the linear theory overshoots every cumulant (a02 by a factor of about 2).
Also the throughput of the rough rule against the smooth one on the same clock.

``python tests/validate/test_rough_validate.py`` prints the numbers as JSON.
"""

import json
import sys
import time

import numpy as np
import pytest

from sonine.dsmc.transient import evolve
from sonine.models import Rough
from sonine.theory.rough import evolve_rough, rough_cooling_rate, temperature_ratio
from sonine.theory.rough_cumulants import rough_cumulants

pytestmark = pytest.mark.validate

POINTS = ((0.9, 0.0), (0.9, 0.5), (0.7, 0.5), (0.5, 0.0))
D, KAPPA = 3, 0.4


def cooling_state(eps, beta, particles=100_000, replicas=8, seed=61, s_end=60.0, s_from=30.0) -> dict:
    theta = float(temperature_ratio(eps, beta, KAPPA, D))
    t = evolve_rough(eps, beta, KAPPA, D, np.arange(0.0, s_end + 1e-9, 2.0), theta0=theta)["t"]
    r = evolve(model=Rough(eps, beta), dim=D, particles=particles, times=t, replicas=replicas, seed=seed,
               theta0=theta, s_stationary=s_from)
    sonine = rough_cumulants(eps, beta, KAPPA, D)
    out = {"eps": eps, "beta": beta, "theta_theory": theta, "theta_sonine": sonine.theta,
           "a20_sonine": sonine.a20, "a02_sonine": sonine.a02, "a11_sonine": sonine.a11,
           "cooling_rate_sonine": sonine.cooling_rate, **r.drive["cooling_state"]}
    s = r.values["s"]
    late = s >= s_from
    # -d lnT_tr/ds in the cooling state: each replica's slope over its late samples
    slopes = np.array([-np.polyfit(s[k][late[k]], r.values["lnT"][k][late[k]], 1)[0] for k in range(replicas)])
    out.update(cooling_rate=float(slopes.mean()), cooling_rate_err=float(slopes.std(ddof=1) / np.sqrt(replicas)),
               cooling_rate_theory=float(rough_cooling_rate(eps, beta, KAPPA, D)),
               s_end=float(s[:, -1].mean()), wall_seconds=r.wall_seconds,
               collisions=float(s[:, -1].sum() * particles / 2))
    return out


def throughput(particles=100_000, s_end=10.0) -> dict:
    """Accepted collisions per second of rough and smooth free cooling on the same physical clock, and of the
    smooth renormalised (fast) transient, one replica each, the kernels already compiled."""
    t = evolve_rough(0.9, 0.0, KAPPA, D, [0.0, s_end])["t"]
    out = {}
    for name, kw in (("rough", {"model": Rough(0.9, 0.0)}),
                     ("smooth_clock", {"restitution": 0.9, "state": "white-noise", "schedule": "0:0"})):
        evolve(particles=1000, times=t, replicas=1, seed=1, **kw)
        t0 = time.perf_counter()
        r = evolve(particles=particles, times=t, replicas=1, seed=2, **kw)
        out[name] = float(r.values["s"][0, -1] * particles / 2 / (time.perf_counter() - t0))
    evolve(0.9, D, 1000, [0.0, s_end], replicas=1, seed=1)
    t0 = time.perf_counter()
    evolve(0.9, D, particles, [0.0, s_end], replicas=1, seed=2)
    out["smooth_fast"] = float(s_end * particles / 2 / (time.perf_counter() - t0))
    out["rough_over_smooth_clock"] = out["rough"] / out["smooth_clock"]
    return out


@pytest.fixture(scope="module")
def states():
    return [cooling_state(e, b) for e, b in POINTS]


def test_theta_in_the_cooling_state_is_the_two_temperature_theory_within_ten_percent(states):
    for st in states:
        assert st["samples"] >= 10
        assert abs(st["theta"] / st["theta_theory"] - 1.0) < 0.10, st
        assert st["theta_err"] < 0.01 * st["theta"], st


def test_the_cooling_rate_is_the_theory_within_ten_percent(states):
    for st in states:
        assert abs(st["cooling_rate"] / st["cooling_rate_theory"] - 1.0) < 0.10, st


def test_the_cumulant_theory_brings_theta_closer_and_gets_the_signs(states):
    print("\n eps  beta  theta: Maxwell  Sonine  DSMC  |  a20, a02, a11: Sonine / DSMC")
    for st in states:
        print(f"{st['eps']:.1f}  {st['beta']:.1f}  {st['theta_theory']:.4f} {st['theta_sonine']:.4f} "
              f"{st['theta']:.4f}  |" + "".join(f"  {st[k + '_sonine']:+.4f}/{st[k]:+.4f}" for k in ("a20", "a02", "a11")))
    for st in states:
        assert abs(st["theta_sonine"] - st["theta"]) < abs(st["theta_theory"] - st["theta"]), st
        assert abs(st["theta_sonine"] / st["theta"] - 1) < (0.02 if st["eps"] >= 0.7 else 0.05), st
        for k in ("a20", "a02", "a11"):
            assert np.sign(st[k + "_sonine"]) == np.sign(st[k]), (k, st)


def test_the_cumulant_theory_is_within_its_first_sonine_error_and_overshoots_at_strong_inelasticity(states):
    for st in states:
        if st["eps"] >= 0.7:
            assert abs(st["a20_sonine"] - st["a20"]) < 0.002, st
            for k in ("a02", "a11"):
                assert abs(st[k + "_sonine"] / st[k] - 1) < 0.15, (k, st)
        else:
            for k in ("a20", "a02", "a11"):
                assert st[k + "_sonine"] > st[k] + 3 * st[k + "_err"], (k, st)


if __name__ == "__main__":
    json.dump({"points": [cooling_state(e, b) for e, b in POINTS], "throughput": throughput()}, sys.stdout, indent=2)
    print()
