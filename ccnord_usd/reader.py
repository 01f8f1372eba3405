"""Read a rendered dataset as a map-style dataset: every variant, stored or derived.

:func:`open_dataset` reads ``DIR/renders/<backend>/ground_truth.csv`` (the one definition of
what a dataset contains: one row per variant, see :mod:`ccnord_usd.render.pipeline`) and gives
one record per row.  A stored variant is read from its EXR file; a derived one (empty ``file``)
is computed from its scene's stored ``canonical`` image with
:func:`ccnord_usd.render.relight.derive_variant`, the function ``ccnord render --materialize``
writes with, so it is bit-identical to that file, noisy variants included.

The dataset has ``len``, integer indexing (negative too), ``(scene, variant)`` indexing and
iteration, so it works directly as a PyTorch ``Dataset`` (``torch.utils.data.DataLoader(ds)``);
this module never imports torch.  It is picklable (DataLoader workers get a copy; each keeps
its own one-scene cache of the canonical image).

Records are dicts with the keys

``image``           float32 (H, W, 3) linear image (a new writable array per call)
``canonical``       float32 (H, W, 3) canonical image of the scene (read-only, shared between
                    the records of one scene; None when the scene stores none)
``illuminant``      float64 (3,) ground-truth light colour (the float32 values as authored)
``scene``, ``variant``, ``family`` (``canonical``, ``cluster``, ``offctc`` or the name's prefix)
``noise_variance``  float (0.0 for a clean image), ``noise_seed`` int or None
``setup``           the scene's setup from the manifest (``closeup``, ``indoor``) or None
``stored``          True when the image was read from a file, False when derived
``file``            the stored file's path, or None
``illuminant_map``  float32 (H, W, 3) per-pixel ground-truth illuminant (issue 14,
                    :func:`ccnord_usd.render.mixing.illuminant_map`): ``sum_k w_k(x) L_k`` with ``w_k``
                    light ``k``'s share of the pixel's white-light luminance (equal shares where no
                    light reaches the pixel); for a single-light scene the constant ``illuminant``
                    (then a read-only broadcast view, no memory per record); None for a multi-light
                    scene rendered with ``--strategy render`` (no per-light renders)
``lights``          float64 (K, 3) every light's colour, the key light first ((1, 3) for one light)
``lit``             bool (H, W): some light reaches the pixel (multi-light scenes), else None
``albedo``, ``shading``, ``depth``, ``normals``, ``instance_id``, ``class_id``
                    the scene's intrinsic passes, present only when rendered (``ccnord render
                    --passes``; :mod:`ccnord_usd.render.passes`, docs/passes.md): float32 (H, W, 3),
                    (H, W), (H, W), (H, W, 3) and uint32 (H, W), (H, W); read-only, shared by the
                    records of one scene; multi-light scenes also ``shading_0``, ``shading_1``, ...
                    (each light alone) and, when rendered, ``direct``, ``indirect`` (H, W, 3)

Multi-light scenes (``ccnord generate --lights K``) store one white render per light,
``canonical_light0.exr`` .. beside ``canonical.exr``; a derived row is
:func:`ccnord_usd.render.mixing.derive_mixed` of them with the row's ``lights`` colours (the
``lights`` column of ``ground_truth.csv``, present only in multi-light datasets).

Filters (arguments of :func:`open_dataset` and :meth:`CCNordDataset.filter`): ``setup``,
``family``, ``noise`` (``"clean"`` or ``"noisy"``), ``scenes`` (a scene-index range: a
``range``, a ``(start, stop)`` pair or a ``"A:B"`` string, half-open, either end may be
empty), ``variants`` (a ``--variants`` string such as ``"cluster,canonical"``) and
``include_canonical`` (False leaves the canonical rows out: the test images of a benchmark).
"""

from __future__ import annotations

import csv
import json
import math
import re
from collections.abc import Iterator
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from ccnord_usd.errors import InputError

GROUND_TRUTH_COLUMNS = ("scene", "variant", "file", "r", "g", "b", "noise_variance", "noise_seed")
_SCENE_INDEX = re.compile(r"^scene_(\d+)$")
CANONICAL = "canonical"


