"""Read a composed USD stage into the plain data a rasterising backend needs.

A pure reader: it opens a stage (with an ``illuminant`` variant selected in the
session layer, never touching the file), and returns world-space triangle
meshes with faceVarying normals and texture coordinates, each mesh's diffuse
material (a constant colour or a linear float32 texture), the camera, the single
``SphereLight`` and the resolution.  It relies only on standard
UsdGeom/UsdShade/UsdLux/UsdRender prims (stages/README.md, "The stage
contract"), so stages written by hand render too.  Nothing here depends on a
renderer; any backend may reuse it.

Every problem that makes a stage unusable raises ``ValueError`` whose one-line
message starts with the stage's path.

Conventions
-----------
* Positions and normals are in the stage's world space (``metersPerUnit`` is
  reported, not applied).  Per-triangle-corner ("unrolled") arrays: triangle
  ``k`` has corners ``3k, 3k+1, 3k+2``.
* Texture pixels are float32 linear values, rows ordered as in the file (row 0
  is the *top* of the image, which is ``t = 1`` in USD's ``st`` convention).
* sRGB decoding is the exact IEC 61966-2-1 piecewise curve, done in float64.

References
----------
UsdPreviewSurface specification (UsdUVTexture, UsdPrimvarReader);
UsdLux (SphereLight: intensity, exposure, color, radius, treatAsPoint);
UsdGeom Camera (focalLength, apertures, clippingRange, expandAperture conform).
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ccnord_usd.usd.conventions import (DEFAULT_WIDTH, check_colour_space, render_camera_path, render_resolution, render_settings_prim,
                                        stage_lens_mm_per_unit)
from render_backends.asset_cache import AssetCache, file_identity, process_cache

#: Diffuse colour used when a mesh has no bound material and no displayColor (UsdPreviewSurface's default).
DEFAULT_DIFFUSE: tuple[float, float, float] = (0.18, 0.18, 0.18)

#: Width used when the stage has no RenderSettings resolution (height follows the camera aperture aspect);
#: see :func:`ccnord_usd.usd.conventions.default_resolution`.
FALLBACK_WIDTH: int = DEFAULT_WIDTH


@dataclass(frozen=True)
class TextureData:
    """A diffuse-colour texture, already decoded to linear float32.

    Attributes
    ----------
    file
        Resolved path of the image file.
    pixels
        (h, w, 3) float32 linear RGB, row 0 = top of the image; ``scale`` and
        ``bias`` of the UsdUVTexture already applied.
    wrap_s, wrap_t
        ``repeat``, ``clamp``, ``mirror`` or ``black`` (``useMetadata`` is read as ``repeat``).
    source_color_space
        The authored ``sourceColorSpace`` (``sRGB``, ``raw`` or ``auto``).
    decoded_srgb
        Whether the sRGB transfer curve was removed.
    """

    file: str
    pixels: np.ndarray
    wrap_s: str
    wrap_t: str
    source_color_space: str
    decoded_srgb: bool


@dataclass(frozen=True)
class MaterialData:
    """A Lambertian material: ``diffuse_color`` unless ``texture`` is set (then the texture is the albedo)."""

    path: str
    diffuse_color: tuple[float, float, float]
    texture: TextureData | None = None


@dataclass(frozen=True)
class MeshData:
    """A triangle mesh in world space, unrolled per triangle corner.

    Attributes
    ----------
    path
        Prim path.
    positions
        (3T, 3) float64 world-space corner positions.
    normals
        (3T, 3) float32 unit world-space normals (faceVarying; flat normals when none are authored).
    st
        (3T, 2) float32 texture coordinates, or None when the mesh has none.
    material
        The bound material.
    """

    path: str
    positions: np.ndarray
    normals: np.ndarray
    st: np.ndarray | None
    material: MaterialData

    @property
    def triangle_count(self) -> int:
        return self.positions.shape[0] // 3


@dataclass(frozen=True)
class CameraData:
    """A perspective camera.

    Attributes
    ----------
    path
        Prim path.
    local_to_world
        (4, 4) float64 matrix in column-vector convention (``p_world = M @ [p, 1]``).
    focal_length_mm, horizontal_aperture_mm, vertical_aperture_mm
        Lens and film back, in the same (arbitrary, usually mm) unit.
    horizontal_aperture_offset_mm, vertical_aperture_offset_mm
        Film back offsets, same unit.
    clipping_range
        (near, far) in scene units.
    """

    path: str
    local_to_world: np.ndarray
    focal_length_mm: float
    horizontal_aperture_mm: float
    vertical_aperture_mm: float
    horizontal_aperture_offset_mm: float
    vertical_aperture_offset_mm: float
    clipping_range: tuple[float, float]

    @property
    def position(self) -> np.ndarray:
        """Eye position in world space (3,)."""
        return self.local_to_world[:3, 3].copy()

    @property
    def forward(self) -> np.ndarray:
        """Unit viewing direction in world space (the camera's local -Z)."""
        v = -self.local_to_world[:3, 2]
        return v / np.linalg.norm(v)

    @property
    def up(self) -> np.ndarray:
        """Unit up direction in world space (the camera's local +Y)."""
        v = self.local_to_world[:3, 1]
        return v / np.linalg.norm(v)

    def conformed_apertures(self, width: int, height: int) -> tuple[float, float]:
        """(horizontal, vertical) aperture after USD's default ``expandAperture`` conform to ``width/height``."""
        h_ap, v_ap = self.horizontal_aperture_mm, self.vertical_aperture_mm
        image_aspect = width / height
        if h_ap / v_ap < image_aspect:
            h_ap = v_ap * image_aspect
        else:
            v_ap = h_ap / image_aspect
        return h_ap, v_ap

    def vertical_fov_deg(self, width: int, height: int) -> float:
        """Full vertical field of view in degrees for a ``width`` x ``height`` image."""
        _, v_ap = self.conformed_apertures(width, height)
        return math.degrees(2.0 * math.atan(0.5 * v_ap / self.focal_length_mm))


@dataclass(frozen=True)
class LightData:
    """The scene's SphereLight, with the variant's colour composed in.

    ``radiant_intensity`` is what stages/README.md defines: ``I * 2^exposure * color``
    (W/sr per unit, per channel); ``radius`` only softens shadows.
    """

    path: str
    position: np.ndarray
    color: tuple[float, float, float]
    intensity: float
    exposure: float
    normalize: bool
    radius: float
    treat_as_point: bool

    @property
    def radiant_intensity(self) -> np.ndarray:
        """(3,) float64 ``I * 2^exposure * color``."""
        return float(self.intensity) * (2.0 ** float(self.exposure)) * np.asarray(self.color, dtype=np.float64)


@dataclass(frozen=True)
class SceneData:
    """Everything a backend needs from one composed stage."""

    stage_path: str
    variant: str | None
    meshes: tuple[MeshData, ...]
    camera: CameraData
    light: LightData
    resolution: tuple[int, int]
    meters_per_unit: float
    up_axis: str
    #: Every SphereLight of the stage (issue 14), the key light ``<defaultPrim>/Light`` first, then
    #: the others in namespace order; :attr:`light` is ``lights[0]``.  Empty only for a SceneData
    #: built by hand with one light (then :attr:`all_lights` is ``(light,)``).
    lights: tuple[LightData, ...] = ()

    @property
    def all_lights(self) -> tuple[LightData, ...]:
        """Every light, the key light first."""
        return self.lights if self.lights else (self.light,)

    @property
    def triangle_count(self) -> int:
        return sum(m.triangle_count for m in self.meshes)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(min, max) corners of all mesh positions (zeros when there are no meshes)."""
        if not self.meshes:
            return np.zeros(3), np.zeros(3)
        lo = np.min([m.positions.min(axis=0) for m in self.meshes], axis=0)
        hi = np.max([m.positions.max(axis=0) for m in self.meshes], axis=0)
        return lo, hi


# --------------------------------------------------------------------------- colour


def srgb_to_linear(encoded: np.ndarray) -> np.ndarray:
    """Remove the sRGB transfer curve (IEC 61966-2-1), exactly, in float64.

    Parameters
    ----------
    encoded
        Non-linear values, nominally in [0, 1] (8-bit images divided by 255).
        Negative input is mirrored (odd extension); NaN stays NaN.

    Returns
    -------
    numpy.ndarray
        float64 linear values.
    """
    c = np.asarray(encoded, dtype=np.float64)
    a = np.abs(c)
    lin = np.where(a <= 0.04045, a / 12.92, ((a + 0.055) / 1.055) ** 2.4)
    return np.copysign(lin, c)


# --------------------------------------------------------------------------- textures


def load_texture_pixels(path: str, source_color_space: str) -> tuple[np.ndarray, bool]:
    """Read an image file as linear float32 RGB, rows top to bottom.

    8-bit/16-bit PNG, JPEG, ... through Pillow; OpenEXR through the OpenEXR package.
    Grey images are replicated to RGB; alpha is dropped.  The sRGB curve is removed
    when ``source_color_space`` is ``sRGB``, or ``auto`` and the file is 8-bit.

    Returns
    -------
    (pixels, decoded_srgb)

    Raises
    ------
    ValueError
        Naming the file when it cannot be read.
    """
    suffix = Path(path).suffix.lower()
    if suffix == ".exr":
        from ccnord_usd.exr import read_exr

        try:
            rgb, _ = read_exr(path)
        except Exception as exc:  # noqa: BLE001 - re-raised with the file named
            raise ValueError(f"{path}: cannot read EXR texture ({exc})") from exc
        data = np.asarray(rgb, dtype=np.float64)
        eight_bit = False
        scale = 1.0
    else:
        from PIL import Image

        try:
            with Image.open(path) as im:
                mode = im.mode
                if mode in ("I;16", "I;16B", "I;16L", "I"):
                    data = np.asarray(im, dtype=np.float64)
                    scale = 65535.0
                    eight_bit = False
                elif mode == "F":
                    data = np.asarray(im, dtype=np.float64)
                    scale = 1.0
                    eight_bit = False
                else:
                    data = np.asarray(im.convert("RGB"), dtype=np.float64)
                    scale = 255.0
                    eight_bit = True
        except Exception as exc:  # noqa: BLE001
            raise ValueError(f"{path}: cannot read texture image ({exc})") from exc
    if data.ndim == 2:
        data = np.repeat(data[..., None], 3, axis=2)
    if data.ndim != 3 or data.shape[2] < 3 or data.shape[0] == 0 or data.shape[1] == 0:
        raise ValueError(f"{path}: texture has unusable shape {data.shape}")
    data = data[..., :3] / scale
    decode = source_color_space == "sRGB" or (source_color_space == "auto" and eight_bit)
    if decode:
        data = srgb_to_linear(data)
    return np.ascontiguousarray(data, dtype=np.float32), decode


TextureLoader = Callable[[str, str], tuple[np.ndarray, bool]]


def cached_texture_loader(cache: AssetCache) -> TextureLoader:
    """:func:`load_texture_pixels` through ``cache``: a file decoded once is served again while its
    :func:`render_backends.asset_cache.file_identity` is unchanged (a rewritten file is decoded
    again; a file modified in the last two seconds is decoded and not cached).  The returned
    pixels are read-only (shared by every stage that uses the file); the values are those of
    :func:`load_texture_pixels` bit for bit."""

    def load(path: str, source_color_space: str) -> tuple[np.ndarray, bool]:
        identity = file_identity(path, settle_ns=cache.settle_ns)
        key = None if identity is None else ("texture", identity, source_color_space)
        hit = None if key is None else cache.get(key)
        if hit is not None:
            return hit  # type: ignore[return-value]
        pixels, decoded = load_texture_pixels(path, source_color_space)
        pixels.flags.writeable = False
        if key is not None:
            cache.put(key, (pixels, decoded), pixels.nbytes)
        return pixels, decoded

    return load


# --------------------------------------------------------------------------- helpers


def _fail(stage_path: str | os.PathLike[str], message: str) -> ValueError:
    return ValueError(f"{stage_path}: {message}")


def _matrix_column_major(gf_matrix) -> np.ndarray:
    """A Gf.Matrix4d (row-vector convention) as a column-vector (4, 4) float64 matrix."""
    return np.array(gf_matrix, dtype=np.float64).reshape(4, 4).T


def _input_value(shader, name: str, default):
    inp = shader.GetInput(name)
    if not inp:
        return default
    value = inp.Get()
    return default if value is None else value


def _connected_source(shader_input):
    """The (UsdShade.Shader, output name) an input is connected to, or None."""
    from pxr import UsdShade

    if not shader_input or not shader_input.HasConnectedSource():
        return None
    sources = shader_input.GetConnectedSources()[0]
    if not sources:
        return None
    info = sources[0]
    return UsdShade.Shader(info.source.GetPrim()), str(info.sourceName)


def _triangulate(counts: np.ndarray, indices: np.ndarray, stage_path, prim_path) -> tuple[np.ndarray, np.ndarray]:
    """Fan-triangulate polygons.

    Returns
    -------
    (corner_face_vertex, face_of_triangle)
        ``corner_face_vertex`` (3T,) indexes the flat faceVertexIndices (faceVarying
        index) of each triangle corner; ``face_of_triangle`` (T,) the source face.
    """
    if np.any(counts < 3):
        raise _fail(stage_path, f"mesh {prim_path} has a face with fewer than 3 vertices")
    if int(counts.sum()) != indices.size:
        raise _fail(stage_path, f"mesh {prim_path}: faceVertexCounts sum {int(counts.sum())} != {indices.size} faceVertexIndices")
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
    if np.all(counts == 3):
        corners = np.arange(indices.size, dtype=np.int64)
        faces = np.arange(counts.size, dtype=np.int64)
        return corners, faces
    tri_per_face = counts - 2
    faces = np.repeat(np.arange(counts.size, dtype=np.int64), tri_per_face)
    local = np.arange(tri_per_face.sum(), dtype=np.int64) - np.repeat(np.cumsum(tri_per_face) - tri_per_face, tri_per_face)
    base = starts[faces]
    corners = np.stack([base, base + local + 1, base + local + 2], axis=1).reshape(-1)
    return corners, faces


def _expand_primvar(values: np.ndarray, interpolation: str, corner_fv: np.ndarray, faces: np.ndarray,
                    indices: np.ndarray, n_points: int, stage_path, what: str) -> np.ndarray | None:
    """Map a primvar onto the unrolled triangle corners, or None when its size does not fit."""
    n_corners = corner_fv.size
    if interpolation == "faceVarying":
        if values.shape[0] != indices.size:
            return None
        return values[corner_fv]
    if interpolation in ("vertex", "varying"):
        if values.shape[0] != n_points:
            return None
        return values[indices[corner_fv]]
    if interpolation == "uniform":
        if values.shape[0] <= int(faces.max(initial=0)):
            return None
        return np.repeat(values[faces], 3, axis=0)
    if interpolation == "constant":
        return np.repeat(values[:1], n_corners, axis=0)
    return None


# --------------------------------------------------------------------------- readers


def _read_material(prim, stage_path, loader: TextureLoader, materials: dict[str, MaterialData] | None = None) -> MaterialData:
    """The material bound to ``prim``; ``materials`` memoises them by material path within one stage
    (meshes that share a material share its :class:`MaterialData`)."""
    from pxr import UsdGeom, UsdShade

    material, _ = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial()
    if not material:
        color = DEFAULT_DIFFUSE
        dc = UsdGeom.PrimvarsAPI(prim).GetPrimvar("displayColor")
        if dc and dc.HasAuthoredValue():
            val = dc.ComputeFlattened()
            if val is not None and len(val) > 0:
                color = tuple(float(c) for c in val[0])
        return MaterialData(path="", diffuse_color=color)
    mpath = str(material.GetPath())
    if materials is not None and mpath in materials:
        return materials[mpath]
    data = _read_bound_material(material, mpath, stage_path, loader)
    if materials is not None:
        materials[mpath] = data
    return data


def _read_bound_material(material, mpath: str, stage_path, loader: TextureLoader) -> MaterialData:
    """The UsdPreviewSurface diffuse colour or texture of ``material`` (a UsdShade.Material)."""
    surface = material.ComputeSurfaceSource()[0]
    if not surface:
        raise _fail(stage_path, f"material {mpath} has no surface shader")
    shader_id = surface.GetIdAttr().Get()
    if shader_id != "UsdPreviewSurface":
        raise _fail(stage_path, f"material {mpath}: surface shader {shader_id!r} is not UsdPreviewSurface")
    diffuse_input = surface.GetInput("diffuseColor")
    source = _connected_source(diffuse_input)
    if source is None:
        color = _input_value(surface, "diffuseColor", DEFAULT_DIFFUSE)
        return MaterialData(path=mpath, diffuse_color=tuple(float(c) for c in color))
    tex_shader, out_name = source
    tex_id = tex_shader.GetIdAttr().Get()
    if tex_id != "UsdUVTexture":
        raise _fail(stage_path, f"material {mpath}: diffuseColor connected to {tex_id!r}, expected UsdUVTexture")
    if out_name not in ("rgb", "r", "g", "b"):
        raise _fail(stage_path, f"material {mpath}: diffuseColor connected to output {out_name!r} of the texture")
    file_attr = tex_shader.GetInput("file")
    asset = file_attr.Get() if file_attr else None
    if asset is None or not asset.path:
        raise _fail(stage_path, f"material {mpath}: UsdUVTexture {tex_shader.GetPath()} has no inputs:file")
    resolved = asset.resolvedPath
    if not resolved or not os.path.isfile(resolved):
        raise _fail(stage_path, f"material {mpath}: texture file {asset.path!r} not found")
    color_space = str(_input_value(tex_shader, "sourceColorSpace", "auto"))
    if color_space not in ("sRGB", "raw", "auto"):
        raise _fail(stage_path, f"material {mpath}: unknown sourceColorSpace {color_space!r}")
    pixels, decoded = loader(resolved, color_space)
    scale = np.asarray(_input_value(tex_shader, "scale", (1.0, 1.0, 1.0, 1.0)), dtype=np.float32)[:3]
    bias = np.asarray(_input_value(tex_shader, "bias", (0.0, 0.0, 0.0, 0.0)), dtype=np.float32)[:3]
    if np.any(scale != 1) or np.any(bias != 0):
        pixels = (pixels * scale + bias).astype(np.float32)
    if out_name != "rgb":
        ch = "rgb".index(out_name)
        pixels = np.repeat(pixels[..., ch : ch + 1], 3, axis=2)
    wraps = []
    for name in ("wrapS", "wrapT"):
        w = str(_input_value(tex_shader, name, "useMetadata"))
        wraps.append("repeat" if w == "useMetadata" else w)
        if wraps[-1] not in ("repeat", "clamp", "mirror", "black"):
            raise _fail(stage_path, f"material {mpath}: unknown {name} {w!r}")
    texture = TextureData(file=resolved, pixels=np.ascontiguousarray(pixels, dtype=np.float32), wrap_s=wraps[0],
                          wrap_t=wraps[1], source_color_space=color_space, decoded_srgb=decoded)
    return MaterialData(path=mpath, diffuse_color=(1.0, 1.0, 1.0), texture=texture)


def _st_name_for(material: MaterialData, prim) -> str:
    """The primvar name the texture reads (``st`` unless a UsdPrimvarReader_float2 says otherwise)."""
    from pxr import UsdShade

    mat, _ = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial()
    if not mat or material.texture is None:
        return "st"
    surface = mat.ComputeSurfaceSource()[0]
    src = _connected_source(surface.GetInput("diffuseColor")) if surface else None
    if src is None:
        return "st"
    reader = _connected_source(src[0].GetInput("st"))
    if reader is None:
        return "st"
    name = _input_value(reader[0], "varname", "st")
    return str(name) or "st"


@dataclass(frozen=True, eq=False)
class _LocalGeometry:
    """A mesh's arrays before its world transform (what :class:`AssetCache` keeps of a mesh).

    ``corner_points`` (3T, 3) float64 local positions per triangle corner; ``corner_normals`` (3T, 3)
    float64 local authored normals per corner, or None (flat normals then); ``left_handed`` the
    orientation; ``corner_fv``, ``faces``, ``indices``, ``n_points`` the triangulation that maps a
    texture-coordinate primvar onto the corners.  All arrays read-only.
    """

    corner_points: np.ndarray
    corner_normals: np.ndarray | None
    left_handed: bool
    corner_fv: np.ndarray
    faces: np.ndarray
    indices: np.ndarray
    n_points: int

    @property
    def nbytes(self) -> int:
        arrays = (self.corner_points, self.corner_normals, self.corner_fv, self.faces, self.indices)
        return sum(a.nbytes for a in arrays if a is not None)


#: The attributes a mesh's :class:`_LocalGeometry` is read from (its cache key covers their opinions).
_GEOMETRY_ATTRIBUTES = ("points", "faceVertexCounts", "faceVertexIndices", "orientation", "normals", "primvars:normals",
                        "primvars:normals:indices")


def _opinions_key(prim, names: tuple[str, ...], identities: dict[str, object], settle_ns: int) -> tuple | None:
    """Where the values of ``prim``'s attributes ``names`` come from: per attribute, every
    (file identity, spec path) of its property stack, strongest first; ``identities`` memoises
    :func:`file_identity` (with ``settle_ns``) per layer file within one stage read.

    None (do not cache) when an opinion lives in an anonymous layer, an edited (dirty) layer, or a
    file without a settled identity.  Two prims with equal keys read equal values: a default value
    is resolved from exactly these specs.
    """
    from pxr import Usd

    out = []
    for name in names:
        attr = prim.GetAttribute(name)
        if not attr:
            out.append(None)
            continue
        specs = []
        for spec in attr.GetPropertyStack(Usd.TimeCode.Default()):
            layer = spec.layer
            real = layer.realPath
            if layer.anonymous or layer.dirty or not real:
                return None
            if real not in identities:
                identities[real] = file_identity(real, settle_ns=settle_ns)
            if identities[real] is None:
                return None
            specs.append((identities[real], str(spec.path)))
        out.append(tuple(specs))
    return tuple(out)


def _read_local_geometry(mesh, prim, stage_path, path: str) -> _LocalGeometry | None:
    """Read and triangulate ``mesh``'s points and normals in its local space; None without points or faces."""
    from pxr import UsdGeom

    points = mesh.GetPointsAttr().Get()
    counts = mesh.GetFaceVertexCountsAttr().Get()
    indices = mesh.GetFaceVertexIndicesAttr().Get()
    if points is None or counts is None or indices is None or len(points) == 0 or len(counts) == 0:
        return None
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    counts = np.asarray(counts, dtype=np.int64)
    indices = np.asarray(indices, dtype=np.int64)
    if indices.size and (indices.min() < 0 or indices.max() >= points.shape[0]):
        raise _fail(stage_path, f"mesh {path}: faceVertexIndices out of range")
    corner_fv, faces = _triangulate(counts, indices, stage_path, path)
    corner_pt = indices[corner_fv]
    local = points[corner_pt]
    normal_src = None
    pv_normals = UsdGeom.PrimvarsAPI(prim).GetPrimvar("normals")
    if pv_normals and pv_normals.HasAuthoredValue():
        normal_src = (np.asarray(pv_normals.ComputeFlattened(), dtype=np.float64).reshape(-1, 3), pv_normals.GetInterpolation())
    else:
        n_attr = mesh.GetNormalsAttr()
        raw = n_attr.Get() if n_attr and n_attr.HasAuthoredValue() else None
        if raw is not None and len(raw) > 0:
            normal_src = (np.asarray(raw, dtype=np.float64).reshape(-1, 3), mesh.GetNormalsInterpolation())
    local_n = None
    if normal_src is not None:
        local_n = _expand_primvar(normal_src[0], normal_src[1], corner_fv, faces, indices, points.shape[0], stage_path, "normals")
    geometry = _LocalGeometry(corner_points=local, corner_normals=local_n,
                              left_handed=mesh.GetOrientationAttr().Get() == "leftHanded", corner_fv=corner_fv, faces=faces,
                              indices=indices, n_points=int(points.shape[0]))
    for a in (local, local_n, corner_fv, faces, indices):
        if a is not None:
            a.flags.writeable = False
    return geometry


def _read_st(prim, st_name: str, geometry: _LocalGeometry, stage_path) -> np.ndarray | None:
    """(3T, 2) float32 read-only texture coordinates of primvar ``st_name`` per corner, or None."""
    from pxr import UsdGeom

    pv_st = UsdGeom.PrimvarsAPI(prim).GetPrimvar(st_name)
    if not (pv_st and pv_st.HasAuthoredValue()):
        return None
    vals = pv_st.ComputeFlattened()
    if vals is None or len(vals) == 0:
        return None
    st = _expand_primvar(np.asarray(vals, dtype=np.float64).reshape(-1, 2), pv_st.GetInterpolation(), geometry.corner_fv,
                         geometry.faces, geometry.indices, geometry.n_points, stage_path, st_name)
    if st is None:
        return None
    st = np.ascontiguousarray(st, dtype=np.float32)
    st.flags.writeable = False
    return st


def _read_mesh(prim, xf_cache, stage_path, loader: TextureLoader, cache: AssetCache | None = None,
               identities: dict[str, object] | None = None, materials: dict[str, MaterialData] | None = None) -> MeshData | None:
    """One renderable mesh in world space; ``cache`` (None: no caching) keeps its local arrays
    between stages, keyed by :func:`_opinions_key` (the world transform is applied per stage, with the
    same operations either way, so the arrays are bit-identical with and without the cache)."""
    from pxr import UsdGeom

    mesh = UsdGeom.Mesh(prim)
    path = str(prim.GetPath())
    identities = {} if identities is None else identities
    key = None if cache is None else _opinions_key(prim, _GEOMETRY_ATTRIBUTES, identities, cache.settle_ns)
    geometry = None if key is None or not key[0] else cache.get(("mesh-geometry", key))
    if geometry is None:
        geometry = _read_local_geometry(mesh, prim, stage_path, path)
        if geometry is None:
            return None
        if key is not None and key[0]:
            cache.put(("mesh-geometry", key), geometry, geometry.nbytes)
    m = _matrix_column_major(xf_cache.GetLocalToWorldTransform(prim))
    world = geometry.corner_points @ m[:3, :3].T + m[:3, 3]
    if geometry.corner_normals is not None:
        normal_matrix = np.linalg.inv(m[:3, :3]).T
        normals = geometry.corner_normals @ normal_matrix.T
    else:  # geometric (flat) normals, counter-clockwise = front for rightHanded orientation
        tri = world.reshape(-1, 3, 3)
        geo = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        if geometry.left_handed:
            geo = -geo
        normals = np.repeat(geo, 3, axis=0)
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    normals = np.divide(normals, length, out=np.zeros_like(normals), where=length > 0)
    material = _read_material(prim, stage_path, loader, materials)
    st_name = _st_name_for(material, prim)
    st_key = None
    if key is not None and key[0]:
        st_opinions = _opinions_key(prim, (f"primvars:{st_name}", f"primvars:{st_name}:indices"), identities,
                                    cache.settle_ns)
        st_key = None if st_opinions is None else ("mesh-st", key, st_name, st_opinions)
    st = None
    if st_key is not None and st_key in cache:
        st = cache.get(st_key)
    else:
        st = _read_st(prim, st_name, geometry, stage_path)
        if st_key is not None and st is not None:
            cache.put(st_key, st, st.nbytes)
    if material.texture is not None and st is None:
        raise _fail(stage_path, f"mesh {path} is textured but has no usable primvars:{st_name}")
    return MeshData(path=path, positions=np.ascontiguousarray(world), normals=np.ascontiguousarray(normals, dtype=np.float32),
                    st=st, material=material)


def _read_camera(stage, settings_prim, stage_path) -> CameraData:
    from pxr import Usd, UsdGeom

    path, _source = render_camera_path(stage)  # RenderSettings camera, else the first Camera (every backend, inspect)
    if path is None:
        raise _fail(stage_path, "no Camera prim")
    cam_prim = stage.GetPrimAtPath(path)
    if not cam_prim or not cam_prim.IsA(UsdGeom.Camera):
        raise _fail(stage_path, f"RenderSettings camera {path} is not a Camera prim")
    cam = UsdGeom.Camera(cam_prim)
    t = Usd.TimeCode.Default()
    if cam.GetProjectionAttr().Get(t) not in (None, "perspective"):
        raise _fail(stage_path, f"camera {cam_prim.GetPath()}: only perspective projection is supported")
    # Lens values in millimetres: USD authors tenths of a scene unit; generator 0.1.0 stages authored mm
    # (ccnord_usd.usd.conventions).  Only the ratios reach the image.
    mm = stage_lens_mm_per_unit(stage)
    focal = float(cam.GetFocalLengthAttr().Get(t)) * mm
    h_ap = float(cam.GetHorizontalApertureAttr().Get(t)) * mm
    v_ap = float(cam.GetVerticalApertureAttr().Get(t)) * mm
    if not (focal > 0 and h_ap > 0 and v_ap > 0) or not all(map(math.isfinite, (focal, h_ap, v_ap))):
        raise _fail(stage_path, f"camera {cam_prim.GetPath()}: focalLength and apertures must be positive")
    near, far = (float(x) for x in cam.GetClippingRangeAttr().Get(t))
    if not (0 < near < far):
        raise _fail(stage_path, f"camera {cam_prim.GetPath()}: bad clippingRange ({near}, {far})")
    m = _matrix_column_major(UsdGeom.XformCache(t).GetLocalToWorldTransform(cam_prim))
    if abs(np.linalg.det(m[:3, :3])) < 1e-12:
        raise _fail(stage_path, f"camera {cam_prim.GetPath()}: singular transform")
    return CameraData(path=str(cam_prim.GetPath()), local_to_world=m, focal_length_mm=focal, horizontal_aperture_mm=h_ap,
                      vertical_aperture_mm=v_ap,
                      horizontal_aperture_offset_mm=float(cam.GetHorizontalApertureOffsetAttr().Get(t) or 0.0) * mm,
                      vertical_aperture_offset_mm=float(cam.GetVerticalApertureOffsetAttr().Get(t) or 0.0) * mm,
                      clipping_range=(near, far))


def _read_lights(stage, xf_cache, stage_path) -> tuple[LightData, ...]:
    """Every SphereLight of the composed stage, ``<defaultPrim>/Light`` first (see :attr:`SceneData.lights`)."""
    from pxr import UsdLux

    lights = []
    others = []
    for p in stage.Traverse():
        if p.IsA(UsdLux.SphereLight):
            lights.append(p)
        elif p.HasAPI(UsdLux.LightAPI):
            others.append(p)
    if others:
        raise _fail(stage_path, f"only a SphereLight is supported, found {others[0].GetTypeName()} {others[0].GetPath()}")
    if not lights:
        raise _fail(stage_path, "expected at least one SphereLight, found 0")
    default = stage.GetDefaultPrim()
    key = str(default.GetPath().AppendChild("Light")) if default else ""
    lights.sort(key=lambda p: 0 if str(p.GetPath()) == key else 1)  # stable: the others keep namespace order
    return tuple(_read_light(p, xf_cache, stage_path) for p in lights)


def _read_light(prim, xf_cache, stage_path) -> LightData:
    from pxr import UsdLux

    light = UsdLux.SphereLight(prim)
    color = light.GetColorAttr().Get()
    color = (1.0, 1.0, 1.0) if color is None else tuple(float(c) for c in color)
    if light.GetEnableColorTemperatureAttr().Get():
        temp = float(light.GetColorTemperatureAttr().Get() or 6500.0)
        bb = UsdLux.BlackbodyTemperatureAsRgb(temp)
        color = tuple(float(c) * float(b) for c, b in zip(color, bb))
    intensity = float(light.GetIntensityAttr().Get() if light.GetIntensityAttr().Get() is not None else 1.0)
    exposure = float(light.GetExposureAttr().Get() or 0.0)
    radius = float(light.GetRadiusAttr().Get() if light.GetRadiusAttr().Get() is not None else 0.5)
    values = (*color, intensity, exposure, radius)
    if not all(math.isfinite(v) for v in values) or radius < 0:
        raise _fail(stage_path, f"light {prim.GetPath()}: non-finite colour/intensity/exposure or negative radius")
    m = _matrix_column_major(xf_cache.GetLocalToWorldTransform(prim))
    return LightData(path=str(prim.GetPath()), position=m[:3, 3].copy(), color=color, intensity=intensity,
                     exposure=exposure, normalize=bool(light.GetNormalizeAttr().Get()), radius=radius,
                     treat_as_point=bool(light.GetTreatAsPointAttr().Get()))


def renderable_mesh_prims(stage):
    """Every ``UsdGeom.Mesh`` prim a backend renders, in the stage's traversal order.

    Instance proxies are included; prims of purpose ``guide`` or ``proxy`` and invisible prims are
    pruned with their children.  The one traversal :func:`read_scene` and the instance-id table of
    the passes (:mod:`render_backends.passes`) share, so ids and meshes line up.

    Parameters
    ----------
    stage : Usd.Stage
        A composed stage (variant already selected).

    Yields
    ------
    Usd.Prim
        Mesh prims, including ones without points or faces (callers skip those).
    """
    from pxr import Usd, UsdGeom

    it = iter(Usd.PrimRange(stage.GetPseudoRoot(), Usd.TraverseInstanceProxies()))
    for prim in it:
        img = UsdGeom.Imageable(prim)
        if img and prim.IsA(UsdGeom.Imageable):
            purpose = img.GetPurposeAttr().Get()
            if purpose in ("guide", "proxy") or img.ComputeVisibility() == UsdGeom.Tokens.invisible:
                it.PruneChildren()
                continue
        if prim.IsA(UsdGeom.Mesh):
            yield prim


def read_scene(stage_path: str | os.PathLike[str], variant: str | None = None,
               texture_loader: TextureLoader | None = None, cache: AssetCache | bool = True) -> SceneData:
    """Compose ``stage_path`` with ``variant`` selected and extract the scene.

    Parameters
    ----------
    stage_path
        A USD stage following stages/README.md (or any stage with standard prims).
    variant
        Name in the default prim's ``illuminant`` variant set; None keeps the stage's selection.
    texture_loader
        ``(resolved_path, source_color_space) -> (pixels, decoded_srgb)``; default
        :func:`load_texture_pixels` through ``cache`` (:func:`cached_texture_loader`).
    cache
        Decoded assets kept between stages (:mod:`render_backends.asset_cache`): True (default) the
        process's cache, an :class:`AssetCache`, or False to read everything afresh.  Texture pixels
        and texture coordinates may then be shared, read-only arrays; positions and normals are
        always this stage's own.  The values are bit-identical either way.

    Returns
    -------
    SceneData

    Raises
    ------
    ValueError
        With a one-line message naming ``stage_path``: unopenable stage, unknown variant,
        no camera, no SphereLight, a non-UsdPreviewSurface material, a missing
        texture file, malformed mesh topology.
    """
    from pxr import Usd, UsdGeom

    from render_backends.base import open_stage_with_variant

    stage_path = str(stage_path)
    if not os.path.isfile(stage_path):
        raise ValueError(f"{stage_path}: no such stage file")
    try:
        stage = open_stage_with_variant(Path(stage_path), variant)
    except ValueError:
        raise
    except Exception as exc:  # noqa: BLE001 - USD raises Tf errors for unreadable layers
        raise ValueError(f"{stage_path}: cannot open USD stage ({str(exc).splitlines()[0] if str(exc) else type(exc).__name__})") from exc
    check_colour_space(stage, stage_path)  # UnsupportedColourSpace (a ValueError) for anything but linear Rec.709
    store = process_cache() if cache is True else (None if cache is False else cache)
    loader = texture_loader or (load_texture_pixels if store is None else cached_texture_loader(store))
    identities: dict[str, object] = {}
    materials: dict[str, MaterialData] = {}
    xf_cache = UsdGeom.XformCache(Usd.TimeCode.Default())
    settings = render_settings_prim(stage)  # one lookup for every reader (ccnord_usd.usd.conventions)
    camera = _read_camera(stage, settings, stage_path)
    lights = _read_lights(stage, xf_cache, stage_path)
    light = lights[0]
    meshes = []
    for prim in renderable_mesh_prims(stage):
        m = _read_mesh(prim, xf_cache, stage_path, loader, store, identities, materials)
        if m is not None:
            meshes.append(m)
    # authored, else UsdRender's schema fallback, else (no RenderSettings) the 640-wide default (stages/README.md)
    (width, height), _source = render_resolution(stage, camera.horizontal_aperture_mm, camera.vertical_aperture_mm)
    if width <= 0 or height <= 0:
        raise _fail(stage_path, f"bad resolution {width}x{height}")
    return SceneData(stage_path=stage_path, variant=variant, meshes=tuple(meshes), camera=camera, light=light,
                     resolution=(width, height), meters_per_unit=float(UsdGeom.GetStageMetersPerUnit(stage)),
                     up_axis=str(UsdGeom.GetStageUpAxis(stage)), lights=lights)
