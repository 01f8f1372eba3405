"""Run colour-constancy methods over a rendered dataset and write the reports.

Input: the dataset reader (:func:`ccnord_usd.open_dataset`) over
``DIR/renders/<backend>/ground_truth.csv``: stored images are read from their EXR files,
derived ones computed from the scene's canonical image (bit-identical to ``--materialize``d
files), so no variant file is needed.  Every non-canonical variant is a test image; the
scene's ``canonical`` variant (white light) is the exposure reference and the
counted-pixel mask of CIEDE2000 (:func:`ccnord_usd.constancy.metrics.delta_e_corrected`).

Sample: ``sample=N`` (``--sample N``) evaluates a seeded stratified sample of N test images
(:func:`stratified_sample`): strata are (setup, family, clean/noisy); each stratum gets
``N * size / total`` images rounded by largest remainder (ties to the earlier stratum in
sorted order), drawn without replacement with ``rng_for(sample_seed, 0, "benchmark-sample:"
+ stratum)``.  The reports say so.

Shared work per image (done once, not once per method): reading or deriving the image and
its scene's canonical image, the counted-pixel mask, the counted pixels (float32, channel-first), the
ground-truth-corrected reference and its CIELAB (:func:`ccnord_usd.constancy.metrics.reference_for`);
methods that give the same unit estimate share one CIEDE2000 evaluation (float32, fused with the
correction: :func:`ccnord_usd.constancy.metrics.delta_e_from_reference`).  The numbers are the
same as :func:`ccnord_usd.constancy.metrics.delta_e_corrected` computes (same function; tested).
Each scene job first makes its process keep freed memory for reuse
(:func:`ccnord_usd.constancy._memory.keep_freed_memory`: no page faults for the next image's arrays).

Subsets: ``all``, ``cluster`` (cluster_00..17), ``offctc`` (offctc_00..06),
``clean`` (noise_variance 0), ``noisy`` (noise_variance > 0); empty subsets are
left out of the reports.  Metrics: ``recovery`` and ``reproduction`` angular
error (degrees) and ``ciede2000``.

Learning methods (:mod:`ccnord_usd.constancy.learning`) are cross-fitted by
scene: scenes are dealt into K = min(5, number of scenes) folds in sorted order;
each fold is predicted by a model trained on the *cluster* images of the other
folds.  With one scene there is nothing to hold out: the model is trained on
that scene's cluster images and tested on all of them (marked "in-sample").

Run time: wall-clock seconds per image of the estimate alone (for learning
methods: feature extraction plus prediction; training is reported separately),
``time.perf_counter``, one thread of this machine.  Run times are the only
non-deterministic numbers in the reports.

Outputs (atomic writes): ``DIR/reports/benchmark.csv``,
``DIR/reports/benchmark.md``, ``DIR/reports/error_vs_runtime.png`` and
``DIR/reports/per_image.csv`` (one row per method and image) for the default backend's
renders; ``DIR/reports/<backend>/`` for any other render folder
(:mod:`ccnord_usd.report.folders`).
"""

from __future__ import annotations

import csv
import io
import math
import re
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ccnord_usd.atomic import atomic_path, atomic_write_text
from ccnord_usd.constancy._image import shared_image_work
from ccnord_usd.constancy._memory import keep_freed_memory
from ccnord_usd.constancy.learning import HistogramRegressor
from ccnord_usd.constancy.metrics import (
    counted_pixels,
    delta_e_from_reference,
    recovery_angular_error,
    reference_for,
    reproduction_angular_error,
)
from ccnord_usd.constancy import pixelwise
from ccnord_usd.constancy.registry import MethodSpec, checked_estimate, resolve_methods
from ccnord_usd.constancy.statistics import summarize
from ccnord_usd.errors import InputError
from ccnord_usd.reader import Entry

