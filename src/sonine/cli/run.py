"""``sonine run`` (one DSMC run: a table or one JSON object) and ``sonine bench``."""

from __future__ import annotations

import dataclasses
import math
import sys

import click

from sonine._validate import check_restitution, check_run
from sonine.cli._common import json_option, print_json, quiet_option, state_options

__all__ = ["bench", "covariance", "format_run", "reliability", "run"]

# Runs expected to take less than this (s) show no progress bar (tqdm's ``delay``).
_BAR_DELAY = 2.0


def reliability(result) -> dict:
    """{"a2_reliable": ..., "a6_reliable": ...} of one run (:func:`sonine.stats.uncertainty.reliable_single_run`)."""
    from sonine.stats.uncertainty import reliable_single_run

    return {f"a{k}_reliable": reliable_single_run(k, result.particles, result.collisions_per_particle,
                                                  result.batches) for k in range(2, 7)}


def infinite_n(result) -> dict:
    """{"a2_inf": ..., "a2_inf_err": ...} of a cooling-state run: a_k - B_k/N with sigma_B/N carried
    (:func:`sonine.stats.finite_n.infinite_n_estimate`); None where B_k is not measured; {} for a driven run."""
    if result.state != "hcs":
        return {}
    from sonine.stats.finite_n import OFFSET_K, infinite_n_estimate

    out = {}
    for k in OFFSET_K:
        v, e = infinite_n_estimate(result.coefficients[k], result.coefficient_errors[k], result.restitution,
                                   result.dim, result.particles, k)
        out[f"a{k}_inf"], out[f"a{k}_inf_err"] = (v, e) if math.isfinite(v) else (None, None)
    return out


def covariance(result) -> dict:
    """{"covariance": [[...]], "cov_a2_a3": ..., "rho_a2_a3": ..., "cov_reliable": ...} of one run: the covariance
    of the batch-mean a2..a6 (diagonal the squared errors; :meth:`SimulationResult.coefficient_covariance`),
    and for the cooling state "covariance_inf", that of a_k(inf) (diagonal the squared a{k}_inf_err)."""
    import numpy as np

    from sonine.stats.covariance import COVARIANCE_K, covariance_columns

    ks = list(COVARIANCE_K)
    cov = result.coefficient_covariance(ks)
    known = bool(np.isfinite(cov).any())
    out = {"covariance": cov.tolist() if known else None, **covariance_columns(cov if known else None, ks),
           "cov_reliable": all(reliability(result).values())}
    inf = infinite_n(result)
    if inf:
        diag = [inf[f"a{k}_inf_err"] for k in ks]
        c = cov.copy()
        np.fill_diagonal(c, [math.nan if x is None else x**2 for x in diag])
        out["covariance_inf"] = c.tolist() if known and None not in diag else None
    return out


