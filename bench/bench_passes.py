#!/usr/bin/env python
"""Cost of the intrinsic passes in VTK against the canonical render (issue 14 target: <= 0.5x).

For each of ``--scenes`` generated scenes (``ccnord generate``, default resolution 1400x965), the
canonical variant is rendered ``--repeats`` times with :meth:`VTKBackend.render` (default options:
supersampling 2, soft shadows) and the backend passes albedo + depth + normals + instance ids
(:func:`render_backends.vtk_backend.passes.render_passes`, the same options) as many times,
alternating, in one process after one warm-up of each (GL context, texture upload, shader
compilation).  Reported per kind: median, min and max wall seconds over all scenes and repeats,
the ratio of the medians, and the machine (CPU count, load average before and after).  The two
derived passes (shading, class) are numpy on the results and timed separately.

    .venv/bin/python bench/bench_passes.py [--scenes 2] [--repeats 5] [--resolution 1400x965] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--seed", type=int, default=2024)
    ap.add_argument("--resolution", default="1400x965")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    from ccnord_usd.dataset import generate_dataset
    from ccnord_usd.spec import spec_from_recipe
    from render_backends.base import RenderOptions
    from render_backends.passes import class_ids, instance_table, shading_from_canonical
    from render_backends.usd_scene import read_scene
    from render_backends.vtk_backend.backend import VTKBackend
    from render_backends.vtk_backend.passes import render_passes

    passes = ("albedo", "depth", "normals", "instance")  # the target's four (not the opt-in direct/indirect split)
    w, h = (int(v) for v in args.resolution.lower().split("x"))
    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="bench-passes-") as tmp:
        d = Path(tmp) / "ds"
        generate_dataset(d, spec_from_recipe(args.seed, args.scenes, resolution=(w, h)), quiet=True)
        stages = sorted((d / "stages").glob("scene_*.usda"))
        backend = VTKBackend()
        opts = RenderOptions()
        times: dict[str, list[float]] = {"canonical": [], "passes": [], "derived": []}
        per_step: list[dict] = []
        for stage in stages:
            backend.render(stage, "canonical", opts)  # warm-up
            render_passes(backend, stage, "canonical", opts, passes)
            rgb = read_scene(stage, "canonical").light.color
            table = instance_table(stage, "canonical")
            for _ in range(args.repeats):
                t0 = time.perf_counter()
                image = backend.render(stage, "canonical", opts)
                times["canonical"].append(time.perf_counter() - t0)
                t0 = time.perf_counter()
                p = render_passes(backend, stage, "canonical", opts, passes)
                times["passes"].append(time.perf_counter() - t0)
                per_step.append(dict(backend.last_timings))
                t0 = time.perf_counter()
                shading_from_canonical(image, rgb, p["albedo"])
                class_ids(p["instance"], table)
                times["derived"].append(time.perf_counter() - t0)
            assert image.shape == (h, w, 3) and p["depth"].shape == (h, w)
        backend.close()
    load_after = os.getloadavg()

    def stats(v: list[float]) -> dict[str, float]:
        return {"median": statistics.median(v), "min": min(v), "max": max(v), "n": len(v)}

    result = {
        "resolution": [w, h],
        "scenes": args.scenes,
        "repeats": args.repeats,
        "options": {"supersampling": opts.supersampling},
        "canonical_s": stats(times["canonical"]),
        "passes_s": stats(times["passes"]),
        "derived_s": stats(times["derived"]),
        "ratio_of_medians": statistics.median(times["passes"]) / statistics.median(times["canonical"]),
        "passes_steps_median_s": {k: statistics.median(float(s[k]) for s in per_step) for k in ("read_stage_s", "albedo_s", "geometry_s")},
        "passes": list(passes),
        "target": "passes <= 0.5 x canonical",
        "machine": {"cpus": os.cpu_count(), "platform": platform.platform(), "python": platform.python_version(),
                    "load_before": [round(x, 2) for x in load_before], "load_after": [round(x, 2) for x in load_after]},
    }
    result["target_met"] = result["ratio_of_medians"] <= 0.5
    text = json.dumps(result, indent=1, sort_keys=True)
    print(text)
    if args.json:
        Path(args.json).write_text(text + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
