"""The memory a device may allocate, and the check that a replay buffer fits in it before
anything is allocated."""

from __future__ import annotations

import os


def device_memory_bytes() -> int | None:
    """The memory one device may allocate: XLA's limit on an accelerator, the host's physical
    memory on the CPU (None where neither is known)."""
    import jax

    try:
        stats = jax.local_devices()[0].memory_stats() or {}
    except Exception:  # a backend that keeps no statistics  # noqa: BLE001
        stats = {}
    if "bytes_limit" in stats:
        return int(stats["bytes_limit"])
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, OSError, ValueError):
        return None


def check_replay_fits(total_bytes: int, devices: int) -> None:
    """Refuses, before anything is allocated, a replay buffer whose share on one device is
    larger than that device's memory (:func:`device_memory_bytes`): a MemoryError the CLI
    reports as one out-of-memory line naming the sizes to lower."""
    limit = device_memory_bytes()
    per_device = total_bytes / max(devices, 1)
    if limit is not None and per_device > limit:
        raise MemoryError(f"the replay buffer needs {per_device / 2**30:.1f} GiB per device "
                          f"({total_bytes / 2**30:.1f} GiB in all) and a device holds {limit / 2**30:.1f} GiB")
