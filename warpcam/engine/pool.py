"""The CPU thread pool and kernel warm-up that the engine and the renderers share.

One Warp CPU launch runs on one thread, and launches release the GIL: a job split into disjoint slices (point
ranges, image-row bands, compaction blocks) runs on all cores through one long-lived pool per thread count.

Warp resolves a generic kernel's overload and loads its module on the kernel's first launch, and concurrent
first launches race inside Warp (1.19): the first time a ``key`` (a kernel, or a kernel and its point type) is
run, its first task runs alone on the calling thread, and only then the rest go to the pool.
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Callable, Hashable, Iterable
from concurrent.futures import ThreadPoolExecutor

import numpy as np

_POOLS: dict[int, ThreadPoolExecutor] = {}
_WARMED: set = set()  # keys whose first task has run alone


def cpu_threads(threads) -> int:
    """The number of CPU threads to use: ``threads`` validated, or every core for None.

    Raises
    ------
    ValueError
        ``threads`` is not a positive integer (``bool`` included).
    """
    threads = (os.cpu_count() or 1) if threads is None else threads
    if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or threads < 1:
        raise ValueError(f"threads must be a positive integer, got {threads!r}")
    return int(threads)


#: camera × point pairs below which a CPU call runs on one thread by default. On the 2-core VM this was measured
#: on, two threads ran at 0.75× of one at 3·10⁴ points, 0.82× at 10⁵ and 0.97× at 3·10⁵ (a Projector, the machine
#: loaded by other jobs), and 1.4-1.8× faster at 10⁷: waking a pool thread costs tens of µs and the second core is
#: often busy.
SMALL_CALL = 1 << 20


#: how many times its camera × point pairs a compacted or z-buffered call counts for :func:`call_threads` (per
#: point they cost 2-8 × the dense projection; compaction of 10⁶ points took 8.5 ms on one thread, 5.0 on two)
HEAVY_CALL = 2


def call_threads(threads, work: int, device: str, heavy: bool = False) -> int:
    """The threads of one engine call: ``threads`` validated (:func:`cpu_threads`), or by default one for a
    CPU call of fewer than :data:`SMALL_CALL` camera × point pairs (fewer than ``SMALL_CALL / HEAVY_CALL`` for a
    ``heavy`` one: compaction or the z-buffer) and every core above."""
    if threads is None and (device != "cpu" or work * (HEAVY_CALL if heavy else 1) < SMALL_CALL):
        return 1
    return cpu_threads(threads)


def cpu_pool(threads: int) -> ThreadPoolExecutor:
    """The long-lived pool of ``threads`` workers (one per thread count, created on first use)."""
    if threads not in _POOLS:
        _POOLS[threads] = ThreadPoolExecutor(max_workers=threads, thread_name_prefix="warpcam")
    return _POOLS[threads]


def run_tasks(key: Hashable, tasks: list[Callable[[], object]], threads: int) -> None:
    """Run every task (each writing only its own part of the outputs): on the pool with ``threads`` ≥ 2, else
    here in order. The first time ``key`` is seen its first task runs alone here first (the warm-up)."""
    if key not in _WARMED and tasks:
        tasks[0]()
        _WARMED.add(key)
        tasks = tasks[1:]
    if threads > 1 and len(tasks) > 1:
        list(cpu_pool(threads).map(lambda task: task(), tasks))
    else:
        for task in tasks:
            task()


def on_pool(key: Hashable, fn: Callable[[int, int], object], bounds: Iterable, threads: int) -> None:
    """``fn(bounds[k], bounds[k + 1])`` for every non-empty range, through :func:`run_tasks` (an empty range has
    nothing to do, and must not be the warm-up)."""
    pairs = [(a, b) for a, b in itertools.pairwise(int(b) for b in bounds) if b > a]
    run_tasks(key, [lambda a=a, b=b: fn(a, b) for a, b in pairs], threads)
