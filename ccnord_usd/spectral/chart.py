"""A spectral chart stage: a plane of tiles with palette reflectance spectra under a point light with an SPD.

The smallest spectral scene that every backend renders: ``tiles_x x tiles_y`` square tiles on the plane
z = 0, each a constant-colour ``UsdPreviewSurface`` whose ``diffuseColor`` is the palette entry's linear
Rec.709 albedo and whose ``Material`` carries the entry's spectrum (``CCNordSpectralSurfaceAPI``:
``ccnord:spectral:wavelengths``, ``ccnord:spectral:reflectance``, docs/spectral.md "Spectral attributes"); a
``SphereLight`` (point) whose ``inputs:color`` is the SPD's colour and which carries the SPD
(``CCNordSpectralLightAPI``: ``ccnord:spectral:spd``), the schemas applied as the overlay applies them; a camera looking
straight down from :attr:`ChartLayout.camera_height` m (35 mm lens, 36 x 24 mm aperture, as the analytic example).

Uses: the spectral relight against Mitsuba's spectral transport (tests, bench/bench_spectral_mitsuba.py)
and camera-dependence measurements (docs/cameras.md): :func:`tile_index_image` gives the tile seen at
each pixel centre, so a white shading render plus the tile spectra give any camera's raw image.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np

from ccnord_usd.spectral.grid import WAVELENGTHS_NM

__all__ = ["ChartLayout", "write_chart_stage", "tile_index_image"]


@dataclass(frozen=True)
class ChartLayout:
    """Geometry of a chart stage (metres, millimetres for the lens)."""

    tiles_x: int = 4
    tiles_y: int = 3
    half_width: float = 1.2
    camera_height: float = 3.0
    focal_mm: float = 35.0
    aperture_mm: tuple[float, float] = (36.0, 24.0)
    light_position: tuple[float, float, float] = (0.3, -0.2, 1.0)

    @property
    def tile_size(self) -> float:
        return 2.0 * self.half_width / self.tiles_x

    @property
    def half_height(self) -> float:
        return 0.5 * self.tile_size * self.tiles_y


def write_chart_stage(path: str | os.PathLike[str], entries: np.ndarray, rgb: np.ndarray, spectra: np.ndarray | None,
                      light_rgb: tuple[float, float, float], spd: np.ndarray | None, resolution: tuple[int, int],
                      layout: ChartLayout = ChartLayout(), intensity: float = math.pi) -> None:
    """Write a chart stage (module docstring) to ``path`` (``.usda``).

    Parameters
    ----------
    entries
        ``(tiles_y, tiles_x)`` labels only (written as tile names' suffixes); row 0 is the chart's +y edge.
    rgb
        ``(tiles_y, tiles_x, 3)`` linear Rec.709 albedos of the tiles.
    spectra
        ``(tiles_y, tiles_x, 31)`` reflectances on the grid, or None (an RGB-only stage).
    light_rgb, spd
        The light's colour (largest channel 1) and its ``(31,)`` SPD (or None).
    resolution
        (width, height) of the render settings.
    intensity
        ``inputs:intensity`` of the light (W/sr per unit colour).
    """
    from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux, UsdRender, UsdShade, Vt

    from ccnord_usd.usd_schemas import SPECTRAL_LIGHT_API, SPECTRAL_SURFACE_API

    stage = Usd.Stage.CreateInMemory()
    stage.SetMetadata("metersPerUnit", 1.0)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    root = UsdGeom.Xform.Define(stage, "/Scene")
    stage.SetDefaultPrim(root.GetPrim())
    stage.SetMetadata("renderSettingsPrimPath", "/Render/Settings")
    wl = Vt.FloatArray([float(w) for w in WAVELENGTHS_NM])
    ts, x0, y1 = layout.tile_size, -layout.half_width, layout.half_height
    for j in range(layout.tiles_y):
        for i in range(layout.tiles_x):
            name = f"Tile_{j}_{i}_{int(entries[j, i])}"
            mat = UsdShade.Material.Define(stage, f"/Scene/Looks/{name}")
            shader = UsdShade.Shader.Define(stage, f"/Scene/Looks/{name}/PreviewSurface")
            shader.CreateIdAttr("UsdPreviewSurface")
            shader.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(*(float(c) for c in rgb[j, i])))
            shader.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(1.0)
            shader.CreateInput("useSpecularWorkflow", Sdf.ValueTypeNames.Int).Set(1)
            shader.CreateInput("specularColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(0.0, 0.0, 0.0))
            mat.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
            if spectra is not None:
                prim = mat.GetPrim()
                prim.AddAppliedSchema(SPECTRAL_SURFACE_API)
                prim.CreateAttribute("ccnord:spectral:wavelengths", Sdf.ValueTypeNames.FloatArray, custom=False).Set(wl)
                prim.CreateAttribute("ccnord:spectral:reflectance", Sdf.ValueTypeNames.FloatArray, custom=False).Set(
                    Vt.FloatArray([float(v) for v in spectra[j, i]]))
            mesh = UsdGeom.Mesh.Define(stage, f"/Scene/Geometry/{name}")
            xa, xb = x0 + i * ts, x0 + (i + 1) * ts
            ya, yb = y1 - (j + 1) * ts, y1 - j * ts
            mesh.CreatePointsAttr([Gf.Vec3f(xa, ya, 0), Gf.Vec3f(xb, ya, 0), Gf.Vec3f(xb, yb, 0), Gf.Vec3f(xa, yb, 0)])
            mesh.CreateFaceVertexCountsAttr([3, 3])
            mesh.CreateFaceVertexIndicesAttr([0, 1, 2, 0, 2, 3])
            mesh.CreateNormalsAttr([Gf.Vec3f(0, 0, 1)] * 6)
            mesh.SetNormalsInterpolation(UsdGeom.Tokens.faceVarying)
            mesh.CreateSubdivisionSchemeAttr("none")
            mesh.CreateDoubleSidedAttr(False)
            UsdShade.MaterialBindingAPI.Apply(mesh.GetPrim()).Bind(mat)
    cam = UsdGeom.Camera.Define(stage, "/Scene/Camera")
    cam.CreateFocalLengthAttr(layout.focal_mm / 100.0)  # tenths of a scene unit (USD)
    cam.CreateHorizontalApertureAttr(layout.aperture_mm[0] / 100.0)
    cam.CreateVerticalApertureAttr(layout.aperture_mm[1] / 100.0)
    cam.CreateClippingRangeAttr(Gf.Vec2f(0.1, 100.0))
    cam.AddTranslateOp().Set(Gf.Vec3d(0.0, 0.0, layout.camera_height))
    light = UsdLux.SphereLight.Define(stage, "/Scene/Light")
    light.CreateIntensityAttr(float(intensity))
    light.CreateExposureAttr(0.0)
    light.CreateNormalizeAttr(False)
    light.CreateRadiusAttr(0.0)
    light.CreateTreatAsPointAttr(True)
    light.CreateColorAttr(Gf.Vec3f(*(float(c) for c in light_rgb)))
    light.AddTranslateOp().Set(Gf.Vec3d(*layout.light_position))
    if spd is not None:
        prim = light.GetPrim()
        prim.AddAppliedSchema(SPECTRAL_LIGHT_API)
        prim.CreateAttribute("ccnord:spectral:wavelengths", Sdf.ValueTypeNames.FloatArray, custom=False).Set(wl)
        prim.CreateAttribute("ccnord:spectral:spd", Sdf.ValueTypeNames.FloatArray, custom=False).Set(Vt.FloatArray([float(v) for v in spd]))
    settings = UsdRender.Settings.Define(stage, "/Render/Settings")
    settings.CreateResolutionAttr(Gf.Vec2i(int(resolution[0]), int(resolution[1])))
    settings.GetCameraRel().SetTargets([cam.GetPath()])
    from ccnord_usd.atomic import atomic_write_text

    atomic_write_text(path, stage.GetRootLayer().ExportToString())


def tile_index_image(layout: ChartLayout, width: int, height: int, margin_px: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """(tile index ``j * tiles_x + i`` at each pixel centre, or -1 off the chart; mask of pixels whose whole
    footprint plus ``margin_px`` lies inside one tile).  USD's expandAperture conform, camera straight down."""
    h_ap, v_ap = layout.aperture_mm
    if h_ap / v_ap < width / height:
        h_ap = v_ap * width / height
    half_w = 0.5 * h_ap / layout.focal_mm * layout.camera_height
    half_h = half_w * height / width
    px = 2.0 * half_w / width  # metres per pixel on the plane
    xs = ((np.arange(width) + 0.5) / width * 2 - 1) * half_w
    ys = -((np.arange(height) + 0.5) / height * 2 - 1) * half_h
    x, y = np.meshgrid(xs, ys)
    ts = layout.tile_size
    fi = (x + layout.half_width) / ts
    fj = (layout.half_height - y) / ts
    i, j = np.floor(fi).astype(np.int64), np.floor(fj).astype(np.int64)
    inside = (i >= 0) & (i < layout.tiles_x) & (j >= 0) & (j < layout.tiles_y)
    index = np.where(inside, j * layout.tiles_x + i, -1)
    m = (0.5 + margin_px) * px / ts
    clear = inside & (fi - i > m) & (i + 1 - fi > m) & (fj - j > m) & (j + 1 - fj > m)
    return index, clear
