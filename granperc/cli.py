"""The ``granperc`` command: analysis of saved states from the shell (``docs/cli.md``).

Commands: ``analyze``, ``fss``, ``rgg``, ``force-perc``, ``packing``,
``compare-chains``, ``convert``, ``export``, ``render``, ``campaign``, ``info``, ``demo``. Every command has ``--help``. Bad input (missing or
malformed files, undefined statistics, bad options) ends with a one-line
``granperc <command>: error: ...`` on stderr and exit status 2, never a
traceback; an unexpected internal failure exits 1 (set ``GRANPERC_DEBUG=1``
for its traceback). Every output directory gets ``run.json``: the command
line, the granperc version, the input files with their sha1, and the date.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import math
import os
import sys
import time

import numpy as np

from ._version import __version__
from .errors import GranpercError
from .outputs import DirectoryLock, ResultDir, check_no_file_in_the_way
from .provenance import write_run_json
from .analysis.settings import DEFAULTS, AnalysisSettings
from ._argtypes import (convert_options, gravity_vector, int_at_least_0 as _int_at_least_0,
                        int_or_all as _int_or_all, linearity, nonneg_float as _nonneg_float,  # noqa: F401
                        name_list, positive_float as _positive_float, positive_int as _positive_int,
                        reader_options, seed_fraction as _seed_fraction)

#: Default --spanning-sample (granperc.analysis.settings.AnalysisSettings, numpy only: the CLI starts without numba).
SPANNING_SAMPLE_DEFAULT = DEFAULTS.spanning_sample

EXIT_BAD_INPUT = 2
EXIT_INTERNAL = 1


class CLIError(GranpercError):
    """Bad command-line input (reported in one line, exit status 2)."""


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors are one line: ``granperc CMD: error: ... (see --help)``."""

    def error(self, message):
        sys.stderr.write(f"{self.prog}: error: {message} (see '{self.prog} --help')\n")
        sys.exit(EXIT_BAD_INPUT)


# ------------------------------------------------------------------ helpers
def _check_outdir(path):
    check_no_file_in_the_way(path)
    if os.path.exists(path) and not os.path.isdir(path):
        raise CLIError(f"output {path} exists and is not a directory")
    return path


def _outdir(path):
    _check_outdir(path)
    try:
        os.makedirs(path, exist_ok=True)
    except OSError as exc:
        raise CLIError(f"cannot create output directory {path}: {exc.strerror}") from None
    return path


def _warn(prog, msg):
    sys.stderr.write(f"{prog}: warning: {msg}\n")


# ----------------------------------------------------------------- ensemble
def _executor(args, check=True):
    """Where an ensemble's states run, from --jobs / --cluster (_Options.jobs): a granperc Executor.

    ``check``: refuse an unknown --cluster now (else the library does, before the run)."""
    from .analysis.ensemble import Executor
    from .campaign.command import batch_options

    cluster = getattr(args, "cluster", None)
    log_dir = os.path.join(os.path.dirname(os.path.abspath(args.out or ".")), "dask-logs")
    ex = Executor(args.jobs, cluster, batch_options(args, cluster, log_dir), name="jobs")
    return ex.check() if check else ex


def _settings(args) -> AnalysisSettings:
    """The analysis settings of the options that ``_Options.ensemble`` adds (checked where they are used)."""
    return AnalysisSettings(r_step=args.r_step, seed_fraction=args.seed_fraction, seed=args.seed,
                            clusters=not args.no_clusters, spanning_sample=args.spanning_sample,
                            weight=getattr(args, "weight", DEFAULTS.weight))


def _progress(args):
    """The progress setting of a command: False with --quiet, else None (granperc.progress.progress_bar)."""
    return False if getattr(args, "quiet", False) else None


def _input_settings(args):
    """The skip-and-report settings that ``_Options.states`` adds."""
    return dict(strict=args.strict, allow_partial=args.allow_partial)


def _screen(args):
    """Screen the input states (granperc.analysis.screening.screen_files): warnings printed, mixed sizes refused."""
    from .analysis.screening import screen_files

    return screen_files(args.states, L_given=getattr(args, "L", 1.0), warn=functools.partial(_warn, args.prog),
                        **_input_settings(args))


def _report_skipped(prog, ens):
    for name, why in ens.skipped:
        _warn(prog, f"skipped {name}: {why}")


def _foreign_sources(args):
    """States of another program's output (--format): callables reading one configuration each (its reader
    warnings printed on stderr: granperc.analysis.screening.read_configuration), named by their first file."""
    from .analysis.screening import group_files, read_configuration

    groups = group_files(args.states, args.format)
    opts, wall_dumps = reader_options(args, len(groups))
    return ([functools.partial(read_configuration, g, args.format, args.prog, **opts, wall_dump=wd)
             for g, wd in zip(groups, wall_dumps)], [g[0] for g in groups])


