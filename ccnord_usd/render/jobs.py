"""Which images a render run makes: variant selections and the per-scene job records.

A variant selection is the ``--variants`` string of ``ccnord render``: a comma-separated list
of tokens, each ``all``, ``canonical``, ``cluster`` (every ``cluster_NN`` variant), ``offctc``
(every ``offctc_NN`` variant) or the name of one variant.  It is parsed once
(:func:`parse_variant_selection`, syntax only) and resolved against each stage's own
``illuminant`` variant set (:func:`resolve_variants`), so hand-written stages with other
variant names work too.

The records here are small frozen dataclasses of plain values: they are pickled to worker
processes (or a distributed engine) unchanged.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

from ccnord_usd.errors import InputError
from ccnord_usd.illuminants.types import CANONICAL, VARIANT_NAMES

#: Group tokens of a variant selection and the variant-name prefix each one selects ('' = every variant).
VARIANT_GROUPS: dict[str, str] = {"all": "", "cluster": "cluster_", "offctc": "offctc_"}

#: What a single variant name may look like (USD variant names: identifiers, '-' also allowed).
_VARIANT_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_\-]*$")

#: Strategies of a render run.
STRATEGIES: tuple[str, ...] = ("relight", "render")


@dataclass(frozen=True)
class VariantSelection:
    """A parsed ``--variants`` string.

    Attributes
    ----------
    groups
        Group tokens given (``all``, ``cluster``, ``offctc``), in the order given.
    names
        Single variant names given (``canonical`` counts as a name), in the order given.
    text
        The string as given (for messages).
    """

    groups: tuple[str, ...]
    names: tuple[str, ...]
    text: str


def parse_variant_selection(text: str) -> VariantSelection:
    """Parse a ``--variants`` string (syntax only; names are checked per stage).

    Raises
    ------
    InputError
        For an empty list, an empty token (``a,,b``) or a token that cannot be a variant name.

    Examples
    --------
    >>> parse_variant_selection("canonical,cluster").groups
    ('cluster',)
    """
    tokens = [t.strip() for t in str(text).split(",")]
    if not text or not str(text).strip():
        raise InputError("--variants: empty variant list (use all, canonical, cluster, offctc or NAME,...)")
    groups: list[str] = []
    names: list[str] = []
    for tok in tokens:
        if not tok:
            raise InputError(f"--variants {text!r}: empty entry in the list")
        if tok in VARIANT_GROUPS:
            if tok not in groups:
                groups.append(tok)
        elif _VARIANT_NAME.match(tok):
            if tok not in names:
                names.append(tok)
        else:
            raise InputError(f"--variants {text!r}: {tok!r} is not a variant name nor one of all, canonical, cluster, offctc")
    return VariantSelection(groups=tuple(groups), names=tuple(names), text=str(text))


def variant_order_key(name: str) -> tuple[int, str]:
    """Sort key: the project's variant order (canonical, cluster_00.., offctc_00..), then others by name."""
    try:
        return (VARIANT_NAMES.index(name), "")
    except ValueError:
        return (len(VARIANT_NAMES), name)


def resolve_variants(selection: VariantSelection, available: list[str] | tuple[str, ...], where: str) -> tuple[str, ...]:
    """The variants of one stage that ``selection`` picks, in the project's order.

    Parameters
    ----------
    selection
        A parsed selection.
    available
        The stage's ``illuminant`` variant names.
    where
        The stage path, for messages.

    Raises
    ------
    InputError
        When a named variant is not in the stage, or the selection picks nothing.
    """
    avail = set(available)
    picked: set[str] = set()
    for name in selection.names:
        if name not in avail:
            shown = ", ".join(sorted(avail, key=variant_order_key)[:6])
            raise InputError(f"{where}: no illuminant variant {name!r} (--variants {selection.text!r}; stage has {len(avail)}: {shown}...)")
        picked.add(name)
    for group in selection.groups:
        prefix = VARIANT_GROUPS[group]
        picked.update(n for n in avail if n.startswith(prefix))
    if not picked:
        raise InputError(f"{where}: --variants {selection.text!r} selects no variant of this stage")
    return tuple(sorted(picked, key=variant_order_key))