@dataclass(frozen=True)
class Entry:
    """One row of ``ground_truth.csv``, parsed.

    Attributes
    ----------
    scene, variant
        Names.
    file
        Absolute path of the stored image, or None for a derived variant.
    rgb
        Light colour (float32 values held as floats, exactly as the renderer used them).
    noise_variance, noise_seed
        0.0 and None for a clean image.
    setup
        The scene's setup (manifest), or None.
    """

    scene: str
    variant: str
    file: Path | None
    rgb: tuple[float, float, float]
    noise_variance: float
    noise_seed: int | None
    setup: str | None = None
    #: Issue 14: every light's colour, key light first (``()`` for a single-light scene).
    lights: tuple[tuple[float, float, float], ...] = ()

    @property
    def family(self) -> str:
        return self.variant.split("_", 1)[0]

    @property
    def noisy(self) -> bool:
        return self.noise_variance > 0.0

    @property
    def scene_index(self) -> int | None:
        m = _SCENE_INDEX.match(self.scene)
        return int(m.group(1)) if m else None


def parse_scene_range(value: Any) -> tuple[int | None, int | None]:
    """``"A:B"``, ``(A, B)`` or ``range(A, B)`` -> (A, B), half-open, either end None.

    Raises
    ------
    InputError
        For a malformed string or a start after the stop.
    """
    if isinstance(value, range):
        if value.step != 1:
            raise InputError(f"scene range {value!r}: step must be 1")
        return value.start, value.stop
    if isinstance(value, str):
        m = re.fullmatch(r"\s*(\d*)\s*:\s*(\d*)\s*", value)
        if not m:
            raise InputError(f"--scenes {value!r}: expected A:B (scene indices, half-open; e.g. 0:100, 50:, :10)")
        a = int(m.group(1)) if m.group(1) else None
        b = int(m.group(2)) if m.group(2) else None
    else:
        a, b = value
        a = None if a is None else int(a)
        b = None if b is None else int(b)
    if a is not None and b is not None and a > b:
        raise InputError(f"scene range {a}:{b}: start after stop")
    return a, b


def _parse_float32(text: str, where: str, key: str) -> float:
    try:
        v = float(np.float32(text))
    except (TypeError, ValueError):
        raise InputError(f"{where}: column {key!r} is not a number ({text!r})") from None
    if not math.isfinite(v) or v < 0:
        raise InputError(f"{where}: column {key!r} must be finite and >= 0 ({text!r})")
    return v


def read_entries(dataset: Path, backend: str = "vtk") -> list[Entry]:
    """Every row of ``DIR/renders/<backend>/ground_truth.csv``, in file order (sorted by scene, variant).

    Raises
    ------
    InputError
        For a missing or malformed file (the message names the file and line), a stored file that
        is missing, or a derived row whose scene stores no ``canonical`` image.
    """
    render_dir = dataset / "renders" / backend
    gt_path = render_dir / "ground_truth.csv"
    if not gt_path.is_file():
        raise InputError(f"{gt_path}: no such file (render the dataset first: ccnord render {dataset})")
    setups = _scene_setups(dataset)
    try:
        with open(gt_path, newline="", encoding="utf-8") as fh:
            reader = csv.DictReader(fh)
            missing = [c for c in GROUND_TRUTH_COLUMNS if c not in (reader.fieldnames or [])]
            if missing:
                raise InputError(f"{gt_path}: missing column(s) {', '.join(missing)}")
            rows = list(reader)
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise InputError(f"{gt_path}: unreadable ground truth ({exc})") from exc
    entries: list[Entry] = []
    stored_canonical: set[str] = set()
    for i, row in enumerate(rows, start=2):
        where = f"{gt_path}:{i}"
        scene = (row.get("scene") or "").strip()
        variant = (row.get("variant") or "").strip()
        if not scene or not variant:
            raise InputError(f"{where}: empty scene or variant")
        rel = (row.get("file") or "").strip()
        path: Path | None = None
        if rel:
            path = dataset / rel
            if not path.is_file() and (render_dir / rel).is_file():
                path = render_dir / rel  # old files relative to the render folder
            if not path.is_file():
                raise InputError(f"{where}: image {path} does not exist")
            if variant == CANONICAL:
                stored_canonical.add(scene)
        rgb = tuple(_parse_float32(row.get(c) or "", where, c) for c in "rgb")
        if not max(rgb) > 0:
            raise InputError(f"{where}: illuminant {rgb} is all 0")
        try:
            variance = float(row.get("noise_variance") or "0")
        except ValueError:
            raise InputError(f"{where}: column 'noise_variance' is not a number ({row.get('noise_variance')!r})") from None
        if not math.isfinite(variance) or variance < 0:
            raise InputError(f"{where}: noise_variance {variance!r} must be finite and >= 0")
        seed_text = (row.get("noise_seed") or "").strip()
        seed: int | None = None
        if variance > 0:
            if not seed_text.isdigit():
                raise InputError(f"{where}: a noisy row needs a non-negative integer noise_seed (got {seed_text!r})")
            seed = int(seed_text)
        lights = _parse_lights(row.get("lights"), where)
        entries.append(Entry(scene, variant, path, rgb, variance, seed, setups.get(scene), lights))  # type: ignore[arg-type]
    for e in entries:
        if e.file is None and e.scene not in stored_canonical:
            raise InputError(f"{gt_path}: {e.scene} {e.variant} is derived but the scene stores no canonical image")
        if e.lights and e.file is None:  # a derived multi-light row needs every per-light render
            for k in range(len(e.lights)):
                light_file = render_dir / e.scene / f"{_light_render_name(k)}.exr"
                if not light_file.is_file():
                    raise InputError(f"{gt_path}: {e.scene} has {len(e.lights)} lights but no per-light render {light_file}")
    return entries


