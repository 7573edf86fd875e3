"""The ``granperc`` command: analysis of saved states from the shell (``docs/cli.md``).

Commands: ``analyze``, ``fss``, ``rgg``, ``force-perc``, ``convert``,
``info``, ``demo``. Every command has ``--help``. Bad input (missing or
malformed files, undefined statistics, bad options) ends with a one-line
``granperc <command>: error: ...`` on stderr and exit status 2, never a
traceback; an unexpected internal failure exits 1 (set ``GRANPERC_DEBUG=1``
for its traceback). Every output directory gets ``run.json``: the command
line, the granperc version, the input files with their sha1, and the date.
"""

from __future__ import annotations

import argparse
import datetime
import functools
import hashlib
import json
import math
import os
import platform
import shlex
import sys
import time

import numpy as np

from ._version import __version__
from .errors import GranpercError
from .outputs import ResultDir, atomic_write_text
from .state import json_default  # numpy scalars/arrays in JSON, as in state files' meta

#: Default --spanning-sample; equal to granperc.clusters.SPANNING_SAMPLE_DEFAULT
#: (tested), repeated so that the CLI starts without importing numba.
SPANNING_SAMPLE_DEFAULT = 64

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
def _sha1(path, block=1 << 20):
    h = hashlib.sha1()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(block), b""):
            h.update(chunk)
    return h.hexdigest()


def _inputs(paths):
    out = []
    for p in paths:
        entry = {"path": os.path.abspath(p)}
        if os.path.isfile(p):
            entry.update(sha1=_sha1(p), bytes=os.path.getsize(p))
        out.append(entry)
    return out


def write_run_json(outdir, inputs=(), **extra):
    """Write ``outdir/run.json`` (command line, version, inputs with sha1, date, extra keys)."""
    info = {
        "command": " ".join(shlex.quote(a) for a in ["granperc"] + sys.argv[1:]),
        "argv": sys.argv[1:],
        "granperc_version": __version__,
        "python": platform.python_version(),
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "cwd": os.getcwd(),
        "inputs": _inputs(inputs),
    }
    info.update(extra)
    path = os.path.join(outdir, "run.json")
    try:
        text = json.dumps(info, indent=2, sort_keys=False, default=json_default, allow_nan=False) + "\n"
    except ValueError as exc:  # a NaN or inf would make invalid JSON
        raise GranpercError(f"run.json: a recorded value is not finite ({exc})") from None
    return atomic_write_text(path, text)


def _check_outdir(path):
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


def _r_grid(step):
    if not (isinstance(step, float) and math.isfinite(step) and 0 < step <= 1):
        raise CLIError(f"--r-step must be a number in (0, 1], got {step}")
    n = int(math.floor(1.0 / step + 1e-9))
    return np.round(np.arange(n + 1) * step, 10)


def _seed_fraction(text):
    if text == "all":
        return "all"
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number in (0, 1] or 'all', got {text!r}") from None
    if not 0 < v <= 1:
        raise argparse.ArgumentTypeError(f"must lie in (0, 1] (or be 'all'), got {text!r}")
    return v


def _int_at_least(text, low, expected):
    """int(text) if it is >= low, else ArgumentTypeError "must be <expected>, got 'text'"."""
    try:
        v = int(text)
    except ValueError:
        v = None
    if v is None or v < low:
        raise argparse.ArgumentTypeError(f"must be {expected}, got {text!r}")
    return v


def _positive_int(text):
    return _int_at_least(text, 1, "a positive integer")


def _int_or_all(text):
    if text == "all":
        return "all"
    return _int_at_least(text, 0, "an integer >= 0 or 'all'")


def _int_at_least_0(text):
    return _int_at_least(text, 0, "an integer >= 0")


def _positive_float(text):
    """float(text) if it is finite and > 0, else ArgumentTypeError."""
    try:
        v = float(text)
    except ValueError:
        v = None
    if v is None or not math.isfinite(v) or v <= 0:
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text!r}")
    return v


def _min_configurations():
    from .ensemble_size import min_configurations

    return min_configurations()


def _check_files(paths, what="state file"):
    for p in paths:
        if not os.path.exists(p):
            raise CLIError(f"{p}: no such {what} (no such file or directory)")
        if os.path.isdir(p):
            raise CLIError(f"{p}: is a directory, expected a {what}")


def _warn(prog, msg):
    sys.stderr.write(f"{prog}: warning: {msg}\n")