def cmd_analyze(args):
    """One AnalyzeRun of the options (settings, inputs, executor), run by the library: screen, compute, write."""
    from .analysis.analyze_run import AnalyzeRun

    t0 = time.perf_counter()
    sources, names = _foreign_sources(args) if args.format != "granperc" else (None, None)
    job = AnalyzeRun(args.states, _settings(args), sources=sources, names=names, L=args.L,
                     executor=_executor(args, check=False), progress=_progress(args), r_name="--r-step",
                     **_input_settings(args))
    res = job.run(args.out, args.prog, warn=functools.partial(_warn, args.prog), t0=t0)
    print(f"analysed {res.ensemble.n_used} of {res.ensemble.n_states} state(s) -> {res.path}/rspan.csv, curves.csv, "
          f"{len(res.figures)} figure(s)")
    return 0


def rgg_store_path(out) -> str:
    """The result store of an unfinished ``granperc rgg -o OUT``: ``OUT.resume.sqlite`` beside OUT."""
    return os.path.abspath(os.fspath(out)).rstrip(os.sep) + ".resume.sqlite"


def cmd_rgg(args):
    from . import __version__
    from .analysis.ensemble import EnsembleAnalysis
    from .campaign.ledger import ResultStore
    from .generators.rgg import random_geometric_graph, rgg_count

    if not (math.isfinite(args.size) and args.size > 2):
        raise CLIError(f"--size must be a number > 2 (units of the connection distance), got {args.size:g}")
    t0 = time.perf_counter()
    seeds = [args.seed + i for i in range(args.count)]
    names = [f"rgg_L{args.size:g}_s{s}" for s in seeds]
    executor = _executor(args)
    rd = ResultDir(args.out, args.prog).check()
    ens = EnsembleAnalysis.from_settings(_settings(args), r_name="--r-step", executor=executor,
                                         progress=_progress(args))
    # one run at a time per output: a second would discard the first's resume store (campaign run does the same)
    with DirectoryLock(args.out, args.prog):
        with rd:
            # each graph's result is stored as it ends: an interrupted run, started again, continues
            settings = dict(size=args.size, seeds=[seeds[0], seeds[-1]], rho=args.rho, k_mean=args.k_mean,
                            r_step=args.r_step, seed_fraction=args.seed_fraction, seed=args.seed,
                            clusters=not args.no_clusters, spanning_sample=args.spanning_sample, version=__version__)
            store = ResultStore(rgg_store_path(args.out), settings)
            if store.note:
                _warn(args.prog, store.note)
            n_before = store.count()
            if n_before:
                print(f"{args.prog}: continuing: {n_before} of {args.count} graph(s) done earlier "
                      f"({store.path})", file=sys.stderr)
            if args.save_states:
                sdir = os.path.join(rd.tmp, "states")
                os.makedirs(sdir)
                sources = [random_geometric_graph(args.size, seed=s, rho=args.rho, k_mean=args.k_mean).save(
                    os.path.join(sdir, nm + ".npz")) for s, nm in zip(seeds, names)]
            else:
                sources = [functools.partial(random_geometric_graph, args.size, seed=s, rho=args.rho,
                                             k_mean=args.k_mean) for s in seeds]
            try:
                ens.compute(sources, names=names, store=store)
            except KeyboardInterrupt:
                print(f"{args.prog}: interrupted: {store.count()} of {args.count} graph(s) stored in {store.path}; "
                      "the same command again continues", file=sys.stderr)
                raise
            ens.save(rd.tmp, L=args.size, L_source="--size", seeds=[seeds[0], seeds[-1]],
                     n_points=rgg_count(args.size, args.rho, args.k_mean), rho=args.rho, k_mean=args.k_mean,
                     r_step=args.r_step, wall_time_s=round(time.perf_counter() - t0, 3), continued_from=n_before,
                     jobs=executor.workers, cluster=executor.cluster or ("local" if executor.workers > 1 else None))
        store.remove()  # under the lock: a run that starts next finds no store, or its own
    _report_skipped(args.prog, ens)
    print(f"{ens.n_states} random geometric graph(s) at L = {args.size:g} -> {rd.path}")
    return 0


@contextlib.contextmanager
def _warnings_once(prog, own=()):
    """Record the warnings of a computation and print them after it, one 'warning:' line each, once.

    Printing inside the recording block would append to the list being
    read; categories in ``own`` are printed as their message alone.
    """
    import warnings

    caught = []
    try:
        with warnings.catch_warnings(record=True) as caught:
            for cat in own:
                warnings.simplefilter("always", cat)
            yield
    finally:
        seen = set()
        for w in caught:
            msg = str(w.message) if issubclass(w.category, tuple(own)) else f"{w.category.__name__}: {w.message}"
            msg = " ".join(msg.split())
            if msg not in seen:
                seen.add(msg)
                _warn(prog, msg)


def cmd_fss(args):
    from .stats.ensemble_size import EnsembleSizeWarning
    from .stats.fss import DegenerateBootstrapWarning, FiniteSizeScaling

    rd = ResultDir(args.out, args.prog).check()
    with _warnings_once(args.prog, own=(EnsembleSizeWarning, DegenerateBootstrapWarning)):
        f = FiniteSizeScaling(conf=args.conf, n_boot=args.n_boot, seed=args.seed, progress=_progress(args),
                              min_configurations=args.min_configurations).compute_dirs(args.dirs)
    with rd:
        f.save(rd.tmp, inputs=args.dirs)
    lo, hi = f.nu_ci
    print(f"r_c = {f.r_c:.4f} [{f.r_c_ci[0]:.4g}, {f.r_c_ci[1]:.4g}], nu = {f.nu:.3f} [{lo:.4g}, {hi:.4g}], "
          f"gamma/nu = {f.gamma_over_nu:.3f} -> {rd.path}/fss.json")
    return 0


