"""The Mitsuba 3 backend: path-traced linear float32 renders of a USD stage on the CPU.

Two registered names, one class each:

- ``mitsuba``: variant ``scalar_rgb`` (linear Rec.709 all the way, comparable pixel for pixel with VTK);
- ``mitsuba-spectral``: variant ``scalar_spectral`` (Mitsuba's own spectral transport: RGB reflectances and
  light colours are upsampled to spectra (Jakob & Hanika 2019; emitters times D65), the film integrates
  with the CIE 1931 observer back to linear Rec.709).

The ``llvm_ad_*`` variants fail at JIT code generation on this machine's LLVM (shared/notes/feasibility.md),
so only the scalar variants are used.

How a render is made:

1. ``render_backends.usd_scene.read_scene`` reads the composed stage (the shared stage reader).
2. Each mesh becomes a ``mitsuba.Mesh`` built in memory from the unrolled corners (positions, the stage's
   faceVarying normals, texture coordinates with ``v = 1 - t``: Mitsuba's row 0 is ``v = 0``, USD's is
   ``t = 1``), with a one-sided ``diffuse`` BSDF (``doubleSided = 0``): a constant colour or a float32
   ``bitmap`` texture (bilinear; ``black`` wrap becomes ``clamp``).
3. The light: ``treatAsPoint`` or radius 0 gives a ``point`` emitter of intensity ``I 2^e color`` (W/sr, the
   stage contract's radiometry, so pixel = rho/pi I cos/d^2); a radius > 0 gives a ``sphere`` with an
   ``area`` emitter of radiance ``I 2^e color / (pi r^2)`` (the same intensity from afar; soft shadows),
   unless ``options.extra["light"] == "point"``.  The emitter is hidden from the camera.
4. Camera: ``perspective`` with the vertical field of view of USD's conformed apertures, near/far clip,
   ``look_at`` from the stage's camera frame; film ``hdrfilm`` float32 RGB, box filter; sampler
   ``independent`` with ``options.samples`` per pixel and seed 0, blocks of :data:`BLOCK_SIZE` pixels (renders
   repeat bit for bit, also across thread counts); integrator ``path`` with ``max_depth = options.bounces + 2`` (bounces 0: direct light).

Aperture offsets other than 0 are refused (BackendError).

Camera raw (``mitsuba-spectral`` with ``options.extra["camera"] = NAME|FILE.csv``, any camera of
:mod:`ccnord_usd.spectral.cameras` without negative lobes): Mitsuba's ``specfilm`` with the camera's three
sensitivities (31 samples, piecewise linear), full transport.  The light must have an SPD: the stage's
``ccnord:spectral:spd``, else :func:`ccnord_usd.spectral.lights.spd_for_rgb` of its colour.  Mitsuba's film value
is scaled into the spectral mode's units (``shading * sum_lambda S_c E R``, a white under D65 with largest
channel 1 at unit shading, as :mod:`ccnord_usd.spectral.relight`): times ``peak_mitsuba / peak_ours`` (the two
colour normalisations of the SPD) and ``1 / STEP_NM`` (Mitsuba integrates over nanometres, the spectral mode
sums the 10 nm samples).  Measured on the analytic plane: within 0.4 % of ``closed form * white_response``.

Spectral stages (``mitsuba-spectral`` only; docs/spectral.md, "Spectral attributes"): a ``Material`` prim with
``float[] ccnord:spectral:wavelengths`` (nm, increasing) and ``float[] ccnord:spectral:reflectance`` (in [0, 1])
gets that reflectance spectrum instead of its RGB colour (constant-colour materials only), and the
``SphereLight`` with ``ccnord:spectral:wavelengths`` and ``float[] ccnord:spectral:spd`` emits that SPD, scaled
so that Mitsuba's own linear Rec.709 colour of it has largest channel 1 (as ``inputs:color``), times
``I 2^e``.  Both are piecewise linear between the samples and 0 outside them.  RGB backends ignore the
attributes (they render ``inputs:color`` and ``diffuseColor``, which a spectral stage should set to the
spectra's colours).
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from render_backends.base import BackendError, RenderOptions
from render_backends.usd_scene import MeshData, SceneData, read_scene

#: Image block edge (pixels) of Mitsuba's parallel renderer.  Fixed: Mitsuba seeds each block's sampler by
#: its index and otherwise picks the block size from the thread count, which changes the pixels.
BLOCK_SIZE = 32

_WRAP = {"repeat": "repeat", "mirror": "mirror", "clamp": "clamp", "black": "clamp"}


def _import_mitsuba(variant: str):
    try:
        import drjit as dr
        import mitsuba as mi
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise BackendError(f"mitsuba backend: mitsuba is not installed ({exc}); pip install -r requirements.lock") from exc
    if variant not in mi.variants():
        raise BackendError(f"mitsuba backend: variant {variant!r} not available (have {', '.join(mi.variants())})")
    mi.set_variant(variant)
    return mi, dr


ATTR_WAVELENGTHS = "ccnord:spectral:wavelengths"
ATTR_REFLECTANCE = "ccnord:spectral:reflectance"
ATTR_SPD = "ccnord:spectral:spd"


def _spectral_pairs(prim, values_attr: str, stage_path, upper: float | None) -> list[tuple[float, float]] | None:
    """``[(nm, value), ...]`` from a prim's spectral attributes, or None when it has none."""
    a_wl, a_v = prim.GetAttribute(ATTR_WAVELENGTHS), prim.GetAttribute(values_attr)
    if not (a_v and a_v.HasAuthoredValue()):
        return None
    wl = np.asarray(a_wl.Get() if a_wl and a_wl.HasAuthoredValue() else [], dtype=np.float64)
    v = np.asarray(a_v.Get(), dtype=np.float64)
    where = f"{stage_path}: {prim.GetPath()}"
    if wl.ndim != 1 or wl.size < 2 or wl.shape != v.shape:
        raise BackendError(f"mitsuba backend: {where}: {values_attr} needs {ATTR_WAVELENGTHS} of the same length (>= 2)")
    if not (np.all(np.isfinite(wl)) and np.all(np.isfinite(v)) and np.all(np.diff(wl) > 0) and v.min() >= 0):
        raise BackendError(f"mitsuba backend: {where}: spectral samples must be finite, wavelengths increasing, values >= 0")
    if upper is not None and v.max() > upper:
        raise BackendError(f"mitsuba backend: {where}: {values_attr} above {upper:g}")
    return [(float(a), float(b)) for a, b in zip(wl, v)]


