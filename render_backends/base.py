"""The backend interface and registry.

A backend takes the path of a USD stage and an optional variant selection of its
``illuminant`` variant set and returns the linear radiance image as a float32
(H, W, 3) array in the project's linear Rec.709 space: no tone mapping, no
clamping, no noise (noise is the render pipeline's job, from the stage's
CCNordNoiseAPI).  Backends never see the generator's internal objects.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from importlib.metadata import entry_points
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np

from ccnord_usd.errors import InputError

ENTRY_POINT_GROUP = "ccnord_usd.backends"


class BackendError(RuntimeError):
    """A backend could not render (missing driver or program, crash, timeout)."""


class StageInputError(InputError, BackendError):
    """The stage cannot be rendered as given (bad input: one line naming the file, exit 2); also a BackendError.

    What every built-in backend raises for a stage it refuses (the VTK and Blender backends; a caller
    that catches BackendError or InputError gets it either way).
    """


@dataclass(frozen=True)
class RenderOptions:
    """Options common to all backends; a backend ignores those it has no use for.

    Attributes
    ----------
    supersampling
        Samples per pixel axis for anti-aliasing by supersampling (VTK): the image
        is rendered at ``s`` times the resolution and box-filtered down in float.
    samples
        Path-tracing samples per pixel (Blender Cycles).
    bounces
        Indirect bounces (0 = direct light only, comparable across backends).
    threads
        Threads a backend may use inside one render.
    resolution
        (width, height) overriding the stage's render settings (tests, benchmarks).
    timeout_s
        Longest a single render may take before the backend gives up (subprocess backends).
    """

    supersampling: int = 2
    samples: int = 64
    bounces: int = 0
    threads: int = 1
    resolution: tuple[int, int] | None = None
    timeout_s: float = 600.0
    extra: dict[str, str] = field(default_factory=dict)


@runtime_checkable
class Backend(Protocol):
    """What every render backend provides."""

    #: Short name used on the command line and in output folders (``renders/<name>/``).
    name: str

    def render(self, stage_path: Path, variant: str | None, options: RenderOptions) -> np.ndarray:
        """Render ``stage_path`` with ``variant`` selected (None: the stage's own selection).

        Returns a C-contiguous float32 array of shape (height, width, 3).
        """
        ...

    def versions(self) -> dict[str, str]:
        """Versions of everything that affects this backend's pixels (recorded in the manifest)."""
        ...

    def close(self) -> None:
        """Release resources (GL context, subprocess)."""
        ...


def available_backends() -> dict[str, str]:
    """Registered backend names mapped to their entry-point targets."""
    return {ep.name: ep.value for ep in sorted(entry_points(group=ENTRY_POINT_GROUP), key=lambda e: e.name)}


def get_backend(name: str) -> type:
    """The backend class registered under ``name``.

    Raises
    ------
    KeyError
        With the list of registered backends when ``name`` is unknown.
    """
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        if ep.name == name:
            return ep.load()
    raise KeyError(f"unknown backend {name!r}; registered: {', '.join(available_backends()) or 'none'}")


def open_stage_with_variant(stage_path: Path, variant: str | None):
    """Open a stage and select ``variant`` of the default prim's ``illuminant`` set.

    The selection is authored in the stage's session layer (as usdview does), so
    the file on disk is never modified.  Raises ValueError naming the file when
    the stage cannot be opened, has no default prim or lacks the variant.
    """
    from pxr import Usd

    import ccnord_usd  # noqa: F401  (registers the schemas first)

    stage = Usd.Stage.Open(str(stage_path))
    if stage is None:
        raise ValueError(f"{stage_path}: cannot open USD stage")
    if variant is not None:
        prim = stage.GetDefaultPrim()
        if not prim:
            raise ValueError(f"{stage_path}: stage has no defaultPrim, cannot select variant {variant!r}")
        vset = prim.GetVariantSets().GetVariantSet("illuminant")
        if not prim.GetVariantSets().HasVariantSet("illuminant") or variant not in vset.GetVariantNames():
            names = vset.GetVariantNames() if prim.GetVariantSets().HasVariantSet("illuminant") else []
            raise ValueError(f"{stage_path}: no illuminant variant {variant!r} (has {len(names)}: {', '.join(names[:5])}...)")
        with Usd.EditContext(stage, stage.GetSessionLayer()):
            vset.SetVariantSelection(variant)
    return stage