def cmd_force_perc(args):
    from .analysis.ensemble import ForcePercolationEnsemble

    if not (args.F_step > 0 and args.F_max >= 0 and math.isfinite(args.F_step) and math.isfinite(args.F_max)):
        raise CLIError("--F-step must be > 0 and --F-max >= 0")
    if args.F_max / args.F_step > 1e6:
        raise CLIError(f"--F-max / --F-step = {args.F_max / args.F_step:.3g} force cuts: at most 1e6")
    _screen(args)
    F = np.round(np.arange(0.0, args.F_max + 1e-9, args.F_step), 10)
    with ResultDir(args.out, args.prog).check() as rd:
        ens = ForcePercolationEnsemble(F, weight=args.weight, progress=_progress(args), executor=_executor(args),
                                       **_input_settings(args)).compute(args.states)
        ens.save(rd.tmp, inputs=args.states, F_max=args.F_max, F_step=args.F_step)
    _report_skipped(args.prog, ens)
    print(f"force percolation of {ens.n_used} of {ens.n_states} state(s) -> {rd.path}/forceperc.csv")
    return 0


def cmd_convert(args):
    from .analysis.screening import check_files, read_configuration
    from .io.formats import guess_format_why
    from .provenance import run_record, sha1_file
    from .state import overwrite_conflict

    if args.format:
        fmt = args.format
    else:
        fmt, why = guess_format_why(args.inputs)
        if fmt != "granperc":
            print(f"format {fmt} (guessed: {why}; --format to choose)")
    check_files(args.inputs, what="LAMMPS dump" if fmt == "lammps" else f"{fmt} input file")
    gravity = gravity_vector(args.gravity) if args.gravity else None
    if not args.out.endswith(".npz"):
        raise CLIError(f"-o {args.out!r}: the state file name must end in .npz")
    check_no_file_in_the_way(args.out)
    d = os.path.dirname(os.path.abspath(args.out))
    if not os.path.isdir(d):
        raise CLIError(f"-o {args.out}: directory {d} does not exist")
    if fmt == "granperc":
        raise CLIError(f"{args.inputs[0]}: is already a granperc state (nothing to convert)")
    # never overwrite what this command did not make (a file that is not a state, a simulation's state) ...
    conflict = overwrite_conflict(args.out, "granperc convert", "convert")
    if conflict:
        raise CLIError(conflict)
    from .progress import progress_bar

    options = convert_options(args, gravity)
    if args.wall_dump:
        check_files([args.wall_dump], what="wall/gran/local dump")
    # the settings a state at -o must have been made with to be replaced: the inputs' contents and the options
    settings = dict(format=fmt, inputs=sorted(sha1_file(p) for p in args.inputs),
                    **{k: v for k, v in options.items() if k != "wall_dump"})
    if args.wall_dump:
        settings["wall_dump"] = sha1_file(args.wall_dump)
    bar = progress_bar(2, desc=f"convert {fmt}", enabled=_progress(args), unit="step")  # read, then save
    st = read_configuration(args.inputs, fmt, args.prog, **options,
                            meta={"provenance": run_record(list(args.inputs) + ([args.wall_dump] if args.wall_dump
                                                                                else [])),
                                  "input_format": fmt, "convert": settings})
    bar.update()
    # ... nor one this command made from other inputs or with other options (checked after the inputs' errors)
    conflict = overwrite_conflict(args.out, "granperc convert", "convert", settings)
    if conflict:
        raise CLIError(conflict)
    path = st.save(args.out)
    bar.update()
    bar.close()
    print(f"{st.n_particles} particles ({st.n_grains} grains), {st.n_contacts} contacts, "
          f"{len(st.walls)} wall(s) -> {path}")
    return 0


def cmd_info(args):
    from .state import load_state

    print("\n".join([f"state      {args.state}"] + load_state(args.state).describe()))
    return 0


def cmd_packing(args):
    """Solid fraction, coordination (rattlers excluded) and contact pressure of each state, then mean and
    spread."""
    import pandas as pd

    from .analysis.ensemble import PackingEnsemble

    _screen(args)
    rd = ResultDir(args.out, args.prog).check() if args.out else None
    ens = PackingEnsemble(min_contacts=args.min_contacts, progress=_progress(args),
                          **_input_settings(args)).compute(args.states)
    _report_skipped(args.prog, ens)
    if rd is not None:
        with rd:
            ens.save(rd.tmp, inputs=args.states)
    with pd.option_context("display.width", 200, "display.max_colwidth", 60):
        print(ens.table.to_string(index=False))
        print(f"\n{len(ens.table)} state(s); mean, sample standard deviation and standard error "
              f"(rattlers: < {args.min_contacts} force-bearing contacts):")
        print(ens.summary.to_string(float_format=lambda v: f"{v:.4g}"))
    return 0


