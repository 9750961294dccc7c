r"""The homogeneous states of a granular gas and their moment closures (the thermostat family).

The kinetic equation of the thermostat family is

    d_t f = J[f, f] + gamma d_v . (v f) + (xi^2 / 2) nabla_v^2 f,

and its steady scaled moments obey, for even p (reduced gamma* = gamma / nu0,
xi*^2 = xi^2 / (nu0 v_T^2), nu0 = n sigma^(d-1) v_T),

    mu_p = (xi*^2 / 2) p (p + d - 2) <c^(p-2)> - p gamma* <c^p>,    xi*^2 = gamma* + mu_2 / d     (S8)

(p = 2 gives the second relation).  The states sonine knows:

- ``"hcs"``: the homogeneous cooling state, d mu_p = p mu_2 <c^p> (eq:mu2mup).  The
  Gaussian thermostat (xi = 0, gamma* = -mu_2 / d) has the same scaled equation;
  :func:`thermostat_moment` with those values reproduces it (a test, not a state).
- ``"white-noise"``: gamma* = 0, mu_p = p (p + d - 2) / (2 d) mu_2 <c^(p-2)>.
- ``"fokker-planck"``: a bath, friction gamma* = G >= 0 (``friction``); G = 0 is white noise.

Each state has ONE closure function, :func:`closure`, which the Sonine hierarchy
(:mod:`sonine.theory.hierarchy`), the a2-a3 theories and the a2 theories
(:mod:`sonine.theory.predictions`) all use.  It is written in units of the
prefactor K_d of the collisional moments (mu_p = K_d m_p):

    d m_p = (A_p + B_p m_2) <c^(p-2)> + (C_p + D_p m_2) <c^p>,

with g = gamma* / K_d:  hcs  A = B = C = 0, D = p;  thermostat  A = d g p (p+d-2)/2,
B = p (p+d-2)/2, C = -d g p, D = 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sonine._validate import ParameterError, check_dim, check_positive

__all__ = [
    "STATES",
    "DrivenState",
    "HCS",
    "as_state",
    "closure",
    "moment_closure",
    "thermostat_moment",
]

#: The state names, the default first.
STATES = ("hcs", "white-noise", "fokker-planck")


@dataclass(frozen=True)
class DrivenState:
    """A homogeneous state: ``name`` in :data:`STATES`, ``friction`` = gamma* (fokker-planck only).

    ``friction`` is the friction rate reduced by nu0 = n sigma^(d-1) v_T at the steady
    temperature; it is None for hcs and white-noise.
    """

    name: str = "hcs"
    friction: float | None = None

    @property
    def is_hcs(self) -> bool:
        return self.name == "hcs"

    @property
    def gamma(self) -> float:
        """gamma*: 0 for white noise, the friction for the bath; NaN for hcs (it is -mu_2/d there)."""
        if self.name == "hcs":
            return math.nan
        return 0.0 if self.friction is None else float(self.friction)

    def reduced_friction(self, dim: int) -> float:
        """g = gamma* / K_d, the friction in the units of the collisional moments."""
        from sonine.theory.collision import collision_prefactor

        return self.gamma / collision_prefactor(check_dim(dim))

    def label(self) -> str:
        """'hcs', 'white-noise' or 'fokker-planck (G = ...)'."""
        if self.name == "fokker-planck":
            return f"fokker-planck (friction {self.friction:g})"
        return self.name


#: The homogeneous cooling state (the default everywhere).
HCS = DrivenState()


def as_state(state=None, friction=None) -> DrivenState:
    """Check and build a :class:`DrivenState` from a name (or a DrivenState) and a friction.

    Unknown names, a friction with any state but ``"fokker-planck"``, a missing,
    negative or non-finite friction raise :class:`~sonine._validate.ParameterError`
    with one line.
    """
    if isinstance(state, DrivenState):
        if friction is not None and friction != state.friction:
            raise ParameterError("friction: give it either in the state or as friction, not both")
        return state
    name = "hcs" if state is None else state
    if not isinstance(name, str) or name not in STATES:
        raise ParameterError(f"state must be one of {', '.join(STATES)}, got {state!r}")
    if name != "fokker-planck":
        if friction is not None:
            raise ParameterError(
                f"friction applies only to state 'fokker-planck' (a bath), got friction={friction!r} "
                f"with state {name!r}"
            )
        return HCS if name == "hcs" else DrivenState(name)
    if friction is None:
        raise ParameterError("friction: state 'fokker-planck' needs the reduced friction gamma* >= 0")
    g = check_positive(friction, "friction", allow_zero=True)
    return DrivenState("fokker-planck", g)


def closure(state: DrivenState, p, dim: int):
    r"""The closure coefficients (A_p, B_p, C_p, D_p) of ``state`` (see the module notes).

    d m_p = (A_p + B_p m_2) <c^(p-2)> + (C_p + D_p m_2) <c^p>, m_p = mu_p / K_d, for
    even p (arrays allowed).  hcs: (eq:mu2mup); the others: (S8) with g = gamma*/K_d.
    """
    d = check_dim(dim)
    p = np.asarray(p, dtype=float)
    zero = np.zeros_like(p)
    if state.is_hcs:
        return zero, zero, zero, p
    g = state.reduced_friction(d)
    half = p * (p + d - 2) / 2
    return d * g * half, half, -d * g * p, zero


def moment_closure(state: DrivenState, p: int, dim: int, mu2, c_pm2, c_p):
    r"""mu_p that ``state`` requires of a steady distribution with cooling rate ``mu2``.

    ``c_pm2`` = <c^(p-2)>, ``c_p`` = <c^p>; mu_p and mu_2 are collisional moments with their
    prefactor K_d (mu_p = K_d m_p).
    hcs: mu_p = (p/d) mu_2 <c^p> (eq:mu2mup); white noise: mu_p = p (p+d-2)/(2d) mu_2 <c^(p-2)>;
    bath: (S8).  Evaluated through :func:`closure`, the function every theory uses.
    """
    from sonine.theory.collision import collision_prefactor

    d = check_dim(dim)
    kd = collision_prefactor(d)
    a, b, c, dd = closure(state, p, d)
    m2 = np.asarray(mu2, dtype=float) / kd
    return kd * ((a + b * m2) * np.asarray(c_pm2, dtype=float) + (c + dd * m2) * np.asarray(c_p, dtype=float)) / d


def thermostat_moment(p, dim: int, xi2, gamma, c_pm2, c_p):
    r"""The general thermostat closure (S8): mu_p = (xi*^2/2) p (p+d-2) <c^(p-2)> - p gamma* <c^p>.

    Any (xi*^2, gamma*): white noise is gamma* = 0, the Gaussian thermostat is
    xi*^2 = 0, gamma* = -mu_2/d (which gives the hcs closure), the bath gamma* > 0.
    """
    d = check_dim(dim)
    p = np.asarray(p, dtype=float)
    return 0.5 * np.asarray(xi2) * p * (p + d - 2) * np.asarray(c_pm2) - p * np.asarray(gamma) * np.asarray(c_p)
