"""Row kernels on several CPU threads: one launch split into contiguous chunks of rows.

Warp runs a CPU kernel on the calling thread, and a launch releases Python's
GIL while the kernel runs, so launches of disjoint row ranges from several
Python threads run at the same time. The solver's pair passes are gathers
(each row writes only its own particle), so a split launch computes exactly
what one launch computes, bit for bit, whatever the number of threads; the
two counters written with ``atomic_*`` (neighbour overflow, wall crossings)
get one slot per chunk, folded after the launch in chunk order
(:func:`warp_isph.kernels.counters.fold_counters`), since Warp's CPU atomics are
plain read-modify-writes.

Kernel convention: the first parameter is ``offset: int`` (row = ``wp.tid() +
offset``); a kernel with a counter takes ``slot: int`` second. On CUDA, or
with one thread, a call is one ordinary launch with offset 0 and slot 0.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from typing import Sequence

import warp as wp

from .kernels.counters import FOLD_SUM, fold_counters

# rows below which a chunk is not split off: handing a chunk to another thread costs ~70-100 us
# (a thread wake-up measured on a 2-CPU virtual machine), a pair pass ~0.2-0.5 us per row
MIN_ROWS_PER_CHUNK = 1024


def available_cpus() -> int:
    """CPUs this process may run on (its affinity mask; os.cpu_count() where that is unknown)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def resolve_threads(threads: int) -> int:
    """``threads`` >= 1 as given; 0 = every CPU available to the process."""
    return available_cpus() if threads == 0 else int(threads)


class RowLauncher:
    """Launches row kernels on ``threads`` CPU threads (1 = plain launches; always 1 on CUDA)."""

    def __init__(self, device: wp.DeviceLike, threads: int = 1) -> None:
        self.device = wp.get_device(device)
        self.threads = 1 if self.device.is_cuda else max(1, int(threads))
        self._pool = ThreadPoolExecutor(self.threads - 1, thread_name_prefix="warp_isph") if self.threads > 1 else None
        self._slots = None

    def chunks(self, n: int, split: int | None = None) -> list[tuple[int, int]]:
        """(offset, rows) of the chunks of [0, n): [0, split) (default n) in equal parts of at least
        MIN_ROWS_PER_CHUNK rows, the rows from ``split`` on (cheap rows, e.g. wall particles in a
        fluid-only pass) added to the last; one chunk where ``split`` is below 2 MIN_ROWS_PER_CHUNK."""
        split = n if split is None else max(0, min(int(split), n))
        k = min(self.threads, max(1, split // MIN_ROWS_PER_CHUNK))
        if k <= 1:
            return [(0, n)]
        bounds = [split * c // k for c in range(k + 1)]
        bounds[-1] = n
        return [(bounds[c], bounds[c + 1] - bounds[c]) for c in range(k)]

    def launch(self, kernel, n: int, inputs: Sequence, outputs: Sequence = (), *, split: int | None = None,
               counter: wp.array | None = None, fold: int = FOLD_SUM) -> None:
        """Launch ``kernel`` over rows [0, n) (see :meth:`chunks` for ``split``). ``counter``: a (1,)
        int32 run counter the kernel updates with ``atomic_*`` (its last output, after ``outputs``;
        the kernel takes its slot after the offset): each chunk counts in a slot of its own, folded
        into ``counter[0]`` by ``fold`` (FOLD_SUM or FOLD_MAX) afterwards."""
        parts = self.chunks(n, split) if self._pool is not None else [(0, n)]
        slots = counter if (counter is None or len(parts) == 1) else self._counter_slots()

        def run(c: int) -> None:
            offset, rows = parts[c]
            head = [offset] if counter is None else [offset, c]
            tail = [] if counter is None else [slots]
            wp.launch(kernel, dim=rows, inputs=[*head, *inputs], outputs=[*outputs, *tail], device=self.device)

        if len(parts) == 1:
            run(0)
            return
        futures = [self._pool.submit(run, c) for c in range(1, len(parts))]
        run(0)
        for f in futures:
            f.result()
        if counter is not None:
            wp.launch(fold_counters, dim=1, inputs=[slots, len(parts), fold], outputs=[counter], device=self.device)

    def _counter_slots(self) -> wp.array:
        if self._slots is None:
            self._slots = wp.zeros(self.threads, dtype=wp.int32, device=self.device)
        return self._slots

    def close(self) -> None:
        """Stop the worker threads (also on garbage collection)."""
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:       # noqa: BLE001 -- interpreter shutdown
            pass
