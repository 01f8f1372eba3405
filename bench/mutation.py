"""Mutation testing of the numeric core with mutmut (issue 16).

Usage::

    .venv/bin/python bench/mutation.py ccnord_usd/constancy/metrics.py [MODULE ...]
    .venv/bin/python bench/mutation.py --all          # every module in MODULE_TESTS (slow: hours on 2 cores)
    .venv/bin/python bench/mutation.py --report-only  # rewrite docs/mutation.md from the stored results

For each module it extracts the committed code and tests (``git archive HEAD``, or
``$CCNORD_MUTATION_COMMIT``) into a scratch folder
(``$CCNORD_MUTATION_DIR``, default ``/tmp/ccnord-mutation/<module>``), writes a ``setup.cfg``
``[mutmut]`` section that mutates only that module and selects only that module's own fast tests
(``MODULE_TESTS``), runs ``mutmut run`` there, reads ``mutmut results --all true`` and
``mutmut show`` for each survivor, and stores the verdicts in ``docs/mutation-results.json``.
``docs/mutation.md`` is then rewritten from all stored modules: per module the mutants killed,
survived and judged equivalent, each equivalent mutant explained in one line (``EQUIVALENT``).

Too slow for CI: run it on the modules a change touches.  After adding tests for survivors,
``--rerun-survivors MODULE`` runs only the stored entry's unkilled mutants again on the new commit (the
module's source must be unchanged since the stored commit, so names and diffs are the same) and merges;
``--out FILE`` writes the new entries to FILE instead (a run beside another one), ``--merge FILE`` merges them.

Why mutmut (3.x) and not cosmic-ray: mutmut 3 compiles every mutant of a file into one copy of the
module ("trampolines") and forks one already-imported pytest process per mutant, running only the
tests that reached the mutated function. On this 2-core machine that is seconds per mutant instead
of a fresh interpreter with numpy/scipy/USD imports per mutant (cosmic-ray's model).

An equivalent mutant is keyed by its mutmut name *and* a fragment of its diff: if the source moves
and the name now denotes another mutation, the note no longer applies and the mutant counts as a
survivor again (listed as such) until someone judges it anew.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
MUTMUT = Path(sys.executable).with_name("mutmut")
RESULTS = REPO / "docs" / "mutation-results.json"
REPORT = REPO / "docs" / "mutation.md"

# Each module and its own fast tests (node ids allowed). Keep these in-process and quick: mutmut runs
# the tests that reached a mutated function once per mutant.
_REFERENCE = [f"tests/test_constancy_reference.py::test_port_matches_authors_code[{m}-clean]"
              for m in ("grayness_index", "msgp")]
_NO_RENDER = ["--deselect", "tests/test_constancy_methods.py::test_every_method_recovers_the_light_of_a_rendered_gray_scene"]
MODULE_TESTS: dict[str, list[str]] = {
    "ccnord_usd/constancy/metrics.py": [
        "tests/test_constancy_metrics.py",
        "tests/test_constancy_shared_work.py::test_counted_pixels_once_per_scene_give_the_same_reference"],
    "ccnord_usd/constancy/statistics.py": ["tests/test_constancy_metrics.py"],
    "ccnord_usd/constancy/ciede2000.py": ["tests/test_constancy_ciede2000.py"],
    "ccnord_usd/render/relight.py": [
        "tests/test_render_pipeline.py::test_relight_is_canonical_times_colour_and_refuses_black_base",
        "tests/test_render_pipeline.py::test_relight_divides_by_a_non_white_canonical_light",
        "tests/test_render_pipeline.py::test_relight_handles_black_nan_and_huge_input",
        "tests/test_render_pipeline.py::test_derive_variant_is_relight_then_noise_and_the_probe_hashes_it",
        "tests/test_render_pipeline.py::test_read_light_color_from_a_stage",
        "tests/test_render_pipeline.py::test_relight_output_is_float32_and_messages_name_the_stage",
    ],
    "ccnord_usd/render/noise.py": [
        "tests/test_render_pipeline.py::test_noise_statistics_match_the_stated_variance",
        "tests/test_render_pipeline.py::test_noise_is_the_same_for_any_thread_count",
        "tests/test_render_pipeline.py::test_noise_blocks_are_independent_and_gaussian",
        "tests/test_render_pipeline.py::test_add_noise_model_by_hand",
        "tests/test_render_pipeline.py::test_read_noise_from_a_stage",
        "tests/test_render_pipeline.py::test_read_noise_with_a_blocked_value_names_it",
    ],
    "ccnord_usd/illuminants/colorimetry.py": ["tests/test_illuminants_colorimetry.py"],
    "ccnord_usd/illuminants/clustering.py": ["tests/test_illuminants_clustering.py"],
    # mapped, not yet run (see docs/mutation.md): the method ports and the modules under change
    # the method ports: their in-process tests (the VTK-rendered scene costs ~7 s per mutant and checks
    # every method only to 0.5 deg: deselected here)
    **{f"ccnord_usd/constancy/methods/{m}.py": ["tests/test_constancy_methods.py", *_NO_RENDER]
       for m in ("gray_world", "shades_of_gray", "general", "gray_edge", "weighted_gray_edge",
                 "pca", "lsrs", "bb_cc", "docc")},
    "ccnord_usd/constancy/methods/_derivatives.py": [
        "tests/test_constancy_methods.py", *_NO_RENDER,
        "tests/test_constancy_shared_work.py::test_derivative_planes_equal_gaussian_derivative_per_channel"],
    # the banded correlation against scipy's own (bit for bit), and the allocator setting (real glibc)
    "ccnord_usd/constancy/methods/_correlate.py": ["tests/test_constancy_correlate.py"],
    "ccnord_usd/constancy/_memory.py": ["tests/test_constancy_memory.py"],
    # the gray-pixel ports also against their authors' code (the stored Octave estimates; the clean images,
    # a few seconds per mutant)
    **{f"ccnord_usd/constancy/methods/{m}.py": ["tests/test_constancy_gray_pixels.py", "tests/test_constancy_methods.py",
                                               *_NO_RENDER, *_REFERENCE]
       for m in ("grayness_index", "msgp", "_grayness")},
    # the shared helpers of every port: their own tests and the quick shared-work ones (every method test reaches
    # these helpers, so with the method tests each mutant costs the whole method suite: ~1 h on 2 loaded cores)
    "ccnord_usd/constancy/_image.py": ["tests/test_constancy_image.py",
                                       *(f"tests/test_constancy_shared_work.py::test_{t}" for t in (
                                           "parameters_are_part_of_the_key",
                                           "cached_arrays_are_read_only_and_only_for_that_image",
                                           "a_writeable_image_shares_nothing"))],
    # the in-process tests (the CLI ones run in subprocesses, which mutmut's per-test selection cannot see)
    "ccnord_usd/constancy/benchmark.py": [*(f"tests/test_constancy_benchmark.py::test_{t}" for t in (
        "exact_methods_on_scaled_canonical_images", "learning_baselines_are_cross_fitted_on_cluster_images",
        "plugin_by_module_function_string", "image_with_nan_is_an_input_error",
        "shared_per_image_work_gives_the_numbers_of_the_metric_functions",
        "learning_baselines_are_fit_on_other_scenes_cluster_lights_only", "reports_in_process_every_column_by_hand",
        "learned_baselines_folds_and_notes", "sample_quotas_by_largest_remainder_and_its_description",
        "ground_truth_and_dataset_errors_in_process", "a_failing_plugin_is_an_input_error_and_images_are_read_only",
        "reports_of_a_sample_without_noisy_images_or_learned_methods", "a_plugin_input_error_passes_through_unchanged",
        "sample_draws_by_the_documented_stream", "report_files_have_a_fixed_format",
        "a_dataset_rendered_again_is_read_again_and_other_backends_are_read",
        "a_derived_image_with_nan_is_named_by_its_stored_source",
        "run_times_are_durations_and_the_sample_seed_defaults_to_0",
        "learned_baselines_records_training_and_ciede2000_against_the_canonical")),
        # multi-light scoring, reader versions, executor, run-time bookkeeping (synthetic datasets, seconds)
        "tests/test_constancy_benchmark_paths.py"],
    # in-process tests on one-scene datasets (seconds per mutant; the CLI and 6-scene tests cost minutes)
    "ccnord_usd/verify.py": [
        *(f"tests/test_dataset.py::test_{t}" for t in (
            "verify_checks_every_recorded_file_and_the_manifest", "verify_names_a_file_the_manifest_does_not_know",
            "verify_notes_dependency_versions_that_differ", "verify_refuses_a_malformed_spec_naming_the_manifest",
            "verify_regenerates_in_a_temporary_folder_and_removes_orphans")),
        *(f"tests/test_reader.py::test_verify_renders_{t}" for t in (
            "counts_each_image_the_ground_truth_each_scene_and_each_derived_variant",
            "a_changed_or_missing_canonical_and_what_follows", "the_ground_truth_file_missing_or_changed",
            "a_forged_row_against_its_stage_and_its_probe", "derived_rows_and_manifest_entries_that_do_not_match",
            "rows_whose_stage_is_gone_or_unreadable")),
    ],
    "ccnord_usd/manifest.py": [
        *(f"tests/test_dataset.py::test_{t}" for t in (
            "manifest_text_is_canonical_and_load_refuses_bad_manifests",
            "record_renders_adds_one_backend_and_keeps_the_rest", "dependency_versions_are_the_installed_ones",
            "verify_checks_every_recorded_file_and_the_manifest", "verify_notes_dependency_versions_that_differ")),
    ],
}

# mutant name -> (fragment of its diff that must still be there, one-line reason it is equivalent)
EQUIVALENT: dict[str, tuple[str, str]] = {
    'ccnord_usd.illuminants.colorimetry.x_into_rendering_gamut__mutmut_32': ('0.0), 1.0)',
        'unmapped rows take the max-normalised input (np.where(mapped, out, n)): their `a` is never used'),
    'ccnord_usd.illuminants.colorimetry.x_into_rendering_gamut__mutmut_34': ('(n + a) * (1.0 + a)',
        'the mixed triplet is max-normalised right after, so a positive scalar denominator cancels'),
    'ccnord_usd.illuminants.colorimetry.x_into_rendering_gamut__mutmut_37': ('(2.0 + a)',
        'the mixed triplet is max-normalised right after, so a positive scalar denominator cancels'),
    'ccnord_usd.illuminants.colorimetry.x_XYZ_to_rgb__mutmut_2': ('dtype=None',
        'matmul with the float64 matrix promotes any input to float64 at the same values'),
    'ccnord_usd.illuminants.colorimetry.x_XYZ_to_rgb__mutmut_4': ('np.asarray(XYZ, )',
        'matmul with the float64 matrix promotes any input to float64 at the same values'),
    'ccnord_usd.illuminants.colorimetry.x_rgb_to_XYZ__mutmut_2': ('dtype=None',
        'matmul with the float64 matrix promotes any input to float64 at the same values'),
    'ccnord_usd.illuminants.colorimetry.x_rgb_to_XYZ__mutmut_4': ('np.asarray(rgb, )',
        'matmul with the float64 matrix promotes any input to float64 at the same values'),
    'ccnord_usd.illuminants.colorimetry.x_uv_to_CCT_Duv__mutmut_13': ('reshape(-2, 2)',
        "numpy 2.4 reads any negative reshape size as 'infer' (same as -1)"),
    'ccnord_usd.illuminants.colorimetry.x_uv_to_CCT_Duv__mutmut_19': ('all(axis=+1)',
        'pts is (n, 2): axis +1 and axis -1 are the same axis'),
    'ccnord_usd.constancy.metrics.x_von_kries_correct__mutmut_3': ('dtype=None',
        'the image is divided by the float64 floored estimate right after: any input dtype is promoted to float64 at the same values'),
    'ccnord_usd.constancy.metrics.x_von_kries_correct__mutmut_5': ('np.asarray(image, )',
        'the image is divided by the float64 floored estimate right after: any input dtype is promoted to float64 at the same values'),
    'ccnord_usd.constancy.metrics.x_reference_for__mutmut_57': ('refimg, None)',
        'rec709_luminance casts to float64, which turns None into NaN; those pixels are only read through the `finite` mask'),
    'ccnord_usd.render.relight.x_derivation_probe__mutmut_5': ('dtype=None',
        'the probe k/120 then comes out float64 and is rounded to float32 by relight: for these 120 values that equals the float32 quotient (no double-rounding case), so the hash is the same'),
    'ccnord_usd.render.relight.x_derivation_probe__mutmut_7': ('np.arange(int(np.prod(PROBE_SHAPE)), )',
        'the probe k/120 then comes out float64 and is rounded to float32 by relight: for these 120 values that equals the float32 quotient (no double-rounding case), so the hash is the same'),
    'ccnord_usd.render.relight.x_read_light_color__mutmut_10': ('value is None',
        "a UsdLux light's colour attribute has the schema fallback (1, 1, 1): Get() never returns None, the branch cannot run"),
    'ccnord_usd.render.relight.x_read_light_color__mutmut_12': ('value is None',
        "a UsdLux light's colour attribute has the schema fallback (1, 1, 1): Get() never returns None, the branch cannot run"),
    'ccnord_usd.render.relight.x_read_light_color__mutmut_13': ('value is None',
        "a UsdLux light's colour attribute has the schema fallback (1, 1, 1): Get() never returns None, the branch cannot run"),
    'ccnord_usd.render.relight.x_read_light_color__mutmut_14': ('value is None',
        "a UsdLux light's colour attribute has the schema fallback (1, 1, 1): Get() never returns None, the branch cannot run"),
    'ccnord_usd.render.relight.x_relight_ratio__mutmut_4': ('dtype=None',
        'colours are tuples of Python floats, which numpy reads as float64 anyway'),
    'ccnord_usd.render.relight.x_relight_ratio__mutmut_6': ('np.asarray(base_rgb, )',
        'colours are tuples of Python floats, which numpy reads as float64 anyway'),
    'ccnord_usd.render.relight.x_relight_ratio__mutmut_9': ('dtype=None',
        'colours are tuples of Python floats, which numpy reads as float64 anyway'),
    'ccnord_usd.render.relight.x_relight_ratio__mutmut_11': ('np.asarray(target_rgb, )',
        'colours are tuples of Python floats, which numpy reads as float64 anyway'),
    'ccnord_usd.render.relight.x_derive_variant__mutmut_4': ('dtype=None',
        'relight already returns float32 (C-contiguous: a new product array)'),
    'ccnord_usd.render.relight.x_derive_variant__mutmut_6': ('relight(canonical, base_rgb, target_rgb, where), )',
        'relight already returns float32 (C-contiguous: a new product array)'),
    'ccnord_usd.render.relight.x_derive_variant__mutmut_17': ('noise_variance >= 0.0',
        'add_noise with variance 0 returns a copy of the image: the same bits'),
    'ccnord_usd.illuminants.clustering.x__canonical_order__mutmut_13': ('np.where(None, 0.0, cct)',
        "undefined rows are ordered by the `undefined` key first, so their primary value is never compared with a defined one's; among themselves NaN ties like 0"),
    'ccnord_usd.illuminants.clustering.x__canonical_order__mutmut_19': ('np.where(undefined, 1.0, cct)',
        'undefined rows are ordered by the `undefined` key first; a constant primary among them ties like 0'),
    'ccnord_usd.illuminants.clustering.x__canonical_order__mutmut_29': ('-uv[:, 0], 1.0)',
        'the secondary key of defined rows is a constant either way (0 or 1): they are ordered by CCT'),
    'ccnord_usd.illuminants.clustering.x_cluster_statistics__mutmut_33': ('n >= 1',
        'one member: the Mahalanobis distance of the centroid itself is 0, as the else branch'),
    'ccnord_usd.illuminants.clustering.x_kmeans_rg__mutmut_38': ('dtype=None',
        'the labels are re-indexed through an int64 array (new_label[labels]) before they are returned'),
    'ccnord_usd.illuminants.clustering.x_kmeans_rg__mutmut_40': ('np.asarray(km.labels_, )',
        'the labels are re-indexed through an int64 array (new_label[labels]) before they are returned'),
    'ccnord_usd.illuminants.clustering.x_rg_to_l1__mutmut_15': ('rg[..., 1:3]',
        'rg has 2 columns: 1:3 and 1:2 are the same slice'),
    'ccnord_usd.render.noise.x__draw_into__mutmut_29': ('NOISE_THREADS > 2',
        'the threaded and the serial path give the same bits (the field is defined per row block; tested for 1, 2, 3 threads)'),
    'ccnord_usd.constancy.metrics.x_delta_e_corrected__mutmut_18': ('dtype=None',
        'the next operation divides by a float64 array, so any input dtype is promoted to float64 at the same values'),
    'ccnord_usd.constancy.metrics.x_delta_e_corrected__mutmut_20': ('np.asarray(image, )',
        'the next operation divides by a float64 array, so any input dtype is promoted to float64 at the same values'),
    'ccnord_usd.constancy.metrics.x_delta_e_corrected__mutmut_22': ('reshape(-2, 3)',
        "numpy 2.4 reads any negative reshape size as 'infer' (same as -1)"),
    'ccnord_usd.constancy.metrics.x_reference_for__mutmut_3': ('dtype=None',
        'the next operation divides by a float64 array, so any input dtype is promoted to float64 at the same values (and rec709_luminance casts to float64)'),
    'ccnord_usd.constancy.metrics.x_reference_for__mutmut_5': ('np.asarray(image, )',
        'the next operation divides by a float64 array, so any input dtype is promoted to float64 at the same values (and rec709_luminance casts to float64)'),
    'ccnord_usd.constancy.metrics.x_reference_for__mutmut_27': ('dtype=None',
        'the canonical is only read by isfinite and rec709_luminance, which casts to float64'),
    'ccnord_usd.constancy.metrics.x_reference_for__mutmut_29': ('np.asarray(canonical, )',
        'the canonical is only read by isfinite and rec709_luminance, which casts to float64'),
    'ccnord_usd.constancy.metrics.x_reference_for__mutmut_19': ('reshape(-2, 3)',
        "numpy 2.4 reads any negative reshape size as 'infer' (same as -1)"),
    'ccnord_usd.constancy.metrics.x_reference_for__mutmut_38': ('reshape(-2, 3)',
        "numpy 2.4 reads any negative reshape size as 'infer' (same as -1)"),
    'ccnord_usd.constancy.metrics.x_reference_for__mutmut_61': ('refimg, 1.0)',
        'the luminance of non-finite pixels is only ever read through the `finite` mask'),
    'ccnord_usd.constancy.metrics.x_reference_for__mutmut_66': ('or True',
        'when top <= 0 no pixel exceeds 1e-3 * top (>= top >= every pixel), so the empty-mask fallback counts every finite pixel, as the else branch'),
    'ccnord_usd.constancy.metrics.x_reference_for__mutmut_70': ('top >= 0',
        'top == 0: no pixel has ref_y > 0, the empty-mask fallback counts every finite pixel, as the else branch'),
    'ccnord_usd.constancy.metrics.x_reference_for__mutmut_73': ('counted = None',
        'unreachable: with top > 0 the brightest pixel itself passes ref_y > 1e-3 top, so the mask is never empty'),
    'ccnord_usd.constancy.metrics.x_reproduction_angular_error__mutmut_8': ('w * w.max',
        'a positive per-row scale: the angle is scale-invariant (w <= 1e6, squares far from overflow)'),
    'ccnord_usd.constancy.metrics.x_reproduction_angular_error__mutmut_9': ('axis=None',
        'a positive global scale: the angle is scale-invariant'),
    'ccnord_usd.constancy.metrics.x_reproduction_angular_error__mutmut_11': ('w.max(keepdims=True)',
        'a positive global scale: the angle is scale-invariant'),
    'ccnord_usd.constancy.metrics.x__scaled_estimate__mutmut_35': ('np.where(zero, 2.0, m)',
        'the divisor of all-zero rows, whose quotient is replaced by 1.0 right after'),
    'ccnord_usd.constancy.ciede2000.x_delta_e_ciede2000__mutmut_34': ('reshape(-2, 3)',
        "numpy 2.4 reads any negative reshape size as 'infer' (same as -1)"),
    'ccnord_usd.constancy.ciede2000.x_delta_e_ciede2000__mutmut_46': ('reshape(-2, 3)',
        "numpy 2.4 reads any negative reshape size as 'infer' (same as -1)"),
    'ccnord_usd.constancy.ciede2000.x_delta_e_ciede2000__mutmut_59': ('stop = None',
        'each chunk then runs to the end and the next chunk overwrites the overlap with the same values: only slower'),
    'ccnord_usd.constancy.ciede2000.x__ciede2000_planes__mutmut_57': ('dot > 0.0',
        'at d = 0 both forms equal 2P (x^2 = P^2 - d^2 = P^2)'),
    'ccnord_usd.constancy.ciede2000.x__ciede2000_planes__mutmut_157': ('(c1 == 0.0) | (c2 == 0.0)',
        "with one colour achromatic dH' = 0, so h_bar only enters S_H (divides 0) and R_T (multiplies dH' = 0)"),
    'ccnord_usd.constancy.ciede2000.x__ciede2000_planes__mutmut_163': ('mc[grey] = 2.0',
        'only the direction of (mc, ms) is used: (2, 0) and (1, 0) both give h_bar = 0'),
    'ccnord_usd.constancy.ciede2000.x__ciede2000_planes__mutmut_167': ('prod >= 0.0',
        "prod = 0 means an achromatic colour, whose a'b' vector is 0, so dot = 0 is not < 0"),
    'ccnord_usd.constancy.ciede2000.x__ciede2000_planes__mutmut_169': ('dot <= 0.0',
        "cross = 0 and dot = 0 together need a zero a'b' vector, i.e. prod = 0"),
    'ccnord_usd.constancy.ciede2000.x__ciede2000_planes__mutmut_170': ('dot < 1.0',
        "parallel same-direction hues then take the textbook path, which gives dh' = 0 and h_bar' = h' too (to the last bit of cos/sin)"),
    'ccnord_usd.constancy.ciede2000.x__hue_deg__mutmut_12': ('= None',
        '_hue_deg is only called for exactly opposite chromatic hues (prod > 0): a = b = 0 never occurs'),
    'ccnord_usd.constancy.ciede2000.x__hue_deg__mutmut_15': ('(a == 1) & (b == 0)',
        '(a, b) = (1, 0) has hue 0 anyway; a = b = 0 never occurs there'),
    'ccnord_usd.constancy.ciede2000.x__hue_deg__mutmut_18': ('= 1.0',
        '_hue_deg is only called for exactly opposite chromatic hues (prod > 0): a = b = 0 never occurs'),
    'ccnord_usd.constancy.ciede2000.x__opposite_fix__mutmut_14': ('/ np.sin',
        "dh' = +-180 exactly, sin(dh'/2) = +-1: dividing equals multiplying"),
    'ccnord_usd.constancy.ciede2000.x_linear_rec709_to_lab__mutmut_3': ('dtype=None',
        'matmul with the float64 matrix promotes any input to float64 at the same values'),
    'ccnord_usd.constancy.ciede2000.x_linear_rec709_to_lab__mutmut_5': ('np.asarray(rgb, )',
        'matmul with the float64 matrix promotes any input to float64 at the same values'),
    'ccnord_usd.constancy.ciede2000.x_linear_rec709_to_lab__mutmut_8': ('xyz >= _EPSILON',
        "CIE's f is continuous at epsilon: both branches give 6/29 there"),
    'ccnord_usd.constancy.ciede2000.x_rec709_luminance__mutmut_2': ('dtype=None',
        'matmul with the float64 row promotes any input to float64 at the same values'),
    'ccnord_usd.constancy.ciede2000.x_rec709_luminance__mutmut_4': ('np.asarray(rgb, )',
        'matmul with the float64 row promotes any input to float64 at the same values'),
    'ccnord_usd.constancy.ciede2000.x__ciede2000_planes__mutmut_113': ('np.where',
        "positive weights on parallel a'b' hue vectors leave the direction of their sum (all that is used) unchanged; an achromatic colour's vector is 0 whatever its weight"),
    'ccnord_usd.constancy.ciede2000.x__ciede2000_planes__mutmut_115': ('np.where',
        "positive weights on parallel a'b' hue vectors leave the direction of their sum (all that is used) unchanged; an achromatic colour's vector is 0 whatever its weight"),
    'ccnord_usd.constancy.ciede2000.x__ciede2000_planes__mutmut_116': ('np.where',
        "positive weights on parallel a'b' hue vectors leave the direction of their sum (all that is used) unchanged; an achromatic colour's vector is 0 whatever its weight"),
    'ccnord_usd.constancy.ciede2000.x__ciede2000_planes__mutmut_117': ('np.where',
        "positive weights on parallel a'b' hue vectors leave the direction of their sum (all that is used) unchanged; an achromatic colour's vector is 0 whatever its weight"),
    'ccnord_usd.constancy.ciede2000.x__ciede2000_planes__mutmut_124': ('np.where',
        "positive weights on parallel a'b' hue vectors leave the direction of their sum (all that is used) unchanged; an achromatic colour's vector is 0 whatever its weight"),
    'ccnord_usd.constancy.ciede2000.x__ciede2000_planes__mutmut_125': ('np.where',
        "positive weights on parallel a'b' hue vectors leave the direction of their sum (all that is used) unchanged; an achromatic colour's vector is 0 whatever its weight"),
    'ccnord_usd.constancy.ciede2000.x__ciede2000_planes__mutmut_126': ('np.where',
        "positive weights on parallel a'b' hue vectors leave the direction of their sum (all that is used) unchanged; an achromatic colour's vector is 0 whatever its weight"),
    'ccnord_usd.constancy.ciede2000.x__ciede2000_planes__mutmut_134': ('np.where',
        "positive weights on parallel a'b' hue vectors leave the direction of their sum (all that is used) unchanged; an achromatic colour's vector is 0 whatever its weight"),
    'ccnord_usd.constancy.ciede2000.x__ciede2000_planes__mutmut_136': ('np.where',
        "positive weights on parallel a'b' hue vectors leave the direction of their sum (all that is used) unchanged; an achromatic colour's vector is 0 whatever its weight"),
    'ccnord_usd.constancy.ciede2000.x__ciede2000_planes__mutmut_137': ('np.where',
        "positive weights on parallel a'b' hue vectors leave the direction of their sum (all that is used) unchanged; an achromatic colour's vector is 0 whatever its weight"),
    'ccnord_usd.constancy.ciede2000.x__ciede2000_planes__mutmut_138': ('np.where',
        "positive weights on parallel a'b' hue vectors leave the direction of their sum (all that is used) unchanged; an achromatic colour's vector is 0 whatever its weight"),
    'ccnord_usd.constancy.ciede2000.x__ciede2000_planes__mutmut_145': ('np.where',
        "positive weights on parallel a'b' hue vectors leave the direction of their sum (all that is used) unchanged; an achromatic colour's vector is 0 whatever its weight"),
    'ccnord_usd.constancy.ciede2000.x__ciede2000_planes__mutmut_146': ('np.where',
        "positive weights on parallel a'b' hue vectors leave the direction of their sum (all that is used) unchanged; an achromatic colour's vector is 0 whatever its weight"),
    'ccnord_usd.constancy.ciede2000.x__ciede2000_planes__mutmut_147': ('np.where',
        "positive weights on parallel a'b' hue vectors leave the direction of their sum (all that is used) unchanged; an achromatic colour's vector is 0 whatever its weight"),
}

# Judged on commit 54cfa981f0dd (ciede2000.py and metrics.py after the fused float32 CIEDE2000, issue 9).
_C = "ccnord_usd.constancy.ciede2000.x_"
_B = "ccnord_usd.constancy.benchmark."
_M = "ccnord_usd.constancy.metrics.x_"
_WEIGHT = ("u1/u2 weight each unit a'b' hue vector in this branch (cross = 0: parallel hues or an achromatic colour; "
           "exactly opposite ones are overwritten by _opposite_fix): any positive weight leaves the direction of "
           "their sum (all that is used) unchanged, and an achromatic colour's vector is 0 whatever its weight")
_PERIOD = "hb enters only through cos/sin: (hs + 360)/2 and (hs - 360)/2 differ by exactly 360 deg (same mean hue to round-off)"
_FILL = "the fill value lands only on non-finite pixels, which `finite` then excludes from top, counted and everything after"
EQUIVALENT.update({
    **{f"{_C}_check_pixels__mutmut_{k}": ("m = np.asarray(matrix", "the matrix is cast to dtype on return: the "
                                           "intermediate dtype (float64 or the caller's) holds the same values")
       for k in (12, 14)},
    **{f"{_C}_check_pixels__mutmut_{k}": ("px.astype(dtype", "the pixels are only read (every chunk's Lab is a new "
                                           "array): a copy or a view give the same values") for k in (20, 22, 23)},
    f"{_C}_ciede2000_planes__mutmut_51": ("(dot >= 0.0).astype(None)", "m is 0 or 1 exactly: products with it and the "
                                          "float32 subtraction computed in float64 round to the same float32 values"),
    f"{_C}_ciede2000_planes__mutmut_52": ("(dot > 0.0)", "at d = 0 both forms equal 2P (x^2 = P^2 - d^2 = P^2), to round-off"),
    f"{_C}_ciede2000_planes__mutmut_65": ("np.finfo(None).tiny", "the floor only acts where P + |d| = 0 (an achromatic "
                                          "colour), where cross = 0 makes the product 0 with any positive floor"),
    **{f"{_C}_ciede2000_planes__mutmut_{k}": ("u1 = np.where", _WEIGHT) for k in (118, 120, 121, 122, 129, 130, 131)},
    **{f"{_C}_ciede2000_planes__mutmut_{k}": ("u2 = np.where", _WEIGHT) for k in (139, 141, 142, 143, 150, 151, 152)},
    f"{_C}_ciede2000_planes__mutmut_162": ("(c1 == 0.0) | (c2 == 0.0)", "with one colour achromatic dH' = 0, so h_bar "
                                           "only enters S_H (divides 0) and R_T (multiplies dH' = 0)"),
    f"{_C}_ciede2000_planes__mutmut_168": ("mc[grey] = 2.0", "only the direction of (mc, ms) is used: (2, 0) and (1, 0) "
                                           "both give h_bar = 0"),
    f"{_C}_ciede2000_planes__mutmut_172": ("(prod >= 0.0)", "prod = 0 means an achromatic colour, whose a'b' vector is 0, "
                                           "so dot = 0 is not < 0"),
    f"{_C}_ciede2000_planes__mutmut_174": ("(dot <= 0.0)", "cross = 0 and dot = 0 together need a zero a'b' vector, i.e. prod = 0"),
    f"{_C}_ciede2000_planes__mutmut_175": ("(dot < 1.0)", "parallel same-direction hues with P < 1 then take the opposite-hue "
                                           "path, which gives them dh' = 0 and h_bar' = h' too (|h1 - h2| = 0), to round-off"),
    **{f"{_C}_ciede2000_planes__mutmut_{k}": ("np.minimum(z", "the clamp only keeps exp(-z^2) off subnormals (speed): "
                                              "unclamped, or at 80/81 in float32, R_T changes by < 2e-11 of Delta E in "
                                              "float32 (below its rounding) and < 1e-34 in float64")
       for k in (289, 292, 293, 296)},
    **{f"{_C}_ciede2000_planes__mutmut_{k}": ("and False", "k * s with k = 1.0 is s exactly") for k in (319, 328, 335)},
    **{f"{_C}_ciede2000_planes__mutmut_{k}": ("np.sqrt(out", "a new array of the same values instead of in place (out "
                                              "is not used afterwards)") for k in (355, 357)},
    f"{_C}_lab_chunk__mutmut_3": ("f < _EPSILON", "CIE's f is continuous at epsilon: both branches give 6/29 there (to round-off)"),
    **{f"{_C}_opposite_fix__mutmut_{k}": ("hb = np.where", _PERIOD) for k in (35, 41, 42, 44, 48)},
    f"{_C}lab_planes__mutmut_23": ("stop = None", "each chunk then runs to the end and the next chunk overwrites the "
                                   "overlap with the same values: only slower"),
    **{f"{_C}mean_delta_e_rgb__mutmut_{k}": ("ref = np.asarray(reference_lab)", "the reference is only read: a copy or "
                                             "a view give the same values") for k in (10, 12, 14)},
    f"{_C}mean_delta_e_rgb__mutmut_23": ('float("NAN")', 'float() parses "NAN" as NaN too'),
    **{f"{_M}reference_for__mutmut_{k}": ("reshape(-2, 3)", "numpy 2.4 reads any negative reshape size as 'infer' (same as -1)")
       for k in (16, 29)},
    **{f"{_M}reference_for__mutmut_{k}": ("np.where(finite[:, None]", _FILL) for k in (53, 57, 63, 67)},
    **{f"{_M}reference_for__mutmut_{k}": ("top", "top = 0 (a black reference): ref_y > 0 then counts nothing and the "
                                          "fallback right after counts every finite pixel, as the else branch does")
       for k in (72, 76)},
    f"{_M}reference_for__mutmut_79": ("counted = None", "unreachable for finite luminances: with top > 0 the brightest "
                                      "pixel always exceeds 1e-3 of top (only a float64 image whose luminance overflows "
                                      "to Inf could get there)"),
    "ccnord_usd.verify.x_verify_renders__mutmut_88": ('info.get("from", "XXXX")', "a record without 'from' names "
        "no stored file either way: the stem ('' or 'XXXX') matches no variant, so every derived variant is missing"),
    "ccnord_usd.manifest.x_dumps__mutmut_6": ("allow_nan=None", "json only tests `not allow_nan`: None and False refuse NaN alike"),
    "ccnord_usd.manifest.x_dumps__mutmut_10": ("ensure_ascii=True, allow_nan", "ensure_ascii=True is json.dumps' default"),
    "ccnord_usd.manifest.x_load_manifest__mutmut_8": ("encoding=None", "manifests are written ASCII-only (ensure_ascii): "
                                                      "the locale's encoding (UTF-8 here; any ASCII superset) reads the same text"),
    "ccnord_usd.manifest.x_load_manifest__mutmut_10": ('encoding="UTF-8"', "the same codec as utf-8"),
    **{f"{_B}xǁBenchmarkResultǁrows__mutmut_{k}": ("dtype=", "a list of Python bools becomes a bool array "
                                                   "whatever dtype is asked (None: inferred)") for k in (6, 8)},
    **{f"{_B}xǁ_SharedImageǁdelta_e__mutmut_{k}": ("key = np.asarray(est", "only the memo's key: estimates are "
                                                   "float64 already, and a miss recomputes the same value")
       for k in (3, 5)},
    **{f"{_B}xǁ_SharedImageǁdelta_e__mutmut_{k}": ("hit = ", "the memo never hits: every estimate's CIEDE2000 is "
                                                   "recomputed, the same value (only slower)") for k in (6, 7)},
    f"{_B}x__reader__mutmut_1": ('version: str = "XXXX"', "the default is part of the cache key only; every "
                                 "caller passes the version"),
    f"{_B}x__load__mutmut_1": ('version: str = "XXXX"', "the default is part of the cache key only; every "
                               "caller passes the version"),
    **{f"{_B}x__measure_scene__mutmut_{k}": ('or "', "every learned spec has a model name, so the default "
                                              "is never used (and features do not depend on the model)")
       for k in (10, 11)},
    f"{_B}x__measure_scene__mutmut_9": ('sp.model and "ridge"', "only the regressor's features are used here, "
                                        "which do not depend on the model kind"),
    f"{_B}x__measure_scene__mutmut_35": ("shared_image_work(None)", "no shared per-image work: each method "
                                         "computes its own intermediates, bit-identical (issue 9's tests), only slower"),
    f"{_B}x_run_benchmark__mutmut_3": ("quiet: bool = False", "only shows progress bars on stderr"),
    f"{_B}x_run_benchmark__mutmut_49": ("setdefault(None", "one job for all scenes instead of one per scene: the "
                                        "same measurements (the grouping only spreads the work over workers)"),
    **{f"{_B}x_run_benchmark__mutmut_{k}": ("progress(ex.map_unordered(_measure_scene, jobs)", "a progress bar's "
                                            "total, label or quietness: display on stderr only")
       for k in (94, 95, 96, 98, 99, 100, 105, 106)},
    **{f"{_B}x_run_benchmark__mutmut_{k}": ("progress(images", "a progress bar's total, label or quietness: display "
                                            "on stderr only") for k in (215, 216, 217, 219, 220, 221, 222, 223)},
    f"{_B}x_run_benchmark__mutmut_87": ("(executor is None) or True", "a given executor is then not used: a new one "
                                        "for the same workers gives the same measurements"),
    **{f"{_B}x_run_benchmark__mutmut_{k}": ("n_folds >", "with one fold the fold test removes every image and the "
                                            "fallback right after restores is_cluster, the else branch's value (the "
                                            "note tests n_folds == 1 first)") for k in (153, 156)},
    f"{_B}x_run_benchmark__mutmut_159": ("fallbacks = 1", "a fold falls back only when every cluster image is in it, "
                                         "so at most one fold does: = 1 and += 1 agree"),
    **{f"{_B}x_run_benchmark__mutmut_{k}": ('or "', "every learned spec names its model: the default is never used")
       for k in (172, 173)},
    **{f"{_B}x_run_benchmark__mutmut_{k}": ("_load(root_s, backend, rec", "the learned phase's reader key then differs "
                                            "from the measuring phase's: the dataset is opened again (slower), the "
                                            "same images") for k in (228, 232)},
    f"{_B}x_run_benchmark__mutmut_256": ("_evaluate(mr, None", "_evaluate does not use its rec argument"),
    f"{_B}xǁ_SharedImageǁ__init____mutmut_1": ("self.rec = None", "_SharedImage.rec is never read"),
    **{f"{_B}x__float__mutmut_{k}": ("", "dead code: benchmark._float is never called (the reader parses the CSV)")
       for k in range(1, 8)},
    f"{_B}x__table__mutmut_17": ("any_row = None", "None and False are both false for the final test"),
    **{f"{_B}x__table__mutmut_{k}": ("is None", "the three metrics always have the same subsets (one row per "
                                     "method, metric and subset), so one missing means all three are")
       for k in (31, 32)},
    f"{_B}x__table__mutmut_36": ("break", "every method has rows for the same subsets: if one lacks this "
                                 "subset's row all do, and break and continue both end with no row"),
    f"{_B}x_stratified_sample__mutmut_15": ("n > total", "n = total then takes every image through the quotas "
                                            "(n * size / total = size exactly), sorted: the same indices and info"),
    f"{_B}x_stratified_sample__mutmut_63": ("replace=None", "Generator.choice tests `if replace`: None draws "
                                            "without replacement as False does"),
    f"{_M}reference_for__mutmut_85": ("astype(None)", "astype(None) is astype(float64)"),
    f"{_M}reference_for__mutmut_107": ("y >= 0", "y = 0 with target_y > 0 means black counted test pixels: every "
                                       "correction of them is unscaled (y = 0 in _correction_matrix) whatever target_y"),
})

# The method ports (issue 16, judged on the session-B runs).
_G = "ccnord_usd.constancy.methods.general.x_general_cc__mutmut_"
_SHARE = ("share only decides whether the derivative planes are cached inside shared_image_work: the same "
          "correlations give the same values either way (the caller only reads them)")
_INPLACE = ("only whether minkowski_mean may compute in place in `data`: here it is a temporary or a boolean-indexed "
            "copy (or no longer overwritten at all), so the values are the same")
EQUIVALENT.update({
    f"{_G}48": ("if not peak >= 0.0", "a black image then takes the general path: all-zero planes or derivatives give "
                "the zero estimate, which finish() turns into the same neutral vector"),
    **{f"{_G}{k}": ("everything = ", "every pixel is then taken through data[keep] with keep all True: the same "
                    "values in the same (row-major) order, a copy") for k in (53, 54)},
    **{f"{_G}{k}": ("share=", _SHARE) for k in (69, 77, 106, 114, 120, 128, 134, 142)},
    **{f"{_G}{k}": (frag, _SHARE) for k, frag in ((74, "0, 0, )"), (111, "2, 0, )"), (125, "0, 2, )"), (139, "1, 1, )"))},
    f"{_G}151": ("if (sigma == 0) and False", "at sigma 0 the planes are abs_planes64 (|I| already): abs() of them is "
                 "the same values"),
    **{f"{_G}{k}": ("own = ", _INPLACE) for k in (183, 185)},
    **{f"{_G}{k}": ("overwrite=", _INPLACE) for k in (193, 199)},
    f"{_G}196": ("p, )", _INPLACE),
    f"{_G}197": ("if (everything) and False", "every pixel is then taken through data[keep] with keep all True: the "
                 "same values in the same order"),
})

_W = "ccnord_usd.constancy.methods.weighted_gray_edge.x_weighted_gray_edge__mutmut_"
_WE = "ccnord_usd.constancy.methods.weighted_gray_edge.x__edge_weights__mutmut_"
_WS = "ccnord_usd.constancy.methods.weighted_gray_edge.x\u01c1_ReferenceSaturation\u01c1"
_UNIFORM = ("a factor common to every pixel's weight (or every channel): the normalised estimate and the stopping "
            "test only see directions")
_CAP = ("S <= |grad| by Cauchy-Schwarz (S^2 = (sum_c d_c)^2 / 3 <= sum_c d_c^2): the cap at 1 only removes "
        "round-off, so no cap or a cap at 2 gives the same weights to round-off")
_XMAX = ("weighted_gray_edge always passes xmax (the same per-channel maxima of the same input, float64): "
         "the fallback that computes them is never used, or computes the same values")
_RECT = ("the rectangle slice and the boolean-indexed interior give the same pixels in the same (row-major) "
         "order: only the faster path is not taken")
_LAZY = ("the corrected image is then built earlier (also when no pixel can reach the level yet): "
         "the test itself is on the image, so the same pixels are removed, only slower")
EQUIVALENT.update({
    f"{_WE}3": ("out.fill(2.0)", _UNIFORM),
    f"{_WE}15": ("b = None", "each chunk then runs to the end and the next one overwrites the overlap with the same "
                 "element-wise values: only slower"),
    f"{_WE}33": ("1.0 / 4.0", _UNIFORM + " (S^2 scaled by 3/4 everywhere; the cap at 1 is not reached, see the cap)"),
    **{f"{_WE}{k}": ("np.minimum(s2", _CAP) for k in (43, 46, 47)},
    **{f"{_WE}{k}": ("integer_power(s2, wexp", "s2 is a temporary of this chunk: computing in place or not gives the "
                     "same products") for k in (51, 54, 55)},
    **{f"{_W}{k}": ("rect = ", _RECT) for k in (33, 39, 42)},
    **{f"{_W}{k}": ("xmax = shared(", "the input's maxima are computed again or cached under another key: the same "
                    "values (no other caller uses that key)") for k in (77, 78, 83, 84)},
    f"{_W}85": ("lambda: None", _XMAX),
    f"{_W}76": ("xmax = None", _XMAX),
    **{f"{_W}{k}": ("wexp if ", "kappa = 0 then takes the exponent kappa p / 2 = 0: every weight x^0 = 1, as the "
                    "None branch gives") for k in (258, 259)},
    f"{_W}87": ("max(axis=None)", _LAZY + " (the largest channel's maximum bounds every channel)"),
    f"{_W}94": ("reshape(3, -2)", "numpy 2.4 reads any negative reshape size as 'infer' (same as -1)"),
    f"{_W}173": ("2.0 / top", _UNIFORM + " (|grad|^2 doubled for every pixel and channel)"),
    **{f"{_W}{k}": ("integer_power(mag, p", "mag is a temporary of this chunk: computing in place or not gives the same "
                    "products") for k in (190, 193, 194)},
    **{f"{_W}{k}": ("where, None)" if k == 214 else "where, )", _XMAX) for k in (214, 218)},
    f"{_W}238": ("2.0 / np.maximum", _UNIFORM + " (inv doubled: the specular ratio S^2 / |grad|^2 is homogeneous of "
                 "degree 0 in inv and the estimate is normalised)"),
    f"{_W}295": (">= cos_tol", "an iteration whose estimate is exactly at the tolerance: one more iteration multiplies "
                 "the total by a near-white estimate that the max-normalisation undoes to round-off"),
    **{f"{_WS}__init____mutmut_{k}": ("xmax", _XMAX) for k in (3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 16, 18)},
    f"{_WS}drop__mutmut_19": ("nan=0.0), )", "np.nan_to_num's default for NaN is 0.0"),
    **{f"{_WS}drop__mutmut_{k}": (frag, _LAZY) for k, frag in ((26, "nan=1.0"), (31, "(2.0 + 1e-9)"),
                                                                (32, "(1.0 + 1.000000001)"))},
    f"{_WS}drop__mutmut_33": ("> self.level", "bound * (1 + 1e-9) == level exactly means bound < level: no pixel of "
                              "the image can equal the level then, so building it or not removes nothing"),
    **{f"{_WS}drop__mutmut_{k}": ("order=", "the memory layout of the copy (C or the transposed strides): the same values "
                                  "divided element-wise") for k in (37, 40, 51)},
})

_D = "ccnord_usd.constancy.methods._derivatives.x_"
_CACHE = ("only whether or under which key the derivative is cached inside shared_image_work (the key is used by "
          "no one else): the same correlations give the same values")
_NEWARR = "the result is written to a new array instead of in place: the same values (the input is not used after)"
EQUIVALENT.update({
    f"{_D}_x_pass__mutmut_10": ("gder_kernel(sigma, order), mode=", "correlate1d's default axis is -1, which is axis 2 "
                                "of the (3, H, W) planes"),
    f"{_D}gaussian_derivative__mutmut_10": ("gder_kernel(sigma, dx), mode=", "correlate1d's default axis is -1, which "
                                            "is axis 1 of a 2-D channel"),
    **{f"{_D}_x_pass__mutmut_{k}": ("return shared(", _CACHE) for k in (19, 25, 26)},
    **{f"{_D}derivative_planes__mutmut_{k}": ("share", _CACHE) for k in (1, 40)},
    f"{_D}derivative_planes__mutmut_4": ("sigma > 1", "0 < sigma <= 1 then goes through gaussian_derivative per "
                                         "plane, which applies the same gDer correlations (bit for bit, tested): "
                                         "only unshared"),
    **{f"{_D}derivative_planes__mutmut_{k}": ("return shared(", _CACHE) for k in (41, 47, 48)},
    **{f"{_D}gaussian_derivative__mutmut_{k}": ("mode=\"nearest\", ", _NEWARR) for k in (23, 28)},
    f"{_D}gaussian_derivative__mutmut_53": ("np.array(out, )", "np.array copies by default"),
})

_GR = "ccnord_usd.constancy.methods._grayness.x_"
_GRO = "ccnord_usd.constancy.methods._grayness.x\u01c1ReferenceOrderGrayness\u01c1"
_SCRATCH = ("only scratch memory (out= / work= / a new array instead of in place): the same values are computed "
            "into other arrays")
_F64 = "the planes are float64 already (gray_pixel_planes): the same array and values"
_SQ = "only squared responses (ax^2 + ay^2) are used: the sign of the derivative kernel or of the sum cannot show"
_DEFAULT_SIGMA = "every caller passes sigma (0.5, DerivGauss's): the default is never used"
EQUIVALENT.update({
    **{f"{_GR}_angle_from_magnitudes__mutmut_{k}": ("<= EPS", "a derivative magnitude exactly equal to eps (2^-52): "
       "no such value arises from the sums of kernel products here") for k in (5, 7, 9)},
    **{f"{_GR}angular_grayness__mutmut_{k}": ("<= EPS", "a derivative magnitude exactly equal to eps (2^-52): no such "
       "value arises from the sums of kernel products here") for k in (26, 28, 30)},
    **{f"{_GR}_angle_from_magnitudes__mutmut_{k}": ("np.clip(cosang, ", "the cosine of two non-negative vectors is "
       ">= 0: the lower clip bound (-1, -2 or none) never acts") for k in (44, 52)},
    **{f"{_GR}angular_grayness__mutmut_{k}": ("work", _SCRATCH) for k in (8, 17, 21)},
    f"{_GR}angular_grayness__mutmut_19": ("logs[c], out=m[c]", "every caller uses angular_grayness's default sigma "
                                          "0.5, which is also derivative_magnitude's default"),
    **{f"{_GR}angular_grayness__mutmut_{k}": ("np.arccos(cosang, ", _SCRATCH) for k in (74, 76)},
    f"{_GR}angular_grayness__mutmut_81": ("(unfiltered) or True", "the filtered path then returns angle from a copy "
                                          "it does not use: the same map"),
    **{f"{_GR}box7__mutmut_{k}": ("h >= 3 and wd >= 3" if k < 26 else "wd >", "at 3 rows (columns) the manual wrap "
       "padding and numpy's wrap padding give the same padded products") for k in (24, 25, 26, 27)},
    **{f"{_GR}box7__mutmut_{k}": ("np.asarray(a, ", _F64 + " (the tiny-image path)") for k in (67, 69)},
    f"{_GR}box7__mutmut_83": ("range(0, h, )", "bands of one row start (each still up to BOX7_BAND rows long): the "
                              "overlaps are written again with the same sums, only slower"),
    **{f"{_GR}box7__mutmut_{k}": ("7 +", "a slice one element longer that numpy clips at the array's end, or one "
                                  "extra row summed and not used: the same output") for k in (93, 113, 140)},
    **{f"{_GR}derivative_kernels__mutmut_{k}": ("arange(", "float64 either way / a start of 0 or 2 instead of 1 "
       "changes no largest width (0 and 1 always pass the die-off test when 2 does; none passing gives 1 anyway)")
       for k in (12, 13, 15, 16, 37, 40)},
    f"{_GR}derivative_kernels__mutmut_26": (">= GAUSSIAN_DIE_OFF", "exp(-p^2 / (2 sigma^2)) exactly equal to 1e-6 "
                                            "for an integer p: no sigma used here gives it"),
    f"{_GR}derivative_kernels__mutmut_53": ("return +x", _SQ),
    f"{_GR}reference_kernel__mutmut_32": ("return +x", _SQ),
    f"{_GR}derivative_magnitude__mutmut_1": ("sigma: float = 1.5", _DEFAULT_SIGMA),
    **{f"{_GR}derivative_magnitude__mutmut_{k}": ("np.asarray(channel, ", _F64) for k in (7, 9)},
    f"{_GR}derivative_magnitude__mutmut_17": ("or True", _SCRATCH),
    **{f"{_GR}derivative_magnitude__mutmut_{k}": ("output=", "convolve1d's default axis is -1, axis 1 of a 2-D array")
       for k in (41, 54)},
    **{f"{_GR}derivative_magnitude__mutmut_{k}": ("np.sqrt(ax, ", _SCRATCH) for k in (90, 92)},
    **{f"{_GR}log_chroma_grayness__mutmut_{k}": ("dtype", _F64) for k in (5, 7)},
    **{f"{_GR}log_chroma_grayness__mutmut_{k}": ("None", _SCRATCH) for k in (27, 31, 42, 43, 47, 48, 70, 71, 75, 76,
                                                                           97, 100, 107, 108, 111, 112, 131, 133)},
    **{f"{_GR}log_chroma_grayness__mutmut_{k}": ("low.size", "the full filter and the pixel-by-pixel sums give the "
       "same low-contrast mask (tested): the 1/8 threshold only chooses the faster path") for k in (62, 63, 64)},
    **{f"{_GR}log_planes__mutmut_{k}": ("logs = np.array(planes", _F64 + "; np.array copies by default")
       for k in (3, 6, 7)},
    **{f"{_GR}log_planes__mutmut_{k}": ("np.log(logs, ", _SCRATCH) for k in (13, 15)},
    f"{_GR}reference_kernel__mutmut_1": ("sigma: float = 1.5", "every caller passes sigma"),
    f"{_GR}reference_kernel__mutmut_5": ("[1].size", "both factors of the separable kernel have the same length"),
    f"{_GR}reference_kernel__mutmut_22": ("w + 2.0", "the extra kernel column (x = w + 1) is never read: the sums "
                                          "index the first 2 w + 1 rows and columns"),
    f"{_GRO}__init____mutmut_6": ("shape[1] // 2", "the kernel is square"),
    **{f"{_GRO}__init____mutmut_{k}": ("self.flat_value = ", "every caller sets flat_value before asking for angles")
       for k in (46, 47)},
    **{f"{_GRO}filtered_at__mutmut_{k}": ("np.asarray(", "the pixel indices come from np.nonzero (intp already)")
       for k in (4, 6, 9, 11)},
    **{f"{_GRO}filtered_at__mutmut_{k}": ("range(8)", "an eighth offset only marks more pixels to compute; the sum "
                                          "loops read the first seven") for k in (19, 26)},
    **{f"{_GRO}filtered_at__mutmut_{k}": ("need = np.zeros(h * w", "a float 0/1 array instead of bool: flatnonzero "
                                          "gives the same pixels") for k in (29, 31)},
    f"{_GRO}raw_angle_at__mutmut_11": ("np.empty((4,", "the fourth row is never read (m[0..2] only; eps replacement "
                                       "on it changes nothing)"),
    **{f"{_GRO}raw_angle_at__mutmut_{k}": ("-= b * nb", _SQ) for k in (30, 35)},
})

_GI = "ccnord_usd.constancy.methods.grayness_index.x_grayness_index__mutmut_"
EQUIVALENT.update({
    **{f"{_GI}{k}": ("need=", "need only limits which pixels' low-contrast status is computed; the excluded ones "
                     "are excluded whatever it says") for k in (33, 36)},
    f"{_GI}45": ("excluded[:] = None", "None stored into a bool array is False"),
})

# metrics.py re-judged on its run at e0d71d5 (the counted-pixel path of issue 9 renumbered its mutants)
_MT = "ccnord_usd.constancy.metrics.x_"
EQUIVALENT.update({
    f"{_MT}_counted_indices__mutmut_5": ("(top > 0) or True", "top = 0: ref_y > 0 then counts nothing and the fallback "
                                         "right after counts every finite pixel, as the else branch does"),
    f"{_MT}_counted_indices__mutmut_9": ("top >= 0", "top = 0: ref_y > 0 then counts nothing and the fallback right "
                                         "after counts every finite pixel, as the else branch does"),
    f"{_MT}_counted_indices__mutmut_7": ("ref_y >= LUMINANCE_FLOOR", "a pixel whose Rec.709 luminance is exactly 1e-3 "
                                         "of the brightest one: no such equality in float64 sums of the scenes here"),
    f"{_MT}_counted_indices__mutmut_12": ("counted = None", "unreachable: with top > 0 the brightest pixel always exceeds "
                                          "1e-3 of top"),
    f"{_MT}_reference_from_counted__mutmut_22": ("y >= 0", "y = 0 with target_y > 0 means black counted test pixels: "
                                                 "every correction of them is unscaled (y = 0 in _correction_matrix)"),
    **{f"{_MT}delta_e_from_reference__mutmut_{k}": ("reference_chroma=", "the chroma is only a cache: without it "
       "mean_delta_e_rgb computes the same chroma of the same Lab") for k in (13, 18)},
    f"{_MT}_scaled_estimate__mutmut_35": ("np.where(zero, 2.0, m)", "the zero rows' quotient is replaced by 1.0 right "
                                          "after (the outer np.where): the divisor there is never used"),
    **{f"{_MT}reproduction_angular_error__mutmut_{k}": ("w = w ", "a positive factor per row (its max, or the global "
       "max): the angle to (1, 1, 1) is scale-free, and w <= 1e6 (floored estimate) cannot overflow")
       for k in (8, 9, 11)},
    **{f"{_MT}von_kries_correct__mutmut_{k}": ("np.asarray(image, ", "the image is divided by the float64 floored "
       "estimate right after: any input dtype is promoted to float64 at the same values") for k in (3, 5)},
    **{f"{_MT}reference_for__mutmut_{k}": ("reshape(-2, 3)", "numpy 2.4 reads any negative reshape size as 'infer' "
       "(same as -1)") for k in (55, 68)},
    **{f"{_MT}reference_for__mutmut_{k}": ("np.where(finite[:, None]", _FILL) for k in (92, 96, 102, 106)},
    f"{_MT}reference_for__mutmut_115": ("astype(None)", "astype(None) is astype(float64)"),
    f"{_MT}reference_for__mutmut_15": ("astype(None)", "astype(None) is astype(float64)"),
    **{f"{_MT}{f}__mutmut_{k}": ("reshape(-2, 3)", "numpy 2.4 reads any negative reshape size as 'infer' (same as -1)")
       for f, k in (("reference_for", 21), ("counted_pixels", 16))},
    **{f"{_MT}counted_pixels__mutmut_{k}": ("np.where(finite[:, None]", _FILL) for k in (30, 34)},
})

_MS = "ccnord_usd.constancy.methods.msgp.x_"
_MSW = "ccnord_usd.constancy.methods.msgp.x\u01c1_Window\u01c1"
_LOOSER = ("the cone that prunes candidate points is only made wider (or no pruning at all): every point it keeps "
           "still gets the exact window test, so the window is the same (tested against the test by hand)")
EQUIVALENT.update({
    **{f"{_MS}reference_gray_pixel_map__mutmut_{k}": ("logs", "the logarithms are computed again from the same planes "
       "instead of being shared (angular_grayness ignores its planes when given logs)") for k in (18, 21, 23, 26, 30, 32)},
    **{f"{_MS}reference_gray_pixel_map__mutmut_{k}": ("r, c = np.nonzero(fast_raw", "the pixels searched for the "
       "largest raw angle: the top pixel itself is always among them, and a wider set has the same maximum")
       for k in (37, 39, 40, 45)},
    f"{_MS}candidate_indices__mutmut_9": ("chosen.size >= k", "with exactly k chosen the thinning step is k // k = 1: "
                                          "every one is kept either way"),
    **{f"{_MS}msgp_candidates__mutmut_{k}": ('order="f"', "numpy accepts the lower-case order name: the same "
                                             "column-major order") for k in (26, 39)},
    f"{_MS}msgp_candidates__mutmut_2": ("1.95", "msgp always passes its saturation level: the default is never used"),
    f"{_MS}reference_gray_pixel_map__mutmut_1": ("1.95", "every caller passes the saturation level"),
    f"{_MSW}_cos_bound__mutmut_6": ("round(mean_sq, 13)", "a finer cache key: more cache misses, each computing the "
                                    "bound for its own length (the same bound)"),
    **{f"{_MSW}_cos_bound__mutmut_{k}": ("", _LOOSER) for k in (9, 14, 15, 16, 19, 21, 22, 25, 29, 33, 34, 44, 48, 49,
                                                                50)},
    f"{_MSW}_cos_bound__mutmut_10": ("or True", "|m|^2 > 0 always (means are unit vectors or non-zero points): the "
                                     "condition is always true"),
    f"{_MSW}_cos_bound__mutmut_12": ("mean_sq >= 0.0", "|m|^2 > 0 always (means are unit vectors or non-zero points)"),
    f"{_MSW}_cos_bound__mutmut_13": ("mean_sq > 1.0", _LOOSER + " (|m|^2 <= 1: no pruning)"),
    f"{_MSW}inside__mutmut_23": ("dot > bound", "a point exactly on the cone's bound is far outside the window (the "
                                 "bound has a 1 % angular margin)"),
    f"{_MS}angular_mean_shift__mutmut_104": ("* inside.size", "_unit normalises right after: dividing or multiplying "
                                              "by the count gives the same direction"),
    **{f"{_MS}angular_mean_shift__mutmut_{k}": (frag, "an exact equality of a float distance with the threshold: "
       "no such case in float64") for k, frag in ((121, "<= stop"), (133, "<= bandwidth / 2.0"))},
    f"{_MS}angular_mean_shift__mutmut_137": ("), -2)", "any negative 'no merge' value fails merge >= 0 alike"),
    **{f"{_MS}angular_mean_shift__mutmut_{k}": ("np.asarray(points, ", "points are float64 already (RGB / max)")
       for k in (4, 6)},
    **{f"{_MS}angular_mean_shift__mutmut_{k}": ("np.asarray(greyness, ", "the map values are float64 already")
       for k in (33, 35)},
})

_LS = "ccnord_usd.constancy.methods.lsrs.x_"
_EMPTY = ("the region is then empty (0 rows or columns): _region_stats returns (C, 0) arrays for it, which add no "
          "block to the concatenation")
EQUIVALENT.update({
    f"{_LS}_region_stats__mutmut_2": ("h == 0 and w == 0", "a region with 0 rows or 0 columns reshapes to (C, 0) "
                                      "sums and maxima as well"),
    **{f"{_LS}_region_stats__mutmut_{k}": ("reshape(c, -2)", "numpy 2.4 reads any negative reshape size as 'infer' "
       "(same as -1)") for k in (32, 41)},
    **{f"{_LS}block_sums_and_maxima__mutmut_{k}": ("", _EMPTY) for k in (16, 24, 26, 34, 36, 45, 46, 47)},
    f"{_LS}lsrs__mutmut_1": ("patch_size: int = 101", "block_size(100) = block_size(101) = 101 (made odd)"),
    f"{_LS}lsrs__mutmut_9": ("img.max()) >= 0.0", "a black image then gives zero sums and maxima, so a zero estimate "
                             "and the same neutral vector from finish(); a negative maximum still returns early"),
    f"{_LS}lsrs__mutmut_51": ("s <= 2", "block sizes are odd: s <= 2 and s <= 1 both mean s = 1"),
    **{f"{_LS}lsrs__mutmut_{k}": ("reshape(3, -2)", "numpy 2.4 reads any negative reshape size as 'infer' (same as -1)")
       for k in (60, 87)},
})

_PC = "ccnord_usd.constancy.methods.pca.x_"
_GUESS = ("only the sampled threshold guess: whatever threshold it picks, the candidates are used only when at least "
          "k pass it, and then every one of the k extreme values passes it too (else all pixels are used): the same "
          "selection")
EQUIVALENT.update({
    **{f"{_PC}_candidates__mutmut_{k}": ("", _GUESS) for k in (3, 9, 10, 11, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22,
                                                             23, 24, 32, 33, 35, 36, 38, 39, 47, 48, 49, 51)},
    f"{_PC}_fast_selection__mutmut_4": ("cand = None", "no guess: all pixels are the candidates (the fallback), the "
                                        "same selection"),
    f"{_PC}_stable_end__mutmut_2": ("k > n", "k = n then goes through the partition: every value is < or == the "
                                    "maximum, all n are returned (in another order, which the Gram matrix ignores)"),
    f"{_PC}_stable_end__mutmut_29": ("tied.size >= need", "tied.size == need: the thinning keeps all of them"),
    **{f"{_PC}_stable_end__mutmut_{k}": ("np.argsort(key", "the keys are distinct column-major positions: every sort "
       "gives the same order") for k in (34, 36, 38)},
    **{f"{_PC}pca__mutmut_{k}": ("order=", "the copy's memory layout only: reshape(3, -1) reads the same logical "
                                 "order") for k in (25, 28, 39, 42)},
    **{f"{_PC}pca__mutmut_{k}": ("peak", "scaling by a power of two is exact: rankings, ratios and the eigenvector's "
       "direction are the same whenever (and by whichever power) it is done") for k in (43, 44, 45, 46, 47, 54)},
    **{f"{_PC}pca__mutmut_{k}": ("gw = ", "a positive factor on the Gray World direction scales every projection "
                                 "alike: the same ranking") for k in (84, 88)},
    **{f"{_PC}pca__mutmut_{k}": ("k_dark", "the fast selection is exact whenever it answers (distinct values at the "
       "boundaries, else None and the stable path), also when the two ends overlap on tiny images: taking it or not "
       "gives the same selection") for k in (121, 122, 123)},
    f"{_PC}pca__mutmut_134": ("k_dark, None, matlab_order", "None is false, as False"),
    **{f"{_PC}selection_counts__mutmut_{k}": ("n ", "start = floor(n (100 - p) / 100) - 1 <= n - 2 for any p > 0: "
       "the upper clamp never acts") for k in (30, 31)},
})

_RG = "ccnord_usd.constancy.methods.msgp.x_reference_gray_pixel_map__mutmut_"
_WIDER = ("only a wider margin (or more passes) for the pixels recomputed in the reference's order: more of them are "
          "recomputed, the recomputed values are exact either way (only slower)")
_NEARTOP = ("the pixels searched for the map's largest value: the top pixel itself is always among them, and a wider "
            "set has the same maximum")
EQUIVALENT.update({
    **{f"{_RG}{k}": ("", _WIDER) for k in (64, 66, 110, 111, 122, 123, 125, 130, 131)},
    **{f"{_RG}{k}": ("", "the masked pixels' value is then also recomputed when it cannot matter (no masked pixel, or "
                     "kth far below the top): the masked value stays the map's largest, so no candidate changes")
       for k in (68, 70, 71, 75, 80)},
    **{f"{_RG}{k}": ("r, c = np.nonzero(fast", _NEARTOP) for k in (83, 85, 86, 91)},
    **{f"{_MS}angular_mean_shift__mutmut_{k}": ("np.zeros(n, ", "a float 0/1 (or float count) array instead of bool / "
       "int64: the same truth values, sums and comparisons") for k in (40, 42, 48, 50, 178, 180)},
    f"{_MS}angular_mean_shift__mutmut_69": ("old = None", "the loop always runs (max_iterations >= 1) and sets old first"),
    f"{_MS}angular_mean_shift__mutmut_1": ("max_iterations: int = 1001", "msgp always passes max_iterations"),
    **{f"{_MSW}_cos_bound__mutmut_{k}": ("1e-9", "the cone keeps a 1 % angular margin: 2e-9 less in its cosine "
       "changes no point's membership") for k in (38, 46)},
    f"{_MSW}inside__mutmut_51": ("<= self.band_sq", "an exact equality of angle * |m - p|^2 with the band: no such "
                                 "case in float64"),
})

_DO = "ccnord_usd.constancy.methods.docc.x_docc__mutmut_"
EQUIVALENT.update({
    f"{_DO}30": ("img.max()) >= 0.0", "a black image then gives zero responses: the zero estimate and the same neutral "
                 "vector from finish()"),
    **{f"{_DO}{k}": ("everything", "every pixel is then taken through do[keep] with keep all True: the same values in "
                     "the same order") for k in (42, 43, 72)},
    **{f"{_DO}{k}": ("overwrite=", "do is a temporary of this channel: computing in place or not gives the same "
                     "values") for k in (68, 71, 74)},
})

_BB = "ccnord_usd.constancy.methods.bb_cc.x_bb_cc__mutmut_"
EQUIVALENT.update({
    f"{_BB}18": ("dilate=None", "None is false: no dilation, as dilate=False"),
    **{f"{_BB}{k}": ("astype(None)", "astype(None) is astype(float64)") for k in (104, 151, 153)},
    f"{_BB}114": ("np.maximum(count, 2.0)", "only blocks with one kept pixel change: that pixel is then salient "
                  "instead of the flat-block fallback taking it, the same pixel either way"),
    f"{_BB}134": ("dev >= k_std", "equality only in flat blocks (deviation 0 = 0 standard deviations): all their "
                  "pixels are then salient, which is what the flat-block fallback takes anyway"),
    f"{_BB}180": ("count >= 0", "a block without kept pixels has block_sum 0 and is skipped by the first test"),
    f"{_BB}190": ("* weight.sum()", "a positive scalar factor: finish() normalises"),
    f"{_BB}37": ("2.0 / peak", "a uniform scale of every pixel: the salient test (deviation against k standard "
                 "deviations) and the chromaticities are scale-free, and the weights all scale alike"),
})

_IM = "ccnord_usd.constancy._image.x_"
_KEYS = ("only the cache key or whether the value is cached inside shared_image_work (no other caller uses that key): "
         "the same values")
_LAYOUT = ("only the copy's memory layout or an explicit copy flag numpy applies anyway (np.array copies, "
           "'c' is read as 'C', the dtype asked equals the input's): the same values")
EQUIVALENT.update({
    **{f"{_IM}saturated_input_pixels__mutmut_{k}": ("return shared(", _KEYS) for k in (2, 8, 9, 16, 22, 23)},
    **{f"{_IM}signed_planes64__mutmut_{k}": ("return shared(", _KEYS) for k in (1, 2, 7, 8)},
    **{f"{_IM}as_planes64__mutmut_{k}": ("np.array(arr.transpose", _LAYOUT) for k in (20, 24, 25, 36)},
    **{f"{_IM}as_scaled_planes__mutmut_{k}": ("np.array(src", _LAYOUT + " (src is float32 on this path)")
       for k in (31, 32, 33, 35, 36, 37, 39)},
    **{f"{_IM}or_all__mutmut_{k}": ("dtype", "ones_like of a bool mask is bool already") for k in (2, 4)},
    **{f"{_IM}remove_border__mutmut_{k}": ("= None", "None stored into a bool array is False") for k in (5, 7, 10, 12)},
    **{f"{_IM}saturation_keep__mutmut_{k}": ("structure=np.ones((3, 3)", "a float structuring element of ones "
       "is the same 3x3 neighbourhood") for k in (21, 23)},
    **{f"{_IM}as_scaled_planes__mutmut_{k}": ("peak", "a boundary equality of the peak with 1e-30 or 1e30 exactly")
       for k in (26, 27, 28)},
})

KEEP = ("ccnord_usd", "render_backends", "tests", "schemas", "stages", "pyproject.toml", "README.md")


def _slug(module: str) -> str:
    return module.removesuffix(".py").replace("/", ".")


def _prepare(module: str, work: Path) -> None:
    """Fresh scratch copy of the repository's code and tests, with a [mutmut] config for one module."""
    if work.exists():
        shutil.rmtree(work)
    work.mkdir(parents=True)
    # the committed tree (not the working tree, which may hold others' unfinished edits): reproducible,
    # and the report names the commit
    present = [n for n in KEEP if subprocess.run(["git", "cat-file", "-e", f"{COMMIT}:{n}"], cwd=REPO).returncode == 0]
    archive = subprocess.run(["git", "archive", "--format=tar", COMMIT, *present], cwd=REPO, capture_output=True,
                             check=True).stdout
    subprocess.run(["tar", "-x", "-C", str(work)], input=archive, check=True)
    tests = "\n    ".join(MODULE_TESTS[module])
    (work / "setup.cfg").write_text(
        "[mutmut]\n"
        "source_paths = ccnord_usd\n"
        f"only_mutate = {module}\n"
        f"pytest_add_cli_args_test_selection =\n    {tests}\n"
        "pytest_add_cli_args =\n    -p\n    no:cacheprovider\n    -q\n"
        "use_git_change_detection = false\n",
        encoding="utf-8",
    )


