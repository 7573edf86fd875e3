# -*- coding: utf-8 -*-
"""The per-configuration records of the reproduction's DEM parts (``reproduction_dem.py run``):
:class:`StateRecords` makes them from a campaign's final states, :func:`records` writes them beside those kept
from an earlier campaign (:func:`carried`), :func:`load` reads them back. In ``part<N>/<system>/``: configs.csv
(a row per state), fbar.csv (Fbar_n(r); part 2 also :data:`EXTRA_CURVES`, r_m on F_GRID), pcl.csv (P_cl(theta,
r), part 4 in 2D) and profiles.csv (theta, sigma_yz per bin) at each r of :func:`peak_window` about r*, and
run.json; numbers with 6 significant digits.
"""

from __future__ import annotations

import csv
import io
import json
import os
import time

import numpy as np

from granperc.analysis.ensemble import Ensemble
from granperc.outputs import atomic_write_text, write_json
from reproduction_systems import F_GRID, RECORDS_VERSION, REPO, RESULTS_OF, load_meta, params_of, spec_of

#: P_cl(theta, r) and the wall profiles are stored at the r of the analysis grid within this distance of r*
#: (:func:`peak_window`; 11 values at the grid's 0.01): records kept from an earlier campaign (:func:`carried`)
#: then merge with new states while r* stays inside their window, and their seeds are not run again.
PEAK_WINDOW = 0.05

#: The curve files of part 2 besides fbar.csv: the per-state result's key -> the file's name.
EXTRA_CURVES = {"S_num": "s_num.csv", "S_den": "s_den.csv", "Rg": "rg.csv", "N": "n.csv", "r_m": "r_m.csv"}


class SystemFailed(SystemExit):
    """One system's campaign or records could not be made (the message says why)."""


class RStarMoved(SystemFailed):
    """The records kept from an earlier campaign were made at another r* than the new states give."""


