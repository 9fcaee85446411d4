"""The moving sequence: which objects to move, in what order, so that the target can be grasped.

Pure set logic over rows of the scene (``docs/method.md``, Moving sequence). Each grasp has a
*blocker set*, the objects in its hand's way in the initial scene (:mod:`ecgrasp.place.gripper`).
An object can be picked once every blocker of one of its grasps has been moved; an object with
no grasp that fits the gripper cannot be moved at all (an obstacle that stays); the target can
be grasped once every blocker of one of its grasps has been moved. Placements are kept out of
the hand's way of every later pick and of the target's grasp, so moving an object only ever
removes blockers: "pickable" only grows as objects are moved.

The search is breadth-first over the sets of moved objects, one more move per level, each move
a pickable object among those that matter (the blockers of the target's grasps and, in turn,
of their grasps): the first level holding a set that frees a target grasp has the fewest moves,
and every such set of that level is a candidate. It is exact while a level has at most
``beam_width`` sets (always, with up to 6 objects that matter: at most C(6, 3) = 20 per level);
above that each level keeps the ``beam_width`` sets nearest a free target grasp (then fewest
total distance to the target), a beam search, and says so.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass


@dataclass(frozen=True)
class Candidate:
    """One shortest sequence: the moves in order, the target grasps it frees."""

    order: tuple[int, ...]
    target_grasps: tuple[int, ...]


@dataclass(frozen=True)
class SequenceResult:
    """What :func:`search_sequences` found.

    ``candidates`` is empty when no sequence frees any target grasp; ``exact`` is False when a
    level was cut to the beam; ``relevant`` are the rows that matter; ``levels`` the number of
    levels explored; ``states`` the sets looked at.
    """

    candidates: list[Candidate]
    exact: bool
    relevant: tuple[int, ...]
    levels: int
    states: int


def relevant_rows(
    target_blockers: Sequence[frozenset[int]],
    pick_blockers: Mapping[int, Sequence[frozenset[int]]],
) -> tuple[int, ...]:
    """The movable rows that matter: blockers of a target grasp whose blockers are all movable,
    and, transitively, blockers of their grasps. Sorted."""
    movable = {r for r, opts in pick_blockers.items() if opts}
    todo = [r for need in target_blockers if need <= movable for r in need]
    seen: set[int] = set()
    while todo:
        r = todo.pop()
        if r in seen:
            continue
        seen.add(r)
        for need in pick_blockers[r]:
            todo.extend(b for b in need if b in movable and b not in seen)
    return tuple(sorted(seen))


def search_sequences(
    target_blockers: Sequence[frozenset[int]],
    pick_blockers: Mapping[int, Sequence[frozenset[int]]],
    *,
    priority: Mapping[int, float] | None = None,
    beam_width: int = 64,
    max_moves: int | None = None,
    max_candidates: int = 8,
) -> SequenceResult:
    """The shortest sequences of moves that free a grasp of the target.

    Parameters
    ----------
    target_blockers : sequence of frozenset of int
        Per grasp of the target (index k), the rows in its way.
    pick_blockers : mapping of int to sequence of frozenset of int
        Per row other than the target, per grasp of it, the rows in that grasp's way; an empty
        sequence for a row that cannot be grasped.
    priority : mapping of int to float, optional
        Smaller first: the order in which moves are tried (the distance to the target), which
        orders the candidates and breaks the beam's ties. Default: the row.
    beam_width : int
        Sets kept per level beyond which the search is a beam search.
    max_moves : int, optional
        Give up beyond this many moves (default: the number of relevant rows).
    max_candidates : int
        Candidates returned at most.

    Returns
    -------
    SequenceResult
    """
    prio = priority or {}
    rel = relevant_rows(target_blockers, pick_blockers)
    order_rows = sorted(rel, key=lambda r: (prio.get(r, float(r)), r))
    free_now = [k for k, need in enumerate(target_blockers) if not need]
    if free_now:
        return SequenceResult([Candidate((), tuple(free_now))], True, rel, 0, 1)
    limit = len(rel) if max_moves is None else min(max_moves, len(rel))
    viable = [(k, need) for k, need in enumerate(target_blockers) if need <= set(rel)]

    def pickable(r: int, done: frozenset[int]) -> bool:
        return any(need <= done for need in pick_blockers[r])

    def score(done: frozenset[int]) -> tuple[int, float]:
        left = min((len(need - done) for _, need in viable), default=len(rel) + 1)
        return left, sum(prio.get(r, float(r)) for r in done)

    level: dict[frozenset[int], tuple[int, ...]] = {frozenset(): ()}
    exact = True
    states = 1
    for depth in range(1, limit + 1):
        nxt: dict[frozenset[int], tuple[int, ...]] = {}
        for done, path in level.items():
            for r in order_rows:
                if r in done or not pickable(r, done):
                    continue
                s = done | {r}
                if s not in nxt:
                    nxt[s] = (*path, r)
        states += len(nxt)
        if not nxt:
            return SequenceResult([], exact, rel, depth, states)
        found = []
        for s, path in nxt.items():
            ks = tuple(k for k, need in viable if need <= s)
            if ks:
                found.append(Candidate(path, ks))
        if found:
            found.sort(key=lambda c: [prio.get(r, float(r)) for r in c.order])
            return SequenceResult(found[:max_candidates], exact, rel, depth, states)
        if len(nxt) > beam_width:
            exact = False
            keep = sorted(nxt, key=lambda s: (score(s), sorted(s)))[:beam_width]
            nxt = {s: nxt[s] for s in keep}
        level = nxt
    return SequenceResult([], exact, rel, limit, states)
