"""The dataset's shared asset pools: meshes and textures written once, referenced by many scenes.

Every pool entry is a pure function of (dataset seed, asset id): procedural
meshes and textures draw from ``rng_for(seed, -1, "<kind>:<asset id>")``; user
assets come from the user's folders in sorted order.  Entries are built lazily
and cached per process.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ccnord_usd.rng import rng_for
from ccnord_usd.scene import meshes, reflectances, textures, textures_natural, user_assets
from ccnord_usd.spec import DatasetSpec
from ccnord_usd.version import LEGACY_GENERATOR_VERSION, generator_at_least

#: Side of the square support surface of close-up scenes, metres.
SURFACE_SIZE_M = 4.0


def room_asset_id(width: float, depth: float, height: float) -> str:
    """Asset id of a room shell of the given size (quantised to centimetres)."""
    return f"room_w{round(width * 100):04d}_d{round(depth * 100):04d}_h{round(height * 100):04d}"


def surface_asset_id(size: float = SURFACE_SIZE_M) -> str:
    """Asset id of the close-up support surface."""
    return f"surface_{round(size * 100):04d}"


def cyclorama_asset_id(width: float, floor_depth: float, cove_radius: float, height: float) -> str:
    """Asset id of a cyclorama backdrop (see :func:`meshes.make_cyclorama`), quantised to centimetres."""
    return f"cyclorama_w{round(width * 100):04d}_l{round(floor_depth * 100):04d}_r{round(cove_radius * 100):04d}_h{round(height * 100):04d}"


@dataclass
class AssetPool:
    """Lazily built, cached pools of a dataset's meshes and textures."""

    spec: DatasetSpec
    _meshes: dict[str, meshes.MeshData | dict[str, meshes.MeshData]] = field(default_factory=dict)
    _textures: dict[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self._user_meshes = user_assets.list_user_meshes(Path(self.spec.user_meshes)) if self.spec.user_meshes else []
        self._user_textures = user_assets.list_user_textures(Path(self.spec.user_textures)) if self.spec.user_textures else []

    # -- ids -----------------------------------------------------------------
    def mesh_ids(self, setup: str) -> list[str]:
        """Ids of the meshes a scene of ``setup`` may place (procedural, then user meshes for close-ups)."""
        ids = [f"{setup}_{j:03d}" for j in range(self.spec.mesh_pool_size)]
        if setup == "closeup":
            ids += [f"user_mesh_{j:03d}" for j in range(len(self._user_meshes))]
        return ids

    def texture_ids(self) -> list[str]:
        """Ids of all textures (procedural, then user textures)."""
        return [f"tex_{j:04d}" for j in range(self.spec.texture_pool_size)] + [
            f"user_tex_{j:03d}" for j in range(len(self._user_textures))
        ]

    # -- builders ------------------------------------------------------------
    def mesh(self, asset_id: str) -> meshes.MeshData:
        """The single mesh of an object asset."""
        cached = self._meshes.get(asset_id)
        if cached is None:
            cached = self._build_mesh(asset_id)
            self._meshes[asset_id] = cached
        assert isinstance(cached, meshes.MeshData)
        return cached

    def parts(self, asset_id: str) -> dict[str, meshes.MeshData]:
        """The named parts of a multi-part asset (room shell), or ``{"": mesh}``."""
        cached = self._meshes.get(asset_id)
        if cached is None:
            cached = self._build_mesh(asset_id)
            self._meshes[asset_id] = cached
        return cached if isinstance(cached, dict) else {"": cached}

    def texture(self, asset_id: str) -> np.ndarray:
        """(size, size, 3) uint8 sRGB texture of ``asset_id``."""
        tex = self._textures.get(asset_id)
        if tex is None:
            size = self.spec.texture_size
            if asset_id.startswith("user_tex_"):
                tex = user_assets.load_user_texture(self._user_textures[int(asset_id[9:])], size)
            elif self.spec.generator_version == LEGACY_GENERATOR_VERSION:
                j = int(asset_id[4:])
                kind = textures.TEXTURE_KINDS[j % len(textures.TEXTURE_KINDS)]
                tex = textures.make_texture(kind, rng_for(self.spec.seed, -1, f"texture:{asset_id}"), size)
            else:  # measured reflectances, natural-image kinds (docs/scenes.md, "Textures")
                kind, tone = self.texture_plan(asset_id)
                retuned = generator_at_least(self.spec.generator_version, "0.3.0")
                balanced = generator_at_least(self.spec.generator_version, "0.5.0")  # chromatic colours even over hue
                tex = textures_natural.make_natural_texture(
                    kind, rng_for(self.spec.seed, -1, f"texture:{asset_id}"), size, tone, chroma_jitter=retuned,
                    neutral_lightness_skew=textures_natural.NEUTRAL_LIGHTNESS_SKEW_0_3_0 if retuned else reflectances.NEUTRAL_LIGHTNESS_SKEW,
                    hue_bins=reflectances.CHROMATIC_HUE_BINS_0_5_0 if balanced else 0)
            self._textures[asset_id] = tex
        return tex

    def texture_plan(self, asset_id: str) -> tuple[str, str]:
        """(kind, tone) of a texture without building it: tone ``"neutral"`` or ``"chromatic"``
        (generator 0.2.0, :func:`textures_natural.texture_plan`), ``"unknown"`` for 0.1.0 textures
        (arbitrary RGB) and user textures (kind ``"user"``)."""
        if asset_id.startswith("user_tex_"):
            return "user", "unknown"
        j = int(asset_id[4:])
        if self.spec.generator_version == LEGACY_GENERATOR_VERSION:
            return textures.TEXTURE_KINDS[j % len(textures.TEXTURE_KINDS)], "unknown"
        if generator_at_least(self.spec.generator_version, "0.4.0"):
            return textures_natural.texture_plan(j, textures_natural.NATURAL_TEXTURE_KINDS_0_4_0)
        return textures_natural.texture_plan(j)

    def _build_mesh(self, asset_id: str) -> meshes.MeshData | dict[str, meshes.MeshData]:
        rng = rng_for(self.spec.seed, -1, f"mesh:{asset_id}")
        if asset_id.startswith("room_"):
            w, d, h = (int(part[1:]) / 100.0 for part in asset_id[5:].split("_"))
            return meshes.make_room_shell(w, d, h)
        if asset_id.startswith("cyclorama_"):
            w, l, r, h = (int(part[1:]) / 100.0 for part in asset_id[10:].split("_"))
            return meshes.make_cyclorama(w, l, r, h)
        if asset_id.startswith("surface_"):
            s = int(asset_id[8:]) / 100.0
            return meshes.make_surface(s, s)
        if asset_id.startswith("user_mesh_"):
            size = float(rng.uniform(0.08, 0.25))
            return user_assets.load_user_mesh(self._user_meshes[int(asset_id[10:])], size)
        setup, j = asset_id.rsplit("_", 1)
        kinds = meshes.CLOSEUP_KINDS if setup == "closeup" else meshes.INDOOR_KINDS
        return meshes.make_mesh(kinds[int(j) % len(kinds)], rng)