COMMIT = os.environ.get("CCNORD_MUTATION_COMMIT") or subprocess.run(
    ["git", "rev-parse", "HEAD"], cwd=REPO, capture_output=True, text=True).stdout.strip()


def _mutmut(work: Path, *args: str, timeout: float | None = None) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")
    return subprocess.run([str(MUTMUT), *args], cwd=work, capture_output=True, text=True, env=env,
                          timeout=timeout)


_DIFF_HELPER = """
import json, sys
from mutmut.mutation.diff_apply import get_diff_for_mutant
out = {}
for name in json.loads(sys.stdin.read()):
    try:
        out[name] = get_diff_for_mutant(name)
    except Exception as exc:  # a diff we cannot show is reported, not fatal
        out[name] = f"(no diff: {exc})"
print(json.dumps(out))
"""


def _diffs(work: Path, names: list[str]) -> dict[str, str]:
    """Diffs of several mutants in one process (``mutmut show`` per mutant costs an interpreter each)."""
    if not names:
        return {}
    r = subprocess.run([sys.executable, "-c", _DIFF_HELPER], cwd=work, input=json.dumps(names),
                       capture_output=True, text=True)
    if r.returncode != 0:
        return {n: _mutmut(work, "show", n).stdout for n in names}
    return json.loads(r.stdout)


