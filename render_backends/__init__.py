"""Render backends: each reads a USD stage (nothing else) and returns a linear float32 image.

Backends are found through the ``ccnord_usd.backends`` entry-point group (see
``pyproject.toml``), so another package can add one without touching the core.
"""

from render_backends.base import Backend, BackendError, RenderOptions, available_backends, get_backend

__all__ = ["Backend", "BackendError", "RenderOptions", "available_backends", "get_backend"]
