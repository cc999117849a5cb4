"""The nearest-obstacle pass of a planning tick: candidate x step x obstacle distances and
their minimum over obstacles, without (K, H, N) arrays.

Two implementations give the same float64 bits:

- ``numpy``: blocks of candidates whose (b, H, N) temporaries stay within a core's cache;
- ``numba``: one compiled loop over candidates, steps and obstacles, with no temporaries
  at all (the optional extra ``navkit[fast]``, ``pip install ".[fast]"`` from the checkout).

:func:`nearest_pass` uses the compiled kernel when numba is installed and ``NAVKIT_KERNEL``
is not ``numpy``; :func:`use_kernel` switches at run time. ``NAVKIT_KERNEL=numba`` without
numba installed is an error naming the extra, never a silent fall-back.

Every value is computed by the same float64 operations in the same order in both: the
sampled centre distance as the square root of the summed squared offsets, the start and
the exact closest approach of a step (where its ends are close) with ``hypot`` (numpy's
and numba's both call the C library's), less the contact distance, less each widening
term in turn. The compiled kernel is built without fast-math, so that no operations are
fused or reordered; ``tests/test_kernels.py`` checks the two against each other and
against the full arrays, bit for bit. These are the operations of navkit before the
kernels existed, so results did not change with them.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

#: Sweep distances are computed exactly below this surface distance [m] (see TickContext).
SWEEP_EXACT_BELOW_M = 1.0

#: The implementations of :func:`nearest_pass`.
KERNELS = ("numpy", "numba")

#: :func:`sweep_block` with ``least_only`` bounds which exact approaches may be the least
#: only where a block has more than this many to compute per candidate and step (below,
#: the bound costs more than it saves; the results are the same either way).
LEAST_ONLY_FROM_APPROACHES_PER_STEP = 1

#: :func:`sweep_block` computes every step's exact approach, and keeps those it needs, where
#: more than this fraction of a block's steps need one (the contingency checks' margins of
#: several metres); below, it computes only those, one by one. The same bits either way.
DENSE_APPROACHES_FROM = 0.25

#: Rounding margin [m] of exact pruning (:func:`may_be_least`): far above float64
#: rounding at any arena size, far below any distance that matters.
PRUNE_SLACK_M = 1e-6


def may_be_least(lower: NDArray[np.float64], least_upper: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Whether a distance known to be at least ``lower`` [m] may be the least of its set, or
    tied with it, when some member of the set is at most ``least_upper`` [m] (broadcast
    against each other): the rule of every exact pruning (here and in
    :mod:`navkit.plugin.pruning`), with :data:`PRUNE_SLACK_M` on each side for rounding.
    A distance for which it is False is greater than the set's least, whatever its value."""
    may: NDArray[np.bool_] = lower <= least_upper + 2 * PRUNE_SLACK_M  # one pass over ``lower``
    return may


def centre_distance(trajectories: NDArray, obstacle_x: NDArray, obstacle_y: NDArray) -> NDArray:
    """(K, H, N) distances from rollout positions (K, H, 3) to obstacle centres given as
    (N, 1, 1) or (N, 1, H) coordinates.

    Computed obstacle-major, (N, K, H) in memory, and returned as a (K, H, N) view:
    reductions over obstacles then run over contiguous slabs, several times faster than
    over a short last axis.
    """
    dx = trajectories[None, :, :, 0] - obstacle_x
    dy = trajectories[None, :, :, 1] - obstacle_y
    dx *= dx
    dy *= dy
    dx += dy
    return np.moveaxis(np.sqrt(dx, out=dx), 0, 2)


def start_distance(here: NDArray, obstacle_now: NDArray, contact: NDArray) -> NDArray:
    """(N,) surface distance [m] from the robot's position now (2,) to each obstacle now (N, 2)."""
    return np.hypot(here[0] - obstacle_now[:, 0], here[1] - obstacle_now[:, 1]) - contact


def _nonzero(mask: NDArray[np.bool_]) -> tuple[NDArray[np.intp], ...]:
    """The indices of ``mask``'s (b, H, N) True elements, as np.nonzero's but in no
    particular order: found over its memory in the order it is laid out, obstacle-major
    (N, b, H) where it is (several times faster than np.nonzero over the strided view)."""
    major = np.moveaxis(mask, 2, 0)
    if not major.flags.c_contiguous:
        return np.nonzero(mask)
    nn, kk, hh = np.unravel_index(np.flatnonzero(major), major.shape)
    return kk, hh, nn


