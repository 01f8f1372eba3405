"""Stage conventions that depend on the generator version, and reading them back.

One place decides what a generator version writes into a stage (:func:`stage_features`),
and how a reader interprets the absolute lens values of any stage (:func:`lens_mm_per_unit`)
and its colour space (:func:`check_colour_space`).  Backends and ``ccnord inspect`` use these,
so every reader agrees.

Lens units.  USD specifies ``focalLength`` and the apertures in tenths of a scene unit
(with ``metersPerUnit = 1``: 0.35 for a 35 mm lens).  Generator 0.1.0 stages (and their
frozen datasets) author millimetres; they say so by ``ccnord:generatorVersion = "0.1.0"`` on
the default prim.  Every other stage (generator 0.2.0 on, hand-written stages) is read as
USD specifies.  The field of view needs only the focal/aperture ratio, which is unit-free,
so renders of either kind are the same.

Colour space.  Generator 0.2.0 applies ``ColorSpaceAPI`` to the default prim with
``colorSpace:name = "lin_rec709_scene"`` (linear Rec.709 primaries, D65, scene-referred):
the space of the light colours, of the material colours and of the rendered images.  A stage
with no authored colour space is read as that space too (USD's default); any other named
space is refused by both backends (:class:`UnsupportedColourSpace`).
"""

from __future__ import annotations

from dataclasses import dataclass

#: Width of the image of a stage without a RenderSettings resolution, in every backend.
DEFAULT_WIDTH: int = 640

#: The one rendering colour space backends support (USD's name for linear Rec.709, scene-referred).
LINEAR_REC709 = "lin_rec709_scene"

#: Generator versions whose stages author lens values in millimetres (before issue 13).
_MM_LENS_VERSIONS = frozenset({"0.1.0"})


@dataclass(frozen=True)
class StageFeatures:
    """What a generator version writes into a scene stage beyond the 0.1.0 layout.

    Attributes
    ----------
    lens_in_scene_units
        focalLength/apertures authored in tenths of a scene unit on the scene's camera.
    colour_space
        ``ColorSpaceAPI`` on ``/Scene`` naming :data:`LINEAR_REC709`.
    display_colors
        ``primvars:displayColor`` (each material's mean linear albedo) on the bound prims.
    model_kinds
        ``kind = "group"`` on ``/Scene/Geometry`` and ``"component"`` on each object.
    semantics
        ``SemanticsLabelsAPI:class`` with the mesh kind (``chair``, ``sphere``, ...) on each object.
    render_products
        ``RenderProduct``/``RenderVar`` prims declaring the colour output; light extents.
    """

    lens_in_scene_units: bool = False
    colour_space: bool = False
    display_colors: bool = False
    model_kinds: bool = False
    semantics: bool = False
    render_products: bool = False


def stage_features(generator_version: str) -> StageFeatures:
    """The stage features of ``generator_version`` (0.1.0: none, byte-identical stages; later: all)."""
    if generator_version == "0.1.0":
        return StageFeatures()
    return StageFeatures(True, True, True, True, True, True)


def mm_to_lens_units(mm: float, meters_per_unit: float) -> float:
    """Millimetres to USD lens units (tenths of a scene unit): ``mm / (100 * metersPerUnit)``."""
    return float(mm) / (100.0 * float(meters_per_unit))


def lens_mm_per_unit(generator_version: str | None, meters_per_unit: float) -> float:
    """Millimetres per authored lens unit of a stage.

    Parameters
    ----------
    generator_version
        The default prim's ``ccnord:generatorVersion`` (None or "" for a stage not made by ccnord).
    meters_per_unit
        The stage's ``metersPerUnit`` (positive; a non-positive or non-finite value is treated as 1,
        USD's fallback being 0.01 only when unauthored, which ``UsdGeom.GetStageMetersPerUnit`` returns).

    Returns
    -------
    float
        1.0 for generator 0.1.0 stages (millimetres authored), else ``100 * metersPerUnit``
        (tenths of a scene unit, as USD specifies).
    """
    if generator_version in _MM_LENS_VERSIONS:
        return 1.0
    mpu = float(meters_per_unit)
    if not (mpu > 0.0) or mpu != mpu or mpu == float("inf"):
        mpu = 1.0
    return 100.0 * mpu


def stage_lens_mm_per_unit(stage) -> float:
    """:func:`lens_mm_per_unit` of an open ``Usd.Stage`` (reads the default prim's generator version)."""
    from pxr import UsdGeom

    root = stage.GetDefaultPrim()
    version = None
    if root:
        attr = root.GetAttribute("ccnord:generatorVersion")
        version = attr.Get() if attr and attr.HasAuthoredValue() else None
    return lens_mm_per_unit(version, UsdGeom.GetStageMetersPerUnit(stage))


class UnsupportedColourSpace(ValueError):
    """A prim declares a colour space other than :data:`LINEAR_REC709`."""


