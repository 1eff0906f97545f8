"""What this machine can hold: the size guards that run before a packing, a mesh or a solve.

Each stage estimates its memory from its size (spheres, mesh nodes or triangles, lattice
particles; the bytes per item are measured, ``benchmarks/README.md``) and refuses, before any
work, what cannot fit the memory this machine has available: a 5 mm box at the default
10 um particle spacing is 125 M particles, ~35 GiB, and would otherwise be killed for memory
after minutes, without a word. ``--force-size`` (the environment variable
:data:`FORCE_SIZE_ENV`, which worker processes inherit) starts it anyway.
"""

from __future__ import annotations

import os

from optiporous.errors import OptiporousError

#: Set to "1" (by ``--force-size``) to start work the size guards would refuse.
FORCE_SIZE_ENV = "OPTIPOROUS_FORCE_SIZE"

#: The share of the available memory a stage may plan to use.
USABLE_SHARE = 0.9


def available_memory() -> int | None:
    """The memory available to a new process now (bytes): ``MemAvailable`` of
    ``/proc/meminfo`` (else the physical memory), capped by this process's cgroup v2 limit
    (``memory.max - memory.current``: a container or a batch job's share), else None."""
    host = _meminfo() or _physical()
    group = _cgroup_free()
    if host is None:
        return group
    return host if group is None else min(host, group)


def _meminfo() -> int | None:
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def _physical() -> int | None:
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return None


def _cgroup_free(root: str = "/sys/fs/cgroup", me: str = "/proc/self/cgroup") -> int | None:
    """The memory this process's cgroup may still take (limit - usage; v2 ``memory.max`` /
    ``memory.current``, or v1 ``memory.limit_in_bytes`` / ``memory.usage_in_bytes``), or None
    where there is no limit or nothing can be read."""
    try:
        with open(me, encoding="ascii") as f:
            groups = dict(
                (parts[1], parts[2].strip()) for parts in (line.split(":", 2) for line in f)
            )
    except (OSError, IndexError):
        return None
    where = [
        (groups.get(""), "", "memory.max", "memory.current"),
        (groups.get("memory"), "memory", "memory.limit_in_bytes", "memory.usage_in_bytes"),
    ]
    for rel, sub, limit_file, used_file in where:
        if rel is None:
            continue
        folder = os.path.join(root, sub, rel.lstrip("/"))
        try:
            with open(os.path.join(folder, limit_file), encoding="ascii") as f:
                limit = f.read().strip()
            with open(os.path.join(folder, used_file), encoding="ascii") as f:
                used = int(f.read().strip())
        except (OSError, ValueError):
            continue
        if limit != "max" and int(limit) < 2**60:  # v1 writes ~2^63 for no limit
            return max(int(limit) - used, 0)
    return None


def size_forced() -> bool:
    """Whether ``--force-size`` is in effect."""
    return os.environ.get(FORCE_SIZE_ENV, "") == "1"


def check_fits(what: str, count: int, unit: str, bytes_each: float, fix: str) -> None:
    """Refuse ``count`` items of ``bytes_each`` bytes where they exceed the usable memory.

    Parameters
    ----------
    what : str
        The work and its key, e.g. ``"solver.resolution 2e-05 m"``.
    count, unit : int, str
        The estimated size, e.g. ``125_000_000, "particles"``.
    bytes_each : float
        Measured memory per item (bytes).
    fix : str
        What to change, e.g. ``"choose a coarser solver.resolution"``.

    Raises
    ------
    OptiporousError
        With the estimate, the available memory and the fix.
    """
    need = float(count) * float(bytes_each)
    memory = available_memory()
    if memory is None or need <= USABLE_SHARE * memory or size_forced():
        return
    raise OptiporousError(
        f"{what} gives about {count:,} {unit}, about {need / 2**30:.1f} GiB "
        f"(~{bytes_each:,.0f} B each), more than the {memory / 2**30:.1f} GiB this machine has "
        f"available; {fix}, or pass --force-size to start anyway"
    )
