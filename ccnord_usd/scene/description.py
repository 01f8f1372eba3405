"""Pure-data description of one generated scene, before it becomes a USD stage.

Nothing here does I/O.  Lengths are metres, angles radians, the world is Z-up.
Transforms are 4x4 matrices in USD's row-vector convention (``p_world = p_local @ M``,
translation in the last row), stored as nested tuples so descriptions are hashable
and compare exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

from ccnord_usd.illuminants.types import Illuminant

Matrix4 = tuple[tuple[float, float, float, float], ...]
Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class PlacedObject:
    """One mesh asset instance in the scene.

    Attributes
    ----------
    name
        Prim name under ``/Scene/Geometry`` (e.g. ``obj_00``, ``Room``).
    mesh
        Asset id of the mesh (file ``assets/meshes/<mesh>.usdc``).
    textures
        Texture asset id per mesh part: ``(("", tex),)`` for a single mesh, or one entry per
        child part (e.g. ``("Floor", tex)``) for a multi-part asset such as a room shell.
    transform
        Object-to-world matrix (row-vector convention).
    """

    name: str
    mesh: str
    textures: tuple[tuple[str, str], ...]
    transform: Matrix4


@dataclass(frozen=True)
class CameraDescription:
    """A pinhole camera looking from ``position`` at ``target`` with world +Z up."""

    position: Vec3
    target: Vec3
    focal_length_mm: float
    horizontal_aperture_mm: float
    vertical_aperture_mm: float
    clipping_range: tuple[float, float]


@dataclass(frozen=True)
class LightDescription:
    """The single point light (UsdLux SphereLight with treatAsPoint).

    ``intensity`` is chosen as ``pi * d_min**2`` with ``d_min`` a lower bound of the
    light-to-geometry distance, so a white Lambertian surface (albedo <= 1) can
    never exceed radiance 1 under a light colour whose largest channel is 1.
    """

    position: Vec3
    radius: float
    intensity: float
    exposure: float
    min_distance: float


@dataclass(frozen=True)
class NoiseDescription:
    """Gaussian noise of one image: variance on the [0, 1] scale and the draw's seed."""

    variance: float
    seed: int


@dataclass(frozen=True)
class SceneDescription:
    """Everything a scene stage holds."""

    dataset_seed: int
    index: int
    setup: str
    resolution: tuple[int, int]
    objects: tuple[PlacedObject, ...]
    camera: CameraDescription
    light: LightDescription
    illuminants: tuple[Illuminant, ...]
    noise: tuple[tuple[str, NoiseDescription], ...]
    generator_version: str
    #: Generator 0.2.0: the composition facts of the ray-cast estimate (a
    #: :class:`ccnord_usd.scene.composition.CompositionReport`); None for 0.1.0.
    composition: object | None = None
    #: Issue 14: every light of the scene, the key light (:attr:`light`) first; empty for the paper's
    #: single light (then :attr:`all_lights` is ``(light,)``).  Extra lights become ``Light_1``, ``Light_2``.
    lights: tuple[LightDescription, ...] = ()
    #: Issue 14: per extra light (``lights[1:]``), its colour in each variant, in :attr:`illuminants`' order.
    light_illuminants: tuple[tuple[Illuminant, ...], ...] = ()

    @property
    def all_lights(self) -> tuple[LightDescription, ...]:
        """Every light, the key light first (``(light,)`` for a single-light scene)."""
        return self.lights if self.lights else (self.light,)

    @property
    def name(self) -> str:
        """``scene_NNNNN``."""
        return scene_name(self.index)

    def mesh_ids(self) -> tuple[str, ...]:
        """Sorted unique mesh asset ids the scene uses."""
        return tuple(sorted({o.mesh for o in self.objects}))

    def texture_ids(self) -> tuple[str, ...]:
        """Sorted unique texture asset ids the scene uses."""
        return tuple(sorted({t for o in self.objects for _, t in o.textures}))


def scene_name(index: int) -> str:
    """The scene's name with five digits, e.g. ``scene_00042``."""
    return f"scene_{index:05d}"
