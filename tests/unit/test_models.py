"""Collision models and drives: checks, keys, and the extension point (a new rule, bit for bit)."""

from dataclasses import dataclass
from typing import ClassVar

import numba
import numpy as np
import pytest

from sonine._validate import ParameterError
from sonine.dsmc import rules, simulate
from sonine.dsmc.backends import kernels_for
from sonine.models import Bath, CollisionModel, Cooling, Smooth, WhiteNoise, as_drive, as_model


@numba.njit(inline="always")
def renamed_scatter(v, i, j, g2, gx, gy, gz, params, three, s0, s1, s2, s3):
    return rules.smooth_scatter(v, i, j, g2, gx, gy, gz, params, three, s0, s1, s2, s3)


@numba.njit(inline="always")
def renamed_along(v, i, j, e, ge, params):
    return rules.smooth_along(v, i, j, e, ge, params)


@dataclass(frozen=True)
class Renamed(CollisionModel):
    """The constant-eps rule under another name, added through the extension point."""

    eps: float = 1.0
    name: ClassVar[str] = "renamed"
    scatter: ClassVar = renamed_scatter
    along: ClassVar = renamed_along

    @property
    def restitution(self):
        return self.eps

    def params(self):
        return (0.25 * (1.0 + self.eps), 0.5 * (1.0 + self.eps))

    def key(self):
        return {"model": self.name, "restitution": self.eps}


@pytest.mark.parametrize("bad", [0.0, -0.1, 1.5, float("nan")])
def test_smooth_checks_its_restitution(bad):
    with pytest.raises(ParameterError, match="restitution"):
        Smooth(bad)


def test_smooth_parameters_and_key():
    m = Smooth(0.5)
    assert m.normal_factor == 0.75
    np.testing.assert_array_equal(m.params(), [0.375, 0.75])
    assert m.key() == {"model": "smooth", "restitution": 0.5}
    assert as_model(None, 0.5) == m and as_model(m) is m
    with pytest.raises(ParameterError, match="not both"):
        as_model(m, 0.6)


def test_drives_from_state_names():
    assert as_drive() == Cooling() and as_drive("hcs").is_cooling
    assert as_drive("white-noise") == WhiteNoise()
    assert as_drive("fokker-planck", 0.5) == Bath(0.5)
    assert Bath(0.5).state.friction == 0.5 and Bath(0.5).key() == {"state": "fokker-planck", "friction": 0.5}
    with pytest.raises(ParameterError, match="friction"):
        Bath(-1.0)


def test_a_new_rule_gets_its_own_compiled_kernels():
    assert kernels_for(Renamed(0.5)).fast_intervals is not kernels_for(Smooth(0.5)).fast_intervals
    assert kernels_for(Renamed(0.3)) is kernels_for(Renamed(0.7))  # compiled once per rule


@pytest.mark.parametrize("dim, backend, state", [(3, "fast", None), (2, "fast", None), (3, "reference", None),
                                                 (2, "fast", "white-noise")])
def test_a_renamed_constant_eps_rule_gives_the_bits_of_smooth(dim, backend, state):
    kw = dict(dim=dim, particles=600, collisions_per_particle=15, seed=11, warmup_cpp=3, backend=backend,
              state=state)
    new = simulate(model=Renamed(0.6), **kw)
    old = simulate(0.6, **kw)
    for name in ("moments", "batch_moments", "histogram_counts"):
        np.testing.assert_array_equal(getattr(new, name), getattr(old, name))
    assert (new.accepted_collisions, new.rejected_pairs) == (old.accepted_collisions, old.rejected_pairs)
    assert new.backend == old.backend == ("noise" if state else backend)
