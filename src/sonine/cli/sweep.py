"""``sonine sweep`` (run or resume a sweep into a store) and ``sonine export`` (its table)."""

from __future__ import annotations

import math
from pathlib import Path

import click

from sonine._validate import ParameterError, SonineError, check_run
from sonine.cli._common import (
    EpsGrid, dim_option, json_option, print_json, quiet_option, state_options, store_option,
)
from sonine.sweep.export import write_csv

__all__ = ["sweep", "export"]


class _Number(click.ParamType):
    """A finite float given as e.g. ``2000`` or ``1e5``; checked further by the API."""

    name = "number"

    def convert(self, value, param, ctx):
        if isinstance(value, (int, float)):
            return value
        try:
            x = float(value)
        except ValueError:
            self.fail(f"{value!r} is not a number", param, ctx)
        if not math.isfinite(x):
            self.fail(f"{value!r} is not a finite number", param, ctx)
        return x


NUMBER = _Number()


class _Roughness(click.ParamType):
    """``--roughness``: values beta in [-1, 1], a comma list or start:stop:step, as sorted unique floats."""

    name = "roughness"

    def convert(self, value, param, ctx):
        from sonine.sweep.rough import normalize_roughness
        from sonine.sweep.tasks import eps_from_key

        if isinstance(value, list):
            return value
        try:
            return [eps_from_key(k) + 0.0 for k in normalize_roughness(value)]
        except ParameterError as err:
            raise click.BadParameter(str(err), ctx=ctx, param=param) from None


@click.command()
@click.option("--eps", "eps", type=EpsGrid(), required=True,
              help="Restitution values: a value, a comma list or start:stop:step, e.g. 0.1:1.0:0.01.")
@dim_option
@click.option("--particles", type=NUMBER, required=True, help="Particles per run, N >= 2 (1e5 accepted).")
@click.option("--collisions", type=NUMBER, default=None,
              help="Sampling length per run in collisions per particle (warm-up excluded); required without "
                   "--evolve.")
@click.option("--replicas", type=click.IntRange(min=1), default=1, show_default=True,
              help="Independent runs per eps.")
@click.option("--seed", type=click.IntRange(min=0), default=1, show_default=True,
              help="Root seed; run (eps, r) uses SeedSequence([seed, round(eps*1e6), r]).")
@store_option("SQLite results store; created if missing, resumed if it exists.")
@click.option("--workers", type=click.IntRange(min=1), default=None,
              help="Local worker processes [default: all cores].")
@click.option("--scheduler", default=None, metavar="tcp://HOST:PORT",
              help="Run the tasks on this Dask scheduler instead of local processes.")
@click.option("--warmup", "warmup", type=NUMBER, default=None,
              help="Warm-up per run in cpp [default: the engine's, see `sonine run --help`].")
@click.option("--target-error", "target_error", type=NUMBER, default=None, metavar="E",
              help="Adaptive: add replicas per eps, in rounds, until the quoted sigma(a2) <= E.")
@click.option("--target-power", "target_power", type=NUMBER, default=None, metavar="P",
              help="Adaptive: add replicas until sigma(a_k)/sigma_paper <= P for k = 2..6 (P = 1: the paper's power).")
@click.option("--max-replicas", "max_replicas", type=NUMBER, default=None, metavar="R",
              help="Adaptive: at most R replicas per eps [default: 64]; --replicas is the first round's count.")
@click.option("--backend", type=click.Choice(["fast", "reference", "parallel"]), default=None,
              help="Collision backend of every task, recorded in the store [default: the store's own when it "
                   "exists (a resume continues with it), else fast].  parallel: every sweep (stationary, --evolve, "
                   "--model rough) on --threads-per-task threads per task.")
@click.option("--threads-per-task", "threads_per_task", type=click.IntRange(min=1), default=None, metavar="T",
              help="With --backend parallel: threads of each task [default: 1] (the same bits for every T; a "
                   "stationary store records it with each result); the pool then runs cores // T workers unless "
                   "--workers is given.")
@click.option("--model", "model_name", type=click.Choice(["smooth", "rough", "viscoelastic"]), default=None,
              help="smooth [default]: constant --eps; rough: the cooling state of rough spheres or disks per (eps, "
                   "--roughness, replica), free cooling on the physical clock; viscoelastic has no cooling state.")
