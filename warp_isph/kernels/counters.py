"""Folding per-chunk counter slots into a run counter (:mod:`warp_isph.threads`)."""

import warp as wp

FOLD_SUM = wp.constant(0)
FOLD_MAX = wp.constant(1)


@wp.kernel
def fold_counters(slots: wp.array(dtype=wp.int32), count: int, op: int, target: wp.array(dtype=wp.int32)):
    """target[0] += sum(slots) (op FOLD_SUM) or max(target[0], slots) (FOLD_MAX), in slot
    order; the slots are reset to 0. One thread."""
    t = target[0]
    for k in range(count):
        if op == FOLD_SUM:
            t += slots[k]
        else:
            t = wp.max(t, slots[k])
        slots[k] = 0
    target[0] = t