def run_module(module: str, max_children: int, names: list[str] | None = None) -> dict:
    """Run mutmut on one module (only the mutants ``names`` if given); return its verdicts and the
    diffs of the survivors."""
    work = Path(os.environ.get("CCNORD_MUTATION_DIR", "/tmp/ccnord-mutation")) / (
        _slug(module) + ("-rerun" if names else ""))
    _prepare(module, work)
    t0 = time.monotonic()
    run = _mutmut(work, "run", "--max-children", str(max_children), *(names or []))
    wall = time.monotonic() - t0
    res = _mutmut(work, "results", "--all", "true")
    status: dict[str, str] = {}
    for line in res.stdout.splitlines():
        m = re.match(r"\s+(\S+__mutmut_\d+): (.+)$", line)
        if m:
            status[m.group(1)] = m.group(2).strip()
    if not status:
        raise SystemExit(f"mutation: error: mutmut produced no results for {module}:\n"
                         f"{run.stdout[-3000:]}\n{run.stderr[-3000:]}")
    diffs = _diffs(work, [name for name, st in status.items() if st != "killed"])
    tail = [ln for ln in run.stdout.splitlines() if ln.strip()][-3:]
    return {"module": module, "tests": MODULE_TESTS[module], "wall_s": round(wall, 1), "commit": COMMIT[:12],
            "status": status, "diffs": diffs, "mutmut_tail": tail}