class StateRecords(Ensemble):
    """The records of one system's states (:meth:`tables`). First pass (``r_star`` None): Fbar_n(r) exactly
    (every directed contact a seed), the packing, a box's (``jam``) p_contact, part 2's (``extra``) other curves
    and force percolation on ``F_GRID``, and P_cl(theta, r) on the whole grid (``pcl``; :meth:`tables` keeps
    :func:`peak_window`'s rows); a state without cluster curves is skipped with the reason. Second pass
    (:meth:`at_peak`): the wall profiles (``profiles``: the bin width) at each r of :func:`peak_window` about
    r*; one BFS per wall contact and r, O(window x wall clusters)."""

    progress_label = "records"

    def __init__(self, r, weight="fn", jam=False, extra=False, pcl=False, profiles=None, r_star=None, jobs=1):
        super().__init__(jobs=jobs, progress=False, strict=True, allow_partial=True)
        self.r, self.weight, self.jam, self.extra = np.asarray(r, dtype=float), weight, bool(jam), bool(extra)
        self.pcl, self.profiles, self.r_star = bool(pcl), profiles, r_star

    def at_peak(self, r_star):
        """The second pass of the same system about ``r_star`` (None when it has nothing to make there: P_cl
        comes from the first pass)."""
        if not self.profiles:
            return None
        return StateRecords(self.r, self.weight, profiles=self.profiles, r_star=r_star, jobs=self.jobs)

    def _per_state(self, st, index):
        from granperc.analysis.clusters import SeededClusters
        from granperc.analysis.graph import TripletGraph
        from granperc.errors import GranpercError
        g = TripletGraph(weight=self.weight).compute(st)
        if self.r_star is not None:
            return self._at_peak(g)
        try:
            cl = SeededClusters(r=self.r, seed_fraction="all", spanning_sample="all", weight=self.weight,
                                n_jobs=1).compute(g)
        except GranpercError as exc:
            return {"status": "skipped", "note": f"no cluster curves ({exc})"}
        from granperc.analysis.packing import PackingStats
        ps = PackingStats().compute(st)
        out = dict(status="ok", note="", grains=st.n_grains, contacts=st.n_contacts, phi=ps.fraction, Z=ps.z,
                   fbar=np.asarray(cl.Fbar, dtype=float))
        if self.pcl:   # P_cl(theta, r) at every r of the grid: the same counts as a search at one r
            out["pcl"] = np.asarray(cl.P_cl, dtype=float)
        if self.jam:
            out["p_contact"] = float(st.meta.get("p_contact", float("nan")))
        if self.extra:
            from granperc.analysis.forceperc import ForcePercolation
            out.update({k: np.asarray(getattr(cl, k), dtype=float) for k in ("S_num", "S_den", "Rg", "N")})
            fp = ForcePercolation(F=F_GRID, weight=self.weight).compute(g)
            perc = np.asarray(fp.percolates, dtype=bool)
            out["F_span"] = float(F_GRID[perc].max()) if perc.any() else float("nan")
            out["r_m"] = np.asarray(fp.r_m, dtype=float)
        return out

    def _at_peak(self, g):
        from granperc.analysis.profiles import WallProfiles
        walls = [g.state.meta["stationary_wall"]] if g.state.meta.get("stationary_wall") else None
        rows = []
        for r in peak_window(self.r, self.r_star):
            w = WallProfiles(r=r, bin_width=self.profiles, walls=walls, weight=self.weight).compute(g)
            rows += [dict(r=f"{r:.2f}", z=round(float(w.z[k]), 6), theta=float(w.theta[k]),
                          sigma_yz=float(w.sigma_yz[k]), counts=int(w.counts[k]), n_wall=int(w.n_wall[k]))
                     for k in range(len(w.z))]
        return dict(status="ok", note="", profiles=rows)

    def _conclude(self):
        self.used = [res for res in self.results if res["status"] != "skipped"]

    def tables(self, keys, r_star, peak=None):
        """{file name: (columns, rows)} of the used states (``keys``: a dict per used state: state, job, seed,
        r_span, note; ``r_star``: the r about which P_cl's rows are kept, :func:`peak_window`; ``peak``:
        :meth:`at_peak`'s ensemble over them, computed)."""
        rows = []
        for k, res in zip(keys, self.used):
            row = dict(state=k["state"], job=k["job"], seed=k["seed"], grains=res["grains"], contacts=res["contacts"],
                       r_span=k["r_span"], phi=res["phi"], Z=res["Z"])
            row.update({c: res[c] for c in ("p_contact", "F_span") if c in res})
            rows.append(dict(row, note=k["note"]))

        def curves(results, key, cols, **first):
            return (["state", "job", *first] + cols,
                    [dict(state=a["state"], job=a["job"], **first, **dict(zip(cols, map(_g, res[key]))))
                     for a, res in zip(rows, results)])
        grid = [f"{x:.2f}" for x in self.r]
        files = {"configs.csv": (list(rows[0]), rows), "fbar.csv": curves(self.used, "fbar", grid)}
        for k, name in EXTRA_CURVES.items() if self.extra else ():
            files[name] = curves(self.used, k, [f"{x:.2f}" for x in F_GRID] if k == "r_m" else grid)
        if self.used and "pcl" in self.used[0]:
            edges = np.linspace(0.0, 180.0, self.used[0]["pcl"].shape[1] + 1)
            cols = [f"{0.5 * (edges[i] + edges[i + 1]):g}" for i in range(len(edges) - 1)]
            at = [int(np.flatnonzero(np.isclose(self.r, r))[0]) for r in peak_window(self.r, r_star)]
            files["pcl.csv"] = (["state", "job", "r"] + cols,
                                [dict(state=a["state"], job=a["job"], r=f"{self.r[i]:.2f}",
                                      **dict(zip(cols, map(_g, res["pcl"][i]))))
                                 for a, res in zip(rows, self.used) for i in at])
        done = peak.used if peak is not None else []
        prof = [dict(state=a["state"], job=a["job"], **p) for a, res in zip(rows, done) for p in res.get("profiles", [])]
        if prof:
            files["profiles.csv"] = (list(prof[0]), prof)
        return files


