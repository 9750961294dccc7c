r"""Collision models and drives: what collides and what drives the gas, as frozen objects.

A **collision model** says how a pair of particles leaves a collision.  It carries its
parameters, checks them when it is made, and names its rule: the pair of ``@njit``
functions of :mod:`sonine.dsmc.rules` that compute the post-collision velocities.

* :meth:`CollisionModel.params` is the tuple of floats the rule receives (by value: it stays
  in registers in the hot loop);
* :meth:`CollisionModel.key` is its identity in seeds and stores (a JSON-able dict).

:class:`Rough` particles also carry a spin (:attr:`CollisionModel.carries_spin`).

A **drive** says what happens between collisions in a spatially homogeneous gas:

* :class:`Cooling`: nothing (free cooling; the DSMC renormalises to the scaled state);
* :class:`WhiteNoise`: random kicks, dv = xi dW;
* :class:`Bath`: a thermostat of reduced friction gamma* = gamma / nu0 >= 0,
  dv = -gamma v dt + xi dW (Ornstein-Uhlenbeck); gamma* = 0 is white noise.

Units: particle mass m = 1 and diameter sigma = 1; restitution dimensionless; rates
in units of nu0 = n sigma^(d-1) v_T, v_T = sqrt(2 T / m).

Adding a collision model is a subclass with its parameters, ``params()``, ``key()``
and the two faces of its rule (``scatter`` and ``along``, see :mod:`sonine.dsmc.rules`);
the DSMC kernels compile against it (docs: development, "Adding a collision rule").
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import ClassVar

from sonine._validate import ParameterError, _finite_float, check_dim, check_positive, check_restitution
from sonine.dsmc import rules
from sonine.theory.rough import UNIFORM_INERTIA
from sonine.theory.states import DrivenState, as_state
from sonine.theory.viscoelastic import PADE_COEFFICIENTS, maxwell_pair_moments

__all__ = [
    "Bath",
    "CollisionModel",
    "Cooling",
    "Drive",
    "Rough",
    "Smooth",
    "Viscoelastic",
    "WhiteNoise",
    "as_drive",
    "as_model",
]


@dataclass(frozen=True)
class CollisionModel:
    """Base of the collision models (see the module notes)."""

    #: The model's name in keys and messages.
    name: ClassVar[str] = ""
    #: The rule's two faces, ``@njit`` functions (:mod:`sonine.dsmc.rules`).
    scatter: ClassVar = None
    along: ClassVar = None

    #: Whether the rule has no velocity scale (constant eps): the runs may then renormalise freely
    #: and the stationary protocol applies; otherwise the rule's parameters follow the temperature.
    is_scale_free: ClassVar[bool] = True
    #: Whether the particles carry a spin besides their velocity: such a model runs only on the
    #: physical-clock kernels, whose rows hold the spin (the transient protocol, free cooling).
    carries_spin: ClassVar[bool] = False

    def params(self) -> tuple:  # pragma: no cover - every model defines it
        raise NotImplementedError

    def params_at(self, log_temperature: float) -> tuple:
        """The rule's parameters for velocities scaled to T = 1 when the gas is at T/T0 =
        exp(``log_temperature``) (a scale-free model: :meth:`params`)."""
        return self.params()

    def key(self) -> dict:  # pragma: no cover - every model defines it
        raise NotImplementedError

    @property
    def restitution(self) -> float:
        """The normal restitution that labels results (the constant eps of :class:`Smooth`)."""
        raise NotImplementedError  # pragma: no cover


@dataclass(frozen=True)
class Smooth(CollisionModel):
    r"""Smooth hard spheres (d = 3) or disks (d = 2) with a constant restitution eps in (0, 1] (eq:eps).

    v_i' = v_i - (1+eps)/2 (g.e) e, v_j' = v_j + (1+eps)/2 (g.e) e; eps = 1 is elastic.
    """

    eps: float = 1.0
    name: ClassVar[str] = "smooth"
    scatter: ClassVar = rules.smooth_scatter
    along: ClassVar = rules.smooth_along

    def __post_init__(self):
        object.__setattr__(self, "eps", check_restitution(self.eps, "restitution"))

    @property
    def restitution(self) -> float:
        return self.eps

    @property
    def normal_factor(self) -> float:
        """k = (1 + eps)/2: the fraction of the normal relative velocity reversed, g.e -> (1 - 2k) g.e."""
        return 0.5 * (1.0 + self.eps)

    def params(self) -> tuple:
        """((1+eps)/4, (1+eps)/2), the factors of :func:`sonine.dsmc.rules.smooth_scatter`."""
        return (0.25 * (1.0 + self.eps), 0.5 * (1.0 + self.eps))

    def key(self) -> dict:
        return {"model": self.name, "restitution": self.eps}


@dataclass(frozen=True)
class Viscoelastic(CollisionModel):
    r"""Viscoelastic spheres (d = 3) or disks (d = 2): eps depends on the normal impact speed g_n = |g.e|.

        eps(g_n) = (1 + p1 v*)/(1 + p1 v* + q2 v*^2 + q3 v*^3 + q4 v*^4),
        v* = (delta/C1)^{1/2} (g_n/v_T)^{1/10},    delta = delta0 (T/T0)^{1/10},

    the [1/4] Pade form (:data:`sonine.theory.viscoelastic.PADE_COEFFICIENTS`, C1 = q2), v_T =
    sqrt(2T/m) at the temperature T of the gas, delta the reduced dissipation
    (:func:`sonine.theory.viscoelastic.viscoelastic_restitution`); then (eq:eps),
    v_i' = v_i - (1+eps)/2 (g.e) e, v_j' = v_j + (1+eps)/2 (g.e) e.  Ramirez, Poeschel,
    Brilliantov & Schwager, Phys. Rev. E 60, 4465 (1999); Mueller & Poeschel, Phys. Rev. E 84,
    021302 (2011).

    ``dissipation`` delta0 >= 0 (finite) at the initial temperature T0; 0 is elastic.  delta
    falls as the gas cools, so there is no scaling state: only the transient protocol
    (:func:`sonine.dsmc.transient.evolve`) applies, which hands the rule the temperature it
    has removed (:meth:`params_at`).
    """

    dissipation: float = 0.0
    name: ClassVar[str] = "viscoelastic"
    scatter: ClassVar = rules.viscoelastic_scatter
    along: ClassVar = rules.viscoelastic_along
    is_scale_free: ClassVar[bool] = False

    def __post_init__(self):
        object.__setattr__(self, "dissipation", check_positive(self.dissipation, "dissipation", allow_zero=True))

    @functools.cached_property
    def restitution(self) -> float:
        """The label of the results: the constant eps that cools a Maxwellian at T0 at the same rate,
        1 - eps^2 = mu_2/K_d = E[(1 - eps(g_n)^2) u] (:func:`sonine.theory.viscoelastic.maxwell_pair_moments`;
        the same in d = 2 and 3; exact to round-off for delta0 <= 3), so eps = 1 at delta0 = 0 and eps -> 0 as
        delta0 -> infinity."""
        mu2 = float(maxwell_pair_moments(self.dissipation)["mu2"])
        return math.sqrt(max(0.0, 1.0 - mu2))

    def dissipation_at(self, log_temperature: float) -> float:
        """delta = delta0 (T/T0)^{1/10} at T/T0 = exp(``log_temperature``)."""
        return self.dissipation * math.exp(0.1 * log_temperature)

    def params_at(self, log_temperature: float) -> tuple:
        """(a, p1, q2, q3, q4) of :func:`sonine.dsmc.rules.pade_restitution` for velocities scaled to
        T = 1 (m = 1, v_T = sqrt 2) when the gas is at T/T0 = exp(``log_temperature``):
        v* = a g_n^{1/10}, a = (delta/C1)^{1/2} 2^{-1/20}, delta = :meth:`dissipation_at`.

        Exact for every collision until the velocities are next rescaled (the rule depends on
        the physical g_n only, and its unit is fixed in between)."""
        if not math.isfinite(log_temperature):
            raise ParameterError(f"log_temperature must be finite, got {log_temperature!r}")
        c1 = PADE_COEFFICIENTS[1]
        return (math.sqrt(self.dissipation_at(log_temperature) / c1) * 2.0**-0.05, *PADE_COEFFICIENTS)

    def params(self) -> tuple:
        """:meth:`params_at` at T = T0."""
        return self.params_at(0.0)

    def key(self) -> dict:
        return {"model": self.name, "dissipation": self.dissipation}




@dataclass(frozen=True)
class Rough(CollisionModel):
    r"""Rough spheres (d = 3, spin a vector) or disks (d = 2, spin a scalar about z).

    With n the unit vector from 1 to 2 (g.n > 0, g = v1 - v2) and the contact slip
    g_ct = g - (g.n) n + (sigma/2)(w1 + w2) x n,

        Q/m = (1/2)[(1+eps)(g.n) n + (kappa/(1+kappa))(1+beta) g_ct],   v1' = v1 - Q/m,  v2' = v2 + Q/m,
        w1' = w1 - (1+beta)/(sigma(1+kappa)) n x g_ct,                  w2' the same change,

    so g.n -> -eps g.n and g_ct -> -beta g_ct (Huthmann & Zippelius, Phys. Rev. E 56, R6275, 1997;
    :func:`sonine.theory.rough.rough_collision`).  ``restitution`` eps in (0, 1]; ``roughness`` beta
    in [-1, 1] (-1 smooth, +1 perfectly rough); ``inertia`` kappa = 4I/(m sigma^2) > 0, None for the
    uniform body of the dimension (2/5 sphere, 1/2 disk), resolved by :meth:`for_dim` (the runs do it).
    Units m = sigma = 1, so I = kappa/4 and the spin is in units of the inverse time of the run.

    The particles carry a spin the renormalised kernels do not hold: only the transient protocol
    (:func:`sonine.dsmc.transient.evolve`, free cooling on the physical clock) runs them.
    """

    restitution: float = 1.0
    roughness: float = -1.0
    inertia: float | None = None
    name: ClassVar[str] = "rough"
    scatter: ClassVar = rules.rough_scatter
    along: ClassVar = rules.rough_along
    carries_spin: ClassVar[bool] = True

    def __post_init__(self):
        object.__setattr__(self, "restitution", check_restitution(self.restitution, "restitution"))
        beta = _finite_float("roughness", self.roughness)
        if not -1.0 <= beta <= 1.0:
            raise ParameterError(f"roughness (tangential restitution beta) must lie in [-1, 1], got {self.roughness!r}")
        object.__setattr__(self, "roughness", beta)
        if self.inertia is not None:
            kappa = check_positive(self.inertia, "inertia (kappa = 4I/(m sigma^2))")
            object.__setattr__(self, "inertia", kappa)

    def for_dim(self, dim: int) -> "Rough":
        """This model with the inertia resolved for dimension ``dim`` (the uniform body's if None)."""
        if self.inertia is not None:
            return self
        return Rough(self.restitution, self.roughness, UNIFORM_INERTIA[check_dim(dim)])

    def params(self) -> tuple:
        """((1+eps)/2, eta, (1+beta)/(1+kappa)), eta = kappa(1+beta)/(2(1+kappa)): the factors of
        :func:`sonine.dsmc.rules.rough_scatter` (sigma = 1).  Needs the inertia (:meth:`for_dim`)."""
        if self.inertia is None:
            raise ParameterError("inertia: the default kappa depends on the dimension; resolve it with for_dim(d)")
        kappa, beta = self.inertia, self.roughness
        return (0.5 * (1.0 + self.restitution), kappa * (1.0 + beta) / (2.0 * (1.0 + kappa)),
                (1.0 + beta) / (1.0 + kappa))

    def key(self) -> dict:
        return {"model": self.name, "restitution": self.restitution, "roughness": self.roughness,
                "inertia": self.inertia}


def as_model(model=None, restitution=None) -> CollisionModel:
    """A :class:`CollisionModel` from a model, or from a restitution eps (:class:`Smooth`)."""
    if isinstance(model, CollisionModel):
        if restitution is not None and restitution != model.restitution:
            raise ParameterError("restitution: give it either in the model or as restitution, not both")
        return model
    if model is not None:
        raise ParameterError(f"model must be a sonine.models.CollisionModel, got {model!r}")
    return Smooth(restitution)


@dataclass(frozen=True)
class Drive:
    """Base of the drives: the homogeneous state they lead to is :attr:`state`."""

    #: The state's name ('hcs', 'white-noise', 'fokker-planck').
    name: ClassVar[str] = ""

    @property
    def state(self) -> DrivenState:
        return as_state(self.name)

    @property
    def is_cooling(self) -> bool:
        return self.name == "hcs"

    def key(self) -> dict:
        st = self.state
        return {"state": st.name, "friction": st.friction}


@dataclass(frozen=True)
class Cooling(Drive):
    """Free cooling: the homogeneous cooling state in scaled variables."""

    name: ClassVar[str] = "hcs"


@dataclass(frozen=True)
class WhiteNoise(Drive):
    """White-noise driving: dv = xi dW between collisions (gamma* = 0)."""

    name: ClassVar[str] = "white-noise"


@dataclass(frozen=True)
class Bath(Drive):
    """A bath of reduced friction gamma* = gamma / nu0 >= 0: dv = -gamma v dt + xi dW."""

    friction: float = 0.0
    name: ClassVar[str] = "fokker-planck"

    def __post_init__(self):
        g = check_positive(self.friction, "friction", allow_zero=True)
        if not math.isfinite(g):
            raise ParameterError(f"friction must be finite, got {self.friction!r}")
        object.__setattr__(self, "friction", g)

    @property
    def state(self) -> DrivenState:
        return as_state("fokker-planck", self.friction)


def as_drive(state=None, friction=None) -> Drive:
    """A :class:`Drive` from a drive, a state name ('hcs', 'white-noise', 'fokker-planck' with a
    friction) or a :class:`~sonine.theory.states.DrivenState`; bad input raises ParameterError."""
    if isinstance(state, Drive):
        if friction is not None:
            raise ParameterError("friction: give it either in the drive or as friction, not both")
        return state
    st = as_state(state, friction)
    if st.is_hcs:
        return Cooling()
    if st.name == "white-noise":
        return WhiteNoise()
    return Bath(st.friction)