_NOT_KILLED = ("survived", "no tests", "not checked")


def rerun_survivors(module: str, previous: dict, max_children: int) -> dict:
    """Run again only the mutants of ``previous`` (an earlier entry) that were not killed, on the current
    commit, and merge.  If the module's source changed since that entry's commit, a mutant's new verdict
    is taken only when its diff (the whole mutated function) is still the same text, i.e. the same mutant
    of an unchanged function; the others keep their old verdict (listed in ``stale``)."""
    base = previous.get("source_commit", previous["commit"])  # the source the stored diffs come from
    same = subprocess.run(["git", "diff", "--quiet", base, COMMIT, "--", module], cwd=REPO).returncode == 0
    names = [n for n, st in previous["status"].items() if st in _NOT_KILLED]
    if not names:
        return previous
    fresh = run_module(module, max_children, names)
    work = Path(os.environ.get("CCNORD_MUTATION_DIR", "/tmp/ccnord-mutation")) / (_slug(module) + "-rerun")
    new_diffs = fresh["diffs"] if same else _diffs(work, names)
    status = dict(previous["status"])
    stale = []
    for n in names:
        if n not in fresh["status"]:
            stale.append(n)
        elif same or new_diffs.get(n) == previous["diffs"].get(n):
            status[n] = fresh["status"][n]
        else:
            stale.append(n)
    diffs = {n: d for n, d in previous["diffs"].items() if status.get(n) not in ("killed", "timeout", "segfault")}
    return {**previous, "status": status, "diffs": diffs, "tests": MODULE_TESTS[module], "commit": COMMIT[:12],
            "source_commit": previous.get("source_commit", previous["commit"]), "stale": sorted(stale),
            "rerun_s": round(previous.get("rerun_s", 0.0) + fresh["wall_s"], 1), "rerun_mutants": len(names)}