def format_run(result) -> str:
    """The readable table of one :class:`~sonine.dsmc.SimulationResult`."""
    r = result
    what = "the homogeneous cooling state" if r.state == "hcs" else (
        f"the driven state {r.state}" + (f" (friction {r.friction:g})" if r.friction is not None else "")
        + ", exact noise on a physical clock")
    lines = [
        f"# sonine run: DSMC of {what}, {r.backend} backend",
        "# reduced speed c = v/sqrt(2T/m), T = sum v^2/(dN); time in collisions per particle (cpp);",
        (f"# a_k from <c^2k> (eq:ckak), errors: batch means over {r.batches} blocks of "
         f"{r.batch_length_cpp:g} cpp; tau_int in cpp"),
        f"eps = {r.restitution:g}   d = {r.dim}   N = {r.particles}   seed = {r.seed}",
        (f"warm-up = {r.warmup_cpp:g} cpp   sampling = {r.collisions_per_particle:g} cpp   "
         f"snapshots = {r.samples} (every {r.sample_interval_cpp:g} cpp)"),
        "",
        f"{'k':>3}  {'a_k':>12}  {'error':>10}  {'tau_int':>8}  {'<c^2k>':>14}",
    ]
    from sonine.stats.uncertainty import MIN_BATCHES, RELIABLE_RUN_SIZE

    flags = reliability(r)
    inf = infinite_n(r)
    show_inf = inf.get("a2_inf") is not None
    if show_inf:
        lines[-1] += f"  {'a_k(N=inf)':>12}  {'error':>10}"
    for k in range(2, 7):
        tau = r.tau_int[k]
        lines.append(
            f"{k:>3}  {r.coefficients[k]:>+12.6f}  {r.coefficient_errors[k]:>10.6f}  "
            f"{'-' if not math.isfinite(tau) else format(tau, '.2f'):>8}  {r.moments[k]:>14.6g}"
            + (f"  {inf[f'a{k}_inf']:>+12.6f}  {inf[f'a{k}_inf_err']:>10.6f}" if show_inf else "")
            + ("" if flags[f"a{k}_reliable"] else "  (error not reliable*)")
        )
    if show_inf:
        lines.append("a_k(N=inf) = a_k - B_k(eps)/N, the measured finite-N offset removed, its error carried "
                     "(sonine.stats.finite_n)")
    if r.batches < MIN_BATCHES:
        lines.append(f"* {r.batches} batches < {MIN_BATCHES}: too few for a trusted batch-means error (documentation: Error bars)")
    elif not all(flags.values()):
        lines.append(f"* one run of N x cpp = {r.particles * r.collisions_per_particle:.3g} < {RELIABLE_RUN_SIZE:.3g}: "
                     "its batch-means error of a4..a6 is too small too often (documentation: Error bars)")
    lines += [
        "",
        (f"accepted collisions = {r.accepted_collisions}   rejected pairs = {r.rejected_pairs}   "
         f"acceptance = {r.acceptance_fraction:.3f}   majorant exceedances = {r.majorant_exceedances}"),
        (f"wall = {r.wall_seconds:.2f} s   {r.collisions_per_second:.3e} collisions/s   "
         f"(JIT compile/cache load {r.compile_seconds:.2f} s)   sonine {r.version}"),
    ]
    if math.isfinite(r.collision_frequency):
        from sonine.dsmc.result import maxwell_collision_frequency

        nu_m = maxwell_collision_frequency(r.dim)
        line = (f"collision frequency nu_c/nu0 = {r.collision_frequency:.5f} +- {r.collision_frequency_err:.5f} "
                f"(beta_d <|g|> over N pairs per snapshot; Maxwellian {nu_m:.5f}, ratio "
                f"{r.collision_frequency / nu_m:.5f}, 1 - a2/16 = {1 - r.coefficients[2] / 16:.5f})")
        lines.append(line)
    if r.drive:
        lines.append(f"clock: nu_c/nu0 = {r.drive['collision_frequency_clock']:.5f} +- "
                     f"{r.drive['collision_frequency_clock_err']:.5f}   <T> = {r.drive['temperature_mean']:.5f} +- "
                     f"{r.drive['temperature_err']:.5f}   physical time = {r.drive['physical_time']:.4g}")
    return "\n".join(lines)


#: The run parameters' names in this command's flags.
_FLAG_NAMES = {"collisions": "collisions", "warmup": "warmup", "interval": "interval"}


@click.command("run")
@click.option("--eps", "eps", default="0.5", show_default=True, help="Coefficient of restitution in (0, 1].")
@click.option("--dim", default="3", show_default=True, help="Spatial dimension: 2 (disks) or 3 (spheres).")
@click.option("--particles", default="1e5", show_default=True, help="Number of particles N >= 2 (1e5 allowed).")
@click.option("--collisions", default="2000", show_default=True,
              help="Sampling length in collisions per particle (> 0), warm-up excluded.")
@click.option("--seed", default=1, type=click.IntRange(min=0), show_default=True, help="Random seed (>= 0).")
@click.option("--warmup", default=None, help="Warm-up in collisions per particle (default: the engine's, 100).")
@click.option("--interval", default="1.0", show_default=True,
              help="Collisions per particle between snapshots, in (0, 1].")
@click.option("--batches", default=None, type=int, help="Number of batch-means blocks (default: automatic).")
@click.option("--backend", type=click.Choice(["fast", "reference", "parallel", "cuda"]), default="fast",
              show_default=True,
              help="fast: the exact law of the collision direction; reference: plain random pairs with the "
                   "2 max speed majorant; parallel: the same chain on several threads, the same bits for any "
                   "--threads (also the driven --state, on its own counter-based chain); cuda: the chain of "
                   "parallel on an NVIDIA GPU (pip install 'sonine[gpu]').")
@click.option("--threads", type=int, default=None,
              help="With --backend parallel: threads >= 1 (default all cores); the result does not depend on it.")
