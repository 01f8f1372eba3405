"""Registration of the project's codeless USD schema plug-in.

The plug-in (``plugInfo.json`` + ``generatedSchema.usda``) is package data in
``ccnord_usd/schemas/``, so a wheel, an editable install and a source checkout all
find it next to this module.  Its source, ``schemas/schema.usda`` at the top of the
repository, is turned into the plug-in by ``python schemas/build_schema.py``.

USD only sees a plug-in registered before its schema registry is first used in
the process, so :func:`register_schemas` runs on ``import ccnord_usd``.  Any other
USD application (usdview, Blender, a plain ``pxr`` script) finds it through
``PXR_PLUGINPATH_NAME``: ``ccnord env`` prints the line (:func:`plugin_env`).
"""

from __future__ import annotations

import os
from pathlib import Path

#: Folder holding the plug-in: generatedSchema.usda and plugInfo.json (package data).
PACKAGE_SCHEMA_DIR = Path(__file__).resolve().parent / "schemas"
#: The folder registered; ``CCNORD_SCHEMA_DIR`` overrides it (a plug-in under development).
SCHEMA_DIR = Path(os.environ.get("CCNORD_SCHEMA_DIR", PACKAGE_SCHEMA_DIR))

SCENE_API = "CCNordSceneAPI"
ILLUMINANT_API = "CCNordIlluminantAPI"
NOISE_API = "CCNordNoiseAPI"
#: The spectral schemas (docs/spectral.md): on a light with an SPD, on a material or texture shader with spectra.
SPECTRAL_LIGHT_API = "CCNordSpectralLightAPI"
SPECTRAL_SURFACE_API = "CCNordSpectralSurfaceAPI"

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
        raise RuntimeError(f"{plug_info}: schema plug-in missing (reinstall ccnord-usd or set CCNORD_SCHEMA_DIR to a folder with plugInfo.json)")
    Plug.Registry().RegisterPlugins(str(SCHEMA_DIR))
    _registered = True


def schema_is_known(name: str) -> bool:
    """True when USD's schema registry knows the API schema ``name``."""
    from pxr import Usd

    return Usd.SchemaRegistry().FindAppliedAPIPrimDefinition(name) is not None


def plugin_env(environ: dict[str, str] | None = None) -> dict[str, str]:
    """Environment variables a USD application needs to see the schemas.

    Parameters
    ----------
    environ
        The current environment (``os.environ`` when None); an existing
        ``PXR_PLUGINPATH_NAME`` is kept after the plug-in folder.

    Returns
    -------
    dict
        ``{"PXR_PLUGINPATH_NAME": "<plug-in folder>[<os.pathsep><previous value>]"}``; the
        folder is absolute and appears once.
    """
    env = os.environ if environ is None else environ
    folder = str(SCHEMA_DIR.resolve())
    parts = [folder] + [x for x in env.get("PXR_PLUGINPATH_NAME", "").split(os.pathsep) if x and x != folder]
    return {"PXR_PLUGINPATH_NAME": os.pathsep.join(parts)}