#: Mutants that can only change how a report looks, never a number in it: scored apart (reported as such).
PRESENTATION: dict[str, str] = {
    "ccnord_usd.constancy.benchmark.x_write_plot__mutmut_": "the error-vs-run-time plot's styling (figure size, "
    "dpi, colours, markers, z-order, label offsets, the 1e-6 s floor of the log axis): no number of the benchmark",
}


def _presentation(entry: dict) -> list[tuple[str, str, str]]:
    """Unkilled, unexcused mutants of a PRESENTATION function: (name, status, diff line)."""
    out = []
    for name, st in sorted(entry["status"].items(), key=lambda kv: _natural(kv[0])):
        if st in _NOT_KILLED and name not in EQUIVALENT and any(name.startswith(p) for p in PRESENTATION):
            out.append((name, st, _diff_lines(entry["diffs"].get(name, ""))))
    return out


def _classify(entry: dict) -> tuple[int, list[tuple[str, str]], list[tuple[str, str, str]], dict[str, int]]:
    """Killed count, equivalent (name, reason), survived (name, status, diff) and other verdicts' counts;
    presentation-only survivors (:data:`PRESENTATION`) are in none of them (see :func:`_presentation`)."""
    killed = 0
    equivalent: list[tuple[str, str]] = []
    survived: list[tuple[str, str, str]] = []
    other: dict[str, int] = {}
    for name, st in sorted(entry["status"].items(), key=lambda kv: _natural(kv[0])):
        if st in ("killed", "timeout", "segfault"):
            # a timeout or a crash is the tests noticing the mutant (mutmut's own convention)
            killed += 1
            continue
        diff = entry["diffs"].get(name, "")
        note = EQUIVALENT.get(name)
        if note and note[0] in diff:
            equivalent.append((name, note[1]))
        elif any(name.startswith(p) for p in PRESENTATION) and st in _NOT_KILLED:
            continue
        elif st == "survived" or st == "no tests":
            survived.append((name, st, _diff_lines(diff)))
        else:
            other[st] = other.get(st, 0) + 1
    return killed, equivalent, survived, other