# ----------------------------------------------------------------- ensemble
def _write_ensemble(outdir, ens, prog):
    """rspan.csv, curves.csv and the PNG figures of one ensemble."""
    from . import plot

    ens.rspan.to_csv(os.path.join(outdir, "rspan.csv"), index=False)
    ens.curves.to_csv(os.path.join(outdir, "curves.csv"), index=False)
    figures = ["P.png"]
    plot.savefig(plot.plot_P(ens.curves), os.path.join(outdir, "P.png"))
    if ens.clusters:
        labels = {"S": "mean cluster size S", "Fbar": r"mean cluster force $\bar F_n$",
                  "Rg": r"radius of gyration $R_g$", "N": "fraction of grains in clusters N"}
        for k, lab in labels.items():
            if k == "S":
                ax = plot.plot_S(ens.curves)
            else:
                ax = plot.plot_curve(ens.curves["r"], ens.curves[k], ens.curves[k + "_se"], ylabel=lab)
            plot.savefig(ax, os.path.join(outdir, f"{k}.png"))
            figures.append(f"{k}.png")
    for name, why in ens.skipped:
        _warn(prog, f"skipped {name}: {why}")
    return figures


def _system_size(ens):
    """L of an ensemble: each state's meta 'L' (or meta params 'L'), else its box size along its first percolation axis."""
    vals = []
    for res in ens.used_results:
        L = res.get("meta_L")
        if L is None:
            L = res["box"][res["perc_axes"][0]]
        vals.append(float(L))
    return float(np.mean(vals)), vals


def _ensemble_analysis(args, **extra):
    """EnsembleAnalysis set up from the options that ``ensemble_options`` adds (see build_parser)."""
    from .ensemble import EnsembleAnalysis

    return EnsembleAnalysis(r=_r_grid(args.r_step), seed_fraction=args.seed_fraction, seed=args.seed,
                            jobs=args.jobs, clusters=not args.no_clusters,
                            spanning_sample=args.spanning_sample, **extra)


def _screen(args):
    """Screen the input states (granperc.ensemble.screen_states): duplicates warned, mixed sizes refused."""
    from .ensemble import screen_states

    _check_files(args.states)
    scr = screen_states(args.states, strict=args.strict, allow_partial=args.allow_partial)
    for group in scr.duplicates:
        _warn(args.prog, f"the same state is given {len(group)} times (identical files: "
              f"{', '.join(group[:3])}{', ...' if len(group) > 3 else ''}); each copy counts as a configuration")
    if getattr(args, "L", "absent") is None:
        rec = scr.recorded_sizes()
        if len(rec) > 1:
            raise CLIError(f"the states are of {len(rec)} different system sizes (metadata L = "
                           f"{', '.join(f'{v:g}' for v in rec[:6])}{', ...' if len(rec) > 6 else ''}): analyse each "
                           "size on its own, or give --L to record one size for all")
        spread = scr.box_size_spread()
        if spread and spread[1] > 1.1 * spread[0]:
            _warn(args.prog, f"the box sizes along the percolation axis differ from {spread[0]:.4g} to "
                  f"{spread[1]:.4g} (states without a recorded L): is this one system size? (--L records one)")
    return scr


def cmd_analyze(args):
    _screen(args)
    with ResultDir(args.out, args.prog).check() as rd:
        t0 = time.perf_counter()
        ens = _ensemble_analysis(args, weight=args.weight, strict=args.strict,
                                 allow_partial=args.allow_partial).compute(args.states)
        out = rd.tmp
        figures = _write_ensemble(out, ens, args.prog)
        L, L_values = _system_size(ens)
        source = "meta L / box size along the percolation axis"
        if args.L is not None:
            L, source = args.L, "--L"
        write_run_json(out, args.states, L=L, L_source=source, L_values=sorted(set(L_values)),
                       n_states=ens.n_states, n_used=ens.n_used, n_skipped=len(ens.skipped),
                       n_nonperc=ens.n_nonperc, seed_fraction=args.seed_fraction, seed=args.seed,
                       r_step=args.r_step, weight=args.weight, figures=figures,
                       skipped=[{"state": n, "why": w} for n, w in ens.skipped],
                       wall_time_s=round(time.perf_counter() - t0, 3))
    out = rd.path
    print(f"analysed {ens.n_used} of {ens.n_states} state(s) -> {out}/rspan.csv, curves.csv, "
          f"{len(figures)} figure(s)")
    if ens.jammed:
        from .stress import JAM_RATIO
        names = ", ".join(f"{os.path.basename(str(n))} ({100 * p:.0f}%)" for n, p in ens.jammed[:5])
        print(f"warning: {len(ens.jammed)} state(s) whose contact network carries less than "
              f"{100 * JAM_RATIO:.0f}% of the wall stress (metadata p_contact; walls jammed at a corner, "
              f"docs/method.md 5c): {names}{', ...' if len(ens.jammed) > 5 else ''}", file=sys.stderr)
    return 0


