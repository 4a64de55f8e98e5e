"""The memory a solver needs, checked before it allocates (a clear error instead of MemoryError)."""

from __future__ import annotations

import os

from .errors import CaseError

BYTES_PER_PARTICLE = 256          # particle fields, PPE vectors, solver buffers [bytes]
BYTES_PER_NEIGHBOUR = 25          # neighbour index, kernel factor, PPE weight, pair buffers, per list slot [bytes]
USABLE_FRACTION = 0.9


def solver_bytes(n: int, max_neighbours: int, multigrid: bool = False) -> int:
    """Bytes of device arrays a solver of ``n`` particles with neighbour lists ``max_neighbours`` wide
    holds (measured: 2.9 kB per particle in 2D at 101 slots, 13 kB in 3D at 541), with the
    multigrid preconditioner's scratch (416 bytes per particle, allocated at the first solve) when
    ``multigrid``."""
    from .kernels.amg_cpu import SCRATCH_BYTES_PER_ROW

    per = BYTES_PER_PARTICLE + BYTES_PER_NEIGHBOUR * int(max_neighbours)
    return int(n) * (per + (SCRATCH_BYTES_PER_ROW if multigrid else 0))


def device_memory(device) -> int | None:
    """Memory of ``device`` [bytes]: a GPU's total, the host's physical memory for the CPU (None if unknown)."""
    if not device.is_cpu:
        return int(getattr(device, "total_memory", 0)) or None
    try:
        return int(os.sysconf("SC_PHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return None


def check_fits(n: int, max_neighbours: int, device, spacing: float, multigrid: bool = False) -> None:
    """CaseError when the solver's arrays (with the multigrid's scratch when ``multigrid``) would
    not fit in ``device``'s memory."""
    need, have = solver_bytes(n, max_neighbours, multigrid), device_memory(device)
    if have is not None and need > USABLE_FRACTION * have:
        raise CaseError(f"{n} particles need about {need / 1e9:.3g} GB of memory, more than the "
                        f"{have / 1e9:.3g} GB of {device}; allowed: a coarser numerics.spacing (now {spacing:g} m; "
                        "memory scales with 1/spacing^dim) or a device with more memory")


def _ours(v) -> bool:
    """A warp_isph object, or an instance of one of its Warp structs (whose class Warp derives
    from the declared one)."""
    return any(c.__module__.startswith("warp_isph") for c in type(v).__mro__)


def held_bytes(obj, _seen: set | None = None) -> int:
    """Bytes of the Warp arrays held by ``obj`` and by the warp_isph objects it holds (attributes,
    and lists, tuples and dicts of them; the fields of its Warp structs), each array counted once."""
    import warp as wp

    seen = set() if _seen is None else _seen
    total = 0
    for value in vars(obj).values():
        items = value.values() if isinstance(value, dict) else (value if isinstance(value, (list, tuple)) else [value])
        for v in items:
            if id(v) in seen:
                continue
            if isinstance(v, wp.array):
                seen.add(id(v))
                total += v.capacity
            elif hasattr(v, "__dict__") and not isinstance(v, type) and _ours(v):
                seen.add(id(v))
                total += held_bytes(v, seen)
    return total
