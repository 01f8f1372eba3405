"""The dataset specification: everything a dataset is generated from.

A :class:`DatasetSpec` plus the versions of the dependencies determine every
byte of a dataset.  The default values are the recipe in
``ccnord_usd/data/recipes/default.json`` (package data; the paper's settings).  The spec is written
into the manifest, and ``ccnord verify`` regenerates the dataset from it.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from ccnord_usd.version import GENERATOR_VERSION, GENERATOR_VERSIONS, LEGACY_GENERATOR_VERSION

RECIPE_DIR = Path(__file__).resolve().parent / "data" / "recipes"  # package data: found from a wheel too
DEFAULT_RECIPE = RECIPE_DIR / "default.json"

SETUPS = ("closeup", "indoor")

#: Exposure rules: ``percentile`` (generator 0.2.0: the light intensity puts the ``exposure_percentile``-th
#: percentile of the canonical luminance, estimated by ray casting, at ``exposure_target``;
#: see ``ccnord_usd/scene/exposure.py``).  Generator 0.1.0 has its fixed rule ``I = pi * d_min^2``.
EXPOSURE_RULES = ("percentile",)
#: Spec fields that generator 0.1.0 neither uses nor writes into the manifest.
DEFAULT_EXPOSURE = {"exposure_rule": "percentile", "exposure_percentile": 99.0, "exposure_target": 0.8,
                    "exposure_clip_fraction": 0.001, "exposure_median_max": 0.3}
_FIELDS_AFTER_0_1_0 = ("generator_version", *DEFAULT_EXPOSURE)


@dataclass(frozen=True)
class NoisePolicy:
    """Which images get Gaussian noise, and which variance.

    Default policy: the canonical (ground-truth) image is always clean; each of
    the other 25 images of a scene independently gets noise with probability
    ``noisy_fraction``, its variance drawn uniformly from ``variances`` (the
    paper's 1e-4 and 2e-4, on the [0, 1] image scale).  Draws come from
    ``rng_for(seed, scene, "noise-policy")``; each noisy image's noise seed from
    ``seed_int(seed, scene, "noise:<variant>")``.
    """

    noisy_fraction: float = 0.3
    variances: tuple[float, ...] = (1e-4, 2e-4)

    def __post_init__(self) -> None:
        if not 0.0 <= self.noisy_fraction <= 1.0:
            raise ValueError(f"noisy_fraction must be in [0, 1], got {self.noisy_fraction}")
        if not self.variances or any(not (v > 0.0) for v in self.variances):
            raise ValueError(f"noise variances must be positive, got {self.variances}")


@dataclass(frozen=True)
class DatasetSpec:
    """Everything a dataset is generated from (besides dependency versions).

    Attributes
    ----------
    seed
        Dataset seed (non-negative integer).
    scenes
        Number of scenes.
    resolution
        (width, height) in pixels; the paper's is 1400x965.
    setups, setup_weights
        Scene setups and the probability of each.
    noise
        The noise policy.
    mesh_pool_size, texture_pool_size
        Sizes of the dataset's shared asset pools (per setup for meshes).
    texture_size
        Edge length in pixels of procedural textures.
    illuminant_sources
        Real datasets' ground-truth files by name (``cube+``, ``rec``, ``intel-tau``, ``rgb``) as given
        by the user; empty for the built-in cluster model.
    user_meshes, user_textures
        Optional folders of OBJ/GLB/PLY meshes and PNG/JPEG textures added to the pools.
    generator_version
        The scene model (one of :data:`ccnord_usd.version.GENERATOR_VERSIONS`); new datasets get
        :data:`ccnord_usd.version.GENERATOR_VERSION`, and ``0.1.0`` still makes the first datasets
        byte for byte.
    exposure_rule, exposure_percentile, exposure_target, exposure_clip_fraction, exposure_median_max
        Generator 0.2.0's exposure (``ccnord_usd/scene/exposure.py``): with rule ``percentile`` the
        canonical image's ``exposure_percentile``-th percentile of luminance (Rec.709 Y, estimated by
        ray casting) is put at ``exposure_target`` (0 < target < 1), unless more than
        ``exposure_clip_fraction`` of the pixels would clip (a channel above 1) or the median luminance
        would exceed ``exposure_median_max``; then the intensity is lowered until neither does.  Not
        used by generator 0.1.0, and left out of its manifests.
    lights
        Lights per scene, 1 to :data:`MAX_LIGHTS` (issue 14; ``ccnord generate --lights K``): the key
        light of the paper plus ``lights - 1`` extra lights placed by :mod:`ccnord_usd.scene.lights`.
        1 (the paper's single light) is left out of the manifest, so single-light datasets keep their
        bytes; more than one needs generator 0.2.0 or later.
    """

    seed: int
    scenes: int
    resolution: tuple[int, int] = (1400, 965)
    setups: tuple[str, ...] = SETUPS
    setup_weights: tuple[float, ...] = (0.5, 0.5)
    noise: NoisePolicy = field(default_factory=NoisePolicy)
    mesh_pool_size: int = 48
    texture_pool_size: int = 192
    texture_size: int = 256
    illuminant_sources: tuple[tuple[str, str], ...] = ()
    user_meshes: str | None = None
    user_textures: str | None = None
    generator_version: str = GENERATOR_VERSION
    exposure_rule: str = DEFAULT_EXPOSURE["exposure_rule"]
    exposure_percentile: float = DEFAULT_EXPOSURE["exposure_percentile"]
    exposure_target: float = DEFAULT_EXPOSURE["exposure_target"]
    exposure_clip_fraction: float = DEFAULT_EXPOSURE["exposure_clip_fraction"]
    exposure_median_max: float = DEFAULT_EXPOSURE["exposure_median_max"]
    lights: int = 1

    def __post_init__(self) -> None:
        if self.seed < 0:
            raise ValueError(f"seed must be non-negative, got {self.seed}")
        if self.seed >= MAX_SEED:
            raise ValueError(f"seed must be below 2^63 (USD stores it as a 64-bit integer), got {self.seed}")
        if self.scenes < 1:
            raise ValueError(f"scenes must be at least 1, got {self.scenes}")
        if self.scenes > MAX_SCENES:
            raise ValueError(f"scenes must be at most {MAX_SCENES}, got {self.scenes}")
        w, h = self.resolution
        if w < 1 or h < 1:
            raise ValueError(f"resolution must be positive, got {w}x{h}")
        if w > MAX_RESOLUTION or h > MAX_RESOLUTION:
            raise ValueError(f"resolution must be at most {MAX_RESOLUTION} per side, got {w}x{h}")
        if not MIN_TEXTURE_SIZE <= self.texture_size <= MAX_TEXTURE_SIZE:
            raise ValueError(f"texture_size must be in [{MIN_TEXTURE_SIZE}, {MAX_TEXTURE_SIZE}] texels, got {self.texture_size}")
        if self.mesh_pool_size > MAX_POOL_SIZE or self.texture_pool_size > MAX_POOL_SIZE:
            raise ValueError(f"asset pools must have at most {MAX_POOL_SIZE} entries, got {self.mesh_pool_size} meshes, "
                             f"{self.texture_pool_size} textures")
        if not self.setups or any(s not in SETUPS for s in self.setups):
            raise ValueError(f"setups must be among {SETUPS}, got {self.setups}")
        if len(self.setup_weights) != len(self.setups) or any(x < 0 for x in self.setup_weights) or sum(self.setup_weights) <= 0:
            raise ValueError(f"setup_weights must be non-negative, one per setup, got {self.setup_weights}")
        if self.mesh_pool_size < 2 or self.texture_pool_size < 2:
            raise ValueError("asset pools need at least 2 entries each")
        if self.generator_version not in GENERATOR_VERSIONS:
            raise ValueError(f"generator_version must be one of {', '.join(GENERATOR_VERSIONS)}, got {self.generator_version!r}")
        if self.exposure_rule not in EXPOSURE_RULES:
            raise ValueError(f"exposure_rule must be one of {', '.join(EXPOSURE_RULES)}, got {self.exposure_rule!r}")
        if not 0.0 < self.exposure_percentile <= 100.0:
            raise ValueError(f"exposure_percentile must be in (0, 100], got {self.exposure_percentile}")
        if not 0.0 < self.exposure_target < 1.0:
            raise ValueError(f"exposure_target must be in (0, 1), got {self.exposure_target}")
        if not 0.0 < self.exposure_clip_fraction < 1.0:
            raise ValueError(f"exposure_clip_fraction must be in (0, 1), got {self.exposure_clip_fraction}")
        if not 0.0 < self.exposure_median_max < 1.0:
            raise ValueError(f"exposure_median_max must be in (0, 1), got {self.exposure_median_max}")
        if isinstance(self.lights, bool) or not isinstance(self.lights, int) or not 1 <= self.lights <= MAX_LIGHTS:
            raise ValueError(f"lights must be an integer in [1, {MAX_LIGHTS}], got {self.lights!r}")
        if self.lights > 1 and self.generator_version == LEGACY_GENERATOR_VERSION:
            raise ValueError(f"lights > 1 needs generator 0.2.0 or later, not {LEGACY_GENERATOR_VERSION}")
        if self.generator_version == LEGACY_GENERATOR_VERSION:  # unused there: one canonical 0.1.0 spec
            for name, value in DEFAULT_EXPOSURE.items():
                object.__setattr__(self, name, value)

    def to_json(self) -> dict[str, Any]:
        """A JSON-serialisable dict (lists for tuples), the form stored in the manifest."""
        d = asdict(self)
        d["resolution"] = list(self.resolution)
        d["setups"] = list(self.setups)
        d["setup_weights"] = list(self.setup_weights)
        d["noise"] = {"noisy_fraction": self.noise.noisy_fraction, "variances": list(self.noise.variances)}
        d["illuminant_sources"] = {k: v for k, v in self.illuminant_sources}
        if self.generator_version == LEGACY_GENERATOR_VERSION:
            for name in _FIELDS_AFTER_0_1_0:  # the form of manifests written before these fields existed
                del d[name]
        if self.lights == 1:
            del d["lights"]  # the form of manifests written before multi-light scenes (byte for byte)
        return d

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> "DatasetSpec":
        """Inverse of :meth:`to_json`; raises KeyError/TypeError/ValueError on a malformed dict."""
        noise = d.get("noise", {})
        return cls(
            seed=int(d["seed"]),
            scenes=int(d["scenes"]),
            resolution=(int(d["resolution"][0]), int(d["resolution"][1])),
            setups=tuple(d["setups"]),
            setup_weights=tuple(float(x) for x in d["setup_weights"]),
            noise=NoisePolicy(float(noise["noisy_fraction"]), tuple(float(v) for v in noise["variances"])),
            mesh_pool_size=int(d["mesh_pool_size"]),
            texture_pool_size=int(d["texture_pool_size"]),
            texture_size=int(d["texture_size"]),
            illuminant_sources=tuple(sorted((str(k), str(v)) for k, v in dict(d.get("illuminant_sources", {})).items())),
            user_meshes=d.get("user_meshes"),
            user_textures=d.get("user_textures"),
            generator_version=str(d.get("generator_version", LEGACY_GENERATOR_VERSION)),
            exposure_rule=str(d.get("exposure_rule", DEFAULT_EXPOSURE["exposure_rule"])),
            exposure_percentile=float(d.get("exposure_percentile", DEFAULT_EXPOSURE["exposure_percentile"])),
            exposure_target=float(d.get("exposure_target", DEFAULT_EXPOSURE["exposure_target"])),
            exposure_clip_fraction=float(d.get("exposure_clip_fraction", DEFAULT_EXPOSURE["exposure_clip_fraction"])),
            exposure_median_max=float(d.get("exposure_median_max", DEFAULT_EXPOSURE["exposure_median_max"])),
            lights=int(d.get("lights", 1)),
        )


#: Bounds checked before anything is generated (issue 10): a seed USD can store (int64), and sizes
#: whose memory and disk use stay sane (a 100000-texel texture would need 74.5 GiB).
MAX_SEED = 2**63
MAX_SCENES = 1_000_000
MAX_RESOLUTION = 16384
MIN_TEXTURE_SIZE = 8
MAX_TEXTURE_SIZE = 4096
MAX_POOL_SIZE = 100_000
#: Most lights per scene (issue 14).
MAX_LIGHTS = 3


def load_recipe(path: Path = DEFAULT_RECIPE) -> dict[str, Any]:
    """Read a recipe JSON (default: the paper's settings)."""
    return json.loads(Path(path).read_text())


def spec_from_recipe(seed: int, scenes: int, recipe: dict[str, Any] | None = None, **overrides: Any) -> DatasetSpec:
    """A spec with the recipe's defaults, the given seed and scene count, and overrides."""
    r = load_recipe() if recipe is None else recipe
    if not isinstance(r, dict):
        raise ValueError(f"a recipe is a JSON object, not {type(r).__name__}")
    try:
        return _spec_from_recipe(seed, scenes, r, overrides)
    except KeyError as exc:
        raise ValueError(f"recipe has no key {exc.args[0]!r}") from None
    except TypeError as exc:
        raise ValueError(f"malformed recipe value ({exc})") from None


def _spec_from_recipe(seed: int, scenes: int, r: dict[str, Any], overrides: dict[str, Any]) -> DatasetSpec:
    values: dict[str, Any] = dict(
        seed=seed,
        scenes=scenes,
        resolution=tuple(r["resolution"]),
        setups=tuple(r["setups"]),
        setup_weights=tuple(r["setup_weights"]),
        noise=NoisePolicy(float(r["noise"]["noisy_fraction"]), tuple(r["noise"]["variances"])),
        mesh_pool_size=int(r["mesh_pool_size"]),
        texture_pool_size=int(r["texture_pool_size"]),
        texture_size=int(r["texture_size"]),
        generator_version=str(r.get("generator_version", GENERATOR_VERSION)),
    )
    exposure = r.get("exposure")
    if exposure is not None:
        values.update(exposure_rule=str(exposure["rule"]), exposure_percentile=float(exposure["percentile"]),
                      exposure_target=float(exposure["target"]), exposure_clip_fraction=float(exposure["clip_fraction"]),
                      exposure_median_max=float(exposure["median_max"]))
    values.update({k: v for k, v in overrides.items() if v is not None})
    return DatasetSpec(**values)