def cmd_rgg(args):
    if not (math.isfinite(args.size) and args.size > 2):
        raise CLIError(f"--size must be a number > 2 (units of the connection distance), got {args.size:g}")
    with ResultDir(args.out, args.prog).check() as rd:
        _rgg_into(args, rd.tmp)
    print(f"{args.count} random geometric graph(s) at L = {args.size:g} -> {rd.path}")
    return 0


def _rgg_into(args, out):
    """The work of cmd_rgg, written into ``out``."""
    from .rgg import random_geometric_graph, rgg_count

    t0 = time.perf_counter()
    seeds = [args.seed + i for i in range(args.count)]
    names = [f"rgg_L{args.size:g}_s{s}" for s in seeds]
    if args.save_states:
        sdir = _outdir(os.path.join(out, "states"))
        sources = []
        for s, nm in zip(seeds, names):
            st = random_geometric_graph(args.size, seed=s, rho=args.rho, k_mean=args.k_mean)
            sources.append(st.save(os.path.join(sdir, nm + ".npz")))
    else:
        sources = [functools.partial(random_geometric_graph, args.size, seed=s, rho=args.rho, k_mean=args.k_mean)
                   for s in seeds]
    ens = _ensemble_analysis(args).compute(sources, names=names)
    figures = _write_ensemble(out, ens, args.prog)
    write_run_json(out, [], L=args.size, L_source="--size", n_states=ens.n_states, n_used=ens.n_used,
                   n_skipped=len(ens.skipped), n_nonperc=ens.n_nonperc, seeds=[seeds[0], seeds[-1]],
                   n_points=rgg_count(args.size, args.rho, args.k_mean), rho=args.rho, k_mean=args.k_mean,
                   seed_fraction=args.seed_fraction, r_step=args.r_step, figures=figures,
                   wall_time_s=round(time.perf_counter() - t0, 3))