def peak_window(r, r_star):
    """The r of grid ``r`` within :data:`PEAK_WINDOW` of ``r_star`` (at which P_cl and the profiles are stored)."""
    r = np.asarray(r, dtype=float)
    return [float(x) for x in r[np.abs(r - float(r_star)) <= PEAK_WINDOW + 1e-9]]


#: The records' files with rows at each r of :func:`peak_window` (column ``r``).
WINDOW_FILES = ("pcl.csv", "profiles.csv")


def kept_window(car):
    """The r (as stored, "%.2f") at which every state kept in ``car`` (:func:`carried`) has its rows in each of
    :data:`WINDOW_FILES` it has; None when it has none of them."""
    have = None
    for name in WINDOW_FILES:
        if name not in car["files"]:
            continue
        per_job = {}
        for row in car["files"][name][1]:
            per_job.setdefault(row["job"], set()).add(row["r"])
        for job in car["jobs"]:
            here = per_job.get(job, set())
            have = set(here) if have is None else have & here
    return have


def _jobs(camp):
    """The ledger's job rows of campaign ``camp`` (job id -> row; empty without a ledger)."""
    from granperc.campaign.ledger import LEDGER_NAME, Ledger
    if not os.path.isfile(os.path.join(camp, LEDGER_NAME)):
        return {}
    led = Ledger(camp)
    try:
        return led.jobs()
    finally:
        led.close()


def second_pass(scene):
    """Whether ``scene``'s records have rows about r* (P_cl, profiles): kept ones merge only while r* stays inside
    their window (:func:`kept_window`)."""
    sysd = spec_of(scene)
    return bool(sysd.get("pcl", sysd["dim"] == 2) or sysd["profiles"])


def carried(scene, camp, out):
    """The records in ``out`` (protocol now, :data:`RECORDS_VERSION`) whose jobs are not done in ``camp``: kept,
    written back by :func:`records`. None, or a dict seeds, jobs, files (name -> (columns, rows as stored)),
    cpu_s (job -> CPU seconds), meta (run.json)."""
    meta = load_meta(scene, os.path.dirname(out))
    if not meta or meta.get("records_version") != RECORDS_VERSION or not os.path.isfile(os.path.join(out, "configs.csv")):
        return None
    done = _ledger_seeds(camp, "done")
    cfg = _read_csv(os.path.join(out, "configs.csv"))
    jobs = {c["job"] for c in cfg if int(c["seed"]) not in done}
    if not jobs:
        return None
    files = {}
    for name in sorted(os.listdir(out)):
        if name.endswith(".csv"):
            with open(os.path.join(out, name), newline="") as f:
                rd = csv.DictReader(f)
                fields, rows = list(rd.fieldnames), [row for row in rd if row["job"] in jobs]
            if name in WINDOW_FILES and "r" not in fields:   # stored at r* alone (before PEAK_WINDOW)
                fields = fields[:2] + ["r"] + fields[2:]
                rows = [dict(row, r=f"{float(meta['r_star_records']):.2f}") for row in rows]
            files[name] = (fields, rows)
    return dict(seeds={int(c["seed"]) for c in cfg if c["job"] in jobs}, jobs=jobs, files=files, meta=meta,
                cpu_s={j: v for j, v in meta.get("cpu_s", {}).items() if j in jobs})


def _ledger_seeds(camp, status=None):
    """The seeds of campaign ``camp``'s ledger jobs (of ``status`` only, when given)."""
    return {int(str(j["params"].get("seed"))) for j in _jobs(camp).values() if status in (None, j["status"])}