def _closest_approach(a: NDArray[np.float64], d: NDArray[np.float64]) -> NDArray[np.float64]:
    """The least centre distance [m] over a step whose relative offset (robot less obstacle)
    starts at ``a`` and changes by ``d`` (each (2, ...): x, then y): at the fraction s of
    the step, clipped to [0, 1], nearest the line, as ``hypot``. Every exact approach of
    :func:`sweep_block` is these operations, so each gives the same bits however many are
    computed together."""
    a0, a1, d0, d1 = a[0], a[1], d[0], d[1]
    length2 = d0 * d0 + d1 * d1
    s = np.clip(-(a0 * d0 + a1 * d1) / np.where(length2 > 0, length2, 1.0), 0.0, 1.0)
    approach: NDArray[np.float64] = np.hypot(a0 + s * d0, a1 + s * d1)
    return approach


def sweep_block(
    sampled: NDArray[np.float64],
    trajectories: NDArray[np.float64],
    here: NDArray[np.float64],
    obstacle_now: NDArray[np.float64],
    obstacle_path: NDArray[np.float64],
    contact: NDArray[np.float64],
    half_step: float,
    exact_below_m: float = SWEEP_EXACT_BELOW_M,
    least_only: Sequence[NDArray[np.float64]] | None = None,
) -> NDArray[np.float64]:
    """The swept surface distances (b, H, N) [m] of the candidates whose rollouts are
    ``trajectories`` (b, H, 2 or 3: x, y first), from their sampled surface distances
    ``sampled`` (b, H, N): the lesser of each step's two ends, replaced by the exact closest
    approach wherever it is below ``exact_below_m`` [m] (default :data:`SWEEP_EXACT_BELOW_M`).
    here: (2,) the robot's position now; obstacle_now (N, 2), obstacle_path (N, H, 2) and
    contact (N,) the obstacles' positions now, at each rollout instant and their contact
    distances [m]. half_step: half the largest relative displacement of robot and obstacle
    in one step [m].

    least_only: for a caller that reads only the least over obstacles, less the widening
    terms given (each (H, N) [m], possibly none), and which obstacle it belongs to. Then
    (where there are more than :data:`LEAST_ONLY_FROM_APPROACHES_PER_STEP` to compute per
    candidate and step) the exact approach is computed only where it may be that least (:func:`may_be_least`:
    at least the lesser end less ``half_step`` less the widening, against the least over
    obstacles of the lesser end less the widening); elsewhere the lesser end stays, larger
    than the least either way, so the least and its first row are the same bits."""
    b, h, n = sampled.shape
    start = start_distance(here, obstacle_now, contact)
    # The lesser of each step's ends (the start, or the step before, and its own), in
    # sampled's memory layout (obstacle-major from centre_distance).
    lesser = np.empty_like(sampled)
    np.minimum(np.broadcast_to(start, (b, n)), sampled[:, 0], out=lesser[:, 0])
    np.minimum(sampled[:, :-1], sampled[:, 1:], out=lesser[:, 1:])
    # Within a step every point lies within half the relative displacement of an end, so
    # steps whose ends are both far cannot come closer than exact_below_m.
    lower = lesser - half_step
    exact = lower < exact_below_m
    # The bound costs three passes over the block: worth it only where there are more
    # approaches to skip than LEAST_ONLY_FROM_APPROACHES_PER_STEP a candidate and step.
    if least_only is not None and np.count_nonzero(exact) > LEAST_ONLY_FROM_APPROACHES_PER_STEP * b * h:
        upper = lesser
        for term in least_only:
            upper = upper - term
            lower = lower - term
        exact &= may_be_least(lower, upper.min(axis=2, keepdims=True))
    approaches = np.count_nonzero(exact)
    if approaches > DENSE_APPROACHES_FROM * exact.size:
        # Most steps need their approach: computing every step's, obstacle-major (N, b, H),
        # and keeping those needed is several times faster than gathering and scattering
        # them one by one; each is the same operations on the same values, so the same bits.
        robot = np.moveaxis(trajectories[:, :, :2], 2, 0)  # (2, b, H)
        robot_start = np.concatenate([np.broadcast_to(here[:, None, None], (2, b, 1)), robot[:, :, :-1]], axis=2)
        obstacle = np.moveaxis(obstacle_path, 2, 0)[:, :, None, :]  # (2, N, 1, H)
        obstacle_start = np.concatenate([obstacle_now.T[:, :, None, None], obstacle[..., :-1]], axis=3)
        a = robot_start[:, None] - obstacle_start  # (2, N, b, H)
        approach = _closest_approach(a, (robot[:, None] - obstacle) - a) - contact[:, None, None]
        np.copyto(lesser, np.moveaxis(approach, 0, 2), where=exact)
    elif approaches:
        kk, hh, nn = _nonzero(exact)
        robot_end = trajectories[kk, hh, :2]
        robot_start = np.where((hh > 0)[:, None], trajectories[kk, np.maximum(hh - 1, 0), :2], here)
        obstacle_end = obstacle_path[nn, hh]
        obstacle_start = np.where((hh > 0)[:, None], obstacle_path[nn, np.maximum(hh - 1, 0)], obstacle_now[nn])
        a = robot_start - obstacle_start
        lesser[kk, hh, nn] = _closest_approach(a.T, ((robot_end - obstacle_end) - a).T) - contact[nn]
    return lesser