def read_spectral_attributes(stage_path, variant: str | None, scene: SceneData) -> tuple[dict[str, list], list | None]:
    """(material path -> reflectance pairs, light SPD pairs or None) of a spectral stage (module docstring)."""
    from render_backends.base import open_stage_with_variant

    try:
        stage = open_stage_with_variant(Path(stage_path), variant)
    except ValueError as exc:
        raise BackendError(str(exc)) from exc
    materials: dict[str, list] = {}
    for mesh in scene.meshes:
        path = mesh.material.path
        if not path or path in materials:
            continue
        pairs = _spectral_pairs(stage.GetPrimAtPath(path), ATTR_REFLECTANCE, stage_path, 1.0)
        if pairs is not None:
            if mesh.material.texture is not None:
                raise BackendError(f"mitsuba backend: {stage_path}: {path}: a spectral reflectance on a textured material")
            materials[path] = pairs
    spd = _spectral_pairs(stage.GetPrimAtPath(scene.light.path), ATTR_SPD, stage_path, None)
    return materials, spd


class MitsubaBackend:
    """Mitsuba 3, variant ``scalar_rgb`` (see the module docstring)."""

    name = "mitsuba"
    variant = "scalar_rgb"

    def __init__(self) -> None:
        self._closed = False
        self._spectral_materials: dict[str, list] = {}
        self._spectral_light: list | None = None
        self._camera = None
        self._film_gain = 1.0
        self.last_timings: dict[str, float] = {}

    # ------------------------------------------------------------------ scene translation

    def _bsdf(self, mi, mesh: MeshData) -> dict:
        mat = mesh.material
        if mat.path in self._spectral_materials:
            return {"type": "diffuse", "reflectance": {"type": "spectrum", "value": self._spectral_materials[mat.path]}}
        if mat.texture is None:
            colour = [float(c) for c in mat.diffuse_color]
            return {"type": "diffuse", "reflectance": {"type": "rgb", "value": colour}}
        tex = mat.texture
        if tex.wrap_s != tex.wrap_t:
            wrap = "repeat" if "repeat" in (tex.wrap_s, tex.wrap_t) else _WRAP[tex.wrap_s]
        else:
            wrap = _WRAP[tex.wrap_s]
        # Mitsuba's binding takes only writable arrays; the stage reader's asset cache hands out read-only ones
        bitmap = mi.Bitmap(np.require(tex.pixels, dtype=np.float32, requirements=["C", "W"]))
        return {"type": "diffuse", "reflectance": {"type": "bitmap", "bitmap": bitmap, "filter_type": "bilinear",
                                                   "wrap_mode": wrap, "raw": False}}

    def _mesh(self, mi, mesh: MeshData, index: int):
        n = int(mesh.positions.shape[0])
        props = mi.Properties()
        props["bsdf"] = mi.load_dict(self._bsdf(mi, mesh))
        has_uv = mesh.st is not None
        obj = mi.Mesh(f"mesh_{index:05d}", vertex_count=n, face_count=n // 3, props=props, has_vertex_normals=True,
                      has_vertex_texcoords=has_uv)
        params = mi.traverse(obj)
        params["vertex_positions"] = np.ascontiguousarray(mesh.positions, dtype=np.float32).ravel()
        params["vertex_normals"] = np.ascontiguousarray(mesh.normals, dtype=np.float32).ravel()
        if has_uv:
            uv = np.column_stack([mesh.st[:, 0], 1.0 - mesh.st[:, 1]]).astype(np.float32)
            params["vertex_texcoords"] = uv.ravel()
        params["faces"] = np.arange(n, dtype=np.uint32)
        params.update()
        return obj

    def _light(self, scene: SceneData, options: RenderOptions) -> dict:
        light = scene.light
        intensity = light.radiant_intensity
        if not np.all(np.isfinite(intensity)) or intensity.min() < 0:
            raise BackendError(f"mitsuba backend: {scene.stage_path}: light intensity {intensity.tolist()} not finite and >= 0")
        as_point = light.radius <= 0.0 or (options.extra or {}).get("light") == "point"
        power = 1.0 if as_point else 1.0 / (math.pi * light.radius**2)  # intensity -> radiance of the sphere
        if self._spectral_light is not None:
            import mitsuba as mi

            wl, v = zip(*self._spectral_light)
            peak = float(max(mi.spectrum_list_to_srgb(list(wl), list(v), bounded=False)))
            if not peak > 0:
                raise BackendError(f"mitsuba backend: {scene.stage_path}: light SPD has no visible power")
            gain = float(light.intensity) * 2.0 ** float(light.exposure) * power / peak
            value = {"type": "spectrum", "value": [(a, b * gain) for a, b in self._spectral_light]}
            if self._camera is not None:  # camera film in the spectral mode's units (module docstring)
                from ccnord_usd.spectral.grid import STEP_NM, resample
                from ccnord_usd.spectral.lights import spd_rgb

                ours = float(spd_rgb(resample(np.asarray(wl), np.asarray(v), outside="zero")).max())
                if not ours > 0:
                    raise BackendError(f"mitsuba backend: {scene.stage_path}: light SPD has no power on 400-700 nm")
                self._film_gain = peak / (STEP_NM * ours)
        else:
            value = {"type": "rgb", "value": [float(c) * power for c in intensity]}
        if as_point:
            return {"type": "point", "position": [float(v) for v in light.position], "intensity": value}
        return {"type": "sphere", "center": [float(v) for v in light.position], "radius": float(light.radius),
                "emitter": {"type": "area", "radiance": value}}

    def _film(self, width: int, height: int) -> dict:
        if self._camera is None:
            return {"type": "hdrfilm", "width": int(width), "height": int(height), "rfilter": {"type": "box"},
                    "pixel_format": "rgb", "component_format": "float32", "sample_border": False}
        from ccnord_usd.spectral.grid import WAVELENGTHS_NM

        film: dict = {"type": "specfilm", "width": int(width), "height": int(height), "rfilter": {"type": "box"},
                      "component_format": "float32", "sample_border": False}
        for k, column in enumerate(self._camera.sensitivities.T):
            film[f"band{k + 1}_{self._camera.channels[k]}"] = {
                "type": "spectrum", "value": [(float(w), float(v)) for w, v in zip(WAVELENGTHS_NM, column)]}
        return film

    def _sensor(self, mi, scene: SceneData, width: int, height: int, samples: int) -> dict:
        cam = scene.camera
        if cam.horizontal_aperture_offset_mm != 0.0 or cam.vertical_aperture_offset_mm != 0.0:
            raise BackendError(f"mitsuba backend: {scene.stage_path}: camera aperture offsets are not supported")
        pos = cam.position
        return {
            "type": "perspective",
            "fov": cam.vertical_fov_deg(width, height),
            "fov_axis": "y",
            "near_clip": float(cam.clipping_range[0]),
            "far_clip": float(cam.clipping_range[1]),
            "to_world": mi.ScalarTransform4f().look_at(origin=pos.tolist(), target=(pos + cam.forward).tolist(), up=cam.up.tolist()),
            "film": self._film(width, height),
            "sampler": {"type": "independent", "sample_count": int(samples), "seed": 0},
        }

    # ------------------------------------------------------------------ protocol

    def render(self, stage_path: Path, variant: str | None, options: RenderOptions) -> np.ndarray:
        """Render ``stage_path`` with ``variant`` selected; float32 (H, W, 3) linear Rec.709 (see the module docstring).

        Raises
        ------
        BackendError
            After :meth:`close`, for a stage the reader refuses (message names the file), aperture offsets,
            a bad light or resolution, or when Mitsuba fails.
        """
        if self._closed:
            raise BackendError("mitsuba backend: render() after close()")
        t0 = time.perf_counter()
        try:
            scene = read_scene(stage_path, variant)
        except ValueError as exc:
            raise BackendError(str(exc)) from exc
        mi, dr = _import_mitsuba(self.variant)
        if "spectral" in self.variant:
            self._spectral_materials, self._spectral_light = read_spectral_attributes(stage_path, variant, scene)
        else:
            self._spectral_materials, self._spectral_light = {}, None
        self._camera = self._film_camera(options)
        self._film_gain = 1.0
        if self._camera is not None and self._spectral_light is None:  # a camera needs an SPD: the light colour's
            from ccnord_usd.spectral.grid import WAVELENGTHS_NM
            from ccnord_usd.spectral.lights import spd_for_rgb

            try:
                spd = spd_for_rgb(np.asarray(scene.light.color, dtype=np.float64), "light")
            except ValueError as exc:
                raise BackendError(f"mitsuba backend: {stage_path}: light colour: {exc}") from exc
            self._spectral_light = [(float(a), float(b)) for a, b in zip(WAVELENGTHS_NM, spd.values)]
        t1 = time.perf_counter()
        width, height = options.resolution or scene.resolution
        if width <= 0 or height <= 0:
            raise BackendError(f"mitsuba backend: bad resolution {width}x{height}")
        samples = max(1, int(options.samples))
        dr.set_thread_count(max(1, int(options.threads)))
        desc = {
            "type": "scene",
            "integrator": {"type": "path", "max_depth": int(options.bounces) + 2, "hide_emitters": True,
                           "block_size": BLOCK_SIZE},
            "sensor": self._sensor(mi, scene, width, height, samples),
            "light": self._light(scene, options),
        }
        for i, mesh in enumerate(scene.meshes):
            desc[f"mesh_{i:05d}"] = self._mesh(mi, mesh, i)
        try:
            mscene = mi.load_dict(desc)
            t2 = time.perf_counter()
            image = np.array(mi.render(mscene, spp=samples, seed=0), dtype=np.float32)
            if self._camera is not None:
                image = (image[..., :3].astype(np.float64) * self._film_gain).astype(np.float32)
        except Exception as exc:  # noqa: BLE001 - Mitsuba raises RuntimeError with multi-line text
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise BackendError(f"mitsuba backend: {stage_path}: {first}") from exc
        t3 = time.perf_counter()
        if image.shape != (height, width, 3):
            raise BackendError(f"mitsuba backend: {stage_path}: got image of shape {image.shape}, expected {(height, width, 3)}")
        self.last_timings = {"read_stage_s": t1 - t0, "build_s": t2 - t1, "render_s": t3 - t2, "triangles": scene.triangle_count}
        return np.ascontiguousarray(image)

    def _film_camera(self, options: RenderOptions):
        """The camera of ``options.extra["camera"]`` (spectral variant only), or None for the Rec.709 film."""
        name = (options.extra or {}).get("camera")
        if not name:
            return None
        if "spectral" not in self.variant:
            raise BackendError(f"mitsuba backend: a camera film needs the spectral variant (backend mitsuba-spectral), not {self.variant}")
        from ccnord_usd.errors import InputError
        from ccnord_usd.spectral.cameras import load_camera

        try:
            camera = load_camera(name)
        except InputError as exc:
            raise BackendError(str(exc)) from exc
        if camera.sensitivities.min() < 0:
            raise BackendError(f"mitsuba backend: camera {camera.name} has negative sensitivities; Mitsuba's film needs >= 0 "
                               "(render without a camera for linear Rec.709)")
        return camera

    def versions(self) -> dict[str, str]:
        """Versions of Mitsuba, Dr.Jit, numpy, USD and the variant (everything that affects the pixels)."""
        from importlib.metadata import PackageNotFoundError, version

        out: dict[str, str] = {"backend": self.name, "variant": self.variant}
        for dist in ("mitsuba", "drjit", "numpy", "usd-core", "Pillow"):
            try:
                out[dist] = version(dist)
            except PackageNotFoundError:
                out[dist] = "missing"
        return out

    def close(self) -> None:
        """Later renders raise BackendError (Mitsuba holds no resources between renders)."""
        self._closed = True

    def __enter__(self) -> "MitsubaBackend":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class MitsubaSpectralBackend(MitsubaBackend):
    """Mitsuba 3, variant ``scalar_spectral`` (spectral transport, linear Rec.709 output)."""

    name = "mitsuba-spectral"
    variant = "scalar_spectral"
