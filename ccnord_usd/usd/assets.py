"""Shared asset files of a dataset: mesh layers (.usdc), textures (.png) and the shared layers.

Assets live in ``DIR/assets/`` and are referenced from stages by relative paths
(``../assets/...``), so a dataset folder can be moved.  Each is written once
(atomically) and is byte-deterministic for the same inputs and versions.
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from pxr import Gf, Sdf, Vt

from ccnord_usd.atomic import atomic_path, atomic_write_bytes
from ccnord_usd.scene.textures import encode_png
from ccnord_usd.usd.sdf_helpers import add_attr

if TYPE_CHECKING:  # a type only: importing the mesh builders (trimesh) costs a chunked generation's parent 1-2 s
    from ccnord_usd.scene.meshes import MeshData

#: Shared layers shipped as package data (``ccnord_usd/usd/layers/``).
PACKAGE_LAYERS = Path(__file__).resolve().parent / "layers"
#: Package layers every scene composes (copied into ``DIR/assets/layers/``).
SHARED_LAYERS = ("camera_rig.usda",)


def mesh_relpath(asset_id: str) -> str:
    """Path of a mesh asset relative to the dataset folder."""
    return f"assets/meshes/{asset_id}.usdc"


def texture_relpath(asset_id: str) -> str:
    """Path of a texture asset relative to the dataset folder."""
    return f"assets/textures/{asset_id}.png"


def layer_relpath(name: str) -> str:
    """Path of a shared repository layer relative to the dataset folder."""
    return f"assets/layers/{name}"


def _author_mesh(parent, name: str, mesh: MeshData) -> None:
    prim = Sdf.PrimSpec(parent, name, Sdf.SpecifierDef, "Mesh")
    n_corners = int(mesh.face_vertex_indices.shape[0])
    add_attr(prim, "points", Sdf.ValueTypeNames.Point3fArray, Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(mesh.points, dtype=np.float32)))
    add_attr(prim, "faceVertexCounts", Sdf.ValueTypeNames.IntArray, Vt.IntArray.FromNumpy(np.full(n_corners // 3, 3, dtype=np.int32)))
    add_attr(prim, "faceVertexIndices", Sdf.ValueTypeNames.IntArray, Vt.IntArray.FromNumpy(np.ascontiguousarray(mesh.face_vertex_indices, dtype=np.int32)))
    add_attr(prim, "normals", Sdf.ValueTypeNames.Normal3fArray, Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(mesh.normals, dtype=np.float32)), interpolation="faceVarying")
    add_attr(prim, "primvars:st", Sdf.ValueTypeNames.TexCoord2fArray, Vt.Vec2fArray.FromNumpy(np.ascontiguousarray(mesh.st, dtype=np.float32)), interpolation="faceVarying")
    add_attr(prim, "subdivisionScheme", Sdf.ValueTypeNames.Token, "none", uniform=True)
    add_attr(prim, "doubleSided", Sdf.ValueTypeNames.Bool, False, uniform=True)
    lo, hi = mesh.points.min(axis=0), mesh.points.max(axis=0)
    add_attr(prim, "extent", Sdf.ValueTypeNames.Float3Array, Vt.Vec3fArray([Gf.Vec3f(*map(float, lo)), Gf.Vec3f(*map(float, hi))]))


def write_mesh_asset(dataset_dir: Path, asset_id: str, parts: dict[str, MeshData]) -> Path:
    """Write a mesh asset layer; ``parts`` is ``{"": mesh}`` or named parts under an Xform.

    The layer's defaultPrim is ``Mesh`` (single mesh) or ``Shell`` (Xform of parts).
    """
    path = dataset_dir / mesh_relpath(asset_id)
    layer = Sdf.Layer.CreateAnonymous(".usdc")
    layer.pseudoRoot.SetInfo("upAxis", "Z")
    layer.pseudoRoot.SetInfo("metersPerUnit", 1.0)
    if list(parts) == [""]:
        _author_mesh(layer.pseudoRoot, "Mesh", parts[""])
        layer.defaultPrim = "Mesh"
    else:
        root = Sdf.PrimSpec(layer.pseudoRoot, "Shell", Sdf.SpecifierDef, "Xform")
        for name in sorted(parts):
            _author_mesh(root, name, parts[name])
        layer.defaultPrim = "Shell"
    with atomic_path(path) as tmp:
        if not layer.Export(str(tmp)):
            raise OSError(f"{path}: USD could not write the mesh layer")
    return path


def write_texture_asset(dataset_dir: Path, asset_id: str, rgb_u8: np.ndarray) -> Path:
    """Write an 8-bit sRGB texture as PNG (deterministic bytes)."""
    path = dataset_dir / texture_relpath(asset_id)
    atomic_write_bytes(path, encode_png(rgb_u8))
    return path


def copy_shared_layers(dataset_dir: Path) -> list[Path]:
    """Copy the package layers scenes compose into ``DIR/assets/layers/``."""
    out = []
    for name in SHARED_LAYERS:
        target = dataset_dir / layer_relpath(name)
        with atomic_path(target) as tmp:
            shutil.copyfile(PACKAGE_LAYERS / name, tmp)
        out.append(target)
    return out