@dataclass(frozen=True)
class VariantSpec:
    """What the composed stage says about one variant's image.

    Attributes
    ----------
    name
        Variant name.
    rgb
        Light colour ``inputs:color`` of the scene light with this variant selected (linear
        Rec.709; float32 values as authored, held as Python floats).
    noise_variance
        ``ccnord:noise:variance`` when the default prim has ``CCNordNoiseAPI`` in this variant,
        else None (a clean image).
    noise_seed
        ``ccnord:noise:seed`` likewise, else None.
    lights_rgb
        Issue 14: every light's colour in this variant, the key light first (``rgb`` is
        ``lights_rgb[0]``); ``()`` for a single-light stage.
    """

    name: str
    rgb: tuple[float, float, float]
    noise_variance: float | None = None
    noise_seed: int | None = None
    lights_rgb: tuple[tuple[float, float, float], ...] = ()

    @property
    def noisy(self) -> bool:
        """True when this variant's image gets noise (a positive variance)."""
        return self.noise_variance is not None and self.noise_variance > 0.0


@dataclass(frozen=True)
class SceneJob:
    """Everything one worker needs to make the images of one scene.

    Attributes
    ----------
    scene
        Scene name (the stage file's stem, e.g. ``scene_00042``).
    stage_path
        Absolute path of the stage.
    out_dir
        Folder the scene's images go to (``DIR/renders/<backend>/<scene>``).
    variants
        The variants to write, in order.
    base
        For ``relight``: the variant rendered once (``canonical``) and its spec; None for ``render``.
    strategy
        ``relight`` or ``render``.
    backend
        Backend name (as given to :func:`ccnord_usd.render.pipeline.load_backend_class`).
    options
        Render options as a plain dict (fields of :class:`render_backends.base.RenderOptions`).
    stage_sha256
        SHA-256 of the stage's root layer file (part of the resume key).
    materialize
        Write every variant's file.  Without it (``relight`` only) the scene stores the
        ``base`` image alone and every other variant is derived (:attr:`stored_names`).
    passes
        Intrinsic passes to write (``--passes``; :mod:`ccnord_usd.render.passes`); empty: none.
    """

    scene: str
    stage_path: str
    out_dir: str
    variants: tuple[VariantSpec, ...]
    base: VariantSpec | None
    strategy: str
    backend: str
    options: dict = field(default_factory=dict)
    stage_sha256: str = ""
    materialize: bool = False
    passes: tuple[str, ...] = ()

    @property
    def out_path(self) -> Path:
        return Path(self.out_dir)

    @property
    def stored_names(self) -> tuple[str, ...]:
        """Variants written as files: the base first (``relight``), then the others when materialized.

        ``render`` stores every variant (each needs the renderer); ``relight`` stores the base
        (``canonical``, also when not selected: every derived image needs it) and, with
        ``materialize``, every selected variant too.
        """
        if self.strategy != "relight" or self.base is None:
            return tuple(s.name for s in self.variants)
        rest = tuple(s.name for s in self.variants if s.name != self.base.name) if self.materialize else ()
        return (self.base.name, *rest)

    @property
    def derived_specs(self) -> tuple[VariantSpec, ...]:
        """Selected variants that are not stored (derived from the base when read)."""
        stored = set(self.stored_names)
        return tuple(s for s in self.variants if s.name not in stored)

    @property
    def stored_specs(self) -> tuple[VariantSpec, ...]:
        """Specs of :attr:`stored_names`, in that order."""
        by_name = {s.name: s for s in self.variants}
        if self.base is not None:
            by_name.setdefault(self.base.name, self.base)
        return tuple(by_name[n] for n in self.stored_names)