@click.option("--roughness", type=_Roughness(), default=None, metavar="LIST",
              help="With --model rough: tangential restitution values beta in (-1, 1], a comma list or "
                   "start:stop:step.")
@click.option("--inertia", type=float, default=None, metavar="K",
              help="With --model rough: kappa = 4I/(m sigma^2) > 0 [default: uniform body, 2/5 sphere, 1/2 disk].")
@click.option("--s-from", "s_from", type=float, default=None, metavar="S",
              help="With --model rough: average the cooling state over s >= S collisions per particle "
                   "[default: 30; at least 3 relaxation times of theta at every point].")
@click.option("--s-end", "s_end", type=float, default=None, metavar="S",
              help="With --model rough: length of each run in collisions per particle [default: 60, or twice "
                   "--s-from where that is more].")
@state_options
@click.option("--evolve", is_flag=True,
              help="A transient sweep: one replica of `sonine evolve` per (eps, initial state, replica), sampled at "
                   "--times (s, or t with a drive), from each --initial, with the drive of --state and --schedule.")
@click.option("--initial", default=None,
              help="With --evolve: initial states, a comma list of maxwellian, a2=X, hcs, white-noise, "
                   "fokker-planck=G (optionally @EPS0 and :dsmc) [default: maxwellian].")
@click.option("--times", default=None,
              help="With --evolve (required): sampling times, a comma list (increasing, >= 0) or log:a:b:n; s in "
                   "collisions per particle for free cooling, t in initial mean free times with a drive.")
@click.option("--schedule", default=None,
              help="With --evolve and a driven --state: the drive's pieces START:TARGET (as `sonine evolve`).")
@quiet_option
@json_option
def sweep(eps, dim, particles, collisions, replicas, seed, store, workers, scheduler, warmup, target_error,
          target_power, max_replicas, backend, threads_per_task, model_name, roughness, inertia, s_from, s_end, state,
          friction, evolve, initial, times, schedule, quiet, as_json):
    """Run, or resume, a sweep: one DSMC run per (eps, replica), each committed to STORE as it ends.

    Rerunning the same command runs only the missing tasks; adding eps values
    or replicas later leaves the finished ones untouched.  The stored results
    are bit-identical whatever the worker count.  A second sweep on the same
    store while one runs is refused.  --state white-noise / fokker-planck
    --friction G sweeps a driven state (its own seeds; the store records it).

    --target-error E or --target-power P make the sweep adaptive: after each
    round, the eps short of the target get more replicas (sigma ~ 1/sqrt(R),
    at most doubling per round, at most --max-replicas), decided only from the
    stored results, so a rerun resumes the same rounds.  The bar shows the eps
    still short; --json gives per eps the replicas used and the final sigma.

    --evolve runs a transient sweep instead: task (eps, initial, r) is one replica of `sonine
    evolve` at --times from that --initial state (its own seed, see sonine.sweep.tasks); the
    store records the times, the drive and the schedule.

    --model rough --roughness LIST runs the cooling state of rough particles: task (eps, beta, r)
    cools freely from theta = T_rot/T_tr of the two-temperature theory to --s-end and averages
    theta, a20, a02, a11, the cooling rates of T_tr and T_rot and a2..a6 over s >= --s-from (see
    sonine.sweep.rough).  --backend parallel --threads-per-task T runs the tasks of any of these
    sweeps on T threads each.
    """
    from sonine.sweep import run_sweep
    from sonine.theory.states import as_state

    st = as_state(state, friction)  # before anything is written

    if workers is not None and scheduler is not None:
        raise ParameterError("--workers and --scheduler exclude each other")
    _check_flags(model_name, roughness, inertia, s_from, s_end, backend, threads_per_task, evolve, st)
    if model_name == "rough":
        summary = _rough(eps, dim, particles, replicas, seed, store, workers, scheduler, roughness, inertia, s_from,
                         s_end, quiet or as_json, backend, threads_per_task,
                         collisions=collisions, warmup=warmup, target_error=target_error, target_power=target_power,
                         max_replicas=max_replicas, initial=initial, times=times, schedule=schedule)
    elif evolve:
        summary = _transient(eps, dim, particles, collisions, replicas, seed, store, workers, scheduler, warmup,
                             target_error, target_power, max_replicas, backend, st, initial, times, schedule,
                             quiet or as_json, threads_per_task)
    else:
        for name, value in (("--initial", initial), ("--times", times), ("--schedule", schedule)):
            if value is not None:
                raise ParameterError(f"{name} goes with --evolve (a transient sweep)")
        if collisions is None:
            raise click.UsageError("Missing option '--collisions' (or give --evolve for a transient sweep).")
        # the run parameters, errors named as the flags; the API checks them again with its own names
        _, _, collisions, warmup, _ = check_run(dim, particles, collisions, warmup, 1.0,
                                                names={"collisions": "collisions", "warmup": "warmup"})
        summary = run_sweep(
            eps, dim, particles, collisions, replicas, seed, store,
            workers=workers, scheduler=scheduler, warmup_cpp=warmup, quiet=quiet or as_json,
            state=st.name, friction=st.friction, backend=backend,
            target_error=target_error, target_power=target_power, max_replicas=max_replicas,
            threads_per_task=threads_per_task,
        )
    if as_json:
        print_json(summary)
        return
    click.echo(
        f"{summary['store']}: {summary['tasks_done_before'] + summary['tasks_run']}/{summary['tasks_total']} "
        f"tasks done ({summary['tasks_run']} now, {summary['tasks_done_before']} before) "
        f"in {summary['wall_seconds']:.1f} s, {summary['collisions_per_second']:.3g} collisions/s; "
        f"`sonine export --store {summary['store']} --json` shows the table"
    )
    if "adaptive" in summary:
        ad = summary["adaptive"]
        used = [e["replicas"] for e in ad["eps"]]
        target = f"sigma(a2) <= {ad['target_error']:g}" if ad["target_error"] is not None else \
            f"sigma(a_k)/sigma_paper <= {ad['target_power']:g}"
        short = ad["eps_short"]
        click.echo(
            f"adaptive ({target}): {ad['rounds']} rounds, {min(used)}-{max(used)} replicas per eps; "
            + ("target met at every eps" if not short else
               f"{len(short)} eps short at --max-replicas {ad['max_replicas']}: " + ", ".join(f"{e:g}" for e in short))
        )