def _numpy_pass(
    trajectories: NDArray,
    here: NDArray,
    obstacle_now: NDArray,
    path: NDArray,
    contact: NDArray,
    terms: list[NDArray],
    surface: bool,
    between_steps: bool,
    half_step: float,
    rows: bool,
    sampled: bool,
    block_elements: int,
) -> tuple[NDArray, NDArray, NDArray]:
    k, h = trajectories.shape[:2]
    n = path.shape[0]
    distance = np.empty((k, h))
    row = np.zeros((k, h), dtype=np.int64)
    least_sampled = np.empty((k, h)) if sampled else np.empty((0, 0))
    obstacle_x, obstacle_y = path[:, None, :, 0], path[:, None, :, 1]
    block = max(1, block_elements // (h * n))
    for first in range(0, k, block):
        rollouts = trajectories[first : first + block]
        d = centre_distance(rollouts, obstacle_x, obstacle_y)
        if surface:
            d = d - contact
        if sampled:
            least_sampled[first : first + block] = d.min(axis=2)
        if between_steps:
            d = sweep_block(d, rollouts, here, obstacle_now, path, contact, half_step, least_only=terms)
        for term in terms:
            d = d - term
        if rows:
            nearest = np.argmin(d, axis=2)
            row[first : first + block] = nearest
            distance[first : first + block] = np.take_along_axis(d, nearest[:, :, None], axis=2)[:, :, 0]
        else:
            distance[first : first + block] = d.min(axis=2)
    return distance, row, least_sampled


_numba_pass: Any = None
_selected: str | None = None


def _load_numba() -> Any:
    global _numba_pass
    if _numba_pass is None:
        from navkit.kernels.compiled import nearest_pass_compiled  # noqa: PLC0415 (optional: navkit[fast], numba)

        _numba_pass = nearest_pass_compiled
    return _numba_pass


def numba_available() -> bool:
    """Whether numba, the optional extra ``navkit[fast]``, is installed."""
    try:
        import numba  # noqa: F401, PLC0415 (optional: navkit[fast])
    except ImportError:
        return False
    return True


def use_kernel(name: str | None) -> str:
    """Select the implementation of navkit's kernels (:func:`nearest_pass`, and MPPI's in
    :mod:`navkit.kernels.mppi`, loaded on the first MPPI tick): ``"numpy"``, ``"numba"``,
    or None for the default (``NAVKIT_KERNEL`` if set, else numba where installed, else numpy).
    Returns the name selected. ``"numba"`` without numba installed raises ImportError
    naming the extra."""
    global _selected
    if name is None:
        name = os.environ.get("NAVKIT_KERNEL") or ("numba" if numba_available() else "numpy")
        source = f"NAVKIT_KERNEL={name!r}" if os.environ.get("NAVKIT_KERNEL") else name
    else:
        source = repr(name)
    if name not in KERNELS:
        raise ValueError(f"kernel {source} is unknown; valid kernels: {', '.join(KERNELS)}")
    if name == "numba":
        if not numba_available():
            raise ImportError(
                f"kernel {source} needs numba, the optional extra navkit[fast]: "
                'pip install ".[fast]" (from the checkout)'
            )
        _load_numba()
    _selected = name
    return name


def selected_kernel() -> str:
    """The implementation :func:`nearest_pass` uses (selecting the default on first call)."""
    return _selected if _selected is not None else use_kernel(None)


def nearest_pass(
    trajectories: NDArray[np.float64],
    here: NDArray[np.float64],
    obstacle_now: NDArray[np.float64],
    path: NDArray[np.float64],
    contact: NDArray[np.float64],
    terms: list[NDArray[np.float64]],
    *,
    surface: bool,
    between_steps: bool,
    half_step: float,
    rows: bool,
    sampled: bool,
    block_elements: int = 1 << 15,
) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.float64]]:
    """The least distance over obstacles at each rollout step, and where it comes from.

    trajectories: (K, H, 3) rollout poses. here: (2,) the robot's position now [m].
    obstacle_now: (N, 2), path: (N, H, 2) the obstacles' positions now and at each rollout
    instant [m], N >= 1. contact: (N,) contact distances [m]. terms: widening amounts (H, N)
    [m], subtracted in order. surface: subtract ``contact`` (else centre distance).
    between_steps: the closest approach during each step (surface only), exact below
    :data:`SWEEP_EXACT_BELOW_M` given ``half_step`` [m]. rows: find the nearest obstacle's
    row (the first on ties). sampled: also the least sampled surface distance.

    Returns (distance (K, H) [m], row (K, H), zeros unless ``rows``, sampled (K, H) [m],
    empty unless ``sampled``).
    """
    kernel = selected_kernel()
    if kernel == "numba":
        h, n = trajectories.shape[1], path.shape[0]
        widen = np.zeros((len(terms), h, n))
        for i, term in enumerate(terms):
            widen[i] = term
        return _numba_pass(
            np.ascontiguousarray(trajectories),
            np.ascontiguousarray(here, dtype=float),
            np.ascontiguousarray(obstacle_now),
            np.ascontiguousarray(path.transpose(1, 0, 2)),
            np.ascontiguousarray(contact),
            widen,
            surface,
            between_steps,
            float(half_step),
            rows,
            sampled,
            SWEEP_EXACT_BELOW_M,
        )
    return _numpy_pass(
        trajectories,
        here,
        obstacle_now,
        path,
        contact,
        terms,
        surface,
        between_steps,
        half_step,
        rows,
        sampled,
        block_elements,
    )