def _size_mismatch(path: Path, shape: tuple[int, ...], other: str, other_shape: tuple[int, ...], scene: str, root: Path) -> str:
    """The one-line message for a stored image whose size (W x H) is not the one of ``other`` of its scene."""
    return (f"{path}: image is {shape[1]}x{shape[0]} but {other} of {scene} is {other_shape[1]}x{other_shape[0]} "
            f"('ccnord verify {root}' lists the changed files; delete this one and run 'ccnord render' again)")


def _light_render_name(k: int) -> str:
    from ccnord_usd.render.mixing import light_render_name

    return light_render_name(k)


def _parse_lights(text: str | None, where: str) -> tuple[tuple[float, float, float], ...]:
    """The ``lights`` column (``"r g b;r g b"``): every light's colour; ``()`` when empty or absent."""
    text = (text or "").strip()
    if not text:
        return ()
    out = []
    for part in text.split(";"):
        values = part.split()
        if len(values) != 3:
            raise InputError(f"{where}: column 'lights' needs three numbers per light, got {part!r}")
        out.append(tuple(_parse_float32(v, where, "lights") for v in values))
    return tuple(out)  # type: ignore[return-value]


def _scene_setups(dataset: Path) -> dict[str, str]:
    try:
        manifest = json.loads((dataset / "manifest.json").read_text(encoding="utf-8"))
        return {str(s["name"]): str(s["setup"]) for s in manifest.get("scenes", []) if "setup" in s}
    except (OSError, ValueError, TypeError, KeyError, AttributeError):
        return {}  # a folder of hand-made stages: setup None


@dataclass(frozen=True)
class Filters:
    """Which rows a :class:`CCNordDataset` shows (None: no restriction)."""

    setup: str | tuple[str, ...] | None = None
    family: str | tuple[str, ...] | None = None
    noise: str | None = None
    scenes: tuple[int | None, int | None] | None = None
    variants: str | None = None
    include_canonical: bool = True

    def keep(self, e: Entry) -> bool:
        def member(value: str | None, allowed: str | tuple[str, ...] | None) -> bool:
            if allowed is None:
                return True
            return value in ((allowed,) if isinstance(allowed, str) else tuple(allowed))

        if not self.include_canonical and e.variant == CANONICAL:
            return False
        if not member(e.setup, self.setup) or not member(e.family, self.family):
            return False
        if self.noise is not None and e.noisy != (self.noise == "noisy"):
            return False
        if self.scenes is not None:
            idx = e.scene_index
            a, b = self.scenes
            if idx is None or (a is not None and idx < a) or (b is not None and idx >= b):
                return False
        return True


