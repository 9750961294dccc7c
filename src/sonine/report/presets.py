r"""The classic transient experiments as presets of ``sonine evolve``: Haff's law, the Mpemba crossing, the Kovacs hump.

Each preset runs DSMC (:func:`sonine.dsmc.transient.evolve`, errors over independent replicas)
and the time-dependent Sonine theory (order a2-a3, :mod:`sonine.theory.transient` and
:mod:`sonine.theory.memory`), draws one figure (PNG and PDF) and returns a JSON-able summary.
Times t are in units of the initial Maxwellian mean free time 1/omega_M(T0), temperatures T/T0.

* ``haff``: free cooling from a Maxwellian at three eps: T(t)/T_Haff(t), T_Haff = T0/(1 + t/tau0)^2
  with the exact steady cooling rate (1/tau0 = mu_2/(2 d K_d), the shipped table; the Sonine
  theory's off the table's grid), and a2(t) against the exact steady a2.
* ``mpemba``: two samples in free cooling, A hotter by x0 = ln(T_A/T_B) = 0.375 of the linear
  window, with a2 = Delta = 0.2 (two Maxwellians, a3 = 0) against B's Maxwellian: the curves
  cross; the control (A the Maxwellian, B with a2 = Delta) does not.  Each DSMC replica pair (A_r, B_r)
  gives one crossing time (ln T_A - ln T_B interpolated onto B's times); the summary is their mean
  and its standard error.
  With ``state="white-noise"`` the two samples relax under the white noise that holds T_s
  instead (Lasanta, Vega Reyes, Prados and Santos 2017), A at T_s (1 + x0/2), B at T_s (1 - x0/2).
* ``kovacs``: the steady white-noise state at T0, the noise switched off, and at T = T_f = T0/2 the
  noise that holds T_f: the hump T/T_f - 1 after the switch, against the Sonine theory and the
  linear closed form.  The hump is 1e-5..1e-3 of T; one snapshot has sigma(T)/T = sqrt(2/(d N)),
  so resolving it needs N x replicas of order 1e7..1e8.
* ``viscoelastic``: free cooling of viscoelastic particles (dissipation delta0 = 0.1 by default, in
  place of an eps) from a Maxwellian: T(t) t^(5/3), which reaches a plateau as T ~ t^(-5/3), and
  a2(s) through its minimum, against the exact transient (:func:`sonine.theory.boltzmann.solve_transient_viscoelastic`)
  and the first-Sonine theory (:mod:`sonine.theory.viscoelastic`).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from sonine.report.style import PAGE_WIDTH, new_grid, save_figure, style

__all__ = ["PRESETS", "run_preset"]

#: The presets, each with its default eps.
PRESETS = {"haff": (0.3, 0.6, 0.9), "mpemba": (0.5,), "kovacs": (0.3,), "viscoelastic": (0.1,)}

_ORDER = "a2a3"
#: One row of two panels across the page.
_ROW = (PAGE_WIDTH, 3.8)


def _err(x):
    return None if x is None or not math.isfinite(x) else float(x)


def _haff(eps_list, dim, particles, replicas, seeds, evolve, progress):
    from sonine.theory import evolve_sonine, haff_law
    from sonine.theory.boltzmann.table import tabulated
    from sonine.theory.collision import collision_prefactor

    times = np.concatenate([[0.0], np.geomspace(0.05, 30.0, 16)])
    grid = new_grid(1, 2, figsize=_ROW)
    ax_t, ax_a = grid[0]
    rows = []
    for k, (eps, ss) in enumerate(zip(eps_list, seeds)):
        r = evolve(eps, dim, particles, times, replicas=replicas, seed=ss, progress=progress)
        theory = evolve_sonine(eps, dim, np.linspace(0.0, 30.0, 301), order=_ORDER)
        t = r.mean("t")
        exact = tabulated(eps, dim)

        def haff(time, eps=eps, exact=exact):
            # Haff's law with the exact steady cooling rate where the table has it, else the theory's
            if exact is None:
                return haff_law(time, eps, dim, order=_ORDER)
            return (1.0 + np.asarray(time) * exact.mu2 / (2 * dim * collision_prefactor(dim))) ** -2

        ratio = r.values["T"] / haff(r.values["t"])
        ratio_err = ratio.std(axis=0, ddof=1) / math.sqrt(replicas) if replicas > 1 else np.full(t.size, np.nan)
        colour = f"C{k}"
        ax_t.errorbar(t, ratio.mean(axis=0), yerr=ratio_err, fmt="o", ms=3, color=colour, label=f"DSMC ε = {eps:g}")
        ax_t.plot(theory["t"], theory["T"] / haff(theory["t"]), color=colour, lw=1)
        ax_a.errorbar(t, r.mean("a2"), yerr=r.error("a2"), fmt="o", ms=3, color=colour)
        ax_a.plot(theory["t"], theory["a2"], color=colour, lw=1)
        if exact is not None:
            ax_a.axhline(exact.coefficients[2], color=colour, ls=":", lw=1)
        rows.append({"eps": eps, "t_end": float(t[-1]), "T_over_haff": float(ratio.mean(axis=0)[-1]),
                     "T_over_haff_err": _err(float(ratio_err[-1])),
                     "T_over_haff_theory": float(theory["T"][-1] / haff(theory["t"][-1])),
                     "haff_rate": "exact" if exact is not None else "Sonine a2-a3",
                     "a2_end": float(r.mean("a2")[-1]), "a2_end_err": _err(float(r.error("a2")[-1])),
                     "a2_exact_steady": None if exact is None else float(exact.coefficients[2]),
                     "wall_seconds": r.wall_seconds})
    for ax in (ax_t, ax_a):
        ax.set_xscale("symlog", linthresh=0.1)
        ax.set_xlim(left=0.0)
        ax.set_xlabel("t  (initial mean free times)")
    ax_t.set_ylabel(r"$T(t)\,/\,T_{\rm Haff}(t)$")
    ax_a.set_ylabel(r"$a_2(t)$")
    ax_t.legend(loc="best")
    ax_t.set_title("T / T_Haff (exact steady rate): DSMC (points), Sonine a2-a3 (lines)")
    ax_a.set_title("a2(t); dotted: the exact steady a2")
    return grid[0, 0].figure, {"eps": rows}


def _first_crossing(t: np.ndarray, curve: np.ndarray) -> float | None:
    """The first t where ``curve`` goes from > 0 to <= 0 (linear interpolation), None if never."""
    idx = np.nonzero((curve[:-1] > 0) & (curve[1:] <= 0))[0]
    if idx.size == 0:
        return None
    i = idx[0]
    return float(t[i] + (t[i + 1] - t[i]) * curve[i] / (curve[i] - curve[i + 1]))


def _crossings(a, b, x_shift: float, t_scale: float):
    """Per replica pair: the first t where ln T_A - ln T_B changes sign from + to - (NaN if never)."""
    out = []
    for r in range(a.values["t"].shape[0]):
        t_b = b.values["t"][r]
        gap = np.interp(t_b, a.values["t"][r] * t_scale, a.values["lnT"][r] + x_shift) - b.values["lnT"][r]
        tc = _first_crossing(t_b, gap)
        out.append(math.nan if tc is None else tc)
    return np.array(out)


def _a3(a2: float, dim: int) -> float:
    """The population a3 of the prepared state with this a2 (0 for a Maxwellian or two Maxwellians at p = 1/2)."""
    from sonine.dsmc.initial import SoninePrepared

    return float(SoninePrepared(a2).coefficients(dim, 3)[3])


def _mpemba_setup(eps_list, seeds, delta: float, window_fraction: float, drive: str, dim: int):
    """(eps, the linear window, x0, the figure's grid, four seed streams) of a Mpemba preset."""
    from sonine.theory import mpemba_linear

    eps = eps_list[0]
    window = mpemba_linear(eps, dim, 1e-9, delta, drive=drive)["window"]
    return eps, window, window_fraction * window, new_grid(1, 2, figsize=_ROW), seeds[0].spawn(4)


def _mpemba(eps_list, dim, particles, replicas, seeds, evolve, progress, delta=0.2, window_fraction=0.375):
    from sonine.theory import mpemba_sonine

    eps, window, x0, grid, ss = _mpemba_setup(eps_list, seeds, delta, window_fraction, "cooling", dim)
    times = np.concatenate([[0.0], np.geomspace(0.02, 12.0, 40)])
    ax_x, ax_a = grid[0]
    cases = {}
    for k, (name, a2_a, a2_b) in enumerate((("mpemba", delta, 0.0), ("control", 0.0, delta))):
        a = evolve(eps, dim, particles, times, replicas=replicas, seed=ss[2 * k], initial=f"a2={a2_a}",
                   progress=progress)
        b = evolve(eps, dim, particles, times, replicas=replicas, seed=ss[2 * k + 1], initial=f"a2={a2_b}",
                   progress=progress)
        # A starts at T_A = e^x0 T_B: its own clock runs 1/sqrt(T_A/T_B) slower in B's units
        t_scale = math.exp(-0.5 * x0)
        cross = _crossings(a, b, x0, t_scale)
        hit = np.isfinite(cross)
        theory = mpemba_sonine(eps, dim, (math.exp(x0), a2_a, _a3(a2_a, dim)), (1.0, a2_b, _a3(a2_b, dim)),
                               order=_ORDER, horizon=12.0)
        t_b = b.values["t"]
        gap = np.array([np.interp(t_b[r], a.values["t"][r] * t_scale, a.values["lnT"][r] + x0) - b.values["lnT"][r]
                        for r in range(replicas)])
        err = gap.std(axis=0, ddof=1) / math.sqrt(replicas) if replicas > 1 else np.zeros(times.size)
        colour = "C0" if name == "mpemba" else "C3"
        ax_x.errorbar(t_b.mean(axis=0), gap.mean(axis=0), yerr=err, fmt="o", ms=3, color=colour,
                      label=f"{name}: a2(A) {a2_a:+g}, a2(B) {a2_b:+g}")
        ax_a.errorbar(a.mean("t") * t_scale, a.mean("a2"), yerr=a.error("a2"), fmt="o", ms=3, color=colour)
        ax_a.errorbar(b.mean("t"), b.mean("a2"), yerr=b.error("a2"), fmt="s", ms=3, color=colour, mfc="none")
        cases[name] = {
            "a2_A": a2_a, "a2_B": a2_b, "replica_pairs_crossing": int(hit.sum()),
            "crossing_time": float(np.mean(cross[hit])) if hit.any() else None,
            "crossing_time_err": (float(np.std(cross[hit], ddof=1) / math.sqrt(hit.sum())) if hit.sum() > 1
                                  else None),
            "theory_crossing_time": theory["time"],
        }
        if theory["time"] is not None:
            ax_x.axvline(theory["time"], color=colour, ls="--", lw=1)
    ax_x.axhline(0.0, color="0.5", lw=0.8)
    ax_x.set_xscale("log")
    ax_a.set_xscale("log")
    for ax in (ax_x, ax_a):
        ax.set_xlabel("t  (mean free times of B at t = 0)")
    ax_x.set_ylabel(r"$\ln(T_A/T_B)$")
    ax_a.set_ylabel(r"$a_2$  (A: filled, B: open)")
    ax_x.legend(loc="best")
    ax_x.set_title(f"Mpemba, free cooling, ε = {eps:g}: dashed the Sonine a2-a3 crossing")
    return grid[0, 0].figure, {"eps": eps, "x0": x0, "delta": delta, "window": window, "cases": cases}


def _mpemba_noise(eps_list, dim, particles, replicas, seeds, evolve, progress, delta=0.2, window_fraction=0.375):
    """The Mpemba effect under white noise (Lasanta et al. 2017): two samples relax to the steady T_s.

    A starts at T_A = T_s (1 + x0/2) with a2 = Delta (two Maxwellians), B at T_B = T_s (1 - x0/2)
    as a Maxwellian, x0 = (T_A - T_B)/T_s = 0.375 of the linear window; both under the white noise
    that holds T_s.  Each run has its own T0 (its initial temperature), so it is sampled at the
    same physical times, t_own = t sqrt(T0_own/T_s) (t in 1/omega_M(T_s)), and its T/T0_own is
    converted to T/T_s; the pairs (A_r, B_r) then give T_A - T_B at common times directly.
    """
    from sonine.theory import mpemba_sonine

    eps, window, x0, grid, ss = _mpemba_setup(eps_list, seeds, delta, window_fraction, "white-noise", dim)
    t = np.concatenate([[0.0], np.geomspace(0.02, 6.0, 40)])
    ax_x, ax_a = grid[0]
    cases = {}
    for k, (name, a2_a, a2_b) in enumerate((("mpemba", delta, 0.0), ("control", 0.0, delta))):
        runs = []
        for j, (temp, a2) in enumerate(((1.0 + x0 / 2, a2_a), (1.0 - x0 / 2, a2_b))):
            r = evolve(eps, dim, particles, t * math.sqrt(temp), replicas=replicas, seed=ss[2 * k + j],
                       initial=f"a2={a2}", state="white-noise", schedule=f"0:{1.0 / temp!r}", progress=progress)
            runs.append(r.values["T"] * temp)
        gap = runs[0] - runs[1]  # (T_A - T_B)/T_s at common times, per replica pair
        err = gap.std(axis=0, ddof=1) / math.sqrt(replicas) if replicas > 1 else np.zeros(t.size)
        # both samples reach T_s, so late noise crosses zero at random: a crossing is the mean
        # curve's, counted when the gap then goes below -3 sigma; its error by the jackknife
        mean = gap.mean(axis=0)
        tc = _first_crossing(t, mean)
        significant = tc is not None and bool(np.any((mean < -3 * err) & (t > tc)))
        jack = [_first_crossing(t, np.delete(gap, r, axis=0).mean(axis=0)) for r in range(replicas)]
        jack_err = (None if (not significant or replicas < 2 or None in jack) else
                    float(math.sqrt((replicas - 1) / replicas * np.sum((np.array(jack) - np.mean(jack)) ** 2))))
        theory = mpemba_sonine(eps, dim, (1.0 + x0 / 2, a2_a, _a3(a2_a, dim)), (1.0 - x0 / 2, a2_b, _a3(a2_b, dim)),
                               drive="white-noise", target=1.0, order=_ORDER, horizon=6.0)
        colour = "C0" if name == "mpemba" else "C3"
        ax_x.errorbar(t, mean, yerr=err, fmt="o", ms=3, color=colour,
                      label=f"{name}: a2(A) {a2_a:+g}, a2(B) {a2_b:+g}")
        ax_a.plot(t, runs[0].mean(axis=0), "o", ms=3, color=colour)
        ax_a.plot(t, runs[1].mean(axis=0), "s", ms=3, color=colour, mfc="none")
        cases[name] = {
            "a2_A": a2_a, "a2_B": a2_b, "replica_pairs_crossing": None,
            "crossing_time": tc if significant else None, "crossing_time_err": jack_err,
            "theory_crossing_time": theory["time"],
        }
        if theory["time"] is not None:
            ax_x.axvline(theory["time"], color=colour, ls="--", lw=1)
    ax_x.axhline(0.0, color="0.5", lw=0.8)
    for ax in (ax_x, ax_a):
        ax.set_xscale("symlog", linthresh=0.1)
        ax.set_xlim(left=0.0)
        ax.set_xlabel(r"t  (mean free times at $T_s$)")
    ax_x.set_ylabel(r"$(T_A - T_B)/T_s$")
    ax_a.set_ylabel(r"$T/T_s$  (A: filled, B: open)")
    ax_x.legend(loc="best")
    ax_x.set_title(f"Mpemba, white noise, ε = {eps:g}: dashed the Sonine a2-a3 crossing")
    return grid[0, 0].figure, {"eps": eps, "drive": "white-noise", "x0": x0, "delta": delta, "window": window,
                               "cases": cases}


def _kovacs(eps_list, dim, particles, replicas, seeds, evolve, progress, final=0.5):
    from sonine.theory import kovacs_linear, kovacs_sonine

    eps = eps_list[0]
    after = np.concatenate([np.geomspace(0.1, 12.0, 14)])
    theory = kovacs_sonine(eps, dim, 1.0, 0.0, final, times=np.linspace(0.0, 12.0, 241), order=_ORDER)
    linear = kovacs_linear(eps, dim, 1.0, 0.0, final, times=np.linspace(0.0, 12.0, 241))
    t_w = theory["t_switch"]
    r = evolve(eps, dim, particles, t_w + after, replicas=replicas, seed=seeds[0], initial="white-noise",
               state="white-noise", schedule=f"0:0,T={final:g}:{final:g}", progress=progress)
    switch = r.extra["switch_times"][:, 0]
    excess = r.values["T"] / final - 1.0
    err = excess.std(axis=0, ddof=1) / math.sqrt(replicas) if replicas > 1 else np.full(after.size, np.nan)
    mean = excess.mean(axis=0)
    grid = new_grid(1, 1, figsize=(PAGE_WIDTH * 0.7, 3.8))
    ax = grid[0, 0]
    ax.errorbar(r.mean("t") - np.nanmean(switch), mean, yerr=err, fmt="o", ms=3, color="C0", label="DSMC")
    ax.plot(theory["times"], theory["excess"], color="C1", label="Sonine a2-a3")
    ax.plot(linear["times"], linear["excess"], color="C2", ls="--", label="linear closed form")
    ax.axhline(0.0, color="0.5", lw=0.8)
    ax.set_xlabel(r"$t - t_w$  (initial mean free times)")
    ax.set_ylabel(r"$T/T_f - 1$")
    ax.legend(loc="best")
    ax.set_title(f"Kovacs, white noise, ε = {eps:g}: noise off until T = {final:g} T0, then the noise of T_f")
    k = int(np.argmin(mean) if theory["extremum"]["sign"] < 0 else np.argmax(mean))
    summary = {
        "eps": eps, "T_final": final,
        "switch_time": float(np.nanmean(switch)),
        "switch_time_err": _err(float(np.nanstd(switch, ddof=1) / math.sqrt(switch.size))) if replicas > 1 else None,
        "switch_time_theory": t_w,
        "hump_dsmc": {"time": float(after[k]), "value": float(mean[k]), "err": _err(float(err[k]))},
        "hump_theory": theory["extremum"], "hump_linear": linear["extremum"],
        "resolved": bool(math.isfinite(err[k]) and abs(theory["extremum"]["value"]) > 3 * err[k]),
    }
    return ax.figure, summary


def _viscoelastic(eps_list, dim, particles, replicas, seeds, evolve, progress):
    """Viscoelastic particles (the preset's number is the dissipation delta0, not an eps)."""
    from sonine.models import Viscoelastic
    from sonine.theory import evolve_viscoelastic, viscoelastic_initial_slopes
    from sonine.theory.boltzmann import solve_transient_viscoelastic

    delta0 = eps_list[0]
    times = np.concatenate([[0.0], np.geomspace(0.1, 400.0, 24)])
    r = evolve(model=Viscoelastic(delta0), dim=dim, particles=particles, times=times, replicas=replicas,
               seed=seeds[0], progress=progress)
    theory = evolve_viscoelastic(delta0, dim, np.concatenate([[0.0], np.geomspace(0.01, 400.0, 400)]))
    exact = solve_transient_viscoelastic(delta0, dim, np.concatenate([[0.0], np.geomspace(0.01, 400.0, 120)]),
                                         step_check=False)
    grid = new_grid(1, 2, figsize=_ROW)
    ax_t, ax_a = grid[0]
    scaled = r.values["T"] * np.maximum(r.values["t"], 1e-300) ** (5.0 / 3.0)
    mean = scaled.mean(axis=0)
    err = scaled.std(axis=0, ddof=1) / math.sqrt(replicas) if replicas > 1 else np.full(mean.size, np.nan)
    t = r.mean("t")
    ax_t.errorbar(t[1:], mean[1:], yerr=err[1:], fmt="o", ms=3, color="C0", label="DSMC")
    ax_t.plot(exact["t"][1:], exact["T"][1:] * exact["t"][1:] ** (5.0 / 3.0), color="k", lw=1,
              label="exact (Boltzmann solver)")
    ax_t.plot(theory["t"][1:], theory["T"][1:] * theory["t"][1:] ** (5.0 / 3.0), color="C1", ls="--",
              label="first Sonine")
    ax_t.set_xscale("log")
    ax_t.set_yscale("log")
    ax_t.set_xlabel("t  (initial mean free times)")
    ax_t.set_ylabel(r"$T(t)\,t^{5/3}$  ($T_0$, initial mean free times)")
    ax_t.legend(loc="best")
    ax_t.set_title(f"Viscoelastic, δ0 = {delta0:g}: T ∝ t^(-5/3) at late times")
    ax_a.errorbar(r.mean("s"), r.mean("a2"), yerr=r.error("a2"), fmt="o", ms=3, color="C0", label="DSMC")
    ax_a.plot(exact["s"], exact["a2"], color="k", lw=1, label="exact (Boltzmann solver)")
    ax_a.plot(theory["s"], theory["a2"], color="C1", ls="--", label="first Sonine")
    k_th = int(np.argmin(theory["a2"]))
    k_ex = int(np.argmin(exact["a2"]))
    ax_a.axvline(theory["s"][k_th], color="C1", ls=":", lw=1)
    ax_a.axvline(exact["s"][k_ex], color="k", ls=":", lw=1)
    ax_a.set_xscale("symlog", linthresh=1.0)
    ax_a.set_xlim(left=0.0)
    ax_a.set_xlabel("s  (collisions per particle)")
    ax_a.set_ylabel(r"$a_2(s)$")
    ax_a.legend(loc="best")
    ax_a.set_title("a2(s) through its minimum (dotted: the theories')")
    k = int(np.argmin(r.mean("a2")))
    slope = viscoelastic_initial_slopes(delta0, dim)
    return ax_t.figure, {
        "dissipation": delta0,
        "a2_minimum_dsmc": {"s": float(r.mean("s")[k]), "a2": float(r.mean("a2")[k]),
                            "err": _err(float(r.error("a2")[k]))},
        "a2_minimum_theory": {"s": float(theory["s"][k_th]), "a2": float(theory["a2"][k_th])},
        "a2_minimum_exact": {"s": float(exact["s"][k_ex]), "a2": float(exact["a2"][k_ex])},
        "T_t53_end": {"t": float(t[-1]), "dsmc": float(mean[-1]), "err": _err(float(err[-1])),
                      "theory": float(np.interp(t[-1], theory["t"], theory["T"]) * t[-1] ** (5.0 / 3.0)),
                      "exact": float(np.interp(t[-1], exact["t"], exact["T"]) * t[-1] ** (5.0 / 3.0))},
        "initial_slope_exact": slope,
    }


_RUNNERS = {"haff": _haff, "mpemba": _mpemba, "kovacs": _kovacs, "viscoelastic": _viscoelastic}


def run_preset(name: str, out_dir, dim: int = 3, particles: int = 100_000, replicas: int = 10, seed=1,
               eps=None, evolve=None, progress=None, state: str = "hcs") -> dict:
    """Run the preset ``name`` (:data:`PRESETS`), write DIR/NAME.png and .pdf, and return its summary.

    ``eps``: the preset's restitution(s) (default :data:`PRESETS`); ``evolve``: the DSMC transient
    (default :func:`sonine.dsmc.transient.evolve`; the CLI passes one with the solution cache);
    ``progress(n)`` is called after each replica-time.  Seeds: ``SeedSequence(seed)`` spawns one
    stream per eps.  ``state="white-noise"`` runs the Mpemba preset under white noise instead of
    in free cooling.
    """
    from sonine.dsmc.transient import evolve as dsmc_evolve

    eps_list = tuple(PRESETS[name] if eps is None else eps)
    seeds = np.random.SeedSequence(seed).spawn(len(eps_list))
    runner = _mpemba_noise if (name == "mpemba" and state == "white-noise") else _RUNNERS[name]
    with style():
        fig, summary = runner(eps_list, dim, particles, replicas, seeds, evolve or dsmc_evolve, progress)
    paths = save_figure(fig, Path(out_dir), name)
    return {"preset": name, "dim": dim, "particles": particles, "replicas": replicas, "seed": seed,
            **summary, "figures": [str(p) for p in paths]}


def preset_replica_times(name: str, replicas: int, eps=None) -> int:
    """The number of replica-times a preset runs (for a progress bar)."""
    n_eps = len(PRESETS[name] if eps is None else eps)
    per = {"haff": 17 * n_eps, "mpemba": 4 * 41, "kovacs": 14, "viscoelastic": 25}[name]
    return per * replicas
