"""The method registry: built-in estimators, Table I's labels and run times, and plug-ins.

A method is named in three ways (:func:`resolve_method`):

1. a built-in name (``gray_world``, ..., ``bb_cc``, ``lch_ridge``, ``lch_trees``);
2. the name of an entry point in the ``ccnord_usd.estimators`` group, declared by
   any installed package, e.g. in its ``pyproject.toml``::

       [project.entry-points."ccnord_usd.estimators"]
       my_c5 = "my_package.c5:estimate"

3. a ``module:function`` string (``my_package.c5:estimate``), imported on demand.

A plug-in object is either a callable ``f(image) -> 3 numbers`` (``image`` is a
(H, W, 3) float32 linear Rec.709 array, exposure-scaled to about [0, 1], never
NaN; negatives from noise possible) or a class whose no-argument instance is such
a callable.  Its result is checked (:func:`checked_estimate`): 3 finite,
non-negative numbers, not all 0, else :class:`ccnord_usd.errors.InputError`.

Per-pixel estimates (issue 14): a method may instead return an (H, W, 3) array of the image's
shape, one colour per pixel (checked by :func:`ccnord_usd.constancy.pixelwise.pixel_estimate`:
finite, non-negative).  The benchmark scores it against the per-pixel ground truth of multi-light
images, and uses the mean of its unit vectors over the lit pixels as its global estimate.  The
built-in per-pixel baseline ``local_gray_world`` (:data:`PIXELWISE_METHODS`) is not in
:data:`DEFAULT_METHODS`; name it with ``--methods``.
"""

from __future__ import annotations

import importlib
import inspect
from collections.abc import Callable
from dataclasses import dataclass
from importlib import metadata

import numpy as np

from ccnord_usd.constancy import methods as _m
from ccnord_usd.errors import InputError

#: Entry-point group through which packages register estimators.
ENTRY_POINT_GROUP = "ccnord_usd.estimators"

Estimator = Callable[..., np.ndarray]


@dataclass(frozen=True)
class MethodSpec:
    """One benchmark method.

    Attributes
    ----------
    name
        Registry name (command line ``--methods``).
    label
        Short label for tables and plots (Table I's where the paper has one).
    kind
        ``traditional``, ``learning`` (trained by the benchmark, see
        :mod:`ccnord_usd.constancy.learning`) or ``plugin``.
    estimate
        ``f(image, mask=None) -> (3,)`` for traditional and plug-in methods.
    model
        For learning methods: the :class:`~ccnord_usd.constancy.learning.HistogramRegressor` model name.
    table1_runtime_s
        The paper's Table I run time in seconds (Intel i7 2.7 GHz, 1400x965), or None.
    reference
        Source of the method and of its default parameters.
    """

    name: str
    label: str
    kind: str
    estimate: Estimator | None = None
    model: str | None = None
    table1_runtime_s: float | None = None
    reference: str = ""


_BUILTIN: tuple[MethodSpec, ...] = (
    MethodSpec("gray_world", "GW", "traditional", _m.gray_world, None, 0.125, "Buchsbaum 1980; general_cc(0,1,0)"),
    MethodSpec("shades_of_gray", "SoG", "traditional", _m.shades_of_gray, None, 0.189, "Finlayson & Trezzi 2004; p=5"),
    MethodSpec("gray_edge_1", "1st GE", "traditional", _m.gray_edge_1, None, 0.313, "van de Weijer 2007; p=5, sigma=2"),
    MethodSpec("gray_edge_2", "2nd GE", "traditional", _m.gray_edge_2, None, 0.345, "van de Weijer 2007; p=5, sigma=2"),
    MethodSpec(
        "weighted_gray_edge", "WGE", "traditional", _m.weighted_gray_edge, None, 2.039, "Gijsenij 2012; kappa=10, p=5, sigma=2, <= 10 iterations"
    ),
    MethodSpec("msgp", "MSGP", "traditional", _m.msgp, None, 0.516, "Qian 2019 (VISAPP); Npre=1%, bandwidth 0.1"),
    MethodSpec("grayness_index", "GI", "traditional", _m.grayness_index, None, 0.340, "Qian 2019 (CVPR); Npre=0.1%, delta=1e-4"),
    MethodSpec("lsrs", "LSRS", "traditional", _m.lsrs, None, 0.114, "Gao 2014; patch 100 (101 px blocks, as the authors' code)"),
    MethodSpec("docc", "DOCC", "traditional", _m.docc, None, 0.325, "Gao 2015; our parameters (no reference code)"),
    MethodSpec("pca", "PCA-CC", "traditional", _m.pca, None, 0.157, "Cheng 2014; 3.5% each end"),
    MethodSpec("bb_cc", "BB-CC", "traditional", _m.bb_cc, None, 0.231, "Ulucan 2023; our reading (no reference code)"),
    MethodSpec("lch_ridge", "LCH-Ridge", "learning", None, "ridge", None, "log-chroma histogram + ridge (ours)"),
    MethodSpec("lch_trees", "LCH-Trees", "learning", None, "trees", None, "log-chroma histogram + extra trees (ours)"),
)