def cmd_compare_chains(args):
    """Spanning quasilinear clusters, strong network at F_c and Peters et al. force chains of each state, their
    overlaps, then mean and standard error over the states (granperc.analysis.chaincompare)."""
    from .analysis.chaincompare import ChainComparisonEnsemble

    if args.r_c is not None and not (math.isfinite(args.r_c) and 0.0 <= args.r_c <= 1.0):
        raise CLIError(f"--r-c must be a number in [0, 1], got {args.r_c}")
    if args.F is not None and not (math.isfinite(args.F) and args.F >= 0):
        raise CLIError(f"--F must be a force cut >= 0 in units of <F_n>, got {args.F}")
    _screen(args)
    with ResultDir(args.out, args.prog).check() as rd:
        ens = ChainComparisonEnsemble(r_c=args.r_c, F=args.F, threshold=args.threshold, angle=args.angle,
                                      min_length=args.min_length, mean_over=args.mean_over, contacts=args.contacts,
                                      progress=_progress(args), executor=_executor(args),
                                      **_input_settings(args)).compute(args.states)
        ens.save(rd.tmp, inputs=args.states)
    _report_skipped(args.prog, ens)
    sm = ens.summary
    sets = ["span", "rc", "strong"] if args.r_c is not None else ["span", "strong"]
    for x in sets:
        for key in (f"frac_chains_in_{x}", f"frac_{x}_in_chains", f"jaccard_{x}_chains"):
            print(f"{key:28s} {sm.loc[key, 'mean']:.4f} +- {sm.loc[key, 'se']:.4f}  ({int(sm.loc[key, 'n'])} states)")
    print(f"force chains of {ens.n_used} of {ens.n_states} state(s) -> {rd.path}/compare_chains.csv")
    return 0


#: Why ``granperc export`` skips a partial state.
EXPORT_PARTIAL_NOTE = "partial state (meta partial: a check run stopped at maxSteps; --allow-partial exports it)"


def cmd_export(args):
    """The states with their clusters in the chosen formats (granperc.export) in a result directory with run.json."""
    from .analysis.screening import load_states
    from .export import _stems, export_states
    from .io.writers import gsd_hoomd, vtk_modules

    t0 = time.perf_counter()
    if "vtk" in args.format:
        vtk_modules()
    if "gsd" in args.format:
        gsd_hoomd()
    rd = ResultDir(args.out, args.prog).check()
    usable = load_states(args.states, args.strict, args.allow_partial, functools.partial(_warn, args.prog),
                         partial_note=EXPORT_PARTIAL_NOTE)
    if not usable:
        raise CLIError(f"none of the {len(args.states)} input(s) is a usable state")
    names = _stems([p for p, _ in usable])
    with rd:
        out = export_states([st for _, st in usable], rd.tmp, args.format, r=args.r, stems=names,
                            weight=args.weight, progress=_progress(args))
        for s in out["states"]:
            if s["note"]:
                _warn(args.prog, f"{s['name']}: {s['note']}")
        rel = [os.path.relpath(f, rd.tmp) for f in out["files"]]
        write_run_json(rd.tmp, [p for p, _ in usable], formats=args.format, r=args.r, weight=args.weight,
                       outputs=rel, states=out["states"], skipped=len(args.states) - len(usable),
                       wall_time_s=round(time.perf_counter() - t0, 3))
    print(f"exported {len(usable)} of {len(args.states)} state(s) as {', '.join(args.format)} -> {rd.path} "
          f"({len(rel)} file(s))")
    return 0


def cmd_demo(args):
    """RGG ensembles at three small sizes, then finite-size scaling of them.

    Each step is the 'rgg' or 'fss' command with that command's defaults
    (parsed by the same parser), except --n-boot 200.
    """
    out = _outdir(args.out)
    parser = build_parser()

    def step(*argv):
        ns = parser.parse_args([str(a) for a in argv])
        ns.prog = args.prog
        return ns

    dirs = []
    for L in args.sizes:
        d = os.path.join(out, f"rgg_L{L:g}")
        cmd_rgg(step("rgg", f"--size={float(L)!r}", f"--count={args.count}", f"--seed={args.seed}",
                     f"--out={d}", f"--jobs={args.jobs}"))
        dirs.append(d)
    try:
        cmd_fss(step("fss", f"--out={os.path.join(out, 'fss')}", "--n-boot=200", f"--seed={args.seed}", "--", *dirs))
    except GranpercError as exc:  # tiny ensembles: say why, keep the per-size results
        _warn(args.prog, f"fss: {_one_line(exc)} (try more graphs, --count, or larger --sizes)")
    write_run_json(out, [], sizes=list(args.sizes), count=args.count, outputs=dirs + [os.path.join(out, "fss")])
    print(f"demo done: {out}/fss/fss.json and figures in {out}/*/")
    return 0