def _natural(name: str) -> tuple:
    base, _, n = name.rpartition("__mutmut_")
    return (base, int(n) if n.isdigit() else 0)


def _diff_lines(diff: str) -> str:
    changed = [ln for ln in diff.splitlines() if ln[:1] in "+-" and not ln.startswith(("+++", "---"))]
    return " / ".join(ln.strip() for ln in changed)[:220]


def write_report(results: dict[str, dict]) -> None:
    lines = [
        "# Mutation testing of the numeric core",
        "",
        "Written by `bench/mutation.py` (mutmut "
        f"{_mutmut_version()}); raw verdicts and survivor diffs: `docs/mutation-results.json`.",
        "Run it on the modules a change touches: `.venv/bin/python bench/mutation.py MODULE...`",
        "(mutmut is a developer tool: `CCNORD_DEV=1 bin/setup` installs `requirements-dev.lock`)",
        "(too slow for CI). Score = killed / (killed + survived), equivalent mutants excluded;",
        "a mutant that times out or crashes the tests counts as killed (mutmut's convention).",
        "",
        "| module | tests | mutants | killed | survived | equivalent | presentation only | score | wall (s) |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    detail: list[str] = []
    tot_k = tot_s = tot_p = 0
    for module in sorted(results):
        e = results[module]
        killed, equivalent, survived, other = _classify(e)
        shown = _presentation(e)
        tot_p += len(shown)
        n = len(e["status"])
        denom = killed + len(survived)
        score = f"{100.0 * killed / denom:.1f} %" if denom else "-"
        tot_k += killed
        tot_s += len(survived)
        # the selected tests: options and the node ids they take (--deselect X) left out
        sel = [t for i, t in enumerate(e["tests"]) if not t.startswith("-") and not (i and e["tests"][i - 1] == "--deselect")]
        tests = ", ".join(t.split("::")[-1] if "::" in t else Path(t).name for t in sel)
        if len(tests) > 60:
            files = [Path(t).name for t in sel if "::" not in t]
            ids = [t for t in sel if "::" in t]
            tests = ", ".join(files + ([f"{len(ids)} tests of " + ", ".join(sorted({Path(t.split('::')[0]).name for t in ids}))]
                                       if ids else []))
        if "--deselect" in e["tests"]:
            tests += " (less the rendered-scene test)"
        lines.append(f"| `{module}` @{e.get('commit', '?')} | {tests} | {n} | {killed} | {len(survived)} | {len(equivalent)} | {len(shown) or ''} | {score} "
                     f"| {e['wall_s']}" + (f" + {e['rerun_s']} (rerun of {e['rerun_mutants']} unkilled)" if "rerun_s" in e else "")
                     + " |")
        if equivalent or survived or other or shown:
            detail.append(f"## `{module}`")
            detail.append("")
            if other:
                detail.append("Other verdicts: " + ", ".join(f"{k}: {v}" for k, v in other.items()))
                detail.append("")
            if equivalent:
                detail.append("Equivalent (cannot change any result):")
                detail.append("")
                detail.extend(f"- `{name}`: {why}" for name, why in equivalent)
                detail.append("")
            if survived:
                detail.append("Survived (a test is still owed):")
                detail.append("")
                detail.extend(f"- `{name}` ({st}): `{d}`" for name, st, d in survived)
                detail.append("")
            if shown:
                why = sorted({w for p, w in PRESENTATION.items() if any(nm.startswith(p) for nm, _, _ in shown)})
                detail.append(f"Presentation only, not scored ({'; '.join(why)}): "
                              + ", ".join(f"`{nm.rpartition('__mutmut_')[2]}`" for nm, _, _ in shown))
                detail.append("")
    denom = tot_k + tot_s
    if denom:
        lines.append(f"| **all** | | | {tot_k} | {tot_s} | | {tot_p} | **{100.0 * tot_k / denom:.1f} %** | |")
        lines.append("")
        lines.append(f"Counting the {tot_p} presentation-only mutants as survivors: "
                     f"{100.0 * tot_k / (denom + tot_p):.1f} %.")
    lines.append("")
    REPORT.write_text("\n".join(lines + detail + _coverage_section()) + "\n", encoding="utf-8")


def _coverage_section() -> list[str]:
    """The hand-written parts appended to the report: notes on the runs, then branch coverage."""
    out: list[str] = []
    for name in ("mutation-notes.md", "mutation-coverage.md"):
        part = REPO / "docs" / name
        if part.exists():
            out += ["", part.read_text(encoding="utf-8").rstrip()]
    return out


def _mutmut_version() -> str:
    try:
        from importlib.metadata import version
        return version("mutmut")
    except Exception:  # pragma: no cover - report still useful without it
        return "?"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("modules", nargs="*")
    p.add_argument("--all", action="store_true")
    p.add_argument("--report-only", action="store_true")
    p.add_argument("--max-children", type=int, default=2)
    p.add_argument("--rerun-survivors", action="store_true",
                   help="run only the stored entry's unkilled mutants again (module source unchanged), merge")
    p.add_argument("--out", type=Path, help="write the new entries to this JSON file instead of the results")
    p.add_argument("--merge", type=Path, help="merge the entries of this JSON file (from --out) into the results")
    a = p.parse_args(argv)
    results = json.loads(RESULTS.read_text(encoding="utf-8")) if RESULTS.exists() else {}
    if a.merge:
        results.update(json.loads(a.merge.read_text(encoding="utf-8")))
        RESULTS.write_text(json.dumps(results, indent=1, sort_keys=True) + "\n", encoding="utf-8")
        a.report_only = True
    modules = list(MODULE_TESTS) if a.all else a.modules
    unknown = [m for m in modules if m not in MODULE_TESTS]
    if unknown:
        print(f"mutation: error: no tests mapped for {', '.join(unknown)} (add them to MODULE_TESTS)",
              file=sys.stderr)
        return 2
    if not a.report_only and not MUTMUT.exists():
        print("mutation: error: mutmut is not installed in this environment "
              "(CCNORD_DEV=1 bin/setup, or pip install -r requirements-dev.lock)", file=sys.stderr)
        return 2
    if not a.report_only:
        for module in modules:
            print(f"[mutation] {module} ...", file=sys.stderr, flush=True)
            if a.rerun_survivors:
                if module not in results:
                    print(f"mutation: error: no stored results for {module} to rerun", file=sys.stderr)
                    return 2
                entry = rerun_survivors(module, results[module], a.max_children)
            else:
                entry = run_module(module, a.max_children)
            results[module] = entry
            k, eq, sv, _ = _classify(entry)
            print(f"[mutation] {module}: {len(entry['status'])} mutants, {k} killed, {len(sv)} survived, "
                  f"{len(eq)} equivalent, {entry['wall_s']} s", file=sys.stderr, flush=True)
            if a.out:
                own = json.loads(a.out.read_text(encoding="utf-8")) if a.out.exists() else {}
                own[module] = entry
                a.out.write_text(json.dumps(own, indent=1, sort_keys=True) + "\n", encoding="utf-8")
            else:
                RESULTS.write_text(json.dumps(results, indent=1, sort_keys=True) + "\n", encoding="utf-8")
    if a.out:
        return 0
    write_report(results)
    return 0


if __name__ == "__main__":
    sys.exit(main())