BUILTIN_METHODS: dict[str, MethodSpec] = {m.name: m for m in _BUILTIN}
#: The default benchmark set: every built-in method, in Table I's order.
DEFAULT_METHODS: tuple[str, ...] = tuple(BUILTIN_METHODS)


def _local_gray_world(image: np.ndarray, mask: object = None) -> np.ndarray:
    from ccnord_usd.constancy.pixelwise import local_gray_world

    return local_gray_world(image)


#: Built-in per-pixel methods (issue 14): named with ``--methods``; not in DEFAULT_METHODS nor in
#: BUILTIN_METHODS (whose estimators all return 3 numbers).
PIXELWISE_METHODS: dict[str, MethodSpec] = {
    "local_gray_world": MethodSpec("local_gray_world", "Local GW", "traditional", _local_gray_world, None, None,
                                   "ours: Gray World in 63 px windows at 1400 px width (per-pixel baseline, issue 14)"),
}


def checked_estimate(name: str, value: object) -> np.ndarray:
    """An estimator's result as a float64 (3,) vector, or InputError naming the method."""
    try:
        e = np.asarray(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise InputError(f"estimator {name!r} returned {value!r}, not 3 numbers") from None
    if e.shape != (3,) or not np.isfinite(e).all() or (e < 0).any() or not e.max() > 0:
        shown = e.tolist() if e.size <= 6 else f"{e.size} numbers"  # plain numbers, not np.float64(...)
        raise InputError(f"estimator {name!r} returned {shown}: expected 3 finite non-negative numbers, not all 0")
    return e


def _as_callable(obj: object, name: str) -> Estimator:
    if inspect.isclass(obj):
        try:
            obj = obj()
        except Exception as exc:  # a plug-in class whose constructor raises: one line naming it
            raise InputError(f"estimator {name!r}: its class {obj.__name__} failed to start: {' '.join(str(exc).split()) or type(exc).__name__}") from exc
    if not callable(obj):
        raise InputError(f"estimator {name!r} is not callable ({type(obj).__name__})")
    return obj  # type: ignore[return-value]


def _plugin(name: str, obj: object, reference: str) -> MethodSpec:
    fn = _as_callable(obj, name)
    label = name.rsplit(":", 1)[-1]
    return MethodSpec(name, label, "plugin", fn, None, None, reference)


def entry_point_methods() -> dict[str, metadata.EntryPoint]:
    """Installed entry points of the ``ccnord_usd.estimators`` group, by name."""
    return {ep.name: ep for ep in metadata.entry_points(group=ENTRY_POINT_GROUP)}


def resolve_method(name: str) -> MethodSpec:
    """The method named ``name`` (built-in, entry point, or ``module:function``).

    Raises
    ------
    InputError
        Unknown name, or a plug-in that cannot be imported or is not callable.
    """
    key = name.strip()
    if key in BUILTIN_METHODS:
        return BUILTIN_METHODS[key]
    if key in PIXELWISE_METHODS:
        return PIXELWISE_METHODS[key]
    eps = entry_point_methods()
    if key in eps:
        try:
            obj = eps[key].load()
        except Exception as exc:
            raise InputError(f"estimator entry point {key!r} ({eps[key].value}) failed to load: {exc}") from exc
        return _plugin(key, obj, f"entry point {eps[key].value}")
    if ":" in key:
        module_name, _, attr = key.partition(":")
        try:
            module = importlib.import_module(module_name)
        except Exception as exc:
            raise InputError(f"estimator {key!r}: cannot import module {module_name!r} ({exc})") from exc
        obj = module
        for part in attr.split("."):
            if not part or not hasattr(obj, part):
                raise InputError(f"estimator {key!r}: module {module_name!r} has no attribute {attr!r}")
            obj = getattr(obj, part)
        return _plugin(key, obj, key)
    known = ", ".join([*BUILTIN_METHODS, *PIXELWISE_METHODS, *eps])
    raise InputError(f"unknown method {key!r} (known: {known}; or give module:function)")


def resolve_methods(names: str | list[str] | None) -> list[MethodSpec]:
    """Resolve a comma-separated string or a list of names; None means :data:`DEFAULT_METHODS`."""
    if names is None:
        items = list(DEFAULT_METHODS)
    elif isinstance(names, str):
        items = [n for n in (s.strip() for s in names.split(",")) if n]
    else:
        items = [str(n).strip() for n in names]
    if not items:
        raise InputError("no methods given")
    seen: dict[str, MethodSpec] = {}
    for n in items:
        if n not in seen:
            seen[n] = resolve_method(n)
    return list(seen.values())