GROUND_TRUTH_COLUMNS = ("scene", "variant", "file", "r", "g", "b", "noise_variance", "noise_seed")
SUBSETS = ("all", "cluster", "offctc", "clean", "noisy")
METRICS = ("recovery", "reproduction", "ciede2000")
CSV_COLUMNS = ("method", "metric", "subset", "mean", "median", "trimean", "best25", "worst25", "runtime_s")
_VARIANT = re.compile(r"^(canonical|cluster_(0\d|1[0-7])|offctc_0[0-6])$")


@dataclass(frozen=True)
class ImageRecord(Entry):
    """One test image: a non-canonical row of ``ground_truth.csv`` as the reader parses it (:class:`Entry`),
    with the benchmark's strata and subsets."""

    @property
    def path(self) -> Path | None:
        """The stored image file, or None for a derived variant (the reader's ``file``)."""
        return self.file

    @property
    def stratum(self) -> tuple[str, str, str]:
        """(setup, family, clean/noisy): the strata of ``--sample``."""
        return (self.setup or "-", self.family, "noisy" if self.noisy else "clean")

    def subsets(self) -> tuple[str, ...]:
        return ("all", self.family, "noisy" if self.noisy else "clean")


@dataclass(frozen=True)
class SampleInfo:
    """What ``--sample`` drew: N of the total, the seed, and per stratum (drawn, available)."""

    n: int
    total: int
    seed: int
    strata: dict[tuple[str, str, str], tuple[int, int]]

    def describe(self) -> str:
        parts = ", ".join(f"{'/'.join(k)} {d} of {a}" for k, (d, a) in sorted(self.strata.items()))
        return (f"stratified sample of {self.n} of {self.total} test images (seed {self.seed}; strata setup/family/"
                f"noise: {parts})")


def stratified_sample(images: Sequence[ImageRecord], n: int, seed: int = 0) -> tuple[list[int], SampleInfo]:
    """Indices (sorted) of a seeded sample of ``n`` images, stratified by :attr:`ImageRecord.stratum`.

    Each stratum gets ``n * size / total`` images, rounded by largest remainder (ties to the
    stratum that sorts first), drawn without replacement by ``rng_for(seed, 0,
    "benchmark-sample:<setup>/<family>/<noise>")``; ``n >= total`` takes every image.

    Raises
    ------
    InputError
        When ``n < 1``.
    """
    from ccnord_usd.rng import rng_for

    if n < 1:
        raise InputError(f"--sample {n}: must be >= 1")
    groups: dict[tuple[str, str, str], list[int]] = {}
    for i, rec in enumerate(images):
        groups.setdefault(rec.stratum, []).append(i)
    total = len(images)
    keys = sorted(groups)
    if n >= total:
        return list(range(total)), SampleInfo(total, total, seed, {k: (len(groups[k]), len(groups[k])) for k in keys})
    quotas = {k: n * len(groups[k]) / total for k in keys}
    take = {k: int(math.floor(q)) for k, q in quotas.items()}
    left = n - sum(take.values())
    for k in sorted(keys, key=lambda k: (-(quotas[k] - take[k]), k))[:left]:
        take[k] += 1
    chosen: list[int] = []
    for k in keys:
        members = groups[k]
        if take[k]:
            rng = rng_for(seed, 0, "benchmark-sample:" + "/".join(k))
            picked = rng.choice(len(members), size=take[k], replace=False)
            chosen.extend(members[int(j)] for j in picked)
    return sorted(chosen), SampleInfo(n, total, seed, {k: (take[k], len(groups[k])) for k in keys})


@dataclass
class MethodResult:
    """Per-image errors and timings of one method."""

    spec: MethodSpec
    errors: dict[str, list[float]] = field(default_factory=lambda: {m: [] for m in METRICS})
    seconds: list[float] = field(default_factory=list)
    estimates: list[np.ndarray] = field(default_factory=list)
    training_s: float = 0.0
    note: str = ""
    #: Issue 14: per multi-light image (its index in BenchmarkResult.images) the per-pixel metrics
    #: (:data:`ccnord_usd.constancy.pixelwise.PIXEL_METRICS`) and whether the estimate was per-pixel.
    pixel_errors: dict[int, dict[str, float]] = field(default_factory=dict)
    pixel_kind: dict[int, str] = field(default_factory=dict)

    @property
    def runtime_s(self) -> float:
        return float(np.mean(self.seconds)) if self.seconds else 0.0