def colour_space_of(prim) -> str:
    """The colour space that applies to ``prim``: the nearest authored ``colorSpace:name`` on it or an
    ancestor, else :data:`LINEAR_REC709` (USD's default)."""
    p = prim
    while p and not p.IsPseudoRoot():
        attr = p.GetAttribute("colorSpace:name")
        if attr and attr.HasAuthoredValue():
            value = attr.Get()
            if value:
                return str(value)
        p = p.GetParent()
    return LINEAR_REC709


def check_colour_space(stage, stage_path: str) -> str:
    """Refuse a stage whose lights or materials are declared in an unsupported colour space.

    Raises
    ------
    UnsupportedColourSpace
        One line naming the file, the prim and the space.
    """
    from pxr import Usd

    for prim in Usd.PrimRange(stage.GetPseudoRoot()):
        attr = prim.GetAttribute("colorSpace:name")
        if attr and attr.HasAuthoredValue():
            space = str(attr.Get() or "")
            if space and space != LINEAR_REC709:
                raise UnsupportedColourSpace(
                    f"{stage_path}: {prim.GetPath()} declares colour space {space!r}; "
                    f"backends render only {LINEAR_REC709!r} (linear Rec.709)")
    return LINEAR_REC709


def render_settings_prim(stage):
    """The stage's RenderSettings prim, found the same way by every backend and ``ccnord inspect``.

    The prim named by the stage's ``renderSettingsPrimPath`` metadata when it is a RenderSettings
    prim; otherwise the first RenderSettings prim in traversal order; None when there is none.
    """
    from pxr import Sdf, UsdRender

    path = stage.GetMetadata("renderSettingsPrimPath")
    if path and Sdf.Path.IsValidPathString(path):
        prim = stage.GetPrimAtPath(path)
        if prim and prim.IsA(UsdRender.Settings):
            return prim
    for prim in stage.Traverse():
        if prim.IsA(UsdRender.Settings):
            return prim
    return None


def render_camera_path(stage) -> tuple[str | None, str]:
    """The path of the camera a stage is rendered through, and where the choice comes from.

    * ``"render settings"``: the first (forwarded) target of the ``camera`` relationship of the
      stage's RenderSettings prim (:func:`render_settings_prim`), as the VTK and Blender backends
      read it; the path is returned whatever prim it names (the caller refuses a non-Camera);
    * ``"first camera"``: no such target: the first Camera prim in traversal order (the VTK
      backend's choice; the Blender backend accepts this only when the stage has one camera);
    * ``"none"``: neither: ``(None, "none")``.
    """
    from pxr import UsdGeom

    settings = render_settings_prim(stage)
    rel = settings.GetRelationship("camera") if settings is not None else None
    targets = rel.GetForwardedTargets() if rel else []
    if targets:
        return str(targets[0]), "render settings"
    for prim in stage.Traverse():
        if prim.IsA(UsdGeom.Camera):
            return str(prim.GetPath()), "first camera"
    return None, "none"


def render_resolution(stage, horizontal_aperture: float, vertical_aperture: float) -> tuple[tuple[int, int], str]:
    """The image size (width, height) in pixels every backend renders the stage at, and where it comes from.

    * ``"authored"``: the RenderSettings prim's authored ``resolution``;
    * ``"schema fallback"``: a RenderSettings prim without an authored ``resolution`` gets UsdRender's
      fallback value, as USD specifies (2048x1080 in usd-core 26.11; read from the schema, not assumed);
    * ``"default"``: no RenderSettings prim at all: :func:`default_resolution` (640 wide).

    The apertures (any one unit) only set the default's height.  The values are returned as read;
    the caller refuses non-positive sizes.
    """
    prim = render_settings_prim(stage)
    if prim is not None:
        attr = prim.GetAttribute("resolution")
        res = attr.Get() if attr else None
        if res is not None:
            return (int(res[0]), int(res[1])), ("authored" if attr.HasAuthoredValue() else "schema fallback")
    return default_resolution(horizontal_aperture, vertical_aperture), "default"


def default_resolution(horizontal_aperture: float, vertical_aperture: float) -> tuple[int, int]:
    """Resolution every backend uses for a stage without a RenderSettings resolution.

    :data:`DEFAULT_WIDTH` (640) pixels wide; the height follows the camera's aperture aspect,
    ``max(1, round(640 * vertical / horizontal))`` (a 36 x 24.8 filmback: 640x441).  Apertures in any
    one unit (only the ratio matters); non-positive or non-finite apertures give 640x640.
    """
    h, v = float(horizontal_aperture), float(vertical_aperture)
    if not (h > 0.0 and v > 0.0) or h == float("inf") or v == float("inf"):
        return DEFAULT_WIDTH, DEFAULT_WIDTH
    return DEFAULT_WIDTH, max(1, int(round(DEFAULT_WIDTH * v / h)))