# ------------------------------------------------------------------ parser
class _Options:
    """Options shared by several subcommands, each declared once."""

    @staticmethod
    def out(q, required=True, metavar="DIR", help="output directory (written whole: see docs/cli.md)"):
        q.add_argument("-o", "--out", required=required, default=None, metavar=metavar, help=help)

    @staticmethod
    def quiet(q):
        q.add_argument("--quiet", action="store_true",
                       help="no progress bar (default: a tqdm bar on a terminal, plain lines in a log)")

    @staticmethod
    def jobs(q):
        """--jobs and the campaign engine's --cluster options, read by _executor."""
        from .campaign.command import add_cluster_arguments

        q.add_argument("--jobs", type=_positive_int, default=1,
                       help="workers (default 1: in this process; more: Dask tasks on the campaign engine)")
        add_cluster_arguments(q, "states")

    @staticmethod
    def weight(q, extra=""):
        q.add_argument("--weight", choices=("fn", "dfn"), default=DEFAULTS.weight,
                       help=f"contact force: fn, or dfn (point-force states: contacts with dfn > 0{extra})")

    @staticmethod
    def states(q, out_required=True, out_help="output directory (written whole: see docs/cli.md)"):
        """STATE... and -o, and the skip-and-report settings read by _screen / _input_settings."""
        q.add_argument("states", nargs="+", metavar="STATE", help="state files (.npz)")
        _Options.out(q, required=out_required, help=out_help)
        q.add_argument("--strict", action="store_true",
                       help="stop at the first file that is not a readable, complete state (default: skip it "
                       "and report it, as the undefined states)")
        q.add_argument("--allow-partial", action="store_true",
                       help="also analyse partial states (meta partial: check runs stopped at maxSteps; "
                       "default: skipped, they are not results)")

    @staticmethod
    def units(q, prefix=""):
        """--length-unit, --box, --boundary-width of the commands that read other programs' output."""
        q.add_argument("--length-unit", default="dp", metavar="dp|input|L",
                       help=f"{prefix}lengths are divided by L (input units): dp (default) the mean grain "
                       "diameter, so that d_p = 1; input: kept; forces stay in the input's unit (docs/formats.md)")
        q.add_argument("--box", default=None, metavar="XLO,XHI,YLO,YHI,ZLO,ZHI",
                       help=f"{prefix}box bounds in input units, '-' keeps one (default: the file's; an axis "
                       "walled on one side only is bounded by the particles on the other)")
        q.add_argument("--boundary-width", type=_nonneg_float, default=1.0, metavar="W",
                       help=f"{prefix}a grain within W (d_p, after --length-unit) of a wall-less box side "
                       "touches it (default 1)")

    @staticmethod
    def ensemble(q):
        """The analysis settings (granperc.analysis.settings.AnalysisSettings) read by _settings."""
        d = DEFAULTS
        q.add_argument("--r-step", type=float, default=d.r_step,
                       help=f"step of the linearity grid over [0, 1] (default {d.r_step:g})")
        q.add_argument("--seed-fraction", type=_seed_fraction, default=d.seed_fraction,
                       help="fraction of directed contacts used as cluster seeds, or 'all' "
                       f"(default {d.seed_fraction:g})")
        q.add_argument("--seed", type=int, default=d.seed,
                       help=f"seed of the seed choice; state i uses SEED+i (default {d.seed})")
        _Options.jobs(q)
        _Options.quiet(q)
        q.add_argument("--no-clusters", action="store_true", help="only exact percolation (P, r_span): much faster")
        q.add_argument("--spanning-sample", type=_int_or_all, default=d.spanning_sample,
                       help="spanning clusters searched in full per state for Fbar and N, or 'all' "
                       f"(exact, slower; default {d.spanning_sample}: measured max abs error vs 'all' 1.2e-4 in "
                       "Fbar and 9e-4 in N on a 2D packing of 1e4 grains, up to 1.4e-2 and 1.8e-2 on 412-grain "
                       "states, where 'all' is cheap; see docs/method.md)")


def _parser_analyze(sub):
    q = sub.add_parser("analyze", help="percolation and cluster statistics of saved states",
                       description="Exact r_span and P(r), and seeded cluster curves S, Fbar, Rg, N with "
                       "standard errors, over the given states. Writes DIR/rspan.csv, DIR/curves.csv, "
                       "PNG figures and DIR/run.json.")
    _Options.states(q)
    _Options.ensemble(q)
    _Options.weight(q)
    q.add_argument("--L", type=_positive_float, default=None,
                   help="system size recorded for 'granperc fss' (default: the states' meta L, "
                   "else the box size along the first percolation axis; states of different recorded "
                   "sizes are refused without it)")
    from .io.formats import FORMATS

    q.add_argument("--format", choices=tuple(FORMATS), default="granperc",
                   help="input format (docs/formats.md): granperc states (default), or another program's "
                   "output, its files per configuration in order (lammps: ATOMDUMP CONTACTDUMP ...)")
    q.add_argument("--wall-type", action="append", metavar="T=SPEC",
                   help="with --format: atom type (or wall) T is a wall, SPEC = AXIS SIDE or NAME:AXIS SIDE")
    q.add_argument("--perc-axes", default=None, help="with --format: percolation axes, e.g. y or xy")
    q.add_argument("--wall-force", action="append", metavar="ID=SPEC",
                   help="with --format liggghts: the atom dump's f_force_ID[1..3] are the wall forces of the "
                   "primitive 'fix ID ... wall/gran ... store_force yes' (SPEC as --wall-type, @POS: the plane)")
    q.add_argument("--wall-dump", action="append", metavar="FILE",
                   help="with --format liggghts: a dump local of compute wall/gran/local (mesh walls) per "
                   "configuration, in the order of the configurations")
    q.add_argument("--wall-mesh", action="append", metavar="K=SPEC",
                   help="with --wall-dump: mesh K (the dump's first id) is the wall SPEC (default: each contact's "
                   "wall from its normal, along an axis)")
    q.add_argument("--wall-fix", action="append", metavar="ID=SPEC",
                   help="with --format lammps: the atom dump's f_ID[1..7] are the contacts of 'fix ID ... "
                   "wall/gran ... contacts' (SPEC as --wall-type, or an axis, e.g. z, for planes at both ends)")
    _Options.units(q, "with --format: ")
    q.set_defaults(func=cmd_analyze)