def _check_flags(model_name, roughness, inertia, s_from, s_end, backend, threads_per_task, evolve, st) -> None:
    """The combinations of --model, its options, --backend parallel and --threads-per-task: one line each."""
    if model_name == "viscoelastic":
        raise ParameterError("--model viscoelastic: viscoelastic particles have no cooling state (their restitution "
                             "depends on the impact speed, so the gas never reaches a scaling state); `sonine evolve "
                             "--model viscoelastic --dissipation D` runs their transient")
    rough = model_name == "rough"
    if not rough:
        for flag, value in (("--roughness", roughness), ("--inertia", inertia), ("--s-from", s_from),
                            ("--s-end", s_end)):
            if value is not None:
                raise ParameterError(f"{flag} goes with --model rough")
    elif evolve:
        raise ParameterError("--model rough measures the cooling state of rough particles; a transient sweep "
                             "(--evolve) runs smooth particles (`sonine evolve --model rough` runs one transient)")
    elif roughness is None:
        raise ParameterError("--model rough needs --roughness (tangential restitution values beta in (-1, 1])")
    elif st.name != "hcs":
        raise ParameterError(f"--state {st.name} does not apply to --model rough (the thermostats act on the "
                             "velocities only; rough particles cool freely)")
    if threads_per_task is not None and backend not in (None, "parallel"):
        raise ParameterError(f"--threads-per-task goes with --backend parallel, got --backend {backend}")
    if rough and backend not in (None, "fast", "parallel"):
        raise ParameterError(f"--backend {backend} does not apply to --model rough (its spins run on a physical "
                             "clock: backend fast or parallel)")


def _rough(eps, dim, particles, replicas, seed, store, workers, scheduler, roughness, inertia, s_from, s_end, quiet,
           backend, threads_per_task, **others) -> dict:
    """``sonine sweep --model rough``: the options checked, then :func:`sonine.sweep.rough_run.run_rough_sweep`."""
    from sonine._validate import check_particles
    from sonine.sweep.rough import DEFAULT_S_FROM
    from sonine.sweep.rough_run import run_rough_sweep

    for name, value in others.items():
        if value is not None:
            flag = "--" + name.replace("_", "-")
            raise ParameterError(f"{flag} does not apply to --model rough (a run cools to --s-end and averages over "
                                 "s >= --s-from)")
    return run_rough_sweep(eps, roughness, replicas, dim, check_particles(particles), seed, store, inertia=inertia,
                           s_from=DEFAULT_S_FROM if s_from is None else s_from, s_end=s_end, backend=backend,
                           threads_per_task=threads_per_task, workers=workers, scheduler=scheduler, quiet=quiet)


