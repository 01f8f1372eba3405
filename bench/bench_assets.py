"""Time procedural mesh and texture generation and PNG encoding.

Usage: ``.venv/bin/python bench/bench_assets.py [--repeats N] [--size PX]``

Prints, per kind, the median / min / max milliseconds of one call (single thread, warm), the
triangle count (meshes) or PNG size (textures), and the machine.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np

from ccnord_usd.scene.meshes import CLOSEUP_KINDS, INDOOR_KINDS, make_mesh, make_room_shell, make_surface
from ccnord_usd.scene.textures import TEXTURE_KINDS, encode_png, make_texture


def _time(fn, repeats: int) -> tuple[list[float], object]:
    result = fn(0)  # warm-up
    times = []
    for i in range(repeats):
        t0 = time.perf_counter()
        result = fn(i + 1)
        times.append((time.perf_counter() - t0) * 1e3)
    return times, result


def _row(name: str, times: list[float], extra: str) -> str:
    return f"{name:16s} median {np.median(times):7.2f}  min {min(times):7.2f}  max {max(times):7.2f} ms   {extra}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=30)
    parser.add_argument("--size", type=int, default=256)
    args = parser.parse_args()
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}")
    print("meshes (ms per make_mesh call, seeds vary):")
    all_mesh = []
    for kind in CLOSEUP_KINDS + INDOOR_KINDS:
        times, m = _time(lambda i, k=kind: make_mesh(k, np.random.default_rng(i)), args.repeats)
        all_mesh += times
        print("  " + _row(kind, times, f"{m.triangle_count} triangles"))
    times, _ = _time(lambda i: make_room_shell(4.0 + 0.01 * i, 5.0, 2.7), args.repeats)
    print("  " + _row("room_shell", times, "5 planes"))
    times, _ = _time(lambda i: make_surface(1.0 + 0.01 * i, 1.0), args.repeats)
    print("  " + _row("surface", times, "2 triangles"))
    print("  " + _row("ALL MESH KINDS", all_mesh, ""))
    print(f"textures ({args.size} px, ms per make_texture call) and PNG encoding:")
    all_tex, all_png = [], []
    for kind in TEXTURE_KINDS:
        times, img = _time(lambda i, k=kind: make_texture(k, np.random.default_rng(i), args.size), args.repeats)
        png_times, data = _time(lambda i, im=img: encode_png(im), args.repeats)
        all_tex += times
        all_png += png_times
        print("  " + _row(kind, times, f"png {np.median(png_times):5.2f} ms, {len(data)} bytes"))
    print("  " + _row("ALL TEXTURES", all_tex, ""))
    print("  " + _row("ALL PNG", all_png, ""))


if __name__ == "__main__":
    main()