@dataclass
class BenchmarkResult:
    dataset: Path
    backend: str
    images: list[ImageRecord]
    methods: list[MethodResult]
    reports: dict[str, Path] = field(default_factory=dict)
    sample: SampleInfo | None = None

    def rows(self) -> list[dict[str, object]]:
        """The summary rows of ``benchmark.csv``."""
        out: list[dict[str, object]] = []
        for mr in self.methods:
            for metric in METRICS:
                values = np.asarray(mr.errors[metric])
                for subset in SUBSETS:
                    sel = np.array([subset in rec.subsets() for rec in self.images], dtype=bool)
                    if not sel.any():
                        continue
                    s = summarize(values[sel])
                    out.append(
                        {
                            "method": mr.spec.name,
                            "metric": metric,
                            "subset": subset,
                            "n": s.n,
                            "mean": s.mean,
                            "median": s.median,
                            "trimean": s.trimean,
                            "best25": s.best25,
                            "worst25": s.worst25,
                            "runtime_s": mr.runtime_s,
                        }
                    )
        return out


def read_ground_truth(render_dir: Path) -> tuple[list[ImageRecord], dict[str, Path | None]]:
    """Test images (non-canonical, sorted by scene then variant) and each scene's canonical file.

    Read through the dataset reader (:func:`ccnord_usd.reader.read_entries`): a derived
    variant has ``path`` None.

    Raises
    ------
    InputError
        Missing or malformed ``ground_truth.csv``, a missing stored image, an unknown
        variant name, or a non-positive illuminant.
    """
    from ccnord_usd.reader import read_entries

    gt_path = render_dir / "ground_truth.csv"
    entries = read_entries(render_dir.parent.parent, render_dir.name)
    images: list[ImageRecord] = []
    canonical: dict[str, Path | None] = {}
    for e in entries:
        if not _VARIANT.match(e.variant):
            raise InputError(f"{gt_path}: {e.scene}: unknown variant {e.variant!r}")
        if e.variant == "canonical":
            canonical[e.scene] = e.file
            continue
        images.append(ImageRecord(e.scene, e.variant, e.file, e.rgb, e.noise_variance, e.noise_seed, e.setup, e.lights))
    if not images:
        raise InputError(f"{gt_path}: no non-canonical images to evaluate")
    images.sort(key=lambda r: (r.scene, r.variant))
    return images, canonical


def _folds(scenes: Sequence[str]) -> dict[str, int]:
    uniq = sorted(set(scenes))
    k = min(5, len(uniq))
    return {s: i % k for i, s in enumerate(uniq)}


def _evaluate(mr: MethodResult, rec: ImageRecord, shared: _SharedImage, est: np.ndarray) -> None:
    mr.estimates.append(est)
    for metric, value in shared.errors(est).items():
        mr.errors[metric].append(value)


@dataclass(frozen=True)
class _SceneJob:
    """One scene's test images, the dataset they come from, and the user's method selection."""

    root: str
    backend: str
    records: tuple[ImageRecord, ...]
    methods: str | list[str] | None
    ground_truth_sha256: str = ""


@dataclass
class _ImageMeasurement:
    """Per image: direct methods' (unit estimate, seconds, errors) and learned methods' (features, seconds)."""

    direct: dict[str, tuple[np.ndarray, float, dict[str, float]]]
    features: dict[str, tuple[np.ndarray, float]]
    #: Issue 14: per method, (per-pixel metrics, "per-pixel" or "global") on a multi-light image.
    pixel: dict[str, tuple[dict[str, float], str]] = field(default_factory=dict)