def _parser_rgg(sub):
    q = sub.add_parser("rgg", help="random geometric graphs through the same analysis",
                       description="Generate COUNT random geometric graphs of size L (units of the connection "
                       "distance; density 0.6363, mean degree 6) and write the same files as 'analyze'.")
    q.add_argument("--size", type=float, required=True, metavar="L", help="side of the square in units of R")
    q.add_argument("--count", type=_positive_int, required=True, metavar="N", help="number of graphs")
    _Options.out(q)
    q.add_argument("--save-states", action="store_true", help="also write every graph as DIR/states/*.npz")
    q.add_argument("--rho", type=float, default=0.6363, help="number density (default 0.6363)")
    q.add_argument("--k-mean", type=float, default=6.0, help="mean degree rho pi R^2 (default 6)")
    _Options.ensemble(q)
    q.set_defaults(func=cmd_rgg)


def _parser_fss(sub):
    from .stats.ensemble_size import min_configurations

    q = sub.add_parser("fss", help="finite-size scaling over several analyze/rgg output directories",
                       description="Each DIR is one system size (its L in DIR/run.json). Writes fss.json "
                       "(r_c, r_c_ci, nu, nu_ci, gamma_over_nu, its CI, per-L table), fss_table.csv and "
                       "collapse figures.")
    q.add_argument("dirs", nargs="+", metavar="DIR", help="output directories of 'analyze' or 'rgg'")
    _Options.out(q)
    q.add_argument("--conf", type=float, default=0.95, help="confidence level (default 0.95)")
    q.add_argument("--n-boot", type=int, default=1000, help="bootstrap resamples over configurations (default 1000; 0: none)")
    q.add_argument("--seed", type=int, default=0, help="bootstrap seed")
    q.add_argument("--min-configurations", type=_int_at_least_0, default=None, metavar="N",
                   help="warn for each size with fewer configurations than N (default: the measured "
                   f"minimum, max({min_configurations()}, (Delta/0.01)^2) at the size's width Delta; "
                   "see docs/ensemble-size.md; 0: never)")
    _Options.quiet(q)
    q.set_defaults(func=cmd_fss)


def _parser_force_perc(sub):
    q = sub.add_parser("force-perc", help="force percolation P_F(F) and r_m(F)",
                       description="For force cuts F (units of <F_n>): the fraction of states whose "
                       "subnetwork F_n >= F spans (P_F) and the maximal linearity r_m of a spanning path. "
                       "Writes DIR/forceperc.csv and DIR/force_percolation.png.")
    _Options.states(q)
    q.add_argument("--F-max", type=float, default=3.0, help="largest force cut (default 3)")
    q.add_argument("--F-step", type=float, default=0.05, help="force cut step (default 0.05)")
    _Options.weight(q, ", cut in units of <dfn>")
    _Options.jobs(q)
    _Options.quiet(q)
    q.set_defaults(func=cmd_force_perc)


