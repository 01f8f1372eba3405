"""Blender/Cycles render backend: USD stages rendered by Cycles (CPU) in a Blender subprocess.

See ``docs/blender_backend.md``.  The parent side (:mod:`.backend`) runs in the
project's Python; :mod:`.worker` runs inside Blender's Python and needs only ``bpy``.
"""

from render_backends.blender_backend.backend import BlenderBackend
from render_backends.blender_backend.stage_facts import StageInputError

__all__ = ["BlenderBackend", "StageInputError"]