class _SharedImage:
    """Work shared by every method on one image: the image, the reference Lab, the counted pixels.

    :meth:`errors` gives exactly what :func:`ccnord_usd.constancy.metrics.delta_e_corrected`
    and the angular errors give (the same functions on the shared
    :class:`~ccnord_usd.constancy.metrics.CiedeReference`), evaluating CIEDE2000 once per
    distinct unit estimate.
    """

    def __init__(self, rec: ImageRecord, img: np.ndarray, canonical: np.ndarray | None, counted=None) -> None:
        self.rec = rec
        self.truth = np.asarray(rec.rgb)
        # counted: the scene's counted_pixels(canonical), shared by its test images (they are finite: _load)
        self.ref = reference_for(img, self.truth, canonical, counted=counted)
        self._memo: dict[bytes, float] = {}

    def delta_e(self, est: np.ndarray) -> float:
        key = np.asarray(est, dtype=np.float64).tobytes()
        hit = self._memo.get(key)
        if hit is None:
            hit = self._memo[key] = delta_e_from_reference(self.ref, est)
        return hit

    def errors(self, est: np.ndarray) -> dict[str, float]:
        return {
            "recovery": float(recovery_angular_error(est, self.truth)),
            "reproduction": float(reproduction_angular_error(est, self.truth)),
            "ciede2000": self.delta_e(est),
        }


_READERS: dict[tuple[str, str, str], object] = {}


def _reader(root: str, backend: str, version: str = ""):
    """This process's dataset reader of ``root`` (opened once per process and ground-truth version:
    a long-lived worker, e.g. a Dask worker, reopens it when the dataset was rendered again)."""
    from ccnord_usd.reader import open_dataset

    key = (root, backend, version)
    if key not in _READERS:
        _READERS.clear()
        _READERS[key] = open_dataset(root, backend)
    return _READERS[key]


def _load(root: str, backend: str, rec: ImageRecord, version: str = "") -> tuple[np.ndarray, np.ndarray | None]:
    """The test image (NaN/Inf rejected) and its scene's canonical image (cached per scene)."""
    ds = _reader(root, backend, version)
    entry = ds.entries[ds._index[(rec.scene, rec.variant)]]  # type: ignore[attr-defined]
    img = ds.finite_image(entry)  # type: ignore[attr-defined]  # NaN/Inf: one line naming the stored file it came from
    return img, ds.canonical(rec.scene)  # type: ignore[attr-defined]


def _measure_scene(job: _SceneJob) -> list[_ImageMeasurement]:
    """Run every direct method and the learned feature extraction on one scene's images."""
    keep_freed_memory()  # the next image's large arrays reuse this one's memory (no page faults)
    specs = resolve_methods(job.methods)
    direct = [sp for sp in specs if sp.kind != "learning"]
    regressors = {sp.name: HistogramRegressor(sp.model or "ridge") for sp in specs if sp.kind == "learning"}
    out = []
    counted_by_scene: dict[str, tuple[np.ndarray, float]] = {}  # the counted-pixel mask depends on the canonical only
    for rec in job.records:
        img, can = _load(job.root, job.backend, rec, job.ground_truth_sha256)
        img.setflags(write=False)  # one method cannot change the pixels the next one sees (issue 10)
        if can is not None and rec.scene not in counted_by_scene:
            counted_by_scene[rec.scene] = counted_pixels(can)
        shared = _SharedImage(rec, img, can, counted_by_scene.get(rec.scene))
        work = shared_image_work(img)  # intermediates common to several methods, computed once (issue 9)
        m = _ImageMeasurement({}, {})
        truth = pixelwise.scene_truth(_reader(job.root, job.backend, job.ground_truth_sha256), rec.scene, rec.variant) if rec.lights else None
        for sp in direct:
            assert sp.estimate is not None
            t0 = time.perf_counter()
            try:
                with work:
                    raw = sp.estimate(img)
            except InputError:
                raise
            except Exception as exc:
                if sp.kind != "plugin":
                    raise
                raise InputError(f"estimator {sp.name!r} failed on {rec.path or (rec.scene + ' ' + rec.variant)}: {exc}") from exc
            dt = time.perf_counter() - t0
            pix = pixelwise.pixel_estimate(sp.name, raw, img.shape)  # None: a global estimate
            est = checked_estimate(sp.name, raw if pix is None else pixelwise.global_from_pixels(pix, truth[1] if truth else None))
            est = est / np.linalg.norm(est)
            m.direct[sp.name] = (est, dt, shared.errors(est))
            if truth is not None:
                m.pixel[sp.name] = (pixelwise.pixel_metrics(est if pix is None else pix, *truth), "global" if pix is None else "per-pixel")
        for name, reg in regressors.items():
            t0 = time.perf_counter()
            vec = reg.features(img)
            m.features[name] = (vec, time.perf_counter() - t0)
        out.append(m)
    return out