class CCNordDataset:
    """A rendered dataset as a sequence of records (see the module docstring)."""

    def __init__(self, root: str | Path, backend: str = "vtk", entries: list[Entry] | None = None, filters: Filters | None = None) -> None:
        self.root = Path(root).resolve()
        self.backend = backend
        if not self.root.is_dir():
            raise InputError(f"{root}: no such dataset folder")
        self._all = entries if entries is not None else read_entries(self.root, backend)
        self.filters = filters or Filters()
        self.entries: list[Entry] = self._select(self._all, self.filters)
        self._index = {(e.scene, e.variant): i for i, e in enumerate(self.entries)}
        self._base = {e.scene: e for e in self._all if e.variant == CANONICAL}
        self._cache: tuple[str, np.ndarray | None] | None = None
        self._light_cache: tuple[str, list[np.ndarray], np.ndarray, np.ndarray] | None = None

    @staticmethod
    def _select(entries: list[Entry], f: Filters) -> list[Entry]:
        kept = [e for e in entries if f.keep(e)]
        if f.variants is not None:
            from ccnord_usd.render.jobs import VARIANT_GROUPS, parse_variant_selection

            sel = parse_variant_selection(f.variants)
            prefixes = tuple(VARIANT_GROUPS[g] for g in sel.groups)
            kept = [e for e in kept if e.variant in sel.names or any(e.variant.startswith(p) for p in prefixes)]
        return kept

    # ------------------------------------------------------------------ selection

    def filter(self, **kwargs: Any) -> CCNordDataset:
        """A new dataset over the same rows with more filters (keywords of :class:`Filters`)."""
        if "scenes" in kwargs and kwargs["scenes"] is not None:
            kwargs["scenes"] = parse_scene_range(kwargs["scenes"])
        if kwargs.get("noise") not in (None, "clean", "noisy"):
            raise InputError(f"noise filter {kwargs['noise']!r}: use 'clean' or 'noisy'")
        merged = replace(self.filters, **kwargs)
        return CCNordDataset(self.root, self.backend, self._all, merged)

    def scenes(self) -> list[str]:
        """Scene names of the selected rows, sorted."""
        return sorted({e.scene for e in self.entries})

    def keys(self) -> list[tuple[str, str]]:
        """``(scene, variant)`` of every selected row, in order."""
        return [(e.scene, e.variant) for e in self.entries]

    # ------------------------------------------------------------------ images

    def canonical(self, scene: str) -> np.ndarray | None:
        """The scene's stored canonical image (read-only; one scene cached), or None."""
        if self._cache is not None and self._cache[0] == scene:
            return self._cache[1]
        base = self._base.get(scene)
        img = None
        if base is not None and base.file is not None:
            from ccnord_usd.exr import read_exr

            img = np.ascontiguousarray(read_exr(base.file)[0], dtype=np.float32)
            img.setflags(write=False)
        self._cache = (scene, img)
        return img

    def light_renders(self, scene: str, count: int) -> tuple[list[np.ndarray], np.ndarray, np.ndarray]:
        """A multi-light scene's per-light white renders (read-only), their shares ``(K, H, W)`` and
        the lit mask ``(H, W)`` (:func:`ccnord_usd.render.mixing.light_shares`; one scene cached).

        Raises
        ------
        InputError
            A per-light render that cannot be read, or whose size differs from the scene's canonical
            image or from the first light's render (a file replaced or rendered with other options):
            one line naming the file and both sizes.
        """
        if self._light_cache is not None and self._light_cache[0] == scene and len(self._light_cache[1]) == count:
            return self._light_cache[1], self._light_cache[2], self._light_cache[3]
        from ccnord_usd.exr import read_exr
        from ccnord_usd.render.mixing import light_shares

        folder = self.root / "renders" / self.backend / scene
        can = self.canonical(scene) if self._base.get(scene) is not None else None
        want, where = (can.shape, "the canonical image") if can is not None else (None, "")
        renders = []
        for k in range(count):
            path = folder / f"{_light_render_name(k)}.exr"
            img = np.ascontiguousarray(read_exr(path)[0], dtype=np.float32)
            if want is None:
                want, where = img.shape, f"{_light_render_name(0)}.exr"
            elif img.shape != want:
                raise InputError(_size_mismatch(path, img.shape, where, want, scene, self.root))
            img.setflags(write=False)
            renders.append(img)
        shares, lit = light_shares(renders)
        shares.setflags(write=False)
        lit.setflags(write=False)
        self._light_cache = (scene, renders, shares, lit)
        return renders, shares, lit

    def has_light_renders(self, scene: str, count: int) -> bool:
        """True when the scene's ``count`` per-light renders exist (strategy ``render`` stores none)."""
        folder = self.root / "renders" / self.backend / scene
        return all((folder / f"{_light_render_name(k)}.exr").is_file() for k in range(count))

    def illuminant_map(self, entry: Entry) -> np.ndarray | None:
        """The row's per-pixel ground truth (float32 (H, W, 3); see the module docstring).

        None for a multi-light row whose scene has no per-light renders (rendered with
        ``--strategy render``: each variant rendered whole, the lights' shares unknown).
        """
        if entry.lights and not self.has_light_renders(entry.scene, len(entry.lights)):
            return None
        if entry.lights:
            from ccnord_usd.render.mixing import illuminant_map

            _renders, shares, _lit = self.light_renders(entry.scene, len(entry.lights))
            return illuminant_map(shares, entry.lights)
        can = self.canonical(entry.scene)
        shape = can.shape[:2] if can is not None else self.image(entry).shape[:2]
        return np.broadcast_to(np.asarray(entry.rgb, dtype=np.float32), (*shape, 3))

    def image(self, entry: Entry) -> np.ndarray:
        """The float32 image of one row: read when stored, derived from the canonical image otherwise.

        Raises
        ------
        InputError
            An unreadable file, or a stored variant whose size differs from its scene's stored
            canonical image (one line naming the file and both sizes).
        """
        if entry.file is not None:
            if entry.variant == CANONICAL:
                can = self.canonical(entry.scene)
                assert can is not None
                return can.copy()
            from ccnord_usd.exr import read_exr

            img = np.ascontiguousarray(read_exr(entry.file)[0], dtype=np.float32)
            can = self.canonical(entry.scene) if self._base.get(entry.scene) is not None else None
            if can is not None and img.shape != can.shape:
                raise InputError(_size_mismatch(entry.file, img.shape, "the canonical image", can.shape, entry.scene, self.root))
            return img
        if entry.lights:  # issue 14: mixed from the per-light renders
            from ccnord_usd.render.mixing import derive_mixed

            renders, _shares, _lit = self.light_renders(entry.scene, len(entry.lights))
            return derive_mixed(renders, entry.lights, entry.noise_variance or None, entry.noise_seed)
        from ccnord_usd.render.relight import derive_variant

        base = self._base[entry.scene]
        can = self.canonical(entry.scene)
        assert can is not None
        return derive_variant(can, base.rgb, entry.rgb, entry.noise_variance or None, entry.noise_seed, str(base.file))

    def finite_image(self, entry: Entry) -> np.ndarray:
        """:meth:`image`, refused when a value is NaN or infinite (what ``benchmark`` and ``export`` read).

        Raises
        ------
        InputError
            One line naming the file the non-finite values came from and how many there are
            (:meth:`check_finite`), plus every error of :meth:`image`.
        """
        img = self.image(entry)
        self.check_finite(entry, img)
        return img

    def check_finite(self, entry: Entry, image: np.ndarray) -> None:
        """Raise :class:`InputError` when ``image`` (the row's image) holds NaN or Inf, naming its source.

        A stored image names its EXR file.  A derived image names the stored file it is computed
        from: the scene's ``canonical.exr`` (single light) or the first per-light render
        ``canonical_light<k>.exr`` (multi-light) holding non-finite values; when those inputs are all
        finite, the derivation overflowed float32 (huge pixels times the row's light colour) and
        the message names the ground truth (``ground_truth.csv``, the row's colours) and the
        largest input value.  Black, negative and huge finite values pass.
        """
        if np.isfinite(image).all():
            return
        bad = int(np.count_nonzero(~np.isfinite(image)))
        what = f"{entry.scene} {entry.variant}"
        fix = f"rendered images are finite; 'ccnord verify {self.root}' lists changed files, 'ccnord render' rewrites them"
        if entry.file is not None:
            raise InputError(f"{entry.file}: {bad} NaN/Inf value(s) in the stored image of {what} ({fix})")
        if entry.lights:
            folder = self.root / "renders" / self.backend / entry.scene
            inputs = [(folder / f"{_light_render_name(k)}.exr", img)
                      for k, img in enumerate(self.light_renders(entry.scene, len(entry.lights))[0])]
            colours = f"lights {list(entry.lights)}"
        else:
            base_file = self._base[entry.scene].file
            can = self.canonical(entry.scene)
            assert base_file is not None and can is not None
            inputs = [(base_file, can)]
            colours = f"light {entry.rgb}"
        for path, arr in inputs:
            n = int(np.count_nonzero(~np.isfinite(arr)))
            if n:
                raise InputError(f"{path}: {n} NaN/Inf value(s) in the stored image from which {what} is derived ({fix})")
        largest = max(float(np.max(np.abs(arr))) if arr.size else 0.0 for _, arr in inputs)
        gt = self.root / "renders" / self.backend / "ground_truth.csv"
        raise InputError(f"{gt}: {what} derived from {', '.join(str(p) for p, _ in inputs)} with {colours} has {bad} "
                         f"NaN/Inf value(s): float32 overflow (largest input value {largest:.6g})")

    def record(self, entry: Entry) -> dict[str, Any]:
        """The record (dict) of one row."""
        image = self.image(entry)
        rec = {
            "image": image,
            "canonical": self.canonical(entry.scene),
            "illuminant": np.asarray(entry.rgb, dtype=np.float64),
            "scene": entry.scene,
            "variant": entry.variant,
            "family": entry.family,
            "noise_variance": float(entry.noise_variance),
            "noise_seed": entry.noise_seed,
            "setup": entry.setup,
            "stored": entry.file is not None,
            "file": str(entry.file) if entry.file is not None else None,
            "illuminant_map": self.illuminant_map(entry),
            "lights": np.asarray(entry.lights or (entry.rgb,), dtype=np.float64),
            "lit": self.light_renders(entry.scene, len(entry.lights))[2]
            if entry.lights and self.has_light_renders(entry.scene, len(entry.lights)) else None,
        }
        rec.update(self.scene_passes(entry.scene))
        return rec

    def scene_passes(self, scene: str) -> dict[str, np.ndarray]:
        """The scene's stored intrinsic passes under their record keys (read-only; one scene cached)."""
        cached = self.__dict__.get("_passes_cache")
        if cached is not None and cached[0] == scene:
            return cached[1]
        from ccnord_usd.render.passes import read_scene_passes

        passes = read_scene_passes(self.root / "renders" / self.backend / scene)
        for arr in passes.values():
            arr.setflags(write=False)
        self._passes_cache = (scene, passes)
        return passes

    # ------------------------------------------------------------------ sequence protocol

    def __len__(self) -> int:
        return len(self.entries)

    def __getitem__(self, key: int | tuple[str, str]) -> dict[str, Any]:
        if isinstance(key, tuple):
            try:
                i = self._index[(str(key[0]), str(key[1]))]
            except KeyError:
                raise KeyError(f"no image {key[0]!r} {key[1]!r} in {self.root} ({self.backend}, with these filters)") from None
            return self.record(self.entries[i])
        if isinstance(key, (int, np.integer)) and not isinstance(key, bool):
            n = len(self.entries)
            i = int(key) + n if key < 0 else int(key)
            if not 0 <= i < n:
                raise IndexError(f"index {key} out of range for {n} images")
            return self.record(self.entries[i])
        raise TypeError(f"index with an int or a (scene, variant) pair, not {type(key).__name__}")

    def __iter__(self) -> Iterator[dict[str, Any]]:
        for e in self.entries:
            yield self.record(e)

    def __contains__(self, key: object) -> bool:
        return key in self._index

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state["_cache"] = None  # each process reads its own canonical images
        state["_light_cache"] = None
        state.pop("_passes_cache", None)
        return state

    def __repr__(self) -> str:
        return f"CCNordDataset({str(self.root)!r}, backend={self.backend!r}, images={len(self)}, scenes={len(self.scenes())})"


