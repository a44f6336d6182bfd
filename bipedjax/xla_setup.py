"""XLA settings for this workload, applied at the edges (CLI, benchmark scripts).

:func:`configure_cpu` adds three process-wide CPU flags to ``XLA_FLAGS``, which must be set
before JAX starts its backend (so a library import never sets them): a small-while-loop
threshold of 2^40 bytes (each ``while`` loop compiles to one function), no
concurrency-optimized scheduler, and one XLA device per core. None changes an "fd" fitness
value; "ad" values and gradients reproduce bit for bit only under the same flags, which the
command line always sets (docs/PERFORMANCE.md; docs/CLI.md, "Devices"). :func:`configure_cache`
turns on JAX's persistent compilation cache (docs/CLI.md, "Compilation cache").
"""

from __future__ import annotations

import os
import sys

__all__ = ["cache_dir", "configure_cache", "configure_cpu"]

#: The environment variable that moves the compilation cache (``0``: no cache).
CACHE_ENV = "BIPEDJAX_CACHE_DIR"

_SCHEDULER_FLAG = "--xla_cpu_enable_concurrency_optimized_scheduler=false"
_LOOP_FLAG = f"--xla_backend_extra_options=xla_cpu_small_while_loop_byte_threshold={2**40}"
_DEVICES_FLAG = "--xla_force_host_platform_device_count"
# the jaxlib versions these flags are tested on (an unknown XLA flag aborts at start-up)
_TESTED_JAXLIB = ((0, 10),)


def _jaxlib_minor() -> tuple[int, int] | None:
    try:
        from importlib.metadata import version

        major, minor = version("jaxlib").split(".")[:2]
        return int(major), int(minor)
    except Exception:  # noqa: BLE001 - no jaxlib metadata: leave the flags alone
        return None


def configure_cpu(devices: int | None = None, *, scheduler: bool = True,
                  fuse_loops: bool = True) -> str:
    """Add bipedjax's XLA CPU flags to ``XLA_FLAGS`` (before JAX starts its backend).

    Args:
      devices: XLA CPU devices to split the host into; None reads
        ``BIPEDJAX_CPU_DEVICES`` (default: the number of cores); < 2 adds nothing.
      scheduler: turn off XLA's concurrency-optimized scheduler (on tested jaxlib only).
      fuse_loops: raise XLA's small-while-loop threshold, so while loops compile to one
        function each (on tested jaxlib only; not added when ``XLA_FLAGS`` already has
        ``--xla_backend_extra_options``, which it would replace).

    Flags the user already set in ``XLA_FLAGS`` are kept and win. Has no effect once the
    JAX backend is running (e.g. when called inside a test process).

    Returns:
      The resulting ``XLA_FLAGS``.
    """
    flags = os.environ.get("XLA_FLAGS", "")
    extra = []
    tested = _jaxlib_minor() in _TESTED_JAXLIB
    if scheduler and "concurrency_optimized_scheduler" not in flags and tested:
        extra.append(_SCHEDULER_FLAG)
    if fuse_loops and "xla_backend_extra_options" not in flags and tested:
        extra.append(_LOOP_FLAG)
    if devices is None:
        want = os.environ.get("BIPEDJAX_CPU_DEVICES", str(os.cpu_count() or 1))
        devices = int(want) if want.isdigit() else 1
    if devices >= 2 and _DEVICES_FLAG not in flags:
        extra.append(f"{_DEVICES_FLAG}={devices}")
    if extra:
        os.environ["XLA_FLAGS"] = " ".join([flags, *extra]).strip()
    return os.environ.get("XLA_FLAGS", "")


def cache_dir(environ=None) -> str | None:
    """Where :func:`configure_cache` keeps compiled programs; None when turned off.

    ``$BIPEDJAX_CACHE_DIR`` if set (``0``, ``off``, ``false``, ``no`` or empty: off), else the
    platform's user cache folder: ``$XDG_CACHE_HOME/bipedjax/jax`` or
    ``~/.cache/bipedjax/jax`` (``~/Library/Caches/bipedjax/jax`` on macOS,
    ``%LOCALAPPDATA%\\bipedjax\\jax`` on Windows).
    """
    env = os.environ if environ is None else environ
    if CACHE_ENV in env:
        value = env[CACHE_ENV].strip()
        if value.lower() in ("", "0", "off", "false", "no"):
            return None
        return os.path.abspath(os.path.expanduser(value))
    if sys.platform == "darwin":
        base = os.path.expanduser("~/Library/Caches")
    elif os.name == "nt":
        base = env.get("LOCALAPPDATA") or os.path.expanduser("~\\AppData\\Local")
    else:
        base = env.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache")
    return os.path.join(base, "bipedjax", "jax")


def configure_cache(path: str | None = None) -> str | None:
    """Turn on JAX's persistent compilation cache in ``path`` (default :func:`cache_dir`).

    Every program is cached, however quick its compilation and however small (docs/CLI.md).
    A folder that cannot be made leaves the cache off; an entry that cannot be written or
    read later (a full disk) is skipped without JAX's warning. Call it before the first
    compilation.

    Returns:
      The cache folder, or None when the cache is off.
    """
    path = cache_dir() if path is None else path
    if path is None:
        return None
    try:
        os.makedirs(path, exist_ok=True)
    except OSError:
        return None
    if not os.access(path, os.W_OK | os.X_OK):
        return None
    import warnings

    import jax

    # a cache entry that cannot be written or read (a full disk) only costs a compilation
    warnings.filterwarnings("ignore", message=r"Error (writing|reading) persistent compilation")
    jax.config.update("jax_compilation_cache_dir", path)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    return path