def _transient(eps, dim, particles, collisions, replicas, seed, store, workers, scheduler, warmup, target_error,
               target_power, max_replicas, backend, st, initial, times, schedule, quiet, threads_per_task) -> dict:
    """``sonine sweep --evolve``: the options checked, then :func:`sonine.sweep.transient.run_transient_sweep`."""
    from sonine._validate import check_particles, parse_times
    from sonine.sweep.transient_run import run_transient_sweep

    for name, value in (("--collisions", collisions), ("--warmup", warmup), ("--target-error", target_error),
                        ("--target-power", target_power), ("--max-replicas", max_replicas)):
        if value is not None:
            raise ParameterError(f"{name} does not apply to --evolve (a transient sweep samples at --times)")
    if times is None:
        raise click.UsageError("Missing option '--times' (the sampling times of --evolve).")
    if schedule is not None and st.name == "hcs":
        raise ParameterError("--schedule needs a drive: --state white-noise or fokker-planck")
    return run_transient_sweep(eps, "maxwellian" if initial is None else initial, parse_times(times), replicas, dim,
                               check_particles(particles), seed, store, state=st.name, friction=st.friction,
                               schedule=schedule, backend=backend, threads_per_task=threads_per_task, workers=workers,
                               scheduler=scheduler, quiet=quiet)


@click.command()
@store_option("The sweep's SQLite results store.")
@click.option("--csv", "csv_path", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Write the aggregated table (one row per eps) to this CSV file.")
@json_option
def export(store, csv_path, as_json):
    """Export a store's aggregated table: per eps, a2..a6 +- error over the replicas, chi^2, timings.

    A driven store's rows start with its state (white-noise, fokker-planck) and friction.
    The joint error of a2..a6: --json gives each row's covariance matrix ("covariance", rows and
    columns a2..a6, diagonal the squared a{k}_err; "covariance_inf" that of a{k}_inf), the CSV
    its entries cov_a{j}_a{k} and correlations rho_a{j}_a{k} (j < k); null / empty where it
    is not known (one replica without batch means).

    A transient store (sonine sweep --evolve) gives one row per (eps, initial, time): the replicas'
    mean and standard error of T, lnT, s or t, a2..a6, collision_frequency and energy_loss, and
    the replicas count; --json prints {"kind", "params", "rows", "covariance_across_times"}, the
    last per (eps, initial) the covariance across times of lnT and a2..a6 (replica covariance / R).

    A rough store (sonine sweep --model rough) gives one row per (eps, roughness): theta, a20, a02,
    a11, rate_tr, rate_rot and a2..a6, each with _err (the replicas' spread, or the run's batch
    means for one replica) and _err_batch; --json prints {"kind": "rough", "params", "rows"}.

    Safe while a sweep is writing the store (it reads a consistent snapshot).
    """
    from sonine.sweep import open_store
    from sonine.sweep.rough import export_rough
    from sonine.sweep.transient import export_transient

    if csv_path is None and not as_json:
        raise click.UsageError("give --csv FILE, --json, or both")
    if csv_path is not None and not csv_path.parent.is_dir():
        raise ParameterError(f"--csv: the directory of {csv_path} does not exist")
    if csv_path is not None and csv_path.resolve() == store.resolve():
        raise ParameterError("--csv must not be the store itself")
    with open_store(store, mode="r") as db:
        exported = export_transient(db) if db.transient else export_rough(db) if db.kind == "rough" else None
        table = db.aggregate() if exported is None else exported["rows"]
    if csv_path is not None:
        try:
            write_csv(table, csv_path)
        except OSError as err:
            raise SonineError(f"--csv: cannot write {csv_path}: {err.strerror}") from None
    if as_json:
        print_json(table if exported is None else exported)
    elif not table:
        click.echo(f"{store}: no finished tasks yet", err=True)


