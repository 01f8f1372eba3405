"""CPU per scene of reading a generated stage (render_backends.usd_scene.read_scene), before and after
the per-process asset cache (render_backends/asset_cache.py).

Three readers run in one process, interleaved scene by scene (the order alternates every repeat),
timed with ``time.process_time`` (CPU of this process, so other jobs on a shared machine count less):

* ``baseline``: revision ``--baseline``'s reader with that revision's VTK texture cache, as its VTK
  backend read stages (textures decoded once per backend, meshes read and triangulated per scene);
* ``uncached``: today's reader with ``cache=False`` (every texture decoded and every mesh read per
  scene: what the other backends did before);
* ``today``: today's reader with the process's asset cache (textures and local mesh arrays shared).

Every scene is read once by each reader first (cold, reported apart), so the repeats show the
steady state of a long run, whose scenes share ``assets/textures`` and ``assets/meshes``.  The
three readers' scene data are compared bit for bit (positions, normals, st, texture pixels).

Run::

    .venv/bin/python bench/bench_stage_read.py                       # 8 generated scenes, 5 repeats
    .venv/bin/python bench/bench_stage_read.py --dataset DIR --scenes 20 --repeats 7 --json out.json

Reports median, min and max over repeats of the mean CPU ms per scene, and the machine.
"""

from __future__ import annotations

import argparse
import importlib.util
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

#: The last revision before the asset cache.
DEFAULT_BASELINE = "451b07c~1"


def _module_from_rev(rev: str, path: str, name: str, work: Path):
    """Import ``path`` as it was at git revision ``rev``, as module ``name``."""
    src = subprocess.run(["git", "-C", str(REPO), "show", f"{rev}:{path}"], check=True, capture_output=True, text=True).stdout
    target = work / f"{name}.py"
    target.write_text(src)
    spec = importlib.util.spec_from_file_location(name, target)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def _same(a, b) -> bool:
    """Whether two SceneData have bit-identical mesh arrays and texture pixels."""
    if [m.path for m in a.meshes] != [m.path for m in b.meshes]:
        return False
    for x, y in zip(a.meshes, b.meshes):
        for name in ("positions", "normals", "st"):
            u, v = getattr(x, name), getattr(y, name)
            if (u is None) != (v is None) or (u is not None and (u.dtype != v.dtype or u.tobytes() != v.tobytes())):
                return False
        tu, tv = x.material.texture, y.material.texture
        if (tu is None) != (tv is None) or (tu is not None and tu.pixels.tobytes() != tv.pixels.tobytes()):
            return False
    return True


def _stats(values: list[float]) -> dict[str, float]:
    return {"median": round(statistics.median(values), 3), "min": round(min(values), 3), "max": round(max(values), 3)}


def main(argv: list[str] | None = None) -> int:
    from bench._machine import write_report

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dataset", type=Path, help="generated dataset folder (default: generate --scenes into a temporary folder)")
    ap.add_argument("--scenes", type=int, default=8)
    ap.add_argument("--seed", type=int, default=2024)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--variant", default="canonical")
    ap.add_argument("--baseline", default=DEFAULT_BASELINE, metavar="REV")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)

    with tempfile.TemporaryDirectory(prefix="bench_stage_read_") as tmp:
        work = Path(tmp)
        dataset = args.dataset
        if dataset is None:
            dataset = work / "ds"
            subprocess.run([sys.executable, "-m", "ccnord_usd", "generate", str(dataset), "--scenes", str(args.scenes),
                            "--seed", str(args.seed), "-q"], check=True, cwd=REPO)
            time.sleep(2.1)  # files younger than asset_cache.SETTLE_NS are read but not cached
        stages = sorted((dataset / "stages").glob("scene_*.usda"))[: args.scenes]
        if not stages:
            print(f"{dataset}: no stages/scene_*.usda", file=sys.stderr)
            return 2
        from render_backends import usd_scene

        base_reader = _module_from_rev(args.baseline, "render_backends/usd_scene.py", "baseline_usd_scene", work)
        base_backend = _module_from_rev(args.baseline, "render_backends/vtk_backend/backend.py", "baseline_vtk_backend", work)
        base_textures = base_backend._TextureCache(base_backend.TEXTURE_CACHE_BYTES)
        readers = {
            "baseline": lambda s: base_reader.read_scene(s, args.variant, texture_loader=base_textures.load),
            "uncached": lambda s: usd_scene.read_scene(s, args.variant, cache=False),
            "today": lambda s: usd_scene.read_scene(s, args.variant),
        }
        cold = {name: 0.0 for name in readers}
        identical = True
        for s in stages:
            scenes = {}
            for name, read in readers.items():
                t = time.process_time()
                scenes[name] = read(s)
                cold[name] += time.process_time() - t
            identical &= _same(scenes["baseline"], scenes["today"]) and _same(scenes["baseline"], scenes["uncached"])
        per_scene: dict[str, list[float]] = {name: [] for name in readers}
        for rep in range(args.repeats):
            totals = {name: 0.0 for name in readers}
            order = list(readers) if rep % 2 == 0 else list(reversed(readers))
            for s in stages:
                for name in order:
                    t = time.process_time()
                    readers[name](s)
                    totals[name] += time.process_time() - t
            for name in readers:
                per_scene[name].append(1e3 * totals[name] / len(stages))
        ratio = [t / b for t, b in zip(per_scene["today"], per_scene["baseline"])]
        from render_backends.asset_cache import process_cache

        cache = process_cache()
        out = {
            "dataset": str(dataset) if args.dataset else f"generated: {args.scenes} scenes, seed {args.seed}",
            "scenes": len(stages), "repeats": args.repeats, "variant": args.variant, "baseline": args.baseline,
            "identical_scene_data": bool(identical),
            "cold_first_read_ms_per_scene": {n: round(1e3 * v / len(stages), 2) for n, v in cold.items()},
            "cpu_ms_per_scene": {n: _stats(v) for n, v in per_scene.items()},
            "today_over_baseline": _stats(ratio),
            "cache": {"entries": len(cache), "mbytes": round(cache.nbytes / 2**20, 2), "hits": cache.hits, "misses": cache.misses},
        }
        return write_report(out, args.json)


if __name__ == "__main__":
    raise SystemExit(main())