def closest_approach(trajectories: NDArray[np.float64], point: NDArray[np.float64]) -> NDArray[np.float64]:
    """(K,) each rollout's closest approach [m] to ``point`` (2,): the least over its poses
    (K, H, 2 or 3: x, y first) of ``hypot`` of the offset, as
    ``np.hypot(x - px, y - py).min(axis=1)`` gives it (numpy), bit for bit (numba: the
    same ``hypot``, taken only where it may be the least)."""
    if selected_kernel() == "numba":
        from navkit.kernels.compiled import closest_approach_compiled  # noqa: PLC0415 (optional: navkit[fast])

        out = np.empty(trajectories.shape[0])
        return closest_approach_compiled(  # type: ignore[no-any-return]
            trajectories, np.ascontiguousarray(point, dtype=float), PRUNE_SLACK_M, out
        )
    distance: NDArray[np.float64] = np.hypot(trajectories[:, :, 0] - point[0], trajectories[:, :, 1] - point[1])
    return distance.min(axis=1)


def warm_up() -> str:
    """Load the selected kernel now (numba: import it and load its compiled code, about
    half a second): done before a pool of worker processes is forked, each worker inherits
    it instead of loading it again. Returns the kernel's name."""
    kernel = selected_kernel()
    trajectories = np.zeros((1, 2, 3))
    path = np.ones((1, 2, 2))
    nearest_pass(
        trajectories,
        np.zeros(2),
        np.ones((1, 2)),
        path,
        np.zeros(1),
        [],
        surface=True,
        between_steps=True,
        half_step=0.1,
        rows=True,
        sampled=True,
    )
    return kernel
