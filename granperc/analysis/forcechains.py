"""Classical force chains: the particle-stress criterion of Peters et al. (2005).

J. F. Peters, M. Muthuswamy, J. Wibowo and A. Tordesillas, "Characterization
of force chains in granular material", Phys. Rev. E 72, 041307 (2005)
define a force chain as a quasilinear chain of three or more grains, each
highly stressed, along which the most compressive principal stress of every
grain points to its neighbours in the chain. ``ForceChains().compute(state)``
restates their criterion as follows (docs/method.md, "Classical force
chains", fixes every choice):

1. **Particle stress.** sigma^p of every grain, its most compressive
   (major) principal stress s1(p) and direction d(p)
   (:class:`granperc.analysis.grainstress.GrainStress`; compression positive).
2. **Highly stressed grains** (candidates): s1(p) > 0 and
   s1(p) >= ``threshold`` x <s1>, <s1> the mean of s1 over all grains
   (``mean_over="all"``, rattlers included, as Peters et al.'s average over
   the assembly) or over the grains with at least one force-bearing contact
   (``mean_over="loaded"``). Default ``threshold = 1.0`` (Peters et al.:
   "greater than the average"); the comparison has a relative slack of
   1e-12 so that a uniformly loaded column, all of whose grains are at the
   mean, qualifies.
3. **Aligned links.** A force-bearing contact (fn > 0) between two
   candidates p, q is an aligned link when, at both ends, the major
   direction makes an angle of at most ``angle`` with the branch vector:
   |d(p) . u_pq| >= cos(angle) and |d(q) . u_pq| >= cos(angle), u_pq the unit
   branch vector (minimum image). d is an axis, so the link's *sense* at p
   is the sign of d(p) . u_pq (the chain goes on "forward" or "backward"
   along d). Default ``angle = 45`` degrees, the tolerance of Peters et al.
   (also the default of Force-Chain Finder, Ejtehadi, Gupta, Khajepor &
   Haeri, Comput. Phys. Commun. 297, 109070 (2024)).
4. **Chains.** Peters et al. march from a grain to the neighbour best
   aligned with its stress direction, in both senses. Order-independently:
   at each grain and in each sense the best aligned link (largest
   |d . u|; ties: the smaller particle row of the neighbour) is its
   choice, and a link is a *chain link* when it is the choice of both its
   ends. Every grain then has at most one chain link per sense, so chain
   links form simple paths whose interior grains continue forward on one
   side and backward on the other (a turn of at most 2 x ``angle`` per
   grain). A closed loop (possible, rare) is opened at its lowest-row
   grain. Paths of at least ``min_length`` grains (default 3, Peters et
   al.) are the chains, each an ordered grain list from its end of lower
   particle row.

Chain measures: length (grains), path length (sum of branch lengths),
end-to-end distance (norm of the sum of the branch vectors along the
chain, so unwrapped across periodic boundaries), straightness = end-to-end /
path length (1 for a straight chain), mean stress (mean s1 of its grains)
and orientation (angle of the end-to-end vector in the x-y plane, degrees in
[0, 180)).

Wall particles carry no stress and are never part of a chain. Numpy only
(YADE can import it). Cost O(N + M log M) (one lexsort of the link ends)
plus a walk over the chain grains; about 0.02 s for 10^4 grains in 2D.
"""

from __future__ import annotations

import math

import numpy as np

from ._compute import Compute, Result, is_integer
from ..errors import GranpercError, UndefinedError
from .grainstress import GrainStress

__all__ = ["ForceChains", "THRESHOLD_DEFAULT", "ANGLE_DEFAULT", "MIN_LENGTH_DEFAULT"]

#: Default stress threshold, a multiple of the mean major principal stress (Peters et al. 2005).
THRESHOLD_DEFAULT = 1.0
#: Default angle tolerance between the major principal direction and the branch vector, degrees (Peters et al. 2005).
ANGLE_DEFAULT = 45.0
#: Default least number of grains of a chain (Peters et al. 2005).
MIN_LENGTH_DEFAULT = 3
#: Relative slack of the stress and angle comparisons (round-off on exact cases).
SLACK = 1e-12