@state_options
@json_option
@quiet_option
def run(eps, dim, particles, collisions, seed, warmup, interval, batches, backend, threads, state, friction, as_json,
        quiet):
    """Simulate the homogeneous cooling state by DSMC; print a2..a6 with errors.

    Reduced speed c = v/sqrt(2T/m); time in collisions per particle.  --json
    prints one object (eps, dim, particles, seed, warmup_cpp,
    collisions_per_particle, samples, a2, a2_err, ..., a6_err, tau_a2, counts,
    timings, version, a2_reliable, ..., a6_reliable: whether the batch-means
    error is trusted: False with fewer than 20 batches, and for a4..a6 below
    N x cpp = 1.6e8; covariance: the covariance matrix of the batch-mean a2..a6, diagonal the
    squared errors, with its entries cov_a2_a3, ... and correlations rho_a2_a3, ..., and
    covariance_inf, that of a2_inf..a6_inf).
    --state white-noise / fokker-planck --friction G runs a driven state with exact
    noise on a physical clock; its JSON adds state, friction and the collision frequency.
    The first run on a machine compiles the kernels it needs (said on stderr, about
    15 s); later runs load them from the cache.
    """
    from sonine.dsmc import max_particles, simulate

    eps_v = check_restitution(eps, "eps")
    dim_v, n, cpp, warm, step = check_run(dim, particles, collisions, warmup, interval, names=_FLAG_NAMES,
                                          max_particles=max_particles)
    from sonine.theory.states import as_state

    st = as_state(state, friction)
    from sonine.dsmc.engine import check_threads

    check_threads(threads, backend)  # one line before any work
    if backend == "cuda":
        from sonine.dsmc.cuda import require_gpu

        require_gpu()  # numba-cuda and a GPU, or one line

    from sonine.dsmc.compile import prepare_kernels
    from sonine.models import Smooth, as_drive

    drive = as_drive(st)
    compile_seconds = prepare_kernels(
        Smooth(eps_v), drive, backend, measure_nu=not drive.is_cooling,
        announce=None if quiet else lambda message: click.echo(f"sonine: {message} ...", err=True))

    bar = None
    progress = None
    if not (quiet or as_json):
        from tqdm import tqdm

        bar = tqdm(total=1.0, unit="cpp", file=sys.stderr, delay=_BAR_DELAY, leave=False,
                   bar_format="{l_bar}{bar}| {n:.0f}/{total:.0f} cpp [{elapsed}<{remaining}]")

        def progress(done, total, accepted):
            bar.total = total
            bar.update(done - bar.n)

    try:
        result = simulate(eps_v, dim_v, n, cpp, seed=seed, warmup_cpp=warm, sample_interval_cpp=step,
                          batches=batches, backend=backend, histogram=False, progress=progress, state=st,
                          threads=threads)
    finally:
        if bar is not None:
            bar.close()
    result = dataclasses.replace(result, compile_seconds=result.compile_seconds + compile_seconds)
    if as_json:
        print_json({**result.summary(), "backend": result.backend, **reliability(result), **infinite_n(result),
                    **covariance(result)})
    else:
        click.echo(format_run(result))


@click.command("bench")
@json_option
@click.option("--quick", is_flag=True, help="Fewer sizes (N = 1e3, 1e5; eps = 0.5): about a minute.")
@click.option("--no-compile", is_flag=True, help="Skip the JIT compile-time measurement.")
def bench(as_json, quick, no_compile):
    """Accepted collisions per second: fast vs reference backend vs a plain numpy DSMC.

    Grid: d = 2, 3; N = 1e3, 1e4, 1e5, 1e6; eps = 0.5, 0.9; each
    rate the best of several timings in this process, so the ratios compare
    like with like.  The numpy baseline is a biased disjoint-pair scheme,
    timed only as a speed reference.
    """
    from sonine.dsmc.bench import FULL, QUICK, format_benchmark, run_benchmark

    grid = QUICK if quick else FULL

    def show(row):
        if not as_json:
            click.echo(f"  d={row['dim']} N={row['particles']} eps={row['eps']}: fast {row['fast']:.3e}/s",
                       err=True)

    result = run_benchmark(grid["dims"], grid["sizes"], grid["eps"], grid["seconds"], grid["repeats"],
                           compile=not no_compile, progress=show)
    if as_json:
        print_json(result)
    else:
        click.echo(format_benchmark(result))