def run_benchmark(
    dataset: str | Path,
    *,
    backend: str = "vtk",
    methods: str | list[str] | None = None,
    quiet: bool = True,
    write: bool = True,
    workers: int = 1,
    sample: int | None = None,
    sample_seed: int = 0,
    executor=None,
    scheduler: str | None = None,
    reports_dir: str | Path | None = None,
    force: bool = False,
) -> BenchmarkResult:
    """Evaluate ``methods`` on ``dataset/renders/<backend>`` and write the reports.

    The reports go to :func:`ccnord_usd.report.folders.reports_folder`: ``dataset/reports`` for the
    default backend's renders, ``dataset/reports/<backend>/`` for any other render folder (another
    backend; a camera's ``<backend>-spectral-<camera>``), so no two backends overwrite each other's
    reports.  ``reports_dir`` replaces that folder.  Before anything is computed, a ``benchmark.md``
    there that describes other renders is refused (InputError) unless ``force``.

    ``sample`` N evaluates the stratified sample :func:`stratified_sample` (seed
    ``sample_seed``) instead of every test image.  ``executor`` (an object with
    ``map_unordered`` and ``close``, as :func:`ccnord_usd.render.executor.make_executor` gives)
    replaces the one made for ``workers``; it is not closed.  ``scheduler`` (``"local"`` or
    ``tcp://HOST:PORT``) runs the scene jobs on Dask instead of the local process pool.

    ``workers`` > 1 spreads the scenes over that many processes (each method still runs on one
    thread per image, so its run time keeps its meaning; the numbers are the same as with one
    worker).  Returns the :class:`BenchmarkResult` (with ``reports`` paths when written).
    """
    from ccnord_usd.progress import progress
    from ccnord_usd.render.executor import make_executor

    root = Path(dataset)
    if not root.is_dir():
        raise InputError(f"{root}: no such dataset folder")
    render_dir = root / "renders" / backend
    if not render_dir.is_dir():
        raise InputError(f"{render_dir}: no renders for backend {backend!r}")
    specs = resolve_methods(methods)
    if write:  # before the first expensive step: never another backend's report, silently
        from ccnord_usd.report.folders import check_report_replaces_own, reports_folder

        reports_dir = reports_folder(root, backend) if reports_dir is None else Path(reports_dir)
        check_report_replaces_own(root, backend, reports_dir / "benchmark.md", force)
    images, _canonical = read_ground_truth(render_dir)
    sample_info: SampleInfo | None = None
    if sample is not None:
        keep, sample_info = stratified_sample(images, int(sample), int(sample_seed))
        images = [images[i] for i in keep]
    results = [MethodResult(s) for s in specs]
    direct = [r for r in results if r.spec.kind != "learning"]
    learned = [r for r in results if r.spec.kind == "learning"]
    features: dict[str, list[np.ndarray]] = {r.spec.name: [] for r in learned}
    feature_s: dict[str, list[float]] = {r.spec.name: [] for r in learned}

    # Direct estimators and learned features, one job per scene (serially or in worker processes).
    by_scene: dict[str, list[int]] = {}
    for i, rec in enumerate(images):
        by_scene.setdefault(rec.scene, []).append(i)
    groups = list(by_scene.values())
    root_s = str(root.resolve())
    from ccnord_usd.hashing import sha256_file

    gt_version = sha256_file(render_dir / "ground_truth.csv")  # + the stored files' hashes, when recorded
    if (render_dir / "images.json").is_file():
        gt_version += sha256_file(render_dir / "images.json")
    jobs = [_SceneJob(root_s, backend, tuple(images[i] for i in idx), methods, gt_version) for idx in groups]
    measured: list[_ImageMeasurement | None] = [None] * len(images)
    ex = make_executor(workers, scheduler) if executor is None else executor
    try:
        for j, out in progress(ex.map_unordered(_measure_scene, jobs), total=len(jobs), desc="benchmark", quiet=quiet):
            for i, m in zip(groups[j], out):
                measured[i] = m
    finally:
        if executor is None:
            ex.close()
    for i_img, m in enumerate(measured):
        assert m is not None
        for mr in direct:
            if mr.spec.name in m.pixel:
                mr.pixel_errors[i_img], mr.pixel_kind[i_img] = m.pixel[mr.spec.name]
            est, dt, errors = m.direct[mr.spec.name]
            mr.estimates.append(est)
            mr.seconds.append(dt)
            for metric in METRICS:
                mr.errors[metric].append(errors[metric])
        for mr in learned:
            vec, dt = m.features[mr.spec.name]
            features[mr.spec.name].append(vec)
            feature_s[mr.spec.name].append(dt)

    if learned:
        fold_of = _folds([r.scene for r in images])
        n_folds = len(set(fold_of.values()))
        folds = np.array([fold_of[r.scene] for r in images])
        is_cluster = np.array([r.family == "cluster" for r in images])
        truths = np.array([r.rgb for r in images])
        predictions: dict[str, np.ndarray] = {}
        for mr in learned:
            x = np.array(features[mr.spec.name])
            preds = np.empty((len(images), 3))
            pred_s = np.zeros(len(images))
            t_train = 0.0
            fallbacks = 0
            for f in range(n_folds):
                test = folds == f
                train = is_cluster & (folds != f) if n_folds > 1 else is_cluster
                if not train.any():  # no cluster image outside this fold: fall back (reported below)
                    fallbacks += 1
                    train = is_cluster if is_cluster.any() else np.ones(len(images), dtype=bool)
                model = HistogramRegressor(mr.spec.model or "ridge")
                t0 = time.perf_counter()
                model.fit(x[train], truths[train])
                t_train += time.perf_counter() - t0
                t0 = time.perf_counter()
                preds[test] = model.predict(x[test])
                pred_s[test] = (time.perf_counter() - t0) / max(int(test.sum()), 1)
            mr.training_s = t_train
            if not is_cluster.any():
                mr.note = "no cluster images in the dataset: trained on all images (in-sample)"
            elif n_folds == 1:
                mr.note = "trained on this scene's cluster images (in-sample: only one scene)"
            elif fallbacks:
                mr.note = (
                    f"trained on cluster images only, {n_folds}-fold by scene; {fallbacks} fold(s) had no "
                    "cluster image elsewhere and used all cluster images (partly in-sample)"
                )
            else:
                mr.note = f"trained on cluster images only, {n_folds}-fold by scene"
            mr.seconds = list(np.asarray(feature_s[mr.spec.name]) + pred_s)
            predictions[mr.spec.name] = preds
        for i, rec in enumerate(progress(images, total=len(images), desc="learned", quiet=quiet)):
            img, can = _load(root_s, backend, rec, gt_version)
            shared = _SharedImage(rec, img, can)
            truth = pixelwise.scene_truth(_reader(root_s, backend, gt_version), rec.scene, rec.variant) if rec.lights else None
            for mr in learned:
                _evaluate(mr, rec, shared, predictions[mr.spec.name][i])
                if truth is not None:
                    mr.pixel_errors[i], mr.pixel_kind[i] = pixelwise.pixel_metrics(predictions[mr.spec.name][i], *truth), "global"

    result = BenchmarkResult(root, backend, images, results, sample=sample_info)
    if write:
        write_reports(result, reports_dir)
    return result