class ForceChains(Compute):
    """Force chains by the particle-stress criterion of Peters et al., Phys. Rev. E 72, 041307 (2005).

    Parameters
    ----------
    threshold : float > 0
        A grain is highly stressed when its major principal stress is at
        least ``threshold`` times the mean (default 1.0).
    angle : float in (0, 90)
        Largest angle, degrees, between a grain's major principal direction
        and the branch vector of a chain link, at both ends (default 45).
    min_length : int >= 2
        Fewest grains of a chain (default 3).
    mean_over : {"all", "loaded"}
        Grains the mean major stress is taken over: all grains (default) or
        those with at least one force-bearing contact.

    Notes
    -----
    The criterion, step by step, is in the module docstring. ``compute``
    takes a State, a path, or a computed
    :class:`~granperc.analysis.grainstress.GrainStress` (reused). Results
    (properties, after :meth:`compute`) are listed below; chains are sorted
    by decreasing length, then by their first grain's row.
    """

    chains = Result("list of (k,) int arrays: the grains (particle rows) of each chain, in chain order.")
    links = Result("list of (k - 1,) int arrays: the state contact rows joining consecutive grains of each chain.")
    length = Result("(n_chains,) int: grains per chain.")
    path_length = Result("(n_chains,) float: sum of the branch lengths along each chain.")
    end_to_end = Result("(n_chains,) float: distance between the chain's end grains (unwrapped).")
    straightness = Result("(n_chains,) float: end_to_end / path_length (1: straight).")
    mean_stress = Result("(n_chains,) float: mean major principal stress of the chain's grains.")
    orientation = Result("(n_chains,) float: angle of the end-to-end vector in the x-y plane, degrees in [0, 180).")
    chain_of = Result("(N,) int: chain index of each particle, -1 outside every chain.")
    contact_mask = Result("(M,) bool: the state contacts that are links of a chain.")
    candidate = Result("(N,) bool: highly stressed grains (major stress >= threshold x mean, > 0).")
    aligned = Result("(M,) bool: contacts that are aligned links (both ends candidates within the angle).")
    mean_major = Result("float: mean major principal stress over the grains of mean_over.")
    threshold_stress = Result("float: threshold x mean_major.")
    stress = Result("GrainStress: the grain stress used.")

    def __init__(self, threshold=THRESHOLD_DEFAULT, angle=ANGLE_DEFAULT, min_length=MIN_LENGTH_DEFAULT,
                 mean_over="all"):
        try:
            threshold = float(threshold)
        except (TypeError, ValueError):
            raise GranpercError(f"threshold: must be a number > 0, got {threshold!r}") from None
        if not (math.isfinite(threshold) and threshold > 0):
            raise GranpercError(f"threshold: must be a finite number > 0 (multiple of the mean), got {threshold!r}")
        try:
            angle = float(angle)
        except (TypeError, ValueError):
            raise GranpercError(f"angle: must be a number of degrees in (0, 90), got {angle!r}") from None
        if not (0.0 < angle < 90.0):
            raise GranpercError(f"angle: must be a number of degrees in (0, 90), got {angle!r}")
        if not is_integer(min_length) or min_length < 2:
            raise GranpercError(f"min_length: must be an integer >= 2, got {min_length!r}")
        if mean_over not in ("all", "loaded"):
            raise GranpercError(f"mean_over: must be 'all' or 'loaded', got {mean_over!r}")
        self.threshold, self.angle = threshold, angle
        self.min_length, self.mean_over = int(min_length), mean_over

    def compute(self, state_or_stress) -> "ForceChains":
        """Find the force chains of a state (State, path or computed GrainStress); return self.

        Raises
        ------
        UndefinedError
            The state has no grains, or no grain is under compression
            (mean major stress <= 0).
        """
        self._clear_results()
        if isinstance(state_or_stress, GrainStress):
            gs = state_or_stress
            gs.tensor  # NotComputedError before compute()
        else:
            gs = GrainStress().compute(state_or_stress)
        st = gs.state
        n, m = st.n_particles, st.n_contacts
        grain = gs.grain
        s1 = gs.major
        d = gs.major_direction
        pool = grain if self.mean_over == "all" else grain & (gs.n_loaded > 0)
        if not pool.any():
            raise UndefinedError("force chains: no grain has a force-bearing contact")
        mean = float(np.mean(s1[pool]))
        if not mean > 0:
            raise UndefinedError(f"force chains: the mean major principal stress is {mean:g}, not compressive")
        thr = self.threshold * mean
        with np.errstate(invalid="ignore"):
            cand = grain & (s1 > 0) & (s1 >= thr * (1.0 - SLACK))
        aligned = np.zeros(m, dtype=bool)
        cos_a = math.cos(math.radians(self.angle))
        chains, links = [], []
        if m:
            ci = st.contact_index()
            l = st.branch_vectors(ci)[:, :st.dim]
            dist = np.linalg.norm(l, axis=1)
            ok = cand[ci[:, 0]] & cand[ci[:, 1]] & (st.fn > 0) & (dist > 0)
            k = np.flatnonzero(ok)
            u = l[k] / dist[k, None]
            a, b = ci[k, 0], ci[k, 1]
            ca = np.einsum("ij,ij->i", d[a], u)
            cb = -np.einsum("ij,ij->i", d[b], u)
            good = (np.abs(ca) >= cos_a - SLACK) & (np.abs(cb) >= cos_a - SLACK)
            k, a, b, ca, cb = k[good], a[good], b[good], ca[good], cb[good]
            aligned[k] = True
            chains, links = self._walk(n, k, a, b, ca, cb, st.dim, l, ci)
        self._finish(gs, chains, links, cand, aligned, mean, thr, ci if m else None, l if m else None)
        return self

    # ------------------------------------------------------------ internals
    def _walk(self, n, k, a, b, ca, cb, dim, l, ci):
        """Chain links (mutual best choices per grain and sense) and their paths; see the module docstring."""
        nl = len(k)
        if nl == 0:
            return [], []
        # the two ends of every aligned link: (grain, sense, |cos|, neighbour, link)
        g = np.concatenate([a, b])
        sense = np.concatenate([ca >= 0, cb >= 0]).astype(np.int64)
        al = np.abs(np.concatenate([ca, cb]))
        other = np.concatenate([b, a])
        link = np.concatenate([np.arange(nl), np.arange(nl)])
        order = np.lexsort((other, -al, sense, g))
        gs_, ss_ = g[order], sense[order]
        first = np.ones(len(order), dtype=bool)
        first[1:] = (gs_[1:] != gs_[:-1]) | (ss_[1:] != ss_[:-1])
        chosen = order[first]                       # the end that is the choice of its (grain, sense)
        votes = np.bincount(link[chosen], minlength=nl)
        keep_end = chosen[votes[link[chosen]] == 2]  # ends of links chosen by both ends
        nb = np.full((n, 2), -1, dtype=np.int64)
        nb_row = np.full((n, 2), -1, dtype=np.int64)
        nb[g[keep_end], sense[keep_end]] = other[keep_end]
        nb_row[g[keep_end], sense[keep_end]] = k[link[keep_end]]
        deg = (nb >= 0).sum(axis=1)
        visited = np.zeros(n, dtype=bool)
        paths = []
        for start in np.flatnonzero(deg == 1):       # open paths, from their lower-row end
            if visited[start]:
                continue
            paths.append(self._trace(start, nb, nb_row, visited, closed=False))
        for start in np.flatnonzero((deg == 2) & ~visited):  # closed loops: opened at their lowest row
            if visited[start]:
                continue
            paths.append(self._trace(start, nb, nb_row, visited, closed=True))
        chains, links = [], []
        for grains, rows in paths:
            if len(grains) >= self.min_length:
                chains.append(np.asarray(grains, dtype=np.int64))
                links.append(np.asarray(rows, dtype=np.int64))
        order = sorted(range(len(chains)), key=lambda i: (-len(chains[i]), int(chains[i][0])))
        return [chains[i] for i in order], [links[i] for i in order]

    @staticmethod
    def _trace(start, nb, nb_row, visited, closed):
        grains, rows = [int(start)], []
        visited[start] = True
        prev, cur = -1, int(start)
        while True:
            nxt, row = -1, -1
            for s in ((1, 0) if closed else (0, 1)):
                c = int(nb[cur, s])
                if c >= 0 and c != prev and not visited[c]:
                    nxt, row = c, int(nb_row[cur, s])
                    break
            if nxt < 0:
                return grains, rows
            visited[nxt] = True
            grains.append(nxt)
            rows.append(row)
            prev, cur = cur, nxt

    def _finish(self, gs, chains, links, cand, aligned, mean, thr, ci, l):
        st = gs.state
        n, m = st.n_particles, st.n_contacts
        nc = len(chains)
        chain_of = np.full(n, -1, dtype=np.int64)
        mask = np.zeros(m, dtype=bool)
        length = np.array([len(c) for c in chains], dtype=np.int64)
        plen, e2e, orient = np.zeros(nc), np.zeros(nc), np.zeros(nc)
        mstress = np.zeros(nc)
        s1 = gs.major
        for i, (grains, rows) in enumerate(zip(chains, links)):
            chain_of[grains] = i
            mask[rows] = True
            # branch vectors oriented along the chain: +l where the contact's first particle is the earlier grain
            sgn = np.where(ci[rows, 0] == grains[:-1], 1.0, -1.0)
            vec = l[rows] * sgn[:, None]
            plen[i] = float(np.sum(np.linalg.norm(vec, axis=1)))
            tot = vec.sum(axis=0)
            e2e[i] = float(np.linalg.norm(tot))
            orient[i] = float(np.degrees(np.arctan2(tot[1], tot[0])) % 180.0)
            mstress[i] = float(np.mean(s1[grains]))
        self.chains, self.links, self.length = chains, links, length
        self.path_length, self.end_to_end = plen, e2e
        with np.errstate(invalid="ignore", divide="ignore"):
            self.straightness = np.where(plen > 0, e2e / np.where(plen > 0, plen, 1.0), np.nan)
        self.mean_stress, self.orientation = mstress, np.where(orient >= 180.0, 0.0, orient)
        self.chain_of, self.contact_mask = chain_of, mask
        self.candidate, self.aligned = cand, aligned
        self.mean_major, self.threshold_stress = mean, thr
        self.stress = gs

    # ---------------------------------------------------------------- derived
    @property
    def n_chains(self) -> int:
        """int: number of chains."""
        return int(len(self._get("chains", as_="n_chains")))

    @property
    def grain_fraction(self) -> float:
        """float: fraction of the grains that belong to a chain."""
        chain_of = self._get("chain_of", as_="grain_fraction")
        g = self.stress.grain
        return float(np.count_nonzero(chain_of[g] >= 0) / max(int(g.sum()), 1))

    def as_dict(self) -> dict:
        """Summary numbers: n_chains, grains in chains (count, fraction), mean length, straightness, stress."""
        nc = self.n_chains
        return {
            "n_chains": nc,
            "n_chain_grains": int(np.count_nonzero(self.chain_of >= 0)),
            "chain_grain_fraction": self.grain_fraction,
            "n_candidates": int(np.count_nonzero(self.candidate)),
            "mean_chain_length": float(np.mean(self.length)) if nc else float("nan"),
            "max_chain_length": int(np.max(self.length)) if nc else 0,
            "mean_straightness": float(np.mean(self.straightness)) if nc else float("nan"),
            "mean_chain_stress": float(np.mean(self.mean_stress)) if nc else float("nan"),
            "mean_major": self.mean_major,
        }
