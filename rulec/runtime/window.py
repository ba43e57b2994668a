"""Verification over a window of periods (LANGUAGE.md §4.9, *Windows*), vectorised.

One period's verification predicts each candidate mode from the state just measured, so a robot
that flies a mode a little off the rules' choice every period (under the accuracy each time) is
explained again every period. Over a window of W periods the deviation accumulates: this module
keeps, per (observer, target) pair, the *hypotheses* that explain the measurements so far, and says
where none does.

An *anchor* is taken in every period k: the measured state of the pair's target at t_k (and its
σ). Its hypotheses are the mode sequences m_k, m_k+1, … that the rules allow — m_k a candidate of
period k within accuracy (the Monitor's verification of the period), each later m_j a successor of
m_j-1 given what was known in period j (δ's possible choices under the agreed knowledge of period
j: sub-events and own-state conditions) — each with its path predicted from the anchor's state
without re-anchoring: period j is integrated from the state the hypothesis predicted at t_j. A
hypothesis is kept while its distance to the measured samples (per period the Monitor's
distance, the largest over the periods so far) is within the accuracy; where the target was
measured with σ > 0 one that leaves it is kept if some state of the anchor's uncertainty box
explains the whole window so far (:func:`rulec.runtime.verify.verify_box` over the window's
paths), and counts as resolved only if that search was decided. An anchor lives W periods (it
then covers periods k … k + W − 1).

A pair is *unexplained* in period k when one of its anchors taken in k − W + 1 … k is left
without a hypothesis in period k: no sequence the rules allow explains periods j … k from the
measured state at t_j, while some explained j … k − 1. The anchor is then dropped: the periods
after are judged by the anchors taken later. For a cooperative target with σ = 0 the true
sequence always survives (its prediction is the true path); with σ > 0 it survives while the
noise is within the margin of the box search, as for one period.
An anchor *concludes nothing* (it is dropped from the verdict, which falls back to
the other anchors and to the period's own verification) when:

- it would hold more than :data:`HYPOTHESES` hypotheses (the bound),
- a sequence enters a mode with a set-valued law (its prediction is a box, not a state), or
- a hypothesis leaves the accuracy under σ > 0 where the pose's x and y are not states (no box
  can be searched).

An anchor whose hypotheses all needed an unresolved box search is *unsure*: it makes the period
at most `uncertain`. Where the own knowledge of every period of an anchor would have allowed the
same sequences (δ's successors of its hypotheses the same from the observer's own knowledge as
from the agreed one), its conclusion holds for the observer alone too (``alone``).

Everything is vectorised over pairs and hypotheses; Python loops run over the ages of anchors
(at most W) only.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rulec.runtime import sensing
from rulec.runtime import verify as ver
from rulec.runtime.motion import integrate_by_mode, positions_by_mode

__all__ = ["HYPOTHESES", "Start", "Window", "WindowVerdict"]

Bool = NDArray[np.bool_]
Float = NDArray[np.float64]
Int = NDArray[np.int64]
HYPOTHESES = 64
"""Hypotheses of one anchor at most; an anchor that would hold more concludes nothing."""
Moves = Callable[[Int], tuple[Bool, Bool]]
"""Rows (R,) of the period's pairs → δ's possible successors of each mode (R, NM, NM) from the
agreed knowledge and from the observer's own."""


@dataclass(frozen=True)
class Start:
    """What the verification of period k gives the window, per pair (B, NM): ``modes`` the
    candidates (possible after consensus) within accuracy; ``centre`` their distance from the
    measured state; ``resolved`` False where within only through an unresolved box search;
    ``consensus`` (B,): the candidates possible after consensus differ from those possible from
    the own knowledge. Where the paths of the candidates from the measured states were predicted
    already: ``index`` (B, NM) the row of each in ``paths`` (C, S + 1, 2) and ``ends`` (C, NS),
    the states at the period's end (-1 where not predicted); the window then reuses them instead
    of integrating those candidates again."""

    modes: Bool
    centre: Float
    resolved: Bool
    consensus: Bool
    index: Int | None = None
    paths: Float | None = None
    ends: Float | None = None