def records(scene, camp, out):
    """Write campaign ``camp``'s records into ``out`` atomically after :func:`carried`'s; r* from them all. ``out``."""
    from granperc.analysis.settings import AnalysisSettings
    from granperc.campaign.command import collect_results
    from granperc.errors import GranpercError, UndefinedError
    from granperc.stats.fss import peak_linearity

    sysd = spec_of(scene)
    where = f"reproduction part {sysd['part']}: {scene}"
    car = carried(scene, camp, out)
    jobs = _jobs(camp)
    if car and not any(j["status"] == "done" for j in jobs.values()):
        print(f"part {sysd['part']}: {scene}: records of {len(car['seeds'])} seeds kept as they are (their campaign "
              f"is not in {os.path.relpath(camp, REPO)}; none of its jobs is done)", flush=True)
        return out
    try:
        paths, results, settings, _ = collect_results(camp)
    except GranpercError as exc:   # e.g. no job has a final state
        raise SystemFailed(f"{where}: no analysed state ({exc})") from None
    ens = StateRecords(AnalysisSettings(r_step=float(settings["r_step"])).r_grid(), sysd["weight"], jam=sysd.get("jam"),
                       extra=sysd.get("extra"), pcl=sysd.get("pcl", sysd["dim"] == 2), profiles=sysd["profiles"])
    try:
        ens.compute(paths)
    except UndefinedError:
        raise SystemFailed(f"{where}: no analysed state in {camp}") from None
    for path, why in ens.skipped:
        print(f"part {sysd['part']}: {scene}: {path}: {why}", flush=True)
    job_of = {os.path.normpath(os.path.join(camp, s["path"])): jid for jid, row in jobs.items() for s in row["states"]}
    keys, used = [], []
    for path, res, own in zip(paths, results, ens.results):
        if own["status"] == "skipped":
            continue
        jid = job_of[os.path.normpath(path)]
        keys.append(dict(state=os.path.relpath(path, camp), job=jid, seed=jobs[jid]["params"].get("seed"),
                         r_span=max([v for v in res["r_span"].values() if np.isfinite(v)], default=float("nan")),
                         note=res["note"].replace(",", ";")))
        used.append(path)
    kept_fbar, kept_groups = [], []
    if car:
        if car["meta"].get("analysis") != json.loads(json.dumps(settings)):
            raise SystemFailed(f"{where}: the records kept in {os.path.relpath(out, REPO)} were analysed with other "
                               f"settings than campaign {os.path.relpath(camp, REPO)}; move them aside to make them again")
        fields, kept = car["files"]["fbar.csv"]
        cols = [c for c in fields if c not in ("state", "job")]
        if cols != [f"{x:.2f}" for x in ens.r]:
            raise SystemFailed(f"{where}: the records kept in {os.path.relpath(out, REPO)} have another r grid than "
                               f"campaign {os.path.relpath(camp, REPO)}")
        kept_fbar = [[float(row[c]) for c in cols] for row in kept]
        kept_groups = [row["job"] for row in kept]
        print(f"part {sysd['part']}: {scene}: records of {len(car['seeds'])} seeds kept from an earlier campaign, "
              f"{len(keys)} states of {os.path.relpath(camp, REPO)} added", flush=True)
    pk = peak_linearity(ens.r, np.array(kept_fbar + [res["fbar"] for res in ens.used]),
                        groups=kept_groups + [k["job"] for k in keys], n_boot=0)
    r_star = pk["r_peak"]
    window = {f"{r:.2f}" for r in peak_window(ens.r, r_star)}
    have = kept_window(car) if car and second_pass(scene) else None
    if have is not None and f"{r_star:.2f}" not in have:
        raise RStarMoved(f"r* moved from {car['meta'].get('r_star_records')} to {r_star} with the new states, and "
                         f"the {len(car['seeds'])} seeds kept in {os.path.relpath(out, REPO)} have P_cl and the "
                         f"profiles at r = {', '.join(sorted(have)) or 'none'} only, and no states here to make "
                         f"them at the new r*")
    peak = ens.at_peak(r_star)
    files = ens.tables(keys, r_star, peak.compute(used) if peak is not None else None)
    if car:
        if set(car["files"]) != set(files) or any(car["files"][k][0] != files[k][0] for k in files):
            raise SystemFailed(f"{where}: the records kept in {os.path.relpath(out, REPO)} have other files or columns "
                               "than the new ones")
        # the kept states' rows at the r of the new window (they have r*, kept_window), then the new states'
        files = {k: (fields, [row for row in car["files"][k][1] if k not in WINDOW_FILES or row["r"] in window] + new)
                 for k, (fields, new) in files.items()}
    os.makedirs(out, exist_ok=True)
    for name, (fields, frows) in files.items():
        write_csv(os.path.join(out, name), fields, frows)
    write_json(os.path.join(out, "run.json"), run_meta(scene, jobs, settings, r_star, car))
    return out