def open_dataset(
    root: str | Path,
    backend: str = "vtk",
    *,
    setup: str | tuple[str, ...] | None = None,
    family: str | tuple[str, ...] | None = None,
    noise: str | None = None,
    scenes: Any = None,
    variants: str | None = None,
    include_canonical: bool = True,
    camera: str | None = None,
) -> CCNordDataset:
    """Open ``root/renders/<backend>`` as a :class:`CCNordDataset` (see the module docstring).

    ``camera`` (a built-in camera name or the CSV file a spectral render used; issue 15) opens that
    camera's raw images instead, ``root/renders/<backend>-spectral-<camera>`` (``ccnord render DIR
    --spectral --camera NAME``; :mod:`ccnord_usd.spectral.dataset`): the same records, with ``image``
    the camera-raw image, ``canonical`` the raw canonical variant and ``illuminant`` the camera's
    response to a perfect white under the variant's light.

    Raises
    ------
    InputError
        For a missing folder or ground truth, a malformed ground-truth row (named by file and
        line), a stored file that is missing, or a bad filter.
    """
    if camera is not None:
        from ccnord_usd.spectral.dataset import camera_render_folder

        backend = camera_render_folder(root, backend, camera)
    ds = CCNordDataset(root, backend)
    return ds.filter(setup=setup, family=family, noise=noise, scenes=scenes, variants=variants, include_canonical=include_canonical)