def _parser_convert(sub):
    q = sub.add_parser("convert", help="LAMMPS, LIGGGHTS, MercuryDPM or YADE VTK output to a state file",
                       description="Read one configuration written by another program into a granperc state: "
                       "LAMMPS atom + contact dumps (docs/lammps.md), LIGGGHTS atom dump + compute pair/gran/local "
                       "dump, MercuryDPM .data + .fstat, YADE VTKRecorder spheres .vtu + intrs .vtp "
                       "(docs/formats.md).")
    q.add_argument("inputs", nargs="+", metavar="FILE",
                   help="ATOMDUMP CONTACTDUMP (lammps, liggghts: in this order), NAME.data NAME.fstat (mercury), "
                   "SPHERES.vtu INTRS.vtp (yade-vtk)")
    _Options.out(q, metavar="STATE.npz", help="state file to write")
    q.add_argument("--format", default=None, choices=("lammps", "liggghts", "mercury", "yade-vtk"),
                   help="input format (default: from the file names: .data+.fstat mercury, .vtu+.vtp yade-vtk, "
                   "'liggghts' in a name liggghts, else lammps)")
    q.add_argument("--wall-type", action="append", metavar="T=SPEC",
                   help="T is a wall: SPEC = AXIS SIDE (y-, x+, ...) or NAME:AXIS SIDE; repeatable. T = atom type "
                   "(lammps, liggghts), species or -k for the fstat's wall j = -k (mercury: --wall-type=-1=z-), "
                   "value of --wall-field (yade-vtk)")
    q.add_argument("--keywords", default=None, metavar="KW,...",
                   help="liggghts: keywords of compute pair/gran/local (default pos,id,force,force_normal,"
                   "force_tangential,contactPoint)")
    q.add_argument("--history", type=int, default=None, help="liggghts: number of history values, with 'history'")
    q.add_argument("--attractive", default=None, choices=("keep", "drop", "refuse"),
                   help="liggghts: contacts with an attractive normal force (default keep, |Fn|)")
    q.add_argument("--periodic", default=None, metavar="AXES", help="mercury: periodic axes, e.g. x or xy")
    q.add_argument("--time", type=float, default=None, help="mercury: snapshot time (default: the last)")
    q.add_argument("--wall-field", default=None, metavar="NAME",
                   help="yade-vtk: sphere array naming walls for --wall-type (default clumpId; or mask, id)")
    q.add_argument("--perc-axes", default=None, help="percolation axes, e.g. y or xy (default: axes walled on both sides)")
    q.add_argument("--dim", type=int, choices=(2, 3), default=None, help="2 or 3 (default: 2 if all z are equal)")
    q.add_argument("--timestep", type=int, default=None, help="snapshot to read (default: the last)")
    q.add_argument("--contact-columns", default=None, metavar="ROLE=COL,...",
                   help="map contact columns, e.g. id1=c_pl[1],id2=c_pl[2],fn=c_pf[1] (names or 1-based numbers)")
    q.add_argument("--wall-force", action="append", metavar="ID=SPEC",
                   help="liggghts: the atom dump's f_force_ID[1..3] are the wall forces of the primitive "
                   "'fix ID ... wall/gran ... store_force yes'; SPEC as --wall-type, NAME:z-@POS also gives the "
                   "plane's coordinate (input units); repeatable")
    q.add_argument("--wall-dump", default=None, metavar="FILE",
                   help="liggghts: a dump local of compute wall/gran/local (mesh walls) of the same step")
    q.add_argument("--wall-keywords", default=None, metavar="KW,...",
                   help="liggghts: keywords of the compute wall/gran/local (default: --keywords)")
    q.add_argument("--wall-mesh", action="append", metavar="K=SPEC",
                   help="liggghts: mesh K (the wall dump's first id) is the wall SPEC (default: each contact's wall "
                   "from its normal, which must lie along an axis)")
    q.add_argument("--wall-fix", action="append", metavar="ID=SPEC",
                   help="lammps: the atom dump's f_ID[1..7] are the contacts of 'fix ID ... wall/gran ... contacts' "
                   "(LAMMPS 2020 and later); SPEC as --wall-type, or an axis (z) for planes at both ends; repeatable")
    _Options.units(q)
    q.add_argument("--gravity", default=None, metavar="GX,GY,GZ", help="gravity vector (default none)")
    _Options.quiet(q)
    q.set_defaults(func=cmd_convert)


def _parser_info(sub):
    q = sub.add_parser("info", help="summary of a state file",
                       description="Print counts, walls, box, periodic axes and metadata of a state.")
    q.add_argument("state", metavar="STATE")
    q.set_defaults(func=cmd_info)


def _parser_packing(sub):
    q = sub.add_parser("packing", help="solid fraction, coordination (rattlers excluded) and contact pressure "
                       "of states",
                       description="Area (2D) or volume (3D) fraction between the walls, mean coordination "
                       "number of the non-rattler grains (rattlers removed iteratively) and the mean pressure "
                       "the contact network carries (Love-Weber, granperc.analysis.stress), per state and as mean, "
                       "standard deviation and standard error (docs/method.md).")
    _Options.states(q, out_required=False,
                    out_help="also write DIR/packing.csv, DIR/packing_summary.csv and DIR/run.json")
    q.add_argument("--min-contacts", type=_positive_int, default=2,
                   help="a grain with fewer force-bearing contacts is a rattler (default 2, frictional)")
    _Options.quiet(q)
    q.set_defaults(func=cmd_packing)


def _parser_compare_chains(sub):
    q = sub.add_parser("compare-chains", help="force chains three ways: spanning linearity clusters, strong network, "
                       "Peters et al. chains",
                       description="For each state: the contacts of the spanning clusters of G(r) at r_span (and at "
                       "--r-c), their wall-to-wall paths, the strong network F_n >= F_c <F_n> at the force-percolation "
                       "threshold F_c, and the classical force chains of Peters et al., Phys. Rev. E 72, 041307 (2005); "
                       "their overlaps (fractions, Jaccard indices) and orientations (docs/method.md, 5d). Writes "
                       "DIR/compare_chains.csv (one row per state), DIR/compare_chains_summary.csv (mean and standard "
                       "error over the states), DIR/orientation.csv, DIR/compare_chains.png (the first state, 2D) and "
                       "DIR/run.json.")
    _Options.states(q)
    q.add_argument("--r-c", type=float, default=None, metavar="R",
                   help="also compare the spanning clusters at this linearity (e.g. the ensemble's r_c)")
    q.add_argument("--F", type=float, default=None, metavar="F",
                   help="force cut of the strong network in units of <F_n> (default: each state's F_c)")
    q.add_argument("--threshold", type=_positive_float, default=1.0,
                   help="a grain is highly stressed at major principal stress >= THRESHOLD x the mean (default 1)")
    q.add_argument("--angle", type=float, default=45.0,
                   help="largest angle, degrees, between the major stress axis and a chain link (default 45)")
    q.add_argument("--min-length", type=_positive_int, default=3, help="fewest grains of a chain (default 3)")
    q.add_argument("--mean-over", choices=("all", "loaded"), default="all",
                   help="grains the mean major stress is taken over (default all; loaded: with a contact)")
    q.add_argument("--contacts", choices=("grain", "all"), default="grain",
                   help="contacts the overlaps count: grain-grain (default) or all, wall contacts included")
    _Options.jobs(q)
    _Options.quiet(q)
    q.set_defaults(func=cmd_compare_chains)