def cmd_fss(args):
    from . import plot
    from .fss import FiniteSizeScaling, load_size_dir

    data = [load_size_dir(d) for d in args.dirs]
    sizes = [d["L"] for d in data]
    if len(set(sizes)) != len(sizes):
        raise CLIError(f"two input directories have the same system size L (sizes: {sizes})")
    r = data[0]["r"]
    for d in data[1:]:
        if len(d["r"]) != len(r) or not np.allclose(d["r"], r):
            raise CLIError(f"{d['path']}: its r grid differs from that of {data[0]['path']}")
    S = [d["S"] for d in data] if all(d["S"] is not None for d in data) else None
    rd = ResultDir(args.out, args.prog).check()
    import warnings

    from .ensemble_size import EnsembleSizeWarning
    from .fss import DegenerateBootstrapWarning

    # warnings of the computation are recorded, then printed after the recording block (one
    # re-emitted inside it would append to the list being read): one 'warning:' line each, once
    caught = []
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", EnsembleSizeWarning)
            warnings.simplefilter("always", DegenerateBootstrapWarning)
            f = FiniteSizeScaling(conf=args.conf, n_boot=args.n_boot, seed=args.seed,
                                  min_configurations=args.min_configurations).compute(
                sizes, [d["r_span"] for d in data], r=r, P=[d["P"] for d in data], S=S)
    except GranpercError as exc:
        # an error about one size names that size's input directory, any other all the inputs
        where = {d["L"]: d["path"] for d in data}.get(getattr(exc, "size", None))
        raise GranpercError(f"{where or ', '.join(d['path'] for d in data)}: {exc}") from None
    finally:
        seen = set()
        for w in caught:
            own = issubclass(w.category, (EnsembleSizeWarning, DegenerateBootstrapWarning))
            msg = " ".join((str(w.message) if own else f"{w.category.__name__}: {w.message}").split())
            if msg not in seen:
                seen.add(msg)
                _warn(args.prog, msg)
    with rd:
        out = rd.tmp
        res = f.to_dict()
        res["inputs"] = [d["path"] for d in data]
        with open(os.path.join(out, "fss.json"), "w") as fh:
            json.dump(res, fh, indent=2)
            fh.write("\n")
        f.table.to_csv(os.path.join(out, "fss_table.csv"), index=False)
        figures = []
        ax = None
        for L, P in zip(f.sizes, f.P):
            ax = plot.plot_curve(r, P, ax=ax, label=f"L = {L:g}", ylabel="percolation probability P")
        plot.savefig(ax, os.path.join(out, "P_vs_r.png"))
        figures.append("P_vs_r.png")
        cp = f.collapse_P()
        xs = np.concatenate([x[(y > 0.005) & (y < 0.995) & np.isfinite(x)] for x, y in cp])
        xlim = None
        if len(xs) and np.ptp(xs) > 0:
            pad = 0.5 * np.ptp(xs)
            xlim = (float(xs.min() - pad), float(xs.max() + pad))
        plot.savefig(plot.plot_collapse(cp, f.sizes, ylabel="P", xlim=xlim), os.path.join(out, "collapse_P.png"))
        figures.append("collapse_P.png")
        if S is not None and np.isfinite(f.gamma_over_nu):
            plot.savefig(plot.plot_collapse(f.collapse_S(), f.sizes, ylabel=r"$S\,L^{-\gamma/\nu}$", logy=True),
                         os.path.join(out, "collapse_S.png"))
            figures.append("collapse_S.png")
        runs = [os.path.join(d, "run.json") for d in args.dirs]
        write_run_json(out, runs + [os.path.join(d, "rspan.csv") for d in args.dirs], figures=figures,
                       sizes=sorted(sizes))
    ci = res["nu_ci"]
    print(f"r_c = {f.r_c:.4f} [{res['r_c_ci'][0]}, {res['r_c_ci'][1]}], nu = {f.nu:.3f} [{ci[0]}, {ci[1]}], "
          f"gamma/nu = {f.gamma_over_nu:.3f} -> {rd.path}/fss.json")
    return 0


def _force_one(path, F, weight="fn", strict=False, allow_partial=False):
    from .ensemble import load_checked
    from .forceperc import ForcePercolation
    from .errors import UndefinedError

    st, why = load_checked(path, strict=strict, allow_partial=allow_partial)
    if st is None:
        return path, None, None, why
    try:
        fp = ForcePercolation(F=F, weight=weight).compute(st)
    except UndefinedError as exc:
        return path, None, None, str(exc)
    return path, fp.percolates.copy(), fp.r_m.copy(), ""


def cmd_force_perc(args):
    from .progress import Progress

    if not (args.F_step > 0 and args.F_max >= 0 and math.isfinite(args.F_step) and math.isfinite(args.F_max)):
        raise CLIError("--F-step must be > 0 and --F-max >= 0")
    if args.F_max / args.F_step > 1e6:
        raise CLIError(f"--F-max / --F-step = {args.F_max / args.F_step:.3g} force cuts: at most 1e6")
    _screen(args)
    F = np.round(np.arange(0.0, args.F_max + 1e-9, args.F_step), 10)
    rd = ResultDir(args.out, args.prog).check()
    results = [None] * len(args.states)
    bar = Progress(len(args.states), desc="states")
    try:
        if args.jobs == 1 or len(args.states) == 1:
            for i, p in enumerate(args.states):
                results[i] = _force_one(p, F, args.weight, args.strict, args.allow_partial)
                bar.update()
        else:
            from concurrent.futures import ProcessPoolExecutor

            with ProcessPoolExecutor(max_workers=min(args.jobs, len(args.states))) as ex:
                n = len(args.states)
                for i, res in enumerate(ex.map(_force_one, args.states, [F] * n, [args.weight] * n,
                                               [args.strict] * n, [args.allow_partial] * n)):
                    results[i] = res
                    bar.update()
    finally:
        bar.close()
    used = [r for r in results if r[1] is not None]
    if not used:
        raise GranpercError(f"no state could be analysed ({results[0][0]}: {results[0][3]})")
    for p, _, _, why in results:
        if why:
            _warn(args.prog, f"skipped {p}: {why}")
    with rd:
        _force_write(args, rd.tmp, F, results, used)
    print(f"force percolation of {len(used)} of {len(results)} state(s) -> {rd.path}/forceperc.csv")
    return 0


