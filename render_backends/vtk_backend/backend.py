"""The VTK backend: linear float32 renders of a USD stage with VTK (OpenGL, headless EGL).

How a render is made (docs/vtk_backend.md has the measurements behind it):

1. ``render_backends.usd_scene.read_scene`` reads the composed stage.
2. VTK rasterises the scene once at ``s`` times the resolution (``options.supersampling``)
   into an RGBA32F colour attachment (no 8-bit step, ``SetMultiSamples(0)``): VTK's own
   per-fragment lighting with one positional scene light, attenuation 1/r^2 (``(0, 0, 1)``),
   exponent 0, material ambient 0 / diffuse 1 / specular 0, two-sided lighting off, light
   colour ``I * 2^exposure * color / pi``; textures are float32 ``vtkTexture``s with
   ``SetColorModeToDirectScalars`` (linear filtering in float).  This is
   ``rho/pi * I 2^e color * max(cos,0) / d^2``; alpha is coverage.  The depth buffer is
   read back too.
3. Shadows: each lit sub-pixel's world position is recovered from the depth; it casts
   occlusion rays (Embree) to the light (one to the centre for radius 0, adaptive samples
   over the sphere's disk otherwise) and is multiplied by the visible fraction.
4. The ``s x s`` blocks are averaged in float64 (box filter) and cast to float32.

One render window (one GL context) per process is created on first use and
reused across renders and backend instances (destroying an EGL window breaks the
others, see :func:`_shared_gl`); actors and the light are rebuilt per render,
decoded textures and mesh arrays are cached per process by the stage reader
(:mod:`render_backends.asset_cache`), uploaded float textures per backend.
"""

from __future__ import annotations

import math
import os
import time
from collections import OrderedDict
from pathlib import Path

import numpy as np

from render_backends.base import BackendError, RenderOptions, StageInputError
from render_backends.usd_scene import MeshData, SceneData, TextureData, read_scene
from render_backends.vtk_backend.gl_probe import install_hint, probe_egl
from render_backends.vtk_backend.shadows import DepthUnprojector, OcclusionScene, light_visibility

#: Default number of light samples per *output* pixel for a light with radius > 0.
DEFAULT_LIGHT_SAMPLES: int = 16

#: Ray offset against self-intersection, as a fraction of the scene's bounding-box diagonal.
RAY_OFFSET_FRACTION: float = 2e-4

_GL_RGBA32F = 0x8814
_GL_RGBA = 0x1908
_GL_FLOAT = 0x1406

def _matrix(m) -> np.ndarray:
    """A vtkMatrix4x4 as a (4, 4) float64 array."""
    return np.array([[m.GetElement(i, j) for j in range(4)] for i in range(4)], dtype=np.float64)


def _prepare_environment() -> None:
    """Pick VTK's EGL window when there is no X display (must run before VTK is imported)."""
    if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")


def _driver_error(detail: str) -> BackendError:
    return BackendError(f"vtk backend: no usable headless OpenGL/EGL driver ({detail}); {install_hint()}")


class StageUnusable(StageInputError, ValueError):
    """A stage the VTK backend cannot render: one line naming the file.

    An InputError (exit 2 from the CLI) and a BackendError like the other backends' refusals, and
    still the ValueError that :func:`render_backends.usd_scene.read_scene` raises.
    """


def read_stage_or_refuse(stage_path, variant: str | None, texture_loader) -> SceneData:
    """:func:`render_backends.usd_scene.read_scene`, its ValueError for an unusable stage raised as
    :class:`StageUnusable` (the same message, on one line)."""
    try:
        return read_scene(stage_path, variant, texture_loader=texture_loader)
    except StageInputError:
        raise
    except ValueError as exc:
        raise StageUnusable(" ".join(str(exc).split())) from exc