def open_stage_for_reading(stage_path: str | Path):
    """Open a stage without loading payloads (variants and light colours compose without them).

    Raises
    ------
    InputError
        When the file is missing or USD cannot open it, or it has no ``illuminant`` variant set
        on its default prim.
    """
    from pxr import Tf, Usd

    import ccnord_usd  # noqa: F401  (registers the schemas before the stage is opened)

    path = Path(stage_path)
    if not path.is_file():
        raise InputError(f"{path}: no such stage")
    try:
        stage = Usd.Stage.Open(str(path), Usd.Stage.LoadNone)
    except Tf.ErrorException as exc:
        raise InputError(f"{path}: cannot open USD stage ({str(exc).strip().splitlines()[-1]})") from exc
    if stage is None:
        raise InputError(f"{path}: cannot open USD stage")
    return stage


def illuminant_variant_set(stage, where: str):
    """The default prim's ``illuminant`` variant set, or None when the stage has none."""
    prim = stage.GetDefaultPrim()
    if not prim or not prim.GetVariantSets().HasVariantSet("illuminant"):
        return None
    return prim.GetVariantSets().GetVariantSet("illuminant")


def stage_variant_names(stage, where: str) -> tuple[str, ...]:
    """The stage's ``illuminant`` variant names in the project's order (empty when it has none)."""
    vset = illuminant_variant_set(stage, where)
    return () if vset is None else tuple(sorted(vset.GetVariantNames(), key=variant_order_key))


def read_variant_specs(stage, names: tuple[str, ...] | list[str], where: str) -> tuple[VariantSpec, ...]:
    """Light colour and noise of each variant in ``names``, read from the composed stage.

    Each variant is selected in turn in the stage's session layer (the file is not modified) and
    the scene light's ``inputs:color`` and the default prim's ``CCNordNoiseAPI`` are read from
    the composition.  The session-layer selection is cleared afterwards.

    Raises
    ------
    InputError
        When the stage has no ``illuminant`` variant set, a name is not one of its variants, or a
        colour or noise value is invalid (see :func:`ccnord_usd.render.relight.read_light_color`
        and :func:`ccnord_usd.render.noise.read_noise`).
    """
    from pxr import Usd

    from ccnord_usd.render.mixing import read_light_colours
    from ccnord_usd.render.noise import read_noise
    from ccnord_usd.render.relight import read_light_color

    vset = illuminant_variant_set(stage, where)
    if vset is None:
        raise InputError(f"{where}: default prim has no 'illuminant' variant set")
    available = set(vset.GetVariantNames())
    specs: list[VariantSpec] = []
    session = stage.GetSessionLayer()
    with Usd.EditContext(stage, session):
        try:
            for name in names:
                if name not in available:
                    raise InputError(f"{where}: no illuminant variant {name!r}")
                vset.SetVariantSelection(name)
                rgb = read_light_color(stage, where)
                noise = read_noise(stage, where)
                specs.append(
                    VariantSpec(
                        name=name,
                        rgb=rgb,
                        noise_variance=None if noise is None else noise.variance,
                        noise_seed=None if noise is None else noise.seed,
                        lights_rgb=read_light_colours(stage, where),
                    )
                )
        finally:
            vset.ClearVariantSelection()  # drops the session opinion: the file's own selection shows again
    return tuple(specs)


def read_current_variant(stage, where: str) -> VariantSpec:
    """Spec of the stage's current composition (its own variant selection, or no variant set)."""
    from ccnord_usd.render.noise import read_noise
    from ccnord_usd.render.relight import read_light_color

    vset = illuminant_variant_set(stage, where)
    name = vset.GetVariantSelection() if vset is not None else ""
    noise = read_noise(stage, where)
    return VariantSpec(
        name=name or "",
        rgb=read_light_color(stage, where),
        noise_variance=None if noise is None else noise.variance,
        noise_seed=None if noise is None else noise.seed,
    )


__all__ = [
    "CANONICAL",
    "STRATEGIES",
    "SceneJob",
    "VariantSelection",
    "VariantSpec",
    "illuminant_variant_set",
    "open_stage_for_reading",
    "read_current_variant",
    "read_variant_specs",
    "stage_variant_names",
    "parse_variant_selection",
    "resolve_variants",
    "variant_order_key",
]