def _force_write(args, out, F, results, used):
    """forceperc.csv, the figure and run.json of cmd_force_perc, written into ``out``."""
    import pandas as pd

    from . import plot

    perc = np.array([u[1] for u in used], dtype=np.float64)
    rm = np.array([u[2] for u in used], dtype=np.float64)
    n = len(used)
    P = perc.mean(axis=0)
    cnt = np.count_nonzero(np.isfinite(rm), axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        rm_mean = np.where(cnt > 0, np.nansum(rm, axis=0) / np.maximum(cnt, 1), np.nan)
        dev = np.where(np.isfinite(rm), rm - rm_mean, 0.0)
        rm_se = np.where(cnt > 1, np.sqrt(np.sum(dev ** 2, axis=0) / np.maximum(cnt - 1, 1) / np.maximum(cnt, 1)),
                         np.nan)
    table = pd.DataFrame({"F": F, "P_F": P, "P_F_se": np.sqrt(P * (1 - P) / n), "r_m": rm_mean,
                          "r_m_se": rm_se, "n_r_m": cnt, "n": n})
    table.to_csv(os.path.join(out, "forceperc.csv"), index=False)
    ax = plot.plot_force_percolation(F, table["P_F"], table["r_m"], P_F_se=table["P_F_se"], r_m_se=table["r_m_se"])
    plot.savefig(ax, os.path.join(out, "force_percolation.png"))
    write_run_json(out, args.states, n_states=len(results), n_used=n, F_max=args.F_max, F_step=args.F_step,
                   weight=args.weight, skipped=[{"state": p, "why": w} for p, _, _, w in results if w],
                   figures=["force_percolation.png"])


def _parse_wall_types(items):
    out = {}
    for item in items or []:
        if "=" not in item:
            raise CLIError(f"--wall-type {item!r}: expected TYPE=SPEC, e.g. 2=y- or 3=top:y+")
        t, spec = item.split("=", 1)
        try:
            out[int(t)] = spec
        except ValueError:
            raise CLIError(f"--wall-type {item!r}: atom type {t!r} is not an integer") from None
    return out


def _parse_columns(text):
    if not text:
        return None
    out = {}
    for part in text.split(","):
        if "=" not in part:
            raise CLIError(f"--contact-columns {text!r}: expected ROLE=COLUMN pairs, e.g. id1=c_pl[1],id2=c_pl[2],fn=c_pf[1]")
        k, v = part.split("=", 1)
        out[k.strip()] = v.strip()
    return out


def cmd_convert(args):
    from .lammps import read_lammps

    _check_files([args.atom_dump, args.contact_dump], what="LAMMPS dump")
    gravity = (0.0, 0.0, 0.0)
    if args.gravity:
        try:
            gravity = tuple(float(v) for v in args.gravity.split(","))
        except ValueError:
            raise CLIError(f"--gravity {args.gravity!r}: expected three numbers gx,gy,gz") from None
        if len(gravity) != 3:
            raise CLIError(f"--gravity {args.gravity!r}: expected three numbers gx,gy,gz")
    prov = {"command": " ".join(shlex.quote(a) for a in ["granperc"] + sys.argv[1:]),
            "granperc_version": __version__,
            "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
            "inputs": _inputs([args.atom_dump, args.contact_dump])}
    st = read_lammps(args.atom_dump, args.contact_dump, wall_types=_parse_wall_types(args.wall_type),
                     perc_axes=args.perc_axes, dim=args.dim, columns=_parse_columns(args.contact_columns),
                     timestep=args.timestep, gravity=gravity, boundary_width=args.boundary_width,
                     meta={"provenance": prov})
    if not args.out.endswith(".npz"):
        raise CLIError(f"-o {args.out!r}: the state file name must end in .npz")
    d = os.path.dirname(os.path.abspath(args.out))
    if not os.path.isdir(d):
        raise CLIError(f"-o {args.out}: directory {d} does not exist")
    path = st.save(args.out)
    print(f"{st.n_particles} particles ({st.n_grains} grains), {st.n_contacts} contacts, "
          f"{len(st.walls)} wall(s) -> {path}")
    return 0


def cmd_info(args):
    from .state import AXIS_NAMES, load_state

    st = load_state(args.state)
    ci = st.contact_index() if st.n_contacts else np.zeros((0, 2), dtype=int)
    ww = int(np.count_nonzero((st.wall[ci[:, 0]] >= 0) & (st.wall[ci[:, 1]] >= 0))) if st.n_contacts else 0
    z = 2.0 * st.n_contacts / max(st.n_particles, 1)
    lines = [
        f"state      {args.state}",
        f"dim        {st.dim}",
        f"particles  {st.n_particles} ({st.n_grains} grains, {st.n_particles - st.n_grains} wall particles)",
        f"contacts   {st.n_contacts} ({ww} wall-wall), mean contacts per particle {z:.3f}",
        f"fn         mean {np.mean(st.fn):.6g}, max {np.max(st.fn):.6g}" if st.n_contacts else "fn         (no contacts)",
        f"box        lo {np.round(st.box_lo, 6).tolist()}  hi {np.round(st.box_hi, 6).tolist()}",
        f"periodic   {''.join(a for a, p in zip(AXIS_NAMES, st.periodic) if p) or 'none'}",
        f"perc axes  {''.join(AXIS_NAMES[a] for a in st.perc_axes)}",
        f"gravity    {st.gravity.tolist()}",
        f"boundary   width {st.boundary_width:g}",
        "walls      " + (", ".join(f"{w.name} ({AXIS_NAMES[w.axis]}{'-' if w.side < 0 else '+'}, "
                                   f"{int(np.count_nonzero(st.wall == k))} particles)"
                                   for k, w in enumerate(st.walls)) or "none"),
        f"dfn        {'yes' if st.dfn is not None else 'no'}; force {'yes' if st.force is not None else 'no'}",
        "meta       " + json.dumps(st.meta, sort_keys=True, default=json_default)[:2000],
    ]
    print("\n".join(lines))
    return 0


def cmd_packing(args):
    """Solid fraction, coordination (rattlers excluded) and contact pressure of each state, then mean and
    spread."""
    import pandas as pd

    from .packing import PackingStats
    from .stress import ContactStress

    from .ensemble import load_checked

    _screen(args)
    rd = ResultDir(args.out, args.prog).check() if args.out else None
    ps = PackingStats(min_contacts=args.min_contacts)
    rows, skipped = [], []
    for path in args.states:
        st, why = load_checked(path, strict=args.strict, allow_partial=args.allow_partial)
        if st is None:
            skipped.append((path, why))
            _warn(args.prog, f"skipped {path}: {why}")
            continue
        row = {"state": path}
        row.update(ps.compute(st).as_dict())
        row["pressure"] = ContactStress().compute(st).pressure
        rows.append(row)
    if not rows:
        raise GranpercError(f"no state could be read ({skipped[0][0]}: {skipped[0][1]})")
    df = pd.DataFrame(rows, columns=["state", "n_grains", "fraction", "z", "z_all", "rattler_fraction",
                                     "pressure"])
    num = df.drop(columns="state")
    summary = pd.DataFrame({"mean": num.mean(), "sd": num.std(ddof=1), "se": num.std(ddof=1) / np.sqrt(len(df))})
    if rd is not None:
        with rd:
            df.to_csv(os.path.join(rd.tmp, "packing.csv"), index=False)
            summary.to_csv(os.path.join(rd.tmp, "packing_summary.csv"), index_label="quantity")
            write_run_json(rd.tmp, inputs=args.states, min_contacts=args.min_contacts,
                           skipped=[{"state": p, "why": w} for p, w in skipped])
    with pd.option_context("display.width", 200, "display.max_colwidth", 60):
        print(df.to_string(index=False))
        print(f"\n{len(df)} state(s); mean, sample standard deviation and standard error "
              f"(rattlers: < {args.min_contacts} force-bearing contacts):")
        print(summary.to_string(float_format=lambda v: f"{v:.4g}"))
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
def build_parser():
    """The argparse parser of the ``granperc`` command."""
    p = _Parser(prog="granperc", description="Linearity percolation of granular contact networks "
                "(Krishnaraj & Nott, PRL 124, 198002 (2020)). See docs/cli.md.")
    p.add_argument("--version", action="version", version=f"granperc {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    def input_options(q):  # read by _screen and the skip-and-report of analyze, force-perc, packing
        q.add_argument("--strict", action="store_true",
                       help="stop at the first file that is not a readable, complete state (default: skip it "
                       "and report it, as the undefined states)")
        q.add_argument("--allow-partial", action="store_true",
                       help="also analyse partial states (meta partial: check runs stopped at maxSteps; "
                       "default: skipped, they are not results)")

    def ensemble_options(q):  # read by _ensemble_analysis
        q.add_argument("--r-step", type=float, default=0.01, help="step of the linearity grid over [0, 1] (default 0.01)")
        q.add_argument("--seed-fraction", type=_seed_fraction, default=0.1,
                       help="fraction of directed contacts used as cluster seeds, or 'all' (default 0.1)")
        q.add_argument("--seed", type=int, default=0, help="seed of the seed choice; state i uses SEED+i (default 0)")
        q.add_argument("--jobs", type=_positive_int, default=1, help="worker processes (default 1)")
        q.add_argument("--no-clusters", action="store_true", help="only exact percolation (P, r_span): much faster")
        q.add_argument("--spanning-sample", type=_int_or_all, default=SPANNING_SAMPLE_DEFAULT,
                       help="spanning clusters searched in full per state for Fbar and N, or 'all' "
                       "(exact, slower; default 64: measured max abs error vs 'all' 1.2e-4 in Fbar and "
                       "9e-4 in N on a 2D packing of 1e4 grains, up to 1.4e-2 and 1.8e-2 on 412-grain "
                       "states, where 'all' is cheap; see docs/method.md)")

    q = sub.add_parser("analyze", help="percolation and cluster statistics of saved states",
                       description="Exact r_span and P(r), and seeded cluster curves S, Fbar, Rg, N with "
                       "standard errors, over the given states. Writes DIR/rspan.csv, DIR/curves.csv, "
                       "PNG figures and DIR/run.json.")
    q.add_argument("states", nargs="+", metavar="STATE", help="state files (.npz)")
    q.add_argument("-o", "--out", required=True, metavar="DIR", help="output directory")
    ensemble_options(q)
    input_options(q)
    q.add_argument("--weight", choices=("fn", "dfn"), default="fn",
                   help="contact force: fn, or dfn (point-force states: contacts with dfn > 0)")
    q.add_argument("--L", type=_positive_float, default=None,
                   help="system size recorded for 'granperc fss' (default: the states' meta L, "
                   "else the box size along the first percolation axis; states of different recorded "
                   "sizes are refused without it)")
    q.set_defaults(func=cmd_analyze)

    q = sub.add_parser("rgg", help="random geometric graphs through the same analysis",
                       description="Generate COUNT random geometric graphs of size L (units of the connection "
                       "distance; density 0.6363, mean degree 6) and write the same files as 'analyze'.")
    q.add_argument("--size", type=float, required=True, metavar="L", help="side of the square in units of R")
    q.add_argument("--count", type=_positive_int, required=True, metavar="N", help="number of graphs")
    q.add_argument("-o", "--out", required=True, metavar="DIR", help="output directory")
    q.add_argument("--save-states", action="store_true", help="also write every graph as DIR/states/*.npz")
    q.add_argument("--rho", type=float, default=0.6363, help="number density (default 0.6363)")
    q.add_argument("--k-mean", type=float, default=6.0, help="mean degree rho pi R^2 (default 6)")
    ensemble_options(q)
    q.set_defaults(func=cmd_rgg)

    q = sub.add_parser("fss", help="finite-size scaling over several analyze/rgg output directories",
                       description="Each DIR is one system size (its L in DIR/run.json). Writes fss.json "
                       "(r_c, r_c_ci, nu, nu_ci, gamma_over_nu, its CI, per-L table), fss_table.csv and "
                       "collapse figures.")
    q.add_argument("dirs", nargs="+", metavar="DIR", help="output directories of 'analyze' or 'rgg'")
    q.add_argument("-o", "--out", required=True, metavar="DIR", help="output directory")
    q.add_argument("--conf", type=float, default=0.95, help="confidence level (default 0.95)")
    q.add_argument("--n-boot", type=int, default=1000, help="bootstrap resamples over configurations (default 1000; 0: none)")
    q.add_argument("--seed", type=int, default=0, help="bootstrap seed")
    q.add_argument("--min-configurations", type=_int_at_least_0, default=None, metavar="N",
                   help="warn for each size with fewer configurations than N (default: the measured "
                   f"minimum, max({_min_configurations()}, (Delta/0.01)^2) at the size's width Delta; "
                   "see docs/ensemble-size.md; 0: never)")
    q.set_defaults(func=cmd_fss)

    q = sub.add_parser("force-perc", help="force percolation P_F(F) and r_m(F)",
                       description="For force cuts F (units of <F_n>): the fraction of states whose "
                       "subnetwork F_n >= F spans (P_F) and the maximal linearity r_m of a spanning path. "
                       "Writes DIR/forceperc.csv and DIR/force_percolation.png.")
    q.add_argument("states", nargs="+", metavar="STATE", help="state files (.npz)")
    q.add_argument("-o", "--out", required=True, metavar="DIR", help="output directory")
    q.add_argument("--F-max", type=float, default=3.0, help="largest force cut (default 3)")
    q.add_argument("--F-step", type=float, default=0.05, help="force cut step (default 0.05)")
    q.add_argument("--weight", choices=("fn", "dfn"), default="fn",
                   help="contact force: fn, or dfn (point-force states: contacts with dfn > 0, cut in units of <dfn>)")
    q.add_argument("--jobs", type=_positive_int, default=1, help="worker processes (default 1)")
    input_options(q)
    q.set_defaults(func=cmd_force_perc)

    q = sub.add_parser("convert", help="LAMMPS atom + contact dumps to a state file",
                       description="Read a LAMMPS atom dump (id type x y z radius ...) and a local dump of "
                       "contacts (patom1 patom2 force ...) into a granperc state (docs/lammps.md).")
    q.add_argument("atom_dump", metavar="ATOMDUMP")
    q.add_argument("contact_dump", metavar="CONTACTDUMP")
    q.add_argument("-o", "--out", required=True, metavar="STATE.npz", help="state file to write")
    q.add_argument("--wall-type", action="append", metavar="T=SPEC",
                   help="atom type T is a wall: SPEC = AXIS SIDE (y-, x+, ...) or NAME:AXIS SIDE; repeatable")
    q.add_argument("--perc-axes", default=None, help="percolation axes, e.g. y or xy (default: axes walled on both sides)")
    q.add_argument("--dim", type=int, choices=(2, 3), default=None, help="2 or 3 (default: 2 if all z are equal)")
    q.add_argument("--timestep", type=int, default=None, help="snapshot to read (default: the last)")
    q.add_argument("--contact-columns", default=None, metavar="ROLE=COL,...",
                   help="map contact columns, e.g. id1=c_pl[1],id2=c_pl[2],fn=c_pf[1] (names or 1-based numbers)")
    q.add_argument("--boundary-width", type=float, default=1.0, help="State.boundary_width (default 1)")
    q.add_argument("--gravity", default=None, metavar="GX,GY,GZ", help="gravity vector (default none)")
    q.set_defaults(func=cmd_convert)

    q = sub.add_parser("info", help="summary of a state file",
                       description="Print counts, walls, box, periodic axes and metadata of a state.")
    q.add_argument("state", metavar="STATE")
    q.set_defaults(func=cmd_info)

    q = sub.add_parser("packing", help="solid fraction, coordination (rattlers excluded) and contact pressure "
                       "of states",
                       description="Area (2D) or volume (3D) fraction between the walls, mean coordination "
                       "number of the non-rattler grains (rattlers removed iteratively) and the mean pressure "
                       "the contact network carries (Love-Weber, granperc.stress), per state and as mean, "
                       "standard deviation and standard error (docs/method.md).")
    q.add_argument("states", nargs="+", metavar="STATE", help="state files (.npz)")
    q.add_argument("-o", "--out", default=None, metavar="DIR",
                   help="also write DIR/packing.csv, DIR/packing_summary.csv and DIR/run.json")
    q.add_argument("--min-contacts", type=_positive_int, default=2,
                   help="a grain with fewer force-bearing contacts is a rattler (default 2, frictional)")
    input_options(q)
    q.set_defaults(func=cmd_packing)

    q = sub.add_parser("demo", help="a small end-to-end run (RGG ensembles + finite-size scaling)",
                       description="Random geometric graphs at a few small sizes through 'rgg' and 'fss' "
                       "(under a minute).")
    q.add_argument("-o", "--out", required=True, metavar="DIR", help="output directory")
    q.add_argument("--sizes", type=float, nargs="+", default=[10.0, 20.0, 40.0], help="system sizes (default 10 20 40)")
    q.add_argument("--count", type=_positive_int, default=40, help="graphs per size (default 40)")
    q.add_argument("--seed", type=int, default=0)
    q.add_argument("--jobs", type=_positive_int, default=1)
    q.set_defaults(func=cmd_demo)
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
    except (OSError, MemoryError) as exc:
        sys.stderr.write(f"{args.prog}: error: {_one_line(exc)}\n")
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


if __name__ == "__main__":
    sys.exit(main())
