"""Intrinsic passes: names, file types, id tables and the backend-neutral derivations.

A render can write, besides the colour image, the *intrinsic passes* of issue 14 (docs/passes.md):

=========  ========  ===============  ==================================================
pass       file      channels / type  meaning
=========  ========  ===============  ==================================================
albedo     .exr      R G B  float32   diffuse reflectance the camera sees (texture x
                                      diffuseColor, linear), filtered like the image
shading    .exr      Y      float32   white-light canonical / albedo (HxW, see
                                      :func:`shading_from_canonical`)
depth      .exr      Z      float32   metres along the camera axis (scene units x
                                      metersPerUnit); 0 where no geometry is seen
normals    .exr      R G B  float32   unit normals in camera space (USD/OpenGL camera:
                                      +X right, +Y up, looking down -Z); 0 background
instance   .exr      id     UINT      1 + index of the gprim in :func:`instance_table`
                                      order; 0 background
class      .exr      id     UINT      :data:`CLASS_LABELS` index of the gprim's
                                      ``SemanticsLabelsAPI:class`` label; 0 background
direct     .exr      R G B  float32   opt-in: the canonical image's direct light
indirect   .exr      R G B  float32   opt-in: its indirect light (direct + indirect =
                                      canonical; 0 in VTK, which renders direct light only)
=========  ========  ===============  ==================================================

A backend renders ``albedo``, ``depth``, ``normals`` and ``instance`` (:data:`BACKEND_PASSES`);
``shading`` (from the canonical image and the albedo) and ``class`` (from the instance ids and
the table) are derived here, the same way for every backend.  Depth, normals and ids are point
samples at pixel centres (no anti-aliasing: an id is never a blend of two objects); the albedo is
filtered over the pixel exactly like the colour image, so that ``canonical = albedo x shading``.

Nothing here depends on a renderer; usd-core is imported inside the functions that read stages.
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

#: The passes ``--passes all`` writes (the interface of issue 14), in the order they are written.
ALL_PASSES: tuple[str, ...] = ("albedo", "shading", "depth", "normals", "instance", "class")

#: Opt-in passes (named explicitly, not in ``all``: each costs a full lit render): the canonical image
#: split into direct and indirect light (Cycles' diffuse direct / indirect passes; VTK renders direct
#: light only, so its indirect pass is 0).
SPLIT_PASSES: tuple[str, ...] = ("direct", "indirect")

#: Every pass, in the order they are written and declared.
PASS_NAMES: tuple[str, ...] = ALL_PASSES + SPLIT_PASSES

#: The passes a backend itself renders (the others are derived from them).
BACKEND_PASSES: tuple[str, ...] = ("albedo", "depth", "normals", "instance", "direct", "indirect")

#: The backend passes that need no light (rasterisation only in VTK; the default of the backends' functions).
GEOMETRY_PASSES: tuple[str, ...] = ("albedo", "depth", "normals", "instance")


@dataclass(frozen=True)
class PassSpec:
    """How one pass is stored and declared.

    Attributes
    ----------
    name
        Pass name (``--passes`` token, file stem ``<name>.exr``).
    channels
        EXR channel names.
    pixel_type
        ``"float32"`` or ``"uint32"`` (EXR ``FLOAT`` / ``UINT``).
    data_type
        The ``UsdRenderVar.dataType`` token declaring it.
    source_name
        The ``UsdRenderVar.sourceName``: an AOV name, or a light path expression.
    description
        One line for the declaration's documentation.
    source_type
        The ``UsdRenderVar.sourceType``: ``raw`` (an AOV) or ``lpe``.
    """

    name: str
    channels: tuple[str, ...]
    pixel_type: str
    data_type: str
    source_name: str
    description: str
    source_type: str = "raw"

    @property
    def file_name(self) -> str:
        return f"{self.name}.exr"


PASS_SPECS: dict[str, PassSpec] = {
    "albedo": PassSpec("albedo", ("R", "G", "B"), "float32", "color3f", "albedo",
                       "diffuse reflectance seen by the camera (linear, texture x diffuseColor), pixel-filtered"),
    "shading": PassSpec("shading", ("Y",), "float32", "float", "shading",
                        "white-light canonical image / albedo (0 where the albedo is 0)"),
    "depth": PassSpec("depth", ("Z",), "float32", "float", "depth",
                      "metres along the camera axis at the pixel centre (0: no geometry)"),
    "normals": PassSpec("normals", ("R", "G", "B"), "float32", "normal3f", "normals",
                        "unit shading normal in camera space (+X right, +Y up, view along -Z; 0: no geometry)"),
    "instance": PassSpec("instance", ("id",), "uint32", "uint", "instance_id",
                         "1 + gprim index in stage traversal order (0: no geometry)"),
    "class": PassSpec("class", ("id",), "uint32", "uint", "class_id",
                      "index of the gprim's SemanticsLabelsAPI:class label in the class table (0: no geometry)"),
    "direct": PassSpec("direct", ("R", "G", "B"), "float32", "color3f", "C<RD>L",
                       "canonical image, light reflected once (diffuse) straight from the lights", "lpe"),
    "indirect": PassSpec("indirect", ("R", "G", "B"), "float32", "color3f", "C<RD>.+L",
                         "canonical image, light after more than one bounce (0 without bounces)", "lpe"),
}

_PER_LIGHT_SHADING = re.compile(r"^shading_(\d+)$")


def pass_spec(name: str) -> PassSpec:
    """The spec of pass ``name``: one of :data:`PASS_SPECS`, or ``shading_<k>`` (light ``k`` alone).

    ``shading_<k>`` is written for multi-light scenes with ``shading``: light ``k``'s white render
    divided by the albedo like ``shading`` (so ``shading = sum_k shading_k`` up to rounding).

    Raises
    ------
    KeyError
        For any other name.
    """
    if name in PASS_SPECS:
        return PASS_SPECS[name]
    m = _PER_LIGHT_SHADING.match(name)
    if m is None:
        raise KeyError(name)
    return PassSpec(name, ("Y",), "float32", "float", name,
                    f"light {int(m.group(1))} alone in white / albedo (0 where the albedo is 0)")


#: The class-id table: index = id.  0 is the background (no geometry), 1 a gprim whose label is
#: missing or not in the table.  Append only: ids of existing labels never change.  The labels are
#: the generator's mesh kinds (``ccnord_usd.scene.meshes``), the close-up surface, cyclorama and
#: room parts, ``user`` (user meshes) and ``plane`` (the hand-written example stage).
CLASS_LABELS: tuple[str, ...] = (
    "background", "other",
    "surface", "cyclorama", "floor", "wall_north", "wall_south", "wall_east", "wall_west",
    "box", "sphere", "cylinder", "cone", "capsule", "torus", "superellipsoid", "vase", "bowl",
    "star_prism", "polygon_prism", "twisted_box", "torus_knot",
    "table", "chair", "stool", "cabinet", "shelf", "sofa", "lamp", "big_box", "big_cylinder", "big_sphere",
    "user", "plane",
)

BACKGROUND_ID = 0
OTHER_CLASS_ID = 1
_CLASS_IDS = {label: i for i, label in enumerate(CLASS_LABELS)}


def class_id(label: str | None) -> int:
    """The class id of a ``SemanticsLabelsAPI:class`` label (:data:`OTHER_CLASS_ID` when unknown or None)."""
    if label is None or label == "background":
        return OTHER_CLASS_ID
    return _CLASS_IDS.get(str(label), OTHER_CLASS_ID)


def parse_passes(text: str | Iterable[str] | None, where: str = "--passes") -> tuple[str, ...]:
    """The passes a ``--passes`` value asks for, in :data:`PASS_NAMES` order.

    ``None``, ``""`` and ``"none"`` ask for none; ``"all"`` for :data:`ALL_PASSES` (plus any
    :data:`SPLIT_PASSES` also named, e.g. ``"all,direct,indirect"``).

    Raises
    ------
    ValueError
        One line naming the unknown entry and the valid names.
    """
    if text is None:
        return ()
    tokens = [t.strip() for t in (text.split(",") if isinstance(text, str) else list(text))]
    tokens = [t for t in tokens if t]
    if not tokens or tokens == ["none"]:
        return ()
    bad = [t for t in tokens if t not in PASS_NAMES and t != "all"]
    if bad:
        raise ValueError(f"{where}: unknown pass {bad[0]!r} (use all, none or any of {', '.join(PASS_NAMES)})")
    return tuple(p for p in PASS_NAMES if p in tokens or ("all" in tokens and p in ALL_PASSES))


def backend_passes_for(passes: Iterable[str]) -> tuple[str, ...]:
    """The backend passes needed to make ``passes`` (shading needs albedo, class needs instance)."""
    want = set(passes)
    need = set(want & set(BACKEND_PASSES))
    if any(n == "shading" or n.startswith("shading_") for n in want):
        need.add("albedo")
    if "class" in want:
        need.add("instance")
    return tuple(p for p in BACKEND_PASSES if p in need)


# --------------------------------------------------------------------------- instance table


@dataclass(frozen=True)
class Instance:
    """One gprim of the id passes.

    Attributes
    ----------
    instance_id
        1-based id (0 is the background).
    path
        Prim path of the Mesh.
    label
        Its ``SemanticsLabelsAPI:class`` label (the prim's own, else the nearest ancestor's), or None.
    class_id
        :func:`class_id` of the label.
    """

    instance_id: int
    path: str
    label: str | None
    class_id: int


def _class_label(prim) -> str | None:
    from pxr import UsdSemantics

    p = prim
    while p and not p.IsPseudoRoot():
        if p.HasAPI(UsdSemantics.LabelsAPI, "class"):
            labels = UsdSemantics.LabelsAPI(p, "class").GetLabelsAttr().Get()
            if labels:
                return str(labels[0])
        p = p.GetParent()
    return None


def instance_table_of_stage(stage) -> tuple[Instance, ...]:
    """The id table of a composed stage: every rendered Mesh in traversal order.

    The traversal is the one :func:`render_backends.usd_scene.read_scene` makes (instance
    proxies included, ``guide``/``proxy`` purposes and invisible prims pruned, meshes without
    points or faces skipped), so ids follow the stage's namespace order and are the same for
    every backend and every run.
    """
    from pxr import UsdGeom

    from render_backends.usd_scene import renderable_mesh_prims

    out: list[Instance] = []
    for prim in renderable_mesh_prims(stage):
        mesh = UsdGeom.Mesh(prim)
        points, counts = mesh.GetPointsAttr().Get(), mesh.GetFaceVertexCountsAttr().Get()
        if points is None or counts is None or len(points) == 0 or len(counts) == 0:
            continue
        label = _class_label(prim)
        out.append(Instance(len(out) + 1, str(prim.GetPath()), label, class_id(label)))
    return tuple(out)


def instance_table(stage_path, variant: str | None = None) -> tuple[Instance, ...]:
    """:func:`instance_table_of_stage` of ``stage_path`` with ``variant`` selected.

    Raises
    ------
    ValueError
        Naming the file when the stage cannot be opened or lacks the variant.
    """
    from render_backends.base import open_stage_with_variant

    return instance_table_of_stage(open_stage_with_variant(stage_path, variant))


def class_lookup(table: Iterable[Instance]) -> np.ndarray:
    """uint32 array mapping instance id -> class id (index 0, the background, maps to 0)."""
    table = tuple(table)
    lut = np.zeros(len(table) + 1, dtype=np.uint32)
    for inst in table:
        lut[inst.instance_id] = inst.class_id
    return lut


def class_ids(instance_ids: np.ndarray, table: Iterable[Instance]) -> np.ndarray:
    """(H, W) uint32 class ids of an (H, W) instance-id image.

    Raises
    ------
    ValueError
        When an id is not in the table (a backend wrote an id the stage does not have).
    """
    lut = class_lookup(table)
    ids = np.asarray(instance_ids)
    if ids.size and int(ids.max()) >= lut.size:
        raise ValueError(f"instance id {int(ids.max())} not in the stage's table of {lut.size - 1} gprims")
    return lut[ids.astype(np.int64)]


# --------------------------------------------------------------------------- shading


def shading_from_canonical(canonical: np.ndarray, canonical_rgb, albedo: np.ndarray) -> np.ndarray:
    """(H, W) float32 shading: the white-light canonical image divided by the albedo.

    ``white_c = canonical_c / L_c`` is the image under a white light (exact for linear transport,
    as :mod:`ccnord_usd.render.relight` uses), and ``shading = sum_c white_c / sum_c albedo_c``,
    computed in float64.  For direct light every channel's ratio is the same number (the
    irradiance term ``I cos(theta) V / (pi d^2)``), so where a pixel holds one surface
    ``canonical_c = albedo_c * shading * L_c`` to float rounding; where the pixel filter mixes
    surfaces of different shading the channel-summed ratio is the albedo-weighted mean.

    Parameters
    ----------
    canonical
        (H, W, 3) linear canonical image (any non-negative values).
    canonical_rgb
        (3,) the canonical light colour; every channel must be > 0 (the relight pipeline checks it).
    albedo
        (H, W, 3) albedo of the same render.

    Returns
    -------
    numpy.ndarray
        float32 (H, W); 0 where ``sum_c albedo_c`` is 0 (background, black surfaces: the division
        is guarded, no NaN or Inf).  NaN in the input stays NaN.
    """
    rgb = np.asarray(canonical_rgb, dtype=np.float64).reshape(3)
    if not np.all(rgb > 0):
        raise ValueError(f"canonical light colour {tuple(rgb)} has a channel <= 0: no white-light image")
    white = np.asarray(canonical, dtype=np.float64) / rgb
    num = white.sum(axis=2)
    den = np.asarray(albedo, dtype=np.float64).sum(axis=2)
    out = np.zeros(num.shape, dtype=np.float64)
    np.divide(num, den, out=out, where=den > 0)
    return out.astype(np.float32)