def _parser_demo(sub):
    q = sub.add_parser("demo", help="a small end-to-end run (RGG ensembles + finite-size scaling)",
                       description="Random geometric graphs at a few small sizes through 'rgg' and 'fss' "
                       "(under a minute).")
    _Options.out(q)
    q.add_argument("--sizes", type=float, nargs="+", default=[10.0, 20.0, 40.0], help="system sizes (default 10 20 40)")
    q.add_argument("--count", type=_positive_int, default=40, help="graphs per size (default 40)")
    q.add_argument("--seed", type=int, default=0)
    _Options.jobs(q)
    q.set_defaults(func=cmd_demo)


def _parser_export(sub):
    from .export import FORMATS  # imports no vtk/gsd until a file is written

    q = sub.add_parser(
        "export", help="write states with their linearity clusters for ParaView, OVITO, LAMMPS tools or CSV",
        description="Write each state with its clusters at linearity R (default: the state's r_span) as VTK "
        "PolyData (.vtp, plus states.pvd for several), GSD with bonds, a LAMMPS atom dump + local dump of "
        "the contacts, or CSV tables, into DIR, with DIR/run.json (docs/viewers.md).")
    _Options.states(q)
    q.add_argument("--format", type=name_list(FORMATS), default=["vtk"], metavar="FMT",
                   help=f"{', '.join(FORMATS)}, a comma-separated list or 'all' (default vtk)")
    q.add_argument("--r", type=linearity, default=None, metavar="R",
                   help="linearity of the cluster columns, in [0, 1] (default: each state's r_span)")
    _Options.weight(q)
    _Options.quiet(q)
    q.set_defaults(func=cmd_export)


def build_parser():
    """The argparse parser of the ``granperc`` command."""
    p = _Parser(prog="granperc", description="Linearity percolation of granular contact networks "
                "(Krishnaraj & Nott, PRL 124, 198002 (2020)). See docs/cli.md.")
    p.add_argument("--version", action="version", version=f"granperc {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for add in (_parser_analyze, _parser_rgg, _parser_fss, _parser_force_perc, _parser_convert, _parser_info,
                _parser_packing, _parser_compare_chains, _parser_demo, _parser_export):
        add(sub)
    from .render import add_parser as add_render_parser  # imports no matplotlib until a picture is drawn

    add_render_parser(sub, _Options)
    from .campaign.command import add_parser as add_campaign_parser  # imports no dask until a campaign runs

    add_campaign_parser(sub, _Options)
    return p


def main(argv=None):
    """Entry point of the ``granperc`` console script; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "command", None):
        parser.print_help(sys.stderr)
        return EXIT_BAD_INPUT
    args.prog = f"granperc {args.command}"
    try:
        return args.func(args)
    except GranpercError as exc:
        sys.stderr.write(f"{args.prog}: error: {_one_line(exc)}\n")
        return EXIT_BAD_INPUT
    except BrokenPipeError:
        # the reader of our output stopped (``| head``): not an error; stdout goes to /dev/null so that the
        # interpreter's final flush does not fail again, and the status is that of a SIGPIPE end
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 128 + 13
    except (OSError, MemoryError) as exc:
        sys.stderr.write(f"{args.prog}: error: {_os_error_line(exc)}\n")
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        sys.stderr.write(f"{args.prog}: interrupted\n")
        return 130
    except Exception as exc:  # an internal bug: one line, traceback on request
        if os.environ.get("GRANPERC_DEBUG"):
            raise
        sys.stderr.write(f"{args.prog}: internal error: {type(exc).__name__}: {_one_line(exc)} "
                         "(set GRANPERC_DEBUG=1 for the traceback)\n")
        return EXIT_INTERNAL


def _one_line(exc):
    return " ".join(str(exc).split()) or type(exc).__name__


def _os_error_line(exc):
    """An OSError as ``FILE: reason`` (or its reason alone), without Python's ``[Errno N]`` prefix."""
    if isinstance(exc, OSError) and exc.strerror:
        names = [f for f in (exc.filename, exc.filename2) if f is not None]
        return _one_line(": ".join([*map(str, names), exc.strerror]))
    return _one_line(exc)


if __name__ == "__main__":
    sys.exit(main())