def box_filter(image: np.ndarray, factor: int) -> np.ndarray:
    """Average ``factor x factor`` blocks of an (H*f, W*f, C) image, in float64, returned as float32.

    The block sum is accumulated in float64 over the ``f^2`` strided sub-images (a fixed order, so
    the result is deterministic), then divided by ``f^2``.  NaN in a block gives NaN; infinities
    propagate.  Channel by channel (long inner loops instead of 3-value ones; the same sums).
    """
    if factor == 1:
        return np.ascontiguousarray(image, dtype=np.float32)
    out = np.empty((image.shape[0] // factor, image.shape[1] // factor, image.shape[2]), dtype=np.float32)
    acc = np.empty(out.shape[:2], dtype=np.float64)
    for ch in range(image.shape[2]):
        out[..., ch] = _block_mean(image[..., ch], factor, acc)
    return out


def _block_mean(plane: np.ndarray, factor: int, acc: np.ndarray) -> np.ndarray:
    """``acc`` (H, W) float64 := the mean of the ``factor x factor`` blocks of the (H*f, W*f) ``plane``:
    ``0 + x_00 + x_01 + ... + x_(f-1)(f-1)`` in float64 in that order, divided by ``f^2``."""
    acc.fill(0.0)
    for a in range(factor):
        for b in range(factor):
            acc += plane[a::factor, b::factor]
    acc /= factor * factor
    return acc


#: Supersampled pixels per band of :func:`lit_mask` and :func:`shadowed_box_filter`: each band's
#: temporaries stay in the CPU caches (the values are those of the whole-image expressions).
BAND_PIXELS: int = 1 << 15


def _bands(rows: int, width: int, factor: int = 1):
    """Row slices of about :data:`BAND_PIXELS` pixels, each a multiple of ``factor`` rows."""
    step = max(factor, (BAND_PIXELS // max(1, width)) // factor * factor)
    for y0 in range(0, rows, step):
        yield slice(y0, min(rows, y0 + step))


def lit_mask(lit: np.ndarray) -> np.ndarray:
    """(H, W) bool: covered sub-pixels (alpha > 0.5) with a positive lit sum ``R + G + B``.

    ``lit`` is the (H, W, 4) float32 read-back.  The sum is float32 in the order R, G, B, band by
    band (the same booleans as the whole-image expression).  NaN gives False.
    """
    out = np.empty(lit.shape[:2], dtype=bool)
    for band in _bands(lit.shape[0], lit.shape[1]):
        part = lit[band]
        total = part[..., 0] + part[..., 1]
        total += part[..., 2]
        np.greater(total, 0, out=out[band])
        out[band] &= part[..., 3] > 0.5
    return out


def shadowed_box_filter(lit: np.ndarray, vis: np.ndarray, factor: int) -> np.ndarray:
    """:func:`box_filter` of ``lit[..., :3] * vis[..., None]``, fused and band by band.

    The product is float32 (as an in-place ``*=`` of the read-back), the block sums float64 in
    the order of :func:`box_filter`, so the result is bit-identical to the two whole-image steps
    without their full-size temporaries.

    Parameters
    ----------
    lit
        (H*f, W*f, C >= 3) float32 lit values (channels after the third ignored).
    vis
        (H*f, W*f) float32 visible fraction of the light.
    factor
        ``f`` >= 1.

    Returns
    -------
    numpy.ndarray
        (H, W, 3) C-contiguous float32.  NaN and infinities propagate as in :func:`box_filter`.
    """
    f = int(factor)
    sh, sw = vis.shape
    out = np.empty((sh // f, sw // f, 3), dtype=np.float32)
    for band in _bands(sh, sw, f):
        prod = np.empty((band.stop - band.start, sw), dtype=np.float32)
        acc = np.empty((prod.shape[0] // f, sw // f), dtype=np.float64)
        rows = slice(band.start // f, band.stop // f)
        for ch in range(3):  # channel by channel: long inner loops (a 3-value inner loop is slow)
            np.multiply(lit[band, :, ch], vis[band], out=prod)
            out[rows, :, ch] = prod if f == 1 else _block_mean(prod, f, acc)
    return out


_SHARED_GL: dict[str, object] = {}


def _shared_gl(headless: bool):
    """The process's one offscreen render window and renderer, created on first use.

    One per *process*, not per backend instance: all EGL windows of a process share
    the EGL display, and VTK terminates that display when a window is destroyed,
    which breaks every other window (measured with VTK 9.7.2: the next render of the
    surviving window reads NaN).  So the window is never destroyed before exit.

    Returns
    -------
    (window, renderer, gl_info)
    """
    if "window" in _SHARED_GL:
        return _SHARED_GL["window"], _SHARED_GL["renderer"], _SHARED_GL["gl_info"]
    from vtkmodules import vtkRenderingOpenGL2  # noqa: F401  (registers the OpenGL factories)
    from vtkmodules.vtkRenderingCore import vtkRenderer, vtkRenderWindow

    window = vtkRenderWindow()
    cls = window.GetClassName()
    if headless and cls != "vtkEGLRenderWindow":
        raise _driver_error(f"VTK created {cls} instead of vtkEGLRenderWindow")
    window.SetOffScreenRendering(1)
    window.SetMultiSamples(0)
    window.SetAlphaBitPlanes(1)
    renderer = vtkRenderer()
    renderer.AutomaticLightCreationOff()
    renderer.TwoSidedLightingOff()
    renderer.SetBackground(0.0, 0.0, 0.0)
    renderer.SetBackgroundAlpha(0.0)
    renderer.SetUseFXAA(False)
    window.AddRenderer(renderer)
    window.SetSize(8, 8)
    window.Render()
    if window.GetRenderFramebuffer() is None:
        raise _driver_error("VTK could not create an OpenGL framebuffer")
    gl_info: dict[str, str] = {}
    for line in (window.ReportCapabilities() or "").splitlines():
        for key in ("OpenGL vendor string", "OpenGL renderer string", "OpenGL version string"):
            if line.startswith(key):
                gl_info[key.replace(" string", "").replace("OpenGL ", "gl_")] = line.split(":", 1)[1].strip()
    _SHARED_GL.update(window=window, renderer=renderer, gl_info=gl_info, target=None, target_size=None)
    return window, renderer, gl_info


class VTKBackend:
    """Render USD stages with VTK on headless OpenGL (EGL), linear float32.

    Parameters
    ----------
    check_driver
        Probe EGL first (when there is no X display) and raise :class:`BackendError`
        with the packages to install when it is unusable.  VTK itself would crash.

    Raises
    ------
    BackendError
        When no GL/EGL driver is usable.
    """

    name = "vtk"

    def __init__(self, check_driver: bool = True):
        _prepare_environment()
        self._headless = os.environ.get("VTK_DEFAULT_OPENGL_WINDOW") == "vtkEGLRenderWindow"
        if check_driver and self._headless:
            problem = probe_egl()
            if problem is not None:
                raise _driver_error(problem)
        self._window = None
        self._renderer = None
        self._gl_info: dict[str, str] = {}
        self._embree_device = None
        self._vtk_textures: OrderedDict[tuple, object] = OrderedDict()
        self._closed = False
        self._readback = None  # ((width, height), rgba vtkFloatArray, depth vtkFloatArray), reused by _grab
        #: Seconds spent in each step of the last render (and the shaded fraction of sub-pixels).
        self.last_timings: dict[str, float] = {}

    # ------------------------------------------------------------------ GL set-up

    def _ensure_window(self) -> None:
        if self._window is None:
            self._window, self._renderer, self._gl_info = _shared_gl(self._headless)

    def _attach_float_target(self, width: int, height: int) -> None:
        """Replace colour attachment 0 with an RGBA32F texture of the window's size (shared, like the window)."""
        from vtkmodules.vtkRenderingOpenGL2 import vtkTextureObject

        window = self._window
        if _SHARED_GL.get("target_size") == (width, height):
            return
        window.SetSize(width, height)
        window.Render()  # lets VTK resize its own framebuffer first
        tex = vtkTextureObject()
        tex.SetContext(window)
        tex.SetInternalFormat(_GL_RGBA32F)
        tex.SetFormat(_GL_RGBA)
        tex.SetDataType(_GL_FLOAT)
        if not tex.Allocate2D(width, height, 4, 10):  # 10 = VTK_FLOAT
            raise BackendError(f"vtk backend: cannot allocate a {width}x{height} RGBA32F colour attachment")
        fbo = window.GetRenderFramebuffer()
        fbo.Bind()
        fbo.AddColorAttachment(0, tex)
        fbo.UnBind()
        old = _SHARED_GL.get("target")
        if old is not None:
            old.ReleaseGraphicsResources(window)
        _SHARED_GL.update(target=tex, target_size=(width, height))

    def _grab(self, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
        """Render; read the float attachment (H, W, 4) and the depth buffer (H, W), float32, row 0 = top.

        The arrays are views of read-back buffers that the next call overwrites."""
        from vtkmodules.util.numpy_support import vtk_to_numpy
        from vtkmodules.vtkCommonCore import vtkFloatArray

        self._window.Render()
        # The read-back arrays are kept and refilled by every render of this size (VTK keeps an
        # array's memory when the size does not change): no fresh 16 + 4 bytes a pixel to map and
        # zero each time.  So the returned views are valid until the next _grab only.
        if self._readback is None or self._readback[0] != (width, height):
            self._readback = ((width, height), vtkFloatArray(), vtkFloatArray())
        _, rgba, z = self._readback
        self._window.GetRGBAPixelData(0, 0, width - 1, height - 1, 0, rgba, 0)
        self._window.GetZbufferData(0, 0, width - 1, height - 1, z)
        img, depth = vtk_to_numpy(rgba), vtk_to_numpy(z)
        if img.size != width * height * 4 or depth.size != width * height:
            raise BackendError(f"vtk backend: read back {img.size} colour and {depth.size} depth values for {width}x{height}")
        return img.reshape(height, width, 4)[::-1], depth.reshape(height, width)[::-1]

    # ------------------------------------------------------------------ scene

    def _vtk_texture(self, texture: TextureData):
        from vtkmodules.util.numpy_support import numpy_to_vtk
        from vtkmodules.vtkCommonDataModel import vtkImageData
        from vtkmodules.vtkRenderingCore import vtkTexture

        key = (id(texture.pixels), texture.pixels.shape, texture.file, texture.wrap_s, texture.wrap_t)
        cached = self._vtk_textures.get(key)
        if cached is not None and cached[1] is texture.pixels:
            self._vtk_textures.move_to_end(key)
            return cached[0]
        h, w, _ = texture.pixels.shape
        image = vtkImageData()
        image.SetDimensions(w, h, 1)
        # VTK images start at the bottom row (t = 0); the file's first row is the top.
        flat = np.ascontiguousarray(texture.pixels[::-1].reshape(-1, 3), dtype=np.float32)
        scalars = numpy_to_vtk(flat, deep=1)
        scalars.SetName("diffuse")
        image.GetPointData().SetScalars(scalars)
        vtex = vtkTexture()
        vtex.SetInputData(image)
        vtex.SetColorModeToDirectScalars()
        vtex.InterpolateOn()
        vtex.MipmapOff()
        vtex.SetUseSRGBColorSpace(False)
        wrap = {"repeat": vtkTexture.Repeat, "clamp": vtkTexture.ClampToEdge, "mirror": vtkTexture.MirroredRepeat,
                "black": vtkTexture.ClampToBorder}
        # VTK has one wrap mode for both axes: use s's (the contract's textures repeat on both).
        vtex.SetWrap(wrap[texture.wrap_s])
        if texture.wrap_s == "black":
            vtex.SetBorderColor(0.0, 0.0, 0.0, 0.0)
        self._vtk_textures[key] = (vtex, texture.pixels)
        while len(self._vtk_textures) > 64:
            self._vtk_textures.popitem(last=False)
        return vtex

    @staticmethod
    def _polydata(mesh: MeshData):
        from vtkmodules.util.numpy_support import numpy_to_vtk
        from vtkmodules.vtkCommonCore import VTK_ID_TYPE, vtkPoints
        from vtkmodules.vtkCommonDataModel import vtkCellArray, vtkPolyData

        n = mesh.positions.shape[0]
        pd = vtkPolyData()
        pts = vtkPoints()
        pts.SetData(numpy_to_vtk(np.ascontiguousarray(mesh.positions, dtype=np.float32), deep=1))
        pd.SetPoints(pts)
        cells = vtkCellArray()
        offsets = np.arange(0, n + 1, 3, dtype=np.int64)
        conn = np.arange(n, dtype=np.int64)
        cells.SetData(numpy_to_vtk(offsets, deep=1, array_type=VTK_ID_TYPE), numpy_to_vtk(conn, deep=1, array_type=VTK_ID_TYPE))
        pd.SetPolys(cells)
        normals = numpy_to_vtk(np.ascontiguousarray(mesh.normals, dtype=np.float32), deep=1)
        normals.SetName("Normals")
        pd.GetPointData().SetNormals(normals)
        if mesh.st is not None:
            st = numpy_to_vtk(np.ascontiguousarray(mesh.st, dtype=np.float32), deep=1)
            st.SetName("st")
            pd.GetPointData().SetTCoords(st)
        return pd

    def _build(self, scene: SceneData, width: int, height: int, light_data=None):
        """Actors, light and camera for ``scene`` at ``width`` x ``height`` (``light_data``: the one light
        to rasterise, default the key light ``scene.light``)."""
        from vtkmodules.vtkRenderingCore import vtkActor
        from vtkmodules.vtkRenderingOpenGL2 import vtkOpenGLPolyDataMapper

        ren = self._renderer
        ren.RemoveAllViewProps()
        ren.RemoveAllLights()
        for mesh in scene.meshes:
            mapper = vtkOpenGLPolyDataMapper()
            mapper.SetInputData(self._polydata(mesh))
            mapper.ScalarVisibilityOff()
            actor = vtkActor()
            actor.SetMapper(mapper)
            prop = actor.GetProperty()
            prop.SetInterpolationToPhong()
            prop.SetAmbient(0.0)
            prop.SetDiffuse(1.0)
            prop.SetSpecular(0.0)
            prop.BackfaceCullingOff()
            prop.SetDiffuseColor(*mesh.material.diffuse_color)
            if mesh.material.texture is not None:
                actor.SetTexture(self._vtk_texture(mesh.material.texture))
            ren.AddActor(actor)
        self._set_light(scene.light if light_data is None else light_data)
        # camera
        cam = scene.camera
        vcam = ren.GetActiveCamera()
        eye = cam.position
        vcam.SetPosition(*eye)
        vcam.SetFocalPoint(*(eye + cam.forward))
        vcam.SetViewUp(*cam.up)
        vcam.SetViewAngle(cam.vertical_fov_deg(width, height))
        h_ap, v_ap = cam.conformed_apertures(width, height)
        vcam.SetWindowCenter(2.0 * cam.horizontal_aperture_offset_mm / h_ap, 2.0 * cam.vertical_aperture_offset_mm / v_ap)
        vcam.SetClippingRange(*cam.clipping_range)

    def _set_light(self, light_data) -> None:
        """Make ``light_data`` (a :class:`render_backends.usd_scene.LightData`) the renderer's only light."""
        from vtkmodules.vtkRenderingCore import vtkLight

        ren = self._renderer
        ren.RemoveAllLights()
        # light: VTK multiplies by intensity * colour; UsdLux radiometry needs the 1/pi of a Lambertian BSDF
        radiant = light_data.radiant_intensity / math.pi
        peak = float(np.max(np.abs(radiant)))
        light = vtkLight()
        light.SetLightTypeToSceneLight()
        light.SetPositional(True)
        light.SetPosition(*light_data.position)
        light.SetFocalPoint(*(light_data.position - np.array([0.0, 0.0, 1.0])))
        light.SetConeAngle(180.0)
        light.SetExponent(0.0)
        light.SetAttenuationValues(0.0, 0.0, 1.0)
        light.SetAmbientColor(0.0, 0.0, 0.0)
        light.SetSpecularColor(0.0, 0.0, 0.0)
        light.SetDiffuseColor(*((radiant / peak) if peak > 0 else np.zeros(3)))
        light.SetIntensity(peak)
        ren.AddLight(light)

    # ------------------------------------------------------------------ public API

    def render(self, stage_path: Path, variant: str | None, options: RenderOptions) -> np.ndarray:
        """Render ``stage_path`` with ``variant`` selected.

        Returns
        -------
        numpy.ndarray
            (height, width, 3) C-contiguous float32 linear radiance (stages/README.md);
            0 where no geometry is seen or the light is hidden.

        Raises
        ------
        StageUnusable
            Unusable stage (one line naming the file; an InputError, a BackendError and a ValueError).
        BackendError
            No GL driver, backend closed, unusable options.
        """
        if self._closed:
            raise BackendError("vtk backend: render() after close()")
        s = int(options.supersampling)
        if s < 1 or s != options.supersampling:
            raise BackendError(f"vtk backend: supersampling must be a positive integer, got {options.supersampling!r}")
        t0 = time.perf_counter()
        scene = read_stage_or_refuse(stage_path, variant, None)
        t1 = time.perf_counter()
        width, height = options.resolution or scene.resolution
        if width <= 0 or height <= 0:
            raise BackendError(f"vtk backend: bad resolution {width}x{height}")
        sw, sh = width * s, height * s
        try:
            light_samples = int((options.extra or {}).get("light_samples", DEFAULT_LIGHT_SAMPLES))
        except ValueError:
            raise BackendError(f"vtk backend: light_samples must be an integer, got {options.extra['light_samples']!r}") from None
        if light_samples < 1:
            raise BackendError(f"vtk backend: light_samples must be at least 1, got {light_samples}")
        self._ensure_window()
        max_size = 16384
        if sw > max_size or sh > max_size:
            raise BackendError(f"vtk backend: {sw}x{sh} supersampled image exceeds {max_size} pixels a side")
        self._attach_float_target(sw, sh)
        if len(scene.all_lights) > 1:  # issue 14: one rasterisation and one shadow pass per light, summed
            rgb, shade, raster_s = self._render_lights(scene, sw, sh, s, light_samples)
            t2 = t1 + raster_s  # timings: rasterising of all lights, then the rest as shadows
        else:
            self._build(scene, sw, sh)
            lit, depth = self._grab(sw, sh)
            self._renderer.RemoveAllViewProps()
            vcam = self._renderer.GetActiveCamera()
            unproject = DepthUnprojector(_matrix(vcam.GetCompositeProjectionTransformMatrix(sw / sh, -1.0, 1.0)),
                                         _matrix(vcam.GetProjectionTransformMatrix(sw / sh, -1.0, 1.0)), sw, sh)
            t2 = time.perf_counter()
            shade = lit_mask(lit)  # lit values are >= 0
            vis = self._visibility(scene, depth, unproject, shade, s, light_samples)
            rgb = None
        t3 = time.perf_counter()
        out = shadowed_box_filter(lit, vis, s) if rgb is None else box_filter(rgb, s)  # one light: product fused in
        t4 = time.perf_counter()
        self.last_timings = {"read_stage_s": t1 - t0, "rasterise_s": t2 - t1, "shadows_s": t3 - t2, "filter_s": t4 - t3,
                             "shaded_fraction": np.count_nonzero(shade) / shade.size, "triangles": scene.triangle_count}
        return out

    def _render_lights(self, scene: SceneData, sw: int, sh: int, s: int, light_samples: int):
        """Several lights: ``sum_k lit_k * visibility_k`` at the supersampled size (issue 14).

        Each light with a non-zero radiant intensity is rasterised alone and shadowed alone (its own
        soft shadows), and the products are summed in float32 in the lights' order; a light of
        intensity 0 (or colour 0) adds nothing and is skipped.  Returns ``(rgb, shade, seconds rasterising)``
        with ``shade`` the union of the lights' shaded sub-pixels.
        """
        rgb = np.zeros((sh, sw, 3), dtype=np.float32)
        shade_any = np.zeros((sh, sw), dtype=bool)
        built = False
        t_raster = 0.0
        for light_data in scene.all_lights:
            if not np.any(light_data.radiant_intensity > 0.0):
                continue
            t = time.perf_counter()
            if not built:
                self._build(scene, sw, sh, light_data)
                built = True
            else:
                self._set_light(light_data)
            lit, depth = self._grab(sw, sh)
            vcam = self._renderer.GetActiveCamera()
            unproject = DepthUnprojector(_matrix(vcam.GetCompositeProjectionTransformMatrix(sw / sh, -1.0, 1.0)),
                                         _matrix(vcam.GetProjectionTransformMatrix(sw / sh, -1.0, 1.0)), sw, sh)
            t_raster += time.perf_counter() - t
            shade = (lit[..., 3] > 0.5) & ((lit[..., 0] + lit[..., 1] + lit[..., 2]) > 0)
            vis = self._visibility(scene, depth, unproject, shade, s, light_samples, light_data)
            rgb += lit[..., :3] * vis[..., None]
            shade_any |= shade
        self._renderer.RemoveAllViewProps()
        return rgb, shade_any, t_raster

    def _visibility(self, scene: SceneData, depth: np.ndarray, unproject: DepthUnprojector, shade: np.ndarray, s: int,
                    light_samples: int, light_data=None) -> np.ndarray:
        """(sh, sw) float32 visible fraction of the light ``light_data`` (default the key light; 1 where not shaded)."""
        light_data = scene.light if light_data is None else light_data
        if not scene.meshes or not shade.any():
            return np.ones(shade.shape, dtype=np.float32)
        if self._embree_device is None:
            from embreex import rtcore

            self._embree_device = rtcore.EmbreeDevice()
        tris = np.concatenate([m.positions for m in scene.meshes]).astype(np.float32).reshape(-1, 3, 3)
        occ = OcclusionScene(self._embree_device, tris)
        lo, hi = scene.bounds()
        lo, hi = np.minimum(lo, light_data.position), np.maximum(hi, light_data.position)
        diag = max(float(np.linalg.norm(hi - lo)), 1e-6)
        radius = float(light_data.radius)
        k = max(1, math.ceil(light_samples / (s * s)))
        return light_visibility(occ, depth, unproject, shade, s, light_data.position, radius, k, RAY_OFFSET_FRACTION * diag)

    def versions(self) -> dict[str, str]:
        """Versions of VTK, the GL driver, Embree, numpy and USD (everything that affects the pixels).

        Looked up once per process (the installed packages and the GL driver do not change while it
        runs; a lookup costs about 10 ms, and the pipeline asks once per scene); a copy is returned.
        """
        from importlib.metadata import PackageNotFoundError, version

        if "versions" in _SHARED_GL:
            return dict(_SHARED_GL["versions"])
        out: dict[str, str] = {"backend": "vtk"}
        for dist in ("vtk", "embreex", "numpy", "usd-core", "Pillow"):
            try:
                out[dist] = version(dist)
            except PackageNotFoundError:
                out[dist] = "missing"
        try:
            self._ensure_window()
            out.update(self._gl_info)
        except BackendError as exc:
            out["gl"] = f"unavailable: {exc}"
            return out  # not kept: a later call tries the driver again
        _SHARED_GL["versions"] = dict(out)
        return out

    def close(self) -> None:
        """Release this instance's actors and uploaded textures; later renders raise BackendError.

        The GL context itself is shared by the process (see :func:`_shared_gl`) and ends with it.
        """
        if self._renderer is not None:
            self._renderer.RemoveAllViewProps()
        for vtex, _ in self._vtk_textures.values():
            if self._window is not None:
                vtex.ReleaseGraphicsResources(self._window)
        self._vtk_textures.clear()
        self._window = self._renderer = None
        self._embree_device = None
        self._closed = True

    def __enter__(self) -> "VTKBackend":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