def run_meta(scene, jobs, settings, r_star, car=None):
    """The records' run.json: protocol, ``settings``, r*, CPU seconds of the done ``jobs`` (and ``car``'s), when."""
    sysd = spec_of(scene)
    cpu = dict(car["cpu_s"]) if car else {}
    cpu.update({jid: round(float(j["cpu_s"] or 0.0), 2) for jid, j in jobs.items() if j["status"] == "done"})
    failed = sorted(str(j["params"].get("seed")) for j in jobs.values() if j["status"] == "failed")
    done = [j for j in jobs.values() if j["status"] == "done" and j.get("started") and j.get("ended")]
    when = {}
    if done:   # when the jobs ran (the report's status block)
        when = {k: time.strftime("%Y-%m-%d %H:%M", time.gmtime(float(f(j[s] for j in done))))
                for k, f, s in (("jobs_started", min, "started"), ("jobs_ended", max, "ended"))}
        if car:   # "%Y-%m-%d %H:%M" strings order as times
            when = {k: f(v for v in (car["meta"].get(k), when[k]) if v)
                    for k, f in (("jobs_started", min), ("jobs_ended", max))}
    return dict(scene=scene, records_version=RECORDS_VERSION, protocol=params_of(scene), what=sysd["what"],
                weight=sysd["weight"], analysis=settings, r_star_records=r_star, n_jobs_done=len(cpu), cpu_s=cpu, **when,
                **({"failed_seeds": failed} if failed else {}),
                **({"kept_from_earlier_campaign": len(car["jobs"])} if car else {}),
                cpu_h=round(sum(cpu.values()) / 3600.0, 4), date=time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
                command=f"/usr/bin/python3 studies/reproduction_dem.py run --systems {scene}")


def record_rows(d):
    """{(seed, state file): (configs.csv row, fbar.csv row)} of a records directory, without the paths."""
    out = {}
    for c, fb in zip(_read_csv(os.path.join(d, "configs.csv")), _read_csv(os.path.join(d, "fbar.csv"))):
        out[(c["seed"], os.path.basename(c["state"]))] = ({k: v for k, v in c.items() if k not in ("state", "job")},
                                                          {k: v for k, v in fb.items() if k not in ("state", "job")})
    return out


def compare_records(new_dir, stored_dir):
    """One-line descriptions of the configurations of ``new_dir`` whose records differ from the stored ones."""
    new, old = record_rows(new_dir), record_rows(stored_dir)
    bad = []
    for key, (c, fb) in new.items():
        if key not in old:
            bad.append(f"seed {key[0]} ({key[1]}): not in {stored_dir}")
            continue
        for what, a, b in (("configs.csv", c, old[key][0]), ("fbar.csv", fb, old[key][1])):
            diff = [k for k in a if a[k] != b.get(k)]
            if diff:
                bad.append(f"seed {key[0]} ({key[1]}): {what} differs in {', '.join(diff[:4])}"
                           f"{' ...' if len(diff) > 4 else ''} ({diff[0]}: {a[diff[0]]} against stored {b.get(diff[0])})")
    return bad


def _g(v):
    return "nan" if not np.isfinite(v) else f"{v:.6g}"


