"""Time the generator-0.2.0 textures and measure the near-neutral share of a texture pool.

Usage: ``.venv/bin/python bench/bench_textures_natural.py [--repeats N] [--size PX] [--pool N] [--seed S]``

Prints, per kind, the median / min / max wall-clock milliseconds of one ``make_natural_texture`` call
(warm, seeds vary, tones alternate) and its median CPU time (less affected by a loaded machine); then, for a pool of ``--pool`` textures built exactly as
``AssetPool.texture`` builds them (generator 0.2.0 and, for comparison, 0.1.0), the share of texels
that are near-neutral (CIELAB C*ab < 5 under the canonical white, the texel decoded from 8-bit sRGB),
per tone and weighted by the role shares of ``materials.pick_texture``; and the machine.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

import numpy as np

from _machine import machine_info
from ccnord_usd.scene import materials, reflectances as refl, textures, textures_natural as tn
from ccnord_usd.scene.pool import AssetPool
from ccnord_usd.spec import spec_from_recipe
from ccnord_usd.version import LEGACY_GENERATOR_VERSION


def _row(name: str, times: list[float], extra: str = "") -> str:
    return f"{name:18s} median {np.median(times):7.2f}  min {min(times):7.2f}  max {max(times):7.2f} ms   {extra}"


def _neutral_share(image: np.ndarray) -> float:
    lin = textures.srgb_decode(image.reshape(-1, 3) / 255.0)
    return float(np.mean(refl.chroma_ab(lin) < refl.NEAR_NEUTRAL_CHROMA))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--size", type=int, default=256)
    parser.add_argument("--pool", type=int, default=192)
    parser.add_argument("--seed", type=int, default=777)
    args = parser.parse_args()
    print(f"machine: {machine_info()}")
    refl.load_palette()
    print(f"textures ({args.size} px, ms per make_natural_texture call; wall clock, and this process's CPU time):")
    everything: list[float] = []
    all_cpu: list[float] = []
    for kind in tn.NATURAL_TEXTURE_KINDS:
        tn.make_natural_texture(kind, np.random.default_rng(0), args.size)  # warm-up
        times, cpu = [], []
        for i in range(args.repeats):
            t0, c0 = time.perf_counter(), time.process_time()
            tn.make_natural_texture(kind, np.random.default_rng(i + 1), args.size, tn.TONES[i % 2])
            times.append((time.perf_counter() - t0) * 1e3)
            cpu.append((time.process_time() - c0) * 1e3)
        everything += times
        all_cpu += cpu
        print("  " + _row(kind, times, f"CPU time median {np.median(cpu):6.2f} ms"))
    print("  " + _row("ALL KINDS", everything, f"CPU time median {np.median(all_cpu):6.2f} ms"))
    legacy, legacy_cpu = [], []
    for kind in textures.TEXTURE_KINDS:  # the same run, for comparison: generator 0.1.0's textures
        for i in range(args.repeats):
            t0, c0 = time.perf_counter(), time.process_time()
            textures.make_texture(kind, np.random.default_rng(i + 1), args.size)
            legacy.append((time.perf_counter() - t0) * 1e3)
            legacy_cpu.append((time.process_time() - c0) * 1e3)
    print("  " + _row("0.1.0 KINDS", legacy, f"CPU time median {np.median(legacy_cpu):6.2f} ms"))

    spec = replace(spec_from_recipe(args.seed, 1), texture_pool_size=args.pool, texture_size=args.size)
    for version in (spec.generator_version, LEGACY_GENERATOR_VERSION):
        pool = AssetPool(replace(spec, generator_version=version))
        t0 = time.perf_counter()
        shares = {t: _neutral_share(pool.texture(t)) for t in pool.texture_ids()}
        elapsed = time.perf_counter() - t0
        print(f"pool, generator {version}: {len(shares)} textures, {elapsed:.2f} s (with the measurement), "
              f"near-neutral texels {100 * np.mean(list(shares.values())):.1f} %")
        if version == LEGACY_GENERATOR_VERSION:
            continue
        for tone in tn.TONES:
            ids = [t for t in shares if pool.texture_plan(t)[1] == tone]
            print(f"  tone {tone:9s}: {len(ids):3d} textures, near-neutral texels {100 * np.mean([shares[t] for t in ids]):.1f} %")
        rng = np.random.default_rng(args.seed)
        for role in materials.ROLES:
            picks = [materials.pick_texture(rng, pool, role) for _ in range(2000)]
            print(f"  role {role:15s}: near-neutral texels {100 * np.mean([shares[t] for t in picks]):.1f} % of its surfaces' texels")


if __name__ == "__main__":
    main()
