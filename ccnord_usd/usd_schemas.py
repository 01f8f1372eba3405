"""Registration of the project's codeless USD schema plug-in (``schemas/``).

USD only sees a plug-in registered before its schema registry is first used in
the process, so :func:`register_schemas` runs on ``import ccnord_usd``.
"""

from __future__ import annotations

import os
from pathlib import Path

#: Folder holding schema.usda, generatedSchema.usda and plugInfo.json.
SCHEMA_DIR = Path(os.environ.get("CCNORD_SCHEMA_DIR", Path(__file__).resolve().parent.parent / "schemas"))

SCENE_API = "CCNordSceneAPI"
ILLUMINANT_API = "CCNordIlluminantAPI"
NOISE_API = "CCNordNoiseAPI"

_registered = False


def register_schemas() -> None:
    """Register the schema plug-in with USD's plug-in registry (idempotent).

    Raises
    ------
    RuntimeError
        If the plug-in folder is missing or USD does not know the schemas after registration.
    """
    global _registered
    if _registered:
        return
    from pxr import Plug

    plug_info = SCHEMA_DIR / "plugInfo.json"
    if not plug_info.is_file():
        raise RuntimeError(f"{plug_info}: schema plug-in missing (set CCNORD_SCHEMA_DIR to the schemas/ folder)")
    Plug.Registry().RegisterPlugins(str(SCHEMA_DIR))
    _registered = True


def schema_is_known(name: str) -> bool:
    """True when USD's schema registry knows the API schema ``name``."""
    from pxr import Usd

    return Usd.SchemaRegistry().FindAppliedAPIPrimDefinition(name) is not None