@dataclass(frozen=True)
class WindowVerdict:
    """The window's conclusions for the pairs of a period (B,)."""

    unexplained: Bool  # an anchor of the window has no hypothesis left
    alone: Bool  # unexplained by an anchor whose sequences never needed the consensus
    unsure: Bool  # an anchor is explained only by unresolved box searches
    distance: Float  # the largest over the live anchors of their best hypothesis's distance
    hypotheses: Int  # the hypotheses kept


def _empty(n: int, *shape: int, dtype: Any = np.float64) -> Any:
    return np.zeros((n, *shape), dtype=dtype)


class Window:
    """The hypotheses of every pair over the last ``size`` periods (size ≥ 2).

    ``core``: the generated core; ``distance``: paths (C, S + 1, 2), measured paths and the row of
    each path among them (C,) → (C,) (the Monitor's distance of one period,
    :func:`rulec.runtime.verify.distance_of`); ``position_states``: the states that are the pose's
    x and y, if they are (σ > 0 is then searched over the uncertainty box); ``limit``: hypotheses
    per anchor.
    """

    def __init__(
        self,
        core: Any,
        size: int,
        distance: Callable[[Float, Float, Int], Any],
        position_states: tuple[int, int] | None,
        limit: int = HYPOTHESES,
    ) -> None:
        if size < 2:
            raise ValueError(f"a window covers at least 2 periods, not {size}")
        self.core, self.size, self.limit = core, int(size), int(limit)
        self.compare = distance
        self.xy = position_states
        self.sets = np.asarray(getattr(core, "SET_VALUED", (False,) * len(core.MODES)), dtype=bool)
        self.paths = 0  # paths of one period integrated so far (hypotheses and box searches)
        self.opened = 0  # anchors that concluded nothing so far (the bound, set-valued laws, ...)
        self._clear(0)

    def _clear(self, steps: int) -> None:
        ns, w = len(self.core.STATES), self.size
        self.steps = steps
        # anchors (A,)
        self.a_key: Int = _empty(0, dtype=np.int64)
        self.a_age: Int = _empty(0, dtype=np.int64)  # periods covered
        self.a_state: Float = _empty(0, ns)
        self.a_sigma: Float = _empty(0)
        self.a_open: Bool = _empty(0, dtype=bool)  # concludes nothing
        self.a_team: Bool = _empty(0, dtype=bool)  # its sequences needed the consensus
        # hypotheses (H,)
        self.h_anchor: Int = _empty(0, dtype=np.int64)
        self.h_seq: Int = _empty(0, w, dtype=np.int64)
        self.h_state: Float = _empty(0, ns)
        self.h_node: Int = _empty(0, dtype=np.int64)  # its node of the last period
        self.h_dist: Float = _empty(0)
        self.h_boxed: Bool = _empty(0, dtype=bool)  # its centre left the accuracy
        self.h_resolved: Bool = _empty(0, dtype=bool)
        # the measured paths of the last periods, newest first (P,)
        self.p_key: Int = _empty(0, dtype=np.int64)
        self.p_path: Float = _empty(0, w, steps + 1, 2)
        self.p_sigma: Float = _empty(0, w)
        # the predicted paths, as a tree: per period (oldest first, the last W − 1), the paths
        # (N, S + 1, 2) of that period's nodes and the node of the period before (N,) (-1 for
        # an anchor's first period)
        self.n_path: list[Float] = []
        self.n_parent: list[Int] = []

    @property
    def hypotheses(self) -> int:
        """The hypotheses kept after the last period."""
        return int(self.h_anchor.size)

    def step(
        self,
        keys: Int,
        P: Float,
        accuracy: Float,
        state: Float,
        sigma: Float,
        measured: Float,
        start: Start,
        moves: Moves,
    ) -> WindowVerdict:
        """One period: the pairs' memory keys (B,), targets' parameter rows (B, NP) and
        accuracies (B,), measured states (B, NS), σ (B,) and paths (B, S + 1, 2), what the
        period's verification found (:class:`Start`) and δ's successors (``moves``) → the
        window's conclusions; the hypotheses are extended, pruned and remembered."""
        b, steps = keys.size, measured.shape[1] - 1
        if steps != self.steps:
            self._clear(steps)
        order = np.argsort(keys, kind="stable")
        sorted_keys = keys[order]

        def rows(stored: Int) -> Int:
            if b == 0 or stored.size == 0:
                return np.full(stored.size, -1, dtype=np.int64)
            at = np.minimum(np.searchsorted(sorted_keys, stored), b - 1)
            return np.where(sorted_keys[at] == stored, order[at], -1)

        hist, hist_sigma = self._history(rows(self.p_key), measured, sigma)
        # The anchors still in the window, of pairs measured again; their hypotheses.
        a_row = rows(self.a_key)
        keep = (a_row >= 0) & (self.a_age < self.size)
        renumber = np.cumsum(keep) - 1
        a_row, a_age = a_row[keep], self.a_age[keep] + 1
        a_state, a_sigma = self.a_state[keep], self.a_sigma[keep]
        a_open, a_team = self.a_open[keep].copy(), self.a_team[keep].copy()
        h_keep = keep[self.h_anchor]
        h_anchor = renumber[self.h_anchor[h_keep]]
        kids = self._extend(
            h_anchor,
            self.h_seq[h_keep],
            self.h_state[h_keep],
            self.h_node[h_keep],
            self.h_dist[h_keep],
            self.h_boxed[h_keep],
            self.h_resolved[h_keep],
            a_row,
            a_age,
            a_open,
            a_team,
            moves,
        )
        anchor, seq, q, node, dist, boxed, resolved = kids
        rr = a_row[anchor]
        at = a_age[anchor] - 1
        modes = seq[np.arange(anchor.size), at]
        new = self._anchors(b, state, sigma, start)
        f_row, f_mode = np.nonzero(start.modes & ~new.open[:, None])
        known = np.full(f_row.size, -1) if start.index is None else start.index[f_row, f_mode]
        redo = np.flatnonzero(known < 0)
        # One batch: the children over this period, and this period's candidates within
        # accuracy from the measured states (the states they predict at t_k+1) not predicted yet.
        every = np.concatenate([modes, f_mode[redo]])
        rows_all = np.concatenate([rr, f_row[redo]])
        samples = integrate_by_mode(
            self.core, every, np.concatenate([q, state[f_row[redo]]]), P[rows_all], steps
        )
        self.paths += int(every.size)
        e = anchor.size
        f_path, f_end = self._firsts(start, known, redo, samples[e:], f_mode, P[f_row])
        samples = samples[:e]
        pos = positions_by_mode(self.core, modes, samples, P[rr], self.xy)
        dist = np.maximum(dist, np.asarray(self.compare(pos, measured, rr), dtype=float))
        within = dist <= accuracy[rr]
        sig = hist_sigma[rr].max(axis=1)
        far = ~within & ~a_open[anchor] & (sig > 0)
        # Under noise a hypothesis leaving the accuracy is searched from the anchor's box: first
        # its coarsest level only (which refutes the far ones), then, for the anchors left with
        # no resolved hypothesis, to the full depth.
        if self.xy is None:
            a_open[np.unique(anchor[far])] = True
        elif np.any(far):
            box = (anchor, seq, pos, node, a_row, a_age, a_state, a_sigma, P, accuracy, hist)
            found, decided = self._box(np.flatnonzero(far), *box, hist_sigma, depth=0)
            within[found] = True
            boxed[found] = True
            resolved[found] &= decided
            sure = np.zeros(a_row.size, dtype=bool)
            sure[anchor[within & resolved]] = True
            again = found[~decided & ~sure[anchor[found]]]
            if again.size:
                found, decided = self._box(again, *box, hist_sigma, depth=ver.DEPTH)
                within[again] = False
                within[found] = True
                resolved[found] = decided
        alive = within & ~a_open[anchor]
        old = _Anchors(a_row, a_age, a_state, a_sigma, a_open, a_team)
        a = old.concat(new)
        f_seq = np.full((f_row.size, self.size), -1, dtype=np.int64)
        f_seq[:, 0] = f_mode
        f_dist = start.centre[f_row, f_mode]
        h_anchor = np.concatenate([anchor[alive], f_row + old.row.size])
        self.h_anchor = h_anchor
        self.h_seq = np.concatenate([seq[alive], f_seq])
        self.h_state = np.concatenate([samples[alive, -1], f_end])
        self._grow(
            np.concatenate([pos[alive], f_path]),
            np.concatenate([node[alive], np.full(f_row.size, -1, dtype=np.int64)]),
        )
        self.h_node = np.arange(self.h_anchor.size, dtype=np.int64)
        self.h_dist = np.concatenate([dist[alive], f_dist])
        # within only through the box search of the period
        self.h_boxed = np.concatenate([boxed[alive], ~(f_dist <= accuracy[f_row])])
        self.h_resolved = np.concatenate([resolved[alive], start.resolved[f_row, f_mode]])
        count = np.bincount(h_anchor, minlength=a.row.size)
        sure = np.bincount(h_anchor, weights=self.h_resolved, minlength=a.row.size) > 0
        best = np.full(a.row.size, np.inf)
        np.minimum.at(best, h_anchor, self.h_dist)
        dead = (count == 0) & ~a.open
        unsure = (count > 0) & ~sure & ~a.open
        unexplained = np.zeros(b, dtype=bool)
        alone = np.zeros(b, dtype=bool)
        doubt = np.zeros(b, dtype=bool)
        np.logical_or.at(unexplained, a.row, dead)
        np.logical_or.at(alone, a.row, dead & ~a.team)
        np.logical_or.at(doubt, a.row, unsure)
        distance = np.zeros(b)
        np.maximum.at(distance, a.row, np.where(a.open, 0.0, best))
        hyps = np.bincount(a.row[h_anchor], minlength=b).astype(np.int64)
        # Only the anchors with hypotheses go on: one found unexplained is reported in this
        # period, and one that concludes nothing has nothing more to say.
        live = count > 0
        self.opened += int(np.count_nonzero(a.open))
        self.h_anchor = (np.cumsum(live) - 1)[h_anchor]
        self.a_key, self.a_age = keys[a.row[live]], a.age[live]
        self.a_state, self.a_sigma = a.state[live], a.sigma[live]
        self.a_open, self.a_team = a.open[live], a.team[live]
        self.p_key, self.p_path, self.p_sigma = keys.copy(), hist, hist_sigma
        return WindowVerdict(unexplained, alone, doubt, distance, hyps)

    # --- the stages of a period ---------------------------------------------------------------

    def _history(self, at: Int, measured: Float, sigma: Float) -> tuple[Float, Float]:
        """The measured paths (B, W, S + 1, 2) and σ (B, W) of the last W periods, newest
        first (NaN and 0 where the pair was not measured)."""
        b, w = measured.shape[0], self.size
        hist = np.full((b, w, *measured.shape[1:]), np.nan)
        hs = np.zeros((b, w))
        seen = at >= 0
        hist[at[seen], 1:] = self.p_path[seen, :-1]
        hs[at[seen], 1:] = self.p_sigma[seen, :-1]
        hist[:, 0] = measured
        hs[:, 0] = sigma
        return hist, hs

    def _firsts(
        self, start: Start, known: Int, redo: Int, samples: Float, f_mode: Int, P: Float
    ) -> tuple[Float, Float]:
        """The anchors' first hypotheses (F,): their rows among the paths predicted already
        (-1 where not), those integrated here (``redo``) and their samples → their paths
        (F, S + 1, 2) over the period and the states at its end (F, NS)."""
        n = known.size
        path = np.empty((n, samples.shape[1], 2))
        end = np.empty((n, samples.shape[2]))
        got = np.flatnonzero(known >= 0)
        if got.size:
            assert start.paths is not None and start.ends is not None
            path[got] = start.paths[known[got]]
            end[got] = start.ends[known[got]]
        path[redo] = positions_by_mode(self.core, f_mode[redo], samples, P[redo], self.xy)
        end[redo] = samples[:, -1]
        return path, end

    def _grow(self, path: Float, parent: Int) -> None:
        """The nodes of this period: their paths (N, S + 1, 2) and parents (N,); the periods
        that no anchor reaches back to any more are forgotten."""
        self.n_path = [*self.n_path, path][-(self.size - 1) :]
        self.n_parent = [*self.n_parent, parent][-(self.size - 1) :]

    def _centre(self, pos: Float, node: Int, ages: Int, g: int) -> Float:
        """Children's paths of this period (F, S + 1, 2), their parents' nodes (F,) and ages
        (F,) → their paths over the window (F, g, S + 1, 2), oldest first, zeros past each
        age."""
        out = np.zeros((pos.shape[0], g, *pos.shape[1:]))
        at = ages - 1
        out[np.arange(pos.shape[0]), at] = pos
        for back in range(1, g):
            j = at - back
            on = np.flatnonzero(j >= 0)
            cur = node[on]
            out[on, j[on]] = self.n_path[-back][cur]
            node = node.copy()
            node[on] = self.n_parent[-back][cur]
        return out

    def _extend(
        self,
        anchor: Int,
        seq: Int,
        q: Float,
        node: Int,
        dist: Float,
        boxed: Bool,
        resolved: Bool,
        a_row: Int,
        a_age: Int,
        a_open: Bool,
        a_team: Bool,
        moves: Moves,
    ) -> tuple[Int, Int, Float, Int, Float, Bool, Bool]:
        """The hypotheses of the live anchors (H,) → their children (E,): every successor δ
        allows their last mode in this period. Anchors past the bound, or entering a set-valued
        mode, are marked open (in ``a_open``) and lose their children; those whose successors
        differ from the own knowledge's are marked in ``a_team``."""
        if anchor.size == 0:
            e = np.zeros(0, dtype=np.int64)
            return e, seq[:0], q[:0], node[:0], dist[:0], boxed[:0], resolved[:0]
        r = a_row[anchor]
        need, idx = np.unique(r, return_inverse=True)
        team, own = moves(need)
        last = seq[np.arange(anchor.size), a_age[anchor] - 2]
        nxt, nxt_own = team[idx, last], own[idx, last]
        a_team[np.unique(anchor[np.any(nxt != nxt_own, axis=1)])] = True
        parent, mode = np.nonzero(nxt)
        kid_anchor = anchor[parent]
        count = np.bincount(kid_anchor, minlength=a_row.size)
        a_open[count > self.limit] = True
        a_open[np.unique(kid_anchor[self.sets[mode]])] = True
        go = ~a_open[kid_anchor]
        parent, mode, kid_anchor = parent[go], mode[go], kid_anchor[go]
        kid_seq = seq[parent].copy()
        kid_seq[np.arange(parent.size), a_age[kid_anchor] - 1] = mode
        return (
            kid_anchor,
            kid_seq,
            q[parent],
            node[parent],
            dist[parent],
            boxed[parent],
            resolved[parent],
        )

    def _box(
        self,
        far: Int,
        anchor: Int,
        seq: Int,
        pos: Float,
        node: Int,
        a_row: Int,
        a_age: Int,
        a_state: Float,
        a_sigma: Float,
        P: Float,
        accuracy: Float,
        hist: Float,
        hist_sigma: Float,
        depth: int,
    ) -> tuple[Int, Bool]:
        """Children ``far`` (F,) whose centre left the accuracy under σ > 0 → those that some
        state of their anchor's uncertainty box may explain over the whole window so far
        (:func:`rulec.runtime.verify.verify_box` halving the box ``depth`` times at most), and
        whether each of those was decided (not left unresolved)."""
        assert self.xy is not None
        a = anchor[far]
        r, ages = a_row[a], a_age[a]
        g = int(ages.max())
        modes, Pc = seq[far, :g], P[r]
        steps, core, xy, s1 = self.steps, self.core, self.xy, self.steps + 1
        # Periods past a hypothesis's age are padding: zeros in both paths, at distance 0.
        pad = np.arange(g)[None, :] >= ages[:, None]  # (F, g)

        def window_paths(i: Int, Q: Float) -> Float:
            out = np.zeros((i.size, g, s1, 2))
            for j in range(g):
                on = np.flatnonzero(~pad[i, j])
                m = modes[i[on], j]
                samples = integrate_by_mode(core, m, Q[on], Pc[i[on]], steps)
                out[on, j] = positions_by_mode(core, m, samples, Pc[i[on]], xy)
                Q = Q.copy()
                Q[on] = samples[:, -1]
                self.paths += int(on.size)
            return out.reshape(i.size, g * s1, 2)

        def window_distance(p: Float, q: Float, rows: Int) -> Float:
            n = p.shape[0]
            d = np.asarray(
                self.compare(
                    np.ascontiguousarray(p.reshape(n * g, s1, 2)),
                    np.ascontiguousarray(q.reshape(-1, s1, 2)),
                    (g * rows[:, None] + np.arange(g)).reshape(-1),
                ),
                dtype=float,
            )
            out: Float = d.reshape(n, g).max(axis=1)
            return out

        Q0 = a_state[a]
        centre = self._centre(pos[far], node[far], ages, g)
        # The measured paths of each window, oldest first, then the padding.
        back = np.clip(ages[:, None] - 1 - np.arange(g)[None, :], 0, None)
        meas = hist[r[:, None], back]
        meas[pad] = 0.0
        own_sigma = np.where(pad, 0.0, hist_sigma[r[:, None], back]).max(axis=1)
        box = ver.verify_box(
            window_paths,
            Q0,
            xy,
            3.0 * a_sigma[a],
            centre.reshape(far.size, g * s1, 2),
            meas.reshape(far.size, g * s1, 2),
            accuracy[r],
            sensing.margin(own_sigma),
            depth=depth,
            distance=window_distance,
        )
        return far[box.within], box.resolved[box.within]

    def _anchors(self, b: int, state: Float, sigma: Float, start: Start) -> _Anchors:
        """The anchors taken in this period, one per pair (B,)."""
        opened = np.any(start.modes & self.sets, axis=1) | (start.modes.sum(axis=1) > self.limit)
        return _Anchors(
            np.arange(b, dtype=np.int64),
            np.ones(b, dtype=np.int64),
            np.asarray(state, dtype=float),
            np.asarray(sigma, dtype=float),
            opened,
            np.asarray(start.consensus, dtype=bool).copy(),
        )


@dataclass(frozen=True)
class _Anchors:
    row: Int
    age: Int
    state: Float
    sigma: Float
    open: Bool
    team: Bool

    def concat(self, other: _Anchors) -> _Anchors:
        return _Anchors(
            np.concatenate([self.row, other.row]),
            np.concatenate([self.age, other.age]),
            np.concatenate([self.state, other.state]),
            np.concatenate([self.sigma, other.sigma]),
            np.concatenate([self.open, other.open]),
            np.concatenate([self.team, other.team]),
        )
