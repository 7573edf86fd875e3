"""The summary of a scene run, as the studies read it.

The scenes write ``<state path without .npz>.summary.json`` next to each state (keys ``scene``,
``params``, ``steps``, ``time``, ``cpu_s``, ``wall_s``, ``n_bodies``, ``n_grains``, ``status`` and
scene-specific ones; the keys the studies read are listed at :data:`SUMMARY_KEYS`). Where there is none
(a state made before the scenes wrote them) the same keys are read from the run's YADE log
(:func:`log_summary`), so no study parses a YADE log.

* :func:`summary_path`, :func:`state_summary`: the summary of the run that wrote one state;
* :func:`run_summaries`: the summaries in one run's output directory;
* :func:`run_failure`: (status, message) of a run that failed (:data:`FAILED_STATUSES`).

Standard library only.
"""

from __future__ import annotations

import glob
import json
import os
import re

__all__ = ["SUMMARY_KEYS", "FAILED_STATUSES", "summary_path", "log_summary", "state_summary", "run_summaries",
           "run_failure"]

#: The summary keys the studies read, and who reads them (the scenes' side must write at least these).
SUMMARY_KEYS = {
    "status": "a written state: 'final', 'partial' (maxSteps stop) or 'snapshot' (the scenes' values; 'ok' "
              "in summaries read from logs); a failure: 'failed' (stopped by the guard, not converged) or "
              "'refused' (set-up error, exit 2): "
              "speed_accuracy collect (failed jobs; a run that writes no state needs a summary in its output "
              "directory all the same, e.g. at the final state's summary path)",
    "message": "the failure's text (what follows 'granperc: FAILED: ' / 'granperc: error: ' on stderr): "
               "speed_accuracy collect",
    "progress": "the run's progress reports, to the END of the run (iso2d: the keContinue hold after the "
                "final state too), each {'stage', 't', 'step', 'ke', 'max_overlap'} ('ke': KE per grain over "
                "all grains; 'max_overlap' null where not reported): speed_accuracy collect (ke_all_hold: the "
                "'hold' reports from the final state on), stability_map (largest 'ke' and 'max_overlap', last "
                "'step')",
}

_NUM = r"([-+0-9.eE]+|nan|inf)"
#: The fields of a progress line (yadescripts.progress_lines.line), each found on its own.
_FIELDS = (("stage_t", re.compile(r"\] (\S+)\s+t=\s*" + _NUM)), ("step", re.compile(r"step=\s*(\d+)")),
           ("ke", re.compile(r"KE/grain=\s*" + _NUM)), ("max_overlap", re.compile(r"max overlap=\s*" + _NUM)))
_FAILURE = re.compile(r"granperc: (FAILED|error): (.*)")


def summary_path(state_path):
    """``<state path without .npz>.summary.json``."""
    base = state_path[:-4] if state_path.endswith(".npz") else state_path
    return base + ".summary.json"


def log_summary(text):
    """The summary keys a YADE log holds (the fallback of :func:`state_summary`): ``progress``, one entry
    per line that reports a step, KE/grain or max overlap (the progress lines of
    :mod:`yadescripts.progress_lines`; a field the line lacks is None), and ``status`` and ``message`` where a
    line ``granperc: FAILED: ...`` (status 'failed') or ``granperc: error: ...`` ('refused') is found (the
    first one)."""
    progress = []
    for line in text.splitlines():
        found = {name: rx.search(line) for name, rx in _FIELDS}
        if not (found["step"] or found["ke"] or found["max_overlap"]):
            continue
        st = found.pop("stage_t")
        p = dict(stage=st.group(1) if st else None, t=float(st.group(2)) if st else None)
        p["step"] = int(found["step"].group(1)) if found["step"] else None
        for name in ("ke", "max_overlap"):
            p[name] = float(found[name].group(1)) if found[name] else None
        progress.append(p)
    out = dict(progress=progress)
    m = _FAILURE.search(text)
    if m:
        out["status"] = "failed" if m.group(1) == "FAILED" else "refused"
        out["message"] = m.group(2).strip()
    return out


def _read_log(log):
    if log is None or not os.path.exists(log):
        return None
    with open(log, errors="replace") as f:
        return f.read()


def state_summary(state_path, log=None, log_text=None):
    """The summary of the run that wrote the state ``state_path``: the scene's JSON
    (:func:`summary_path`) when there is one, otherwise :func:`log_summary` of the run's YADE log (the
    file ``log``, or its text ``log_text``), otherwise {}. ``state_path`` may be None (no state: only
    the log is read)."""
    p = summary_path(state_path) if state_path else None
    s = {}
    if p and os.path.exists(p):
        with open(p) as f:
            s = json.load(f)
    text = log_text if log_text is not None else _read_log(log)
    if text is None:
        return s
    from_log = log_summary(text)
    if not s:
        return from_log
    # a scene writes the summary with the state; a run that goes on after it (iso2d's keContinue hold)
    # reports to the end of the run only in its log
    if len(from_log.get("progress") or []) > len(s.get("progress") or []):
        s = dict(s, progress=from_log["progress"])
    return s


#: Summary statuses of a failed run (every other status is a state that was written).
FAILED_STATUSES = ("failed", "refused")


def run_summaries(directory, pattern="*"):
    """The scene summaries ``pattern + '.summary.json'`` in ``directory`` (one run's output directory),
    oldest first (by modification time, then name): [(path, summary)]."""
    paths = glob.glob(os.path.join(directory, pattern + ".summary.json"))
    out = []
    for p in sorted(paths, key=lambda q: (os.path.getmtime(q), q)):
        try:
            with open(p) as f:
                out.append((p, json.load(f)))
        except (OSError, ValueError):
            continue  # being written
    return out


def run_failure(directory, log=None, log_text=None, pattern="*"):
    """(status, message) of a run that failed ('failed' or 'refused'): from the scene summaries in its
    output ``directory`` (the last one whose status is in :data:`FAILED_STATUSES`), else from its YADE log; None when
    neither tells of a failure."""
    bad = [s for _, s in run_summaries(directory, pattern) if s.get("status") in FAILED_STATUSES]
    s = bad[-1] if bad else state_summary(None, log=log, log_text=log_text)
    if s.get("status") not in FAILED_STATUSES:
        return None
    return s["status"], s.get("message", "")
