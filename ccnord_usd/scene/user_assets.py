"""Meshes and textures from a user's folders (optional extra assets for the generator).

Meshes: OBJ, GLB/glTF and PLY files read with :mod:`trimesh`; textures: PNG and JPEG images
read with Pillow.  Listings are sorted by file name (deterministic, independent of the file
system's order); only regular, non-hidden files directly in the folder are listed.  Loading
is pure apart from reading the file: the same file gives bit-identical arrays.

Bad input raises :class:`ccnord_usd.errors.InputError` with a one-line message naming the file.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh
from PIL import Image, ImageOps, UnidentifiedImageError

from ccnord_usd.errors import InputError
from ccnord_usd.scene.meshes import MeshData, _assemble, _Part

__all__ = [
    "MESH_SUFFIXES",
    "TEXTURE_SUFFIXES",
    "UP_AXIS_BY_SUFFIX",
    "MAX_USER_TRIANGLES",
    "list_user_meshes",
    "load_user_mesh",
    "list_user_textures",
    "load_user_texture",
]

MESH_SUFFIXES: tuple[str, ...] = (".glb", ".gltf", ".obj", ".ply")
TEXTURE_SUFFIXES: tuple[str, ...] = (".jpeg", ".jpg", ".png")

#: Largest triangle count accepted from a user mesh (the VTK renderer's frame-time budget
#: was measured with about 1e5 triangles per scene; decimate bigger meshes first).
MAX_USER_TRIANGLES = 200_000

#: The up axis assumed for each format when none is given: glTF is +Y up by specification;
#: OBJ has no convention but most tools (Blender's default export included) write +Y up;
#: PLY (scans, CAD) is taken as written (+Z up).
UP_AXIS_BY_SUFFIX: dict[str, str] = {".glb": "Y", ".gltf": "Y", ".obj": "Y", ".ply": "Z"}


def _list(folder: Path, suffixes: tuple[str, ...], what: str) -> list[Path]:
    folder = Path(folder)
    if not folder.is_dir():
        raise InputError(f"{folder}: not a folder (expected a folder of {what})")
    found = [
        p
        for p in folder.iterdir()
        if p.suffix.lower() in suffixes and not p.name.startswith(".") and p.is_file()
    ]
    return sorted(found, key=lambda p: p.name)


def list_user_meshes(folder: Path) -> list[Path]:
    """Mesh files (``.obj``, ``.glb``, ``.gltf``, ``.ply``, any case) in ``folder``, sorted by name.

    Raises
    ------
    InputError
        If ``folder`` is not an existing folder.
    """
    return _list(folder, MESH_SUFFIXES, "OBJ/GLB/PLY meshes")


def list_user_textures(folder: Path) -> list[Path]:
    """Image files (``.png``, ``.jpg``, ``.jpeg``, any case) in ``folder``, sorted by name.

    Raises
    ------
    InputError
        If ``folder`` is not an existing folder.
    """
    return _list(folder, TEXTURE_SUFFIXES, "PNG/JPEG images")


# --------------------------------------------------------------------------------------------
# Meshes
# --------------------------------------------------------------------------------------------


def _geometries(path: Path) -> list[trimesh.Trimesh]:
    """Every triangle mesh in the file, with its scene-graph transform applied."""
    try:
        loaded = trimesh.load(str(path), process=False)
    except Exception as exc:  # trimesh raises many kinds for malformed files
        raise InputError(f"{path}: unreadable mesh ({type(exc).__name__}: {exc})".replace("\n", " ")) from None
    if isinstance(loaded, trimesh.Scene):
        geoms = loaded.dump(concatenate=False) if loaded.geometry else []
    else:
        geoms = [loaded]
    return [g for g in geoms if isinstance(g, trimesh.Trimesh) and len(g.faces) > 0]


def _closed(vertices: np.ndarray, faces: np.ndarray) -> bool:
    """Whether every edge (after welding equal positions) is shared by exactly two faces."""
    _, inverse = np.unique(vertices, axis=0, return_inverse=True)
    f = inverse.reshape(-1)[faces]
    edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    return bool(np.all(counts == 2))


def load_user_mesh(path: Path, target_size: float, up_axis: str | None = None) -> MeshData:
    """One mesh from an OBJ, GLB/glTF or PLY file, normalised for placement.

    All triangle geometry in the file (a glTF scene graph with its transforms, an OBJ with
    several objects) is merged; polygons are triangulated by trimesh; zero-area triangles and
    unused vertices are dropped.  The mesh is turned to Z up (see :data:`UP_AXIS_BY_SUFFIX`),
    scaled uniformly so its largest bounding-box extent equals ``target_size`` metres, centred
    in xy and put on ``z = 0``.  Normals are faceVarying, auto-smoothed from the geometry (normals
    stored in the file are ignored); a closed part whose signed volume is negative has its
    winding flipped, open parts keep the file's winding.  UVs come from the file where a part has
    per-vertex UVs, otherwise a box projection (one UV unit per ``clip(size, 0.05, 0.5)`` m).

    Parameters
    ----------
    path
        The file.
    target_size
        Largest extent after scaling (metres), positive and finite.
    up_axis
        ``"Y"`` or ``"Z"``: the file's up axis; ``None`` picks by suffix.

    Returns
    -------
    MeshData
        ``kind = "user:<file name>"``.  The triangle count is the file's; no decimation is done.

    Raises
    ------
    InputError
        Unreadable file, no triangles, more than :data:`MAX_USER_TRIANGLES` triangles, all
        triangles degenerate, or non-finite coordinates.
    ValueError
        ``target_size`` not positive and finite, or an unknown ``up_axis``.
    """
    path = Path(path)
    if not (np.isfinite(target_size) and target_size > 0.0):
        raise ValueError(f"target_size must be a positive finite length in metres, got {target_size!r}")
    if not path.is_file():
        raise InputError(f"{path}: mesh file not found")
    axis = (up_axis or UP_AXIS_BY_SUFFIX.get(path.suffix.lower(), "Z")).upper()
    if axis not in ("Y", "Z"):
        raise ValueError(f"up_axis must be 'Y' or 'Z', got {up_axis!r}")
    geoms = _geometries(path)
    if not geoms:
        raise InputError(f"{path}: the file holds no triangle mesh")
    n_triangles = sum(len(g.faces) for g in geoms)
    if n_triangles > MAX_USER_TRIANGLES:
        raise InputError(
            f"{path}: the mesh has {n_triangles} triangles, more than the {MAX_USER_TRIANGLES} supported (decimate it first)"
        )

    raw: list[tuple[np.ndarray, np.ndarray, np.ndarray | None]] = []
    for g in geoms:
        v = np.asarray(g.vertices, dtype=np.float64)
        f = np.asarray(g.faces, dtype=np.int64)
        uv = getattr(g.visual, "uv", None) if getattr(g.visual, "kind", None) == "texture" else None
        uv = None if uv is None or len(uv) != len(v) else np.asarray(uv, dtype=np.float64)[:, :2]
        if uv is not None and not np.all(np.isfinite(uv)):
            uv = None
        used, inverse = np.unique(f.reshape(-1), return_inverse=True)
        raw.append((v[used], inverse.reshape(-1, 3), None if uv is None else uv[used]))
    all_v = np.concatenate([r[0] for r in raw])
    if not np.all(np.isfinite(all_v)):
        raise InputError(f"{path}: the mesh has non-finite vertex coordinates")
    if axis == "Y":  # (x, y, z) -> (x, -z, y): +Y becomes +Z, right-handed
        rotate = lambda p: np.stack([p[:, 0], -p[:, 2], p[:, 1]], axis=1)  # noqa: E731
    else:
        rotate = lambda p: p  # noqa: E731
    all_v = rotate(all_v)
    extent = float(np.max(np.ptp(all_v, axis=0)))
    if not extent > 0.0:
        raise InputError(f"{path}: the mesh has zero extent")
    scale = float(target_size) / extent
    parts = []
    for v, f, uv in raw:
        vs = rotate(v) * scale
        parts.append(
            _Part(vs, f, "vertex" if uv is not None else "box", vertex_uv=uv, orient=_closed(vs, f))
        )
    try:
        return _assemble(f"user:{path.name}", parts)
    except ValueError:
        raise InputError(f"{path}: every triangle of the mesh has zero area") from None


# --------------------------------------------------------------------------------------------
# Textures
# --------------------------------------------------------------------------------------------


def load_user_texture(path: Path, size: int = 256) -> np.ndarray:
    """A square texture from a PNG or JPEG file.

    The image is turned upright by its EXIF orientation, converted to 8-bit RGB (alpha is
    dropped; greyscale and palette images are expanded; 16-bit greyscale is scaled to 8 bits),
    centre-cropped to a square and resized to ``size`` x ``size`` with Pillow's Lanczos filter
    (deterministic for a fixed Pillow build).  Values are kept sRGB-encoded as in the file (the
    filter works on encoded values; colour profiles are not applied).

    Returns
    -------
    numpy.ndarray
        ``(size, size, 3)`` uint8, sRGB-encoded.

    Raises
    ------
    InputError
        Missing, unreadable, truncated or empty image.
    ValueError
        ``size`` below 1.
    """
    path = Path(path)
    if int(size) != size or size < 1:
        raise ValueError(f"texture size must be a positive integer, got {size!r}")
    if not path.is_file():
        raise InputError(f"{path}: image file not found")
    try:
        with Image.open(path) as opened:
            opened.load()
            image = ImageOps.exif_transpose(opened)
            if image.mode in ("I;16", "I;16B", "I;16L", "I"):
                grey = np.asarray(image, dtype=np.float64)
                peak = 65535.0 if image.mode.startswith("I;16") or grey.max() > 255 else 255.0
                u8 = np.rint(np.clip(grey / peak, 0.0, 1.0) * 255.0).astype(np.uint8)
                image = Image.fromarray(np.repeat(u8[:, :, None], 3, axis=2))
            else:
                image = image.convert("RGB")
    except (UnidentifiedImageError, OSError, ValueError, SyntaxError) as exc:
        raise InputError(f"{path}: unreadable image ({type(exc).__name__}: {exc})".replace("\n", " ")) from None
    w, h = image.size
    if w == 0 or h == 0:
        raise InputError(f"{path}: the image is empty")
    side = min(w, h)
    left, top = (w - side) // 2, (h - side) // 2
    square = image.crop((left, top, left + side, top + side))
    if side != size:
        square = square.resize((int(size), int(size)), Image.Resampling.LANCZOS)
    return np.ascontiguousarray(np.asarray(square, dtype=np.uint8)[:, :, :3])