def write_csv(path, fields, rows):
    """Write ``rows`` (dicts) under the header ``fields``, floats as :func:`_g`, atomically."""
    f = io.StringIO()
    w = csv.DictWriter(f, fieldnames=fields, lineterminator="\n")
    w.writeheader()
    for row in rows:
        w.writerow({k: (_g(v) if isinstance(v, float) else v) for k, v in row.items()})
    atomic_write_text(path, f.getvalue())


def _read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _curves(path, skip=("state", "job")):
    """(the rows, the column values as floats, the values as an array) of a curve file."""
    rows = _read_csv(path)
    cols = [c for c in rows[0] if c not in skip]
    return rows, np.array([float(c) for c in cols]), np.array([[float(row[c]) for c in cols] for row in rows])


def _drop_jammed(out):
    """Leave out of ``out`` (in place) the states with p_contact < :data:`granperc.analysis.stress.NOT_A_PACKING`
    (jammed at a corner); their (seed, p_contact) go to ``out["jammed"]``."""
    from granperc.analysis.stress import NOT_A_PACKING
    pc = np.array([float(c.get("p_contact") or "nan") for c in out["configs"]])
    bad = np.isfinite(pc) & (pc < NOT_A_PACKING)
    out["jammed"] = [(out["configs"][i]["seed"], float(pc[i])) for i in np.flatnonzero(bad)]
    if not bad.any():
        return out
    keep = np.flatnonzero(~bad)
    out["configs"] = [out["configs"][i] for i in keep]
    out["groups"] = [out["groups"][i] for i in keep]
    for k in ("fbar", "s_num", "s_den", "rg", "n", "r_m"):
        if k in out:
            out[k] = out[k][keep]
    if "pcl" in out:   # P_cl rows are per state too, in the same order
        out["pcl"] = out["pcl"][keep]
        out["pcl_groups"] = [out["pcl_groups"][i] for i in keep]
    return out


def load(scene, root=None, dirname=None):
    """The stored records of ``scene`` (dict, :func:`_drop_jammed`), None without records of its protocol now;
    ``dirname``: the records of ``scene`` in ``root``/``dirname`` whatever their protocol (a superseded series,
    ``superseded/<scene>-<tag>``)."""
    d = os.path.join(root or RESULTS_OF[spec_of(scene)["part"]], dirname or scene)
    meta = load_meta(dirname, root, any_protocol=True) if dirname else load_meta(scene, root)
    if not meta:
        return None
    fb, r, fbar = _curves(os.path.join(d, "fbar.csv"))
    out = dict(meta=meta, configs=_read_csv(os.path.join(d, "configs.csv")), r=r, fbar=fbar, groups=[row["job"] for row in fb])
    at = f"{float(meta['r_star_records']):.2f}" if meta.get("r_star_records") is not None else None
    if os.path.exists(os.path.join(d, "pcl.csv")):   # the rows at r* (the file holds peak_window's)
        pc, out["pcl_theta"], pcl = _curves(os.path.join(d, "pcl.csv"), ("state", "job", "r"))
        at = at or pc[0]["r"]
        sel = [i for i, row in enumerate(pc) if row["r"] == at]
        if len(sel) != len(out["configs"]):
            raise SystemFailed(f"{os.path.join(d, 'pcl.csv')}: {len(sel)} rows at r* = {at} for "
                               f"{len(out['configs'])} states in configs.csv")
        out["pcl"], out["pcl_groups"], out["pcl_r"] = pcl[sel], [pc[i]["job"] for i in sel], float(at)
    if os.path.exists(os.path.join(d, "profiles.csv")):
        out["profiles"] = [row for row in _read_csv(os.path.join(d, "profiles.csv")) if row.get("r", at) == at]
    for name in EXTRA_CURVES.values():
        if os.path.exists(os.path.join(d, name)):
            k = name[:-4]
            _, grid, out[k] = _curves(os.path.join(d, name))
            if k == "r_m":
                out["F"] = grid
    return _drop_jammed(out)
