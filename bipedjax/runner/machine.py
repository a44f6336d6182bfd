"""What a results file records about the machine it was made on."""

from __future__ import annotations

import contextlib
import os
import platform
from typing import Any

import jax
import jaxlib

__all__ = ["machine_info"]


def machine_info() -> dict[str, Any]:
    """JAX/jaxlib versions, the devices and the CPU count, for results files."""
    devs = jax.devices()
    kinds = sorted(
        {
            d.platform if d.device_kind == d.platform else f"{d.platform}: {d.device_kind}"
            for d in devs
        }
    )
    cpu_model = platform.processor() or None
    with contextlib.suppress(OSError), open("/proc/cpuinfo", encoding="utf-8") as fh:
        cpu_model = next(
            (ln.split(":", 1)[1].strip() for ln in fh if ln.startswith("model name")), cpu_model
        )
    return {
        "jax": jax.__version__,
        "jaxlib": getattr(jaxlib, "__version__", "?"),
        "backend": jax.default_backend(),
        "device": ", ".join(kinds),
        "device_count": len(devs),
        "cpus": os.cpu_count(),
        "cpu_model": cpu_model,
        "python": platform.python_version(),
        "platform": platform.platform(),
    }