def _fmt(x: float) -> str:
    return f"{x:.6f}"


def benchmark_csv(result: BenchmarkResult) -> str:
    """``benchmark.csv``: one row per method, metric and subset."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CSV_COLUMNS)
    for row in result.rows():
        w.writerow([row[c] if c in ("method", "metric", "subset") else _fmt(float(row[c])) for c in CSV_COLUMNS])
    return buf.getvalue()


def per_image_csv(result: BenchmarkResult) -> str:
    """``per_image.csv``: each method's estimate and errors on each image."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(
        ["method", "scene", "variant", "noise_variance", "est_r", "est_g", "est_b", *METRICS, "seconds"]
    )
    for mr in result.methods:
        for i, rec in enumerate(result.images):
            e = mr.estimates[i]
            w.writerow(
                [
                    mr.spec.name,
                    rec.scene,
                    rec.variant,
                    repr(rec.noise_variance),
                    *(_fmt(float(v)) for v in e),
                    *(_fmt(mr.errors[m][i]) for m in METRICS),
                    _fmt(mr.seconds[i]),
                ]
            )
    return buf.getvalue()


def _table(result: BenchmarkResult, subset: str, title: str) -> list[str]:
    idx = {(r["method"], r["metric"], r["subset"]): r for r in result.rows()}
    lines = [
        f"### {title}",
        "",
        "| Method | AE mean | AE med. | AE tri. | AE B.25% | AE W.25% | RE mean | RE med. | \u0394E00 mean | "
        "\u0394E00 med. | \u0394E00 B.25% | \u0394E00 W.25% | Run time (s) | Table I run time (s) |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    any_row = False
    for mr in result.methods:
        ae = idx.get((mr.spec.name, "recovery", subset))
        re_ = idx.get((mr.spec.name, "reproduction", subset))
        de = idx.get((mr.spec.name, "ciede2000", subset))
        if ae is None or re_ is None or de is None:
            continue
        any_row = True
        paper = f"{mr.spec.table1_runtime_s:.3f}" if mr.spec.table1_runtime_s is not None else "\u2013"
        cells = [
            ae["mean"], ae["median"], ae["trimean"], ae["best25"], ae["worst25"],
            re_["mean"], re_["median"],
            de["mean"], de["median"], de["best25"], de["worst25"],
        ]
        lines.append(
            f"| {mr.spec.label} | " + " | ".join(f"{float(c):.3f}" for c in cells) + f" | {mr.runtime_s:.3f} | {paper} |"
        )
    lines.append("")
    return lines if any_row else []


def benchmark_markdown(result: BenchmarkResult) -> str:
    """``benchmark.md``: Table I-style tables for each non-empty subset."""
    n = len(result.images)
    scenes = len({r.scene for r in result.images})
    counts = {s: sum(1 for r in result.images if s in r.subsets()) for s in SUBSETS}
    lines = [
        f"# Colour-constancy benchmark: {result.dataset.name} ({result.backend} renders)",
        "",
        f"{n} test images from {scenes} scene(s): "
        + ", ".join(f"{s} {counts[s]}" for s in SUBSETS)
        + ". AE = recovery angular error, RE = reproduction angular error (degrees); "
        "\u0394E00 = mean CIEDE2000 between the image corrected with the estimate and with the ground truth "
        "(von Kries, same mean luminance as the canonical render, lit pixels; see docs/benchmark.md). "
        "B.25% / W.25% = mean of the best / worst quarter. Run time = seconds per image on this machine "
        "(one thread); Table I's run times are the paper's (Intel i7 2.7 GHz).",
        "",
    ]
    if result.sample is not None:
        lines[2:2] = [f"**Sample:** {result.sample.describe()}.", ""]
    titles = {
        "all": "All test images",
        "cluster": "Cluster illuminants (the 18 standard lights)",
        "offctc": "Off-CTC illuminants (the 7 out-of-ordinary lights)",
        "clean": "Noise-free images",
        "noisy": "Noisy images",
    }
    for subset in SUBSETS:
        lines += _table(result, subset, titles[subset])
    lines += pixelwise.pixelwise_markdown(result)  # issue 14: multi-light images (nothing for one light)
    notes = [f"- {mr.spec.label}: {mr.note}; training {mr.training_s:.3f} s in all" for mr in result.methods if mr.note]
    if notes:
        lines += ["### Learning-based baselines", "", *notes, ""]
    lines += ["### Methods", ""]
    lines += [f"- {mr.spec.label} (`{mr.spec.name}`, {mr.spec.kind}): {mr.spec.reference}" for mr in result.methods]
    lines.append("")
    return "\n".join(lines)


def write_plot(result: BenchmarkResult, path: Path) -> None:
    """Median and worst-25 % recovery error (all images) against seconds per image, log time axis."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    idx = {(r["method"], r["metric"], r["subset"]): r for r in result.rows()}
    fig, ax = plt.subplots(figsize=(8.0, 5.5), dpi=110)
    for mr in result.methods:
        row = idx.get((mr.spec.name, "recovery", "all"))
        if row is None:
            continue
        t = max(mr.runtime_s, 1e-6)
        med, worst = float(row["median"]), float(row["worst25"])
        ax.plot([t, t], [med, worst], color="0.8", lw=1, zorder=1)
        ax.scatter([t], [med], marker="o", color="tab:blue", zorder=2)
        ax.scatter([t], [worst], marker="^", color="tab:red", zorder=2)
        ax.annotate(mr.spec.label, (t, med), textcoords="offset points", xytext=(4, 4), fontsize=8)
    ax.scatter([], [], marker="o", color="tab:blue", label="median")
    ax.scatter([], [], marker="^", color="tab:red", label="worst 25 %")
    ax.set_xscale("log")
    ax.set_xlabel("run time per image (s, log scale)")
    ax.set_ylabel("recovery angular error (degrees)")
    ax.set_title(f"Error against run time: {result.dataset.name} ({len(result.images)} images)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="best")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", metadata={"Software": None})
    plt.close(fig)


def write_reports(result: BenchmarkResult, out: str | Path | None = None) -> dict[str, Path]:
    """Write the four report files under ``out`` atomically; return their paths.

    ``out`` defaults to :func:`ccnord_usd.report.folders.reports_folder` of the result's renders
    (``DATASET/reports`` for the default backend, ``DATASET/reports/<backend>/`` otherwise).
    """
    from ccnord_usd.report.folders import reports_folder

    out = reports_folder(result.dataset, result.backend) if out is None else Path(out)
    paths = {
        "csv": out / "benchmark.csv",
        "markdown": out / "benchmark.md",
        "plot": out / "error_vs_runtime.png",
        "per_image": out / "per_image.csv",
    }
    atomic_write_text(paths["csv"], benchmark_csv(result))
    atomic_write_text(paths["per_image"], per_image_csv(result))
    atomic_write_text(paths["markdown"], benchmark_markdown(result))
    if any(mr.pixel_errors for mr in result.methods):  # issue 14: multi-light datasets only
        paths["per_pixel"] = out / "per_pixel.csv"
        atomic_write_text(paths["per_pixel"], pixelwise.pixelwise_csv(result))
    write_plot(result, paths["plot"])
    result.reports = paths
    return paths
