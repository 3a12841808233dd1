"""The one guard against requests whose arrays cannot fit in memory."""

from __future__ import annotations

__all__ = ["available", "refuse_beyond"]


def available() -> int | None:
    """``MemAvailable`` in bytes where the system reports it (Linux), else None."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def refuse_beyond(need: float, message: str, *, limit: float = 2.0**62) -> None:
    """Raise ValueError when `need` bytes exceed `limit` or the available memory.

    The message is `message` (which names the argument and what needs the bytes) with the
    size needed and, where known, the size available filled in for ``{need}`` and
    ``{have}``.
    """
    have_bytes = available()
    if need > limit or (have_bytes is not None and need > have_bytes):
        have = "" if have_bytes is None else f" but only {have_bytes / 2**30:.3f} GiB is available"
        raise ValueError(message.format(need=f"{need / 2**30:.4g} GiB", have=have))
