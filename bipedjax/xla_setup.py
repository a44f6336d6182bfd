"""XLA settings for this workload, applied at the edges (CLI, benchmark scripts, import).

:func:`configure_cpu` adds process-wide CPU flags to ``XLA_FLAGS`` before JAX starts its
backend (docs/SCALING.md, docs/PERFORMANCE.md); :func:`configure_import` is what
``import bipedjax`` does: the same flags on one device, only where the user set no
``XLA_FLAGS``, JAX's backend has not started and ``BIPEDJAX_XLA_FLAGS`` is not ``0``;
:func:`configure_cache` turns on JAX's persistent compilation cache (docs/CLI.md).
"""

from __future__ import annotations

import contextlib
import os
import sys
import warnings
from importlib.metadata import version

__all__ = ["cache_dir", "configure_cache", "configure_cpu", "configure_import"]

#: The environment variable that moves the compilation cache (``0``: no cache).
CACHE_ENV = "BIPEDJAX_CACHE_DIR"
#: The environment variable that keeps ``import bipedjax`` off ``XLA_FLAGS`` (``0``).
IMPORT_ENV = "BIPEDJAX_XLA_FLAGS"
_OFF = ("0", "off", "false", "no")

_SCHEDULER_FLAG = "--xla_cpu_enable_concurrency_optimized_scheduler=false"
_LOOP_FLAG = f"--xla_backend_extra_options=xla_cpu_small_while_loop_byte_threshold={2**40}"
_DEVICES_FLAG = "--xla_force_host_platform_device_count"
# the jaxlib versions these flags are tested on (an unknown XLA flag aborts at start-up)
_TESTED_JAXLIB = ((0, 10),)


def _jaxlib_minor() -> tuple[int, int] | None:
    try:
        major, minor = version("jaxlib").split(".")[:2]
        return int(major), int(minor)
    except Exception:  # noqa: BLE001 - no jaxlib metadata: leave the flags alone
        return None


def configure_cpu(
    devices: int | None = None, *, scheduler: bool = True, fuse_loops: bool = True
) -> str:
    """Add bipedjax's XLA CPU flags to ``XLA_FLAGS``; flags the user set there win.

    Args:
      devices: CPU devices to split the host into (None: ``$BIPEDJAX_CPU_DEVICES`` or the
        core count); < 2 adds nothing.
      scheduler: turn off the concurrency-optimized scheduler (tested jaxlib only).
      fuse_loops: raise the small-while-loop threshold (tested jaxlib only).

    Returns:
      The resulting ``XLA_FLAGS`` (no effect once the JAX backend is running).
    """
    if devices is None:
        want = os.environ.get("BIPEDJAX_CPU_DEVICES", str(os.cpu_count() or 1))
        devices = int(want) if want.isdigit() else 1
    tested = _jaxlib_minor() in _TESTED_JAXLIB
    flags = os.environ.get("XLA_FLAGS", "")
    wanted = (
        (scheduler and tested, "concurrency_optimized_scheduler", _SCHEDULER_FLAG),
        (fuse_loops and tested, "xla_backend_extra_options", _LOOP_FLAG),
        (devices >= 2, _DEVICES_FLAG, f"{_DEVICES_FLAG}={devices}"),
    )
    extra = [flag for on, key, flag in wanted if on and key not in flags]
    if extra:
        os.environ["XLA_FLAGS"] = " ".join([flags, *extra]).strip()
    return os.environ.get("XLA_FLAGS", "")


def _backend_started() -> bool:
    """Whether JAX has started a backend (then XLA_FLAGS are read already); True if unsure."""
    if "jax" not in sys.modules:
        return False
    try:
        from jax._src import xla_bridge  # no public probe; any failure: leave the flags

        return bool(xla_bridge.backends_are_initialized())
    except Exception:  # noqa: BLE001
        return True


def configure_import() -> str | None:
    """What ``import bipedjax`` does: :func:`configure_cpu` on one device, when nobody chose.

    Only where ``XLA_FLAGS`` is unset or empty, ``$BIPEDJAX_XLA_FLAGS`` is not ``0`` (the
    opt-out) and JAX's backend has not started; the flags are speed only in "fd" (bits:
    docs/PERFORMANCE.md).

    Returns:
      The ``XLA_FLAGS`` set, or None where nothing was changed.
    """
    if os.environ.get("XLA_FLAGS", "").strip():
        return None
    if os.environ.get(IMPORT_ENV, "").strip().lower() in _OFF or _backend_started():
        return None
    return configure_cpu(devices=1) or None


def cache_dir(environ=None) -> str | None:
    """Where :func:`configure_cache` keeps compiled programs (docs/CLI.md).

    Args:
      environ: the environment to read (default ``os.environ``).

    Returns:
      ``$BIPEDJAX_CACHE_DIR`` or the platform's user cache folder; None when turned off.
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
    """Turn on JAX's persistent compilation cache for every program (before compiling).

    Args:
      path: the cache folder (default :func:`cache_dir`); one that cannot be made: no cache.

    Returns:
      The cache folder, or None when the cache is off.
    """
    path = cache_dir() if path is None else path
    if path is None:
        return None
    with contextlib.suppress(OSError):
        os.makedirs(path, exist_ok=True)
    if not (os.path.isdir(path) and os.access(path, os.W_OK | os.X_OK)):
        return None
    import jax

    # a cache entry that cannot be written or read (a full disk) only costs a compilation
    warnings.filterwarnings("ignore", message=r"Error (writing|reading) persistent compilation")
    jax.config.update("jax_compilation_cache_dir", path)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    return path
