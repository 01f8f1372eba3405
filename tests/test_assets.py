"""Procedural meshes and textures, and user-supplied assets (real trimesh, Pillow, colour-science)."""

from __future__ import annotations

import io
import os
import struct
import subprocess
import sys
import zlib

import numpy as np
import pytest
import trimesh
from PIL import Image

from ccnord_usd.errors import InputError
from ccnord_usd.scene import meshes, textures, user_assets
from ccnord_usd.scene.meshes import CLOSEUP_KINDS, INDOOR_KINDS, SMOOTH_ANGLE_DEG, make_mesh, make_room_shell, make_surface
from ccnord_usd.scene.textures import TEXTURE_KINDS, encode_png, make_texture, srgb_decode, srgb_encode

SEEDS = (0, 1, 2)


def rng(seed: int) -> np.random.Generator:
    return np.random.Generator(np.random.PCG64(seed))


def face_normals(m: meshes.MeshData) -> np.ndarray:
    tri = m.points[m.faces].astype(np.float64)
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    return n / np.linalg.norm(n, axis=1)[:, None]


def check_valid(m: meshes.MeshData, resting: bool = True) -> None:
    k = m.triangle_count
    assert m.points.dtype == np.float32 and m.points.ndim == 2 and m.points.shape[1] == 3
    assert m.face_vertex_indices.dtype == np.int32 and m.face_vertex_indices.shape == (3 * k,)
    assert m.normals.dtype == np.float32 and m.normals.shape == (3 * k, 3)
    assert m.st.dtype == np.float32 and m.st.shape == (3 * k, 2)
    assert k > 0
    for a in (m.points, m.normals, m.st):
        assert np.all(np.isfinite(a))
    assert m.face_vertex_indices.min() >= 0 and m.face_vertex_indices.max() < m.points.shape[0]
    # every point is used
    assert np.unique(m.face_vertex_indices).shape[0] == m.points.shape[0]
    np.testing.assert_allclose(np.linalg.norm(m.normals, axis=1), 1.0, atol=1e-6)
    # normals agree with the winding: within the smoothing angle of the geometric normal
    dots = np.einsum("ij,ij->i", np.repeat(face_normals(m), 3, axis=0), m.normals)
    assert dots.min() > np.cos(np.deg2rad(SMOOTH_ANGLE_DEG)) - 1e-4
    if resting:
        assert m.points[:, 2].min() == 0.0
        lo, hi = m.points.min(axis=0), m.points.max(axis=0)
        np.testing.assert_allclose((lo[:2] + hi[:2]) / 2, 0.0, atol=1e-6)
        xy = m.points[:, :2].astype(np.float64)
        assert m.footprint_radius == pytest.approx(np.sqrt((xy**2).sum(axis=1)).max())
        assert m.height == pytest.approx(float(hi[2]))
        assert m.footprint_radius > 0


# ------------------------------------------------------------------------------ meshes


def test_kind_lists_cover_the_brief():
    for kind in ("box", "sphere", "cylinder", "cone", "capsule", "torus", "superellipsoid", "vase", "bowl", "star_prism", "twisted_box"):
        assert kind in CLOSEUP_KINDS
    for kind in ("table", "chair", "cabinet", "shelf", "sofa", "lamp"):
        assert kind in INDOOR_KINDS
    assert not set(CLOSEUP_KINDS) & set(INDOOR_KINDS)
    assert meshes.MESH_KINDS == CLOSEUP_KINDS + INDOOR_KINDS


@pytest.mark.parametrize("kind", CLOSEUP_KINDS + INDOOR_KINDS)
def test_every_mesh_kind_is_valid_closed_and_sized(kind):
    for seed in SEEDS:
        m = make_mesh(kind, rng(seed))
        assert m.kind == kind
        check_valid(m)
        assert m.height > 0
        # closed and outward: trimesh without merging (parts of furniture are separate shells)
        tm = m.to_trimesh()
        assert tm.is_watertight, kind
        assert tm.is_winding_consistent, kind
        assert tm.volume > 0.0, kind
        extent = float(np.max(np.ptp(m.points, axis=0)))
        if kind in CLOSEUP_KINDS:
            assert 0.04 <= extent <= 0.35, (kind, extent)
            assert 12 <= m.triangle_count <= 3000
        else:
            assert 0.25 <= extent <= 2.5, (kind, extent)
            assert 12 <= m.triangle_count <= 2000
        # UVs: about one tile per object (close-up) or per 0.5 m (furniture), never degenerate
        span = np.ptp(m.st, axis=0)
        assert np.all(span >= 0.2) and np.all(span <= 12.0), (kind, span)


@pytest.mark.parametrize("kind", CLOSEUP_KINDS + INDOOR_KINDS)
def test_meshes_are_deterministic_and_vary_with_the_seed(kind):
    a, b, c = make_mesh(kind, rng(5)), make_mesh(kind, rng(5)), make_mesh(kind, rng(6))
    for name in ("points", "face_vertex_indices", "normals", "st"):
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype and x.tobytes() == y.tobytes()
    assert a.points.shape != c.points.shape or not np.array_equal(a.points, c.points)


def test_mesh_arrays_are_read_only():
    m = make_mesh("box", rng(0))
    with pytest.raises(ValueError):
        m.points[0, 0] = 1.0
    source = np.zeros((3, 3), np.float32)
    meshes.MeshData("x", source, np.arange(3, dtype=np.int32), np.tile([0, 0, 1], (3, 1)).astype(np.float32), np.zeros((3, 2), np.float32))
    source[0, 0] = 1.0  # the caller's array stays writable (MeshData keeps its own copy)


def test_make_mesh_draws_only_from_the_given_generator():
    g = rng(11)
    make_mesh("table", g)
    after_one = g.random()
    g2 = rng(11)
    np.random.seed(123)  # the global RNG must not matter
    make_mesh("table", g2)
    assert g2.random() == after_one


def test_curved_parts_are_smooth_and_edges_are_flat():
    sphere = make_mesh("sphere", rng(0))
    centre = np.array([0.0, 0.0, sphere.height / 2])
    radial = sphere.points[sphere.face_vertex_indices].astype(np.float64) - centre
    radial /= np.linalg.norm(radial, axis=1)[:, None]
    assert np.einsum("ij,ij->i", radial, sphere.normals).min() > 0.999  # smooth: like the true normal

    box = make_mesh("box", rng(0))
    np.testing.assert_allclose(box.normals, np.repeat(face_normals(box), 3, axis=0), atol=1e-6)  # flat
    assert np.unique(np.round(box.normals, 5), axis=0).shape[0] == 6

    cyl = make_mesh("cylinder", rng(0))
    corners = cyl.points[cyl.face_vertex_indices]
    top = np.isclose(corners[:, 2], cyl.height) & (np.repeat(face_normals(cyl)[:, 2], 3) > 0.99)
    assert top.sum() > 0
    np.testing.assert_allclose(cyl.normals[top], [[0.0, 0.0, 1.0]] * int(top.sum()), atol=1e-6)  # cap flat
    side = np.abs(np.repeat(face_normals(cyl)[:, 2], 3)) < 0.01
    assert np.abs(cyl.normals[side, 2]).max() < 1e-6  # side normals horizontal
    # smooth around the side: corners at the same point on the side share one normal
    key = np.round(corners[side], 6)
    _, inv = np.unique(key, axis=0, return_inverse=True)
    n_side = cyl.normals[side]
    for g in range(3):
        members = n_side[inv.reshape(-1) == g]
        assert np.ptp(members, axis=0).max() < 1e-6


CURVED = ("sphere", "cylinder", "cone", "capsule", "torus", "superellipsoid", "vase", "bowl", "torus_knot", "big_cylinder", "big_sphere")


@pytest.mark.parametrize("kind", CURVED)
def test_wrapped_uvs_have_no_seam_triangles(kind):
    # a triangle across the angular seam would span nearly a whole repeat of u (about 1 or
    # more); with integer repeats around the axis and the seam unwrapped, side triangles span
    # a small part (caps and poles, |n_z| > 0.75, use planar or pole-averaged u and are left out)
    for seed in SEEDS:
        m = make_mesh(kind, rng(seed))
        side = np.abs(face_normals(m)[:, 2]) < 0.75
        span = np.ptp(m.st.reshape(-1, 3, 2)[side], axis=1)
        assert span[:, 0].max() <= 0.75, (kind, seed, span.max())


def test_normals_do_not_depend_on_the_chunk_size(monkeypatch):
    m = make_mesh("torus_knot", rng(0))
    p, f = m.points.astype(np.float64), m.faces
    whole = meshes.faceted_normals(p, f)
    monkeypatch.setattr(meshes, "_PAIR_CHUNK", 1000)
    assert meshes.faceted_normals(p, f).tobytes() == whole.tobytes()
    np.testing.assert_allclose(whole, m.normals, atol=1e-6)


def test_unknown_mesh_kind_is_refused():
    with pytest.raises(ValueError, match="unknown mesh kind"):
        make_mesh("teapot", rng(0))


def test_surface_plane():
    s = make_surface(1.2, 0.8, subdivisions=3)
    check_valid(s)
    assert s.triangle_count == 18
    assert np.all(s.points[:, 2] == 0.0)
    np.testing.assert_allclose(s.bounds, [[-0.6, -0.4, 0.0], [0.6, 0.4, 0.0]], atol=1e-6)
    np.testing.assert_allclose(s.normals, np.tile([0.0, 0.0, 1.0], (54, 1)))
    corners = s.points[s.face_vertex_indices]
    np.testing.assert_allclose(s.st, (corners[:, :2] + [0.6, 0.4]) / 0.5, atol=1e-6)
    with pytest.raises(ValueError):
        make_surface(0.0, 1.0)


def test_room_shell_faces_into_the_room():
    w, d, h = 5.0, 4.0, 2.7
    shell = make_room_shell(w, d, h)
    assert list(shell) == ["floor", "wall_north", "wall_south", "wall_east", "wall_west"]
    inside = np.array([0.0, 0.0, h / 2])
    for name, m in shell.items():
        check_valid(m, resting=False)
        corners = m.points[m.face_vertex_indices].astype(np.float64)
        assert np.einsum("ij,ij->i", inside - corners, m.normals).min() > 0, name
        lo, hi = m.bounds
        assert lo[2] == 0.0 and hi[2] == pytest.approx(0.0 if name == "floor" else h)
    np.testing.assert_allclose(shell["floor"].bounds, [[-w / 2, -d / 2, 0], [w / 2, d / 2, 0]])
    assert np.all(shell["wall_north"].points[:, 1] == np.float32(d / 2))
    assert np.all(shell["wall_south"].points[:, 1] == np.float32(-d / 2))
    assert np.all(shell["wall_east"].points[:, 0] == np.float32(w / 2))
    assert np.all(shell["wall_west"].points[:, 0] == np.float32(-w / 2))
    np.testing.assert_allclose(np.ptp(shell["wall_east"].st, axis=0), [d / 0.5, h / 0.5], rtol=1e-6)


# ------------------------------------------------------------------------------ sRGB


def test_srgb_matches_colour_science_and_round_trips():
    import colour

    x = np.linspace(0.0, 1.0, 10001)
    np.testing.assert_allclose(srgb_encode(x), colour.models.eotf_inverse_sRGB(x), rtol=0, atol=1e-12)
    np.testing.assert_allclose(srgb_decode(x), colour.models.eotf_sRGB(x), rtol=0, atol=1e-12)
    np.testing.assert_allclose(srgb_decode(srgb_encode(x)), x, rtol=0, atol=1e-12)
    u = np.arange(256) / 255.0
    np.testing.assert_allclose(srgb_encode(srgb_decode(u)), u, rtol=0, atol=1e-12)
    assert srgb_encode(np.array(0.5)) == pytest.approx(0.7353569830524495, abs=1e-15)
    assert srgb_encode(np.array(0.0031308)) == pytest.approx(12.92 * 0.0031308)
    assert srgb_encode(np.array(0.5)).dtype == np.float64


def test_srgb_clips_and_refuses_nan():
    # the formula gives 1.055 - 0.055 = 1 - 2**-53 at 1 (kept exact, not patched)
    np.testing.assert_allclose(srgb_encode(np.array([-1.0, -np.inf, 2.0, np.inf])), [0.0, 0.0, 1.0, 1.0], atol=2e-16)
    np.testing.assert_array_equal(srgb_decode(np.array([-0.5, 1.5])), [0.0, 1.0])
    with pytest.raises(ValueError, match="NaN"):
        srgb_encode(np.array([0.2, np.nan]))
    with pytest.raises(ValueError, match="NaN"):
        srgb_decode(np.array([np.nan]))


# ------------------------------------------------------------------------------ textures


def neighbour_steps(img: np.ndarray) -> np.ndarray:
    a = img.astype(np.int32)
    return np.concatenate([np.abs(np.diff(a, axis=0)).max(axis=2).ravel(), np.abs(np.diff(a, axis=1)).max(axis=2).ravel()])


def line_steps(img: np.ndarray, axis: int) -> np.ndarray:
    """Mean colour step across each of the ``size`` lines between rows (axis 0) or columns,
    the last entry being the wrap-around line (last row/column to the first)."""
    a = img.astype(np.int32)
    step = np.abs(np.roll(a, -1, axis=axis) - a).max(axis=2)
    return step.mean(axis=1 - axis)


def seam_like_interior(img: np.ndarray, axis: int) -> bool:
    lines = line_steps(img, axis)
    return bool(lines[-1] <= 1.25 * lines[:-1].max() + 0.5)


def test_seam_check_catches_a_non_tileable_texture():
    for kind in ("smooth_noise", "gradient"):
        img = make_texture(kind, rng(7), 150)[:100, :100]  # a crop is no longer periodic
        assert not (seam_like_interior(img, 0) and seam_like_interior(img, 1)), kind


def n_colours(img: np.ndarray) -> int:
    return int(np.unique(img.reshape(-1, 3), axis=0).shape[0])


@pytest.mark.parametrize("kind", TEXTURE_KINDS)
def test_every_texture_kind_is_valid_tileable_and_in_albedo_range(kind):
    lo = int(np.rint(srgb_encode(np.array(textures.ALBEDO_MIN)) * 255))
    hi = int(np.rint(srgb_encode(np.array(textures.ALBEDO_MAX)) * 255))
    for seed in range(8):
        for size in (64, 100):
            img = make_texture(kind, rng(seed), size)
            assert img.shape == (size, size, 3) and img.dtype == np.uint8 and img.flags.c_contiguous
            assert img.min() >= lo and img.max() <= hi
            # tileable: the wrap-around line is like the lines inside (a non-tileable texture's
            # seam would be a line of unrelated colours, far above every interior line)
            for axis in (0, 1):
                assert seam_like_interior(img, axis), (kind, seed, size, axis)


@pytest.mark.parametrize("kind", TEXTURE_KINDS)
def test_textures_are_deterministic_with_identical_png_bytes(kind):
    a, b = make_texture(kind, rng(3)), make_texture(kind, rng(3))
    assert a.tobytes() == b.tobytes()
    pa, pb = encode_png(a), encode_png(b)
    assert pa == pb
    np.testing.assert_array_equal(np.asarray(Image.open(io.BytesIO(pa))), a)
    assert not np.array_equal(make_texture(kind, rng(4)), a)


def png_chunk_types(data: bytes) -> list[bytes]:
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    pos, types = 8, []
    while pos < len(data):
        (length,) = struct.unpack(">I", data[pos : pos + 4])
        kind = data[pos + 4 : pos + 8]
        body = data[pos + 8 : pos + 8 + length]
        (crc,) = struct.unpack(">I", data[pos + 8 + length : pos + 12 + length])
        assert zlib.crc32(kind + body) == crc
        types.append(kind)
        pos += 12 + length
    return types


def test_png_has_no_metadata_and_rejects_bad_arrays():
    img = make_texture("motif", rng(0), 32)
    assert set(png_chunk_types(encode_png(img))) == {b"IHDR", b"IDAT", b"IEND"}
    with pytest.raises(ValueError):
        encode_png(img.astype(np.float32))
    with pytest.raises(ValueError):
        encode_png(img[:, :, :2])


def test_uniform_has_one_colour():
    for seed in SEEDS:
        assert n_colours(make_texture("uniform", rng(seed))) == 1


def test_smooth_kinds_vary_gently():
    for kind in ("gradient", "smooth_noise"):
        for seed in SEEDS:
            img = make_texture(kind, rng(seed))
            assert n_colours(img) >= 20, kind
            steps = neighbour_steps(img)
            assert np.percentile(steps, 99) <= 16 and steps.max() <= 32, (kind, steps.max())


def test_sharp_has_hard_edges_between_flat_regions():
    for seed in range(6):
        img = make_texture("sharp", rng(seed))
        steps = neighbour_steps(img)
        assert 2 <= n_colours(img) <= 8
        assert np.mean(steps == 0) > 0.9  # flat regions
        assert np.sum(steps >= 20) >= 50  # hard edges, not ramps: no step between 1 and 19
        assert np.count_nonzero((steps > 0) & (steps < 8)) == 0  # no ramps: every change is a jump


def test_motif_repeats_shapes_on_a_dominant_ground():
    for seed in range(6):
        img = make_texture("motif", rng(seed))
        colours, counts = np.unique(img.reshape(-1, 3), axis=0, return_counts=True)
        assert 2 <= colours.shape[0] <= 3
        assert counts.max() / counts.sum() > 0.4  # the ground dominates
        motif = np.any(img != colours[np.argmax(counts)], axis=2)
        assert motif.mean() > 0.02
        # the motif repeats: at least two separate runs of motif pixels along some row or column
        runs_r = np.count_nonzero(np.diff(motif.astype(np.int8), axis=1) == 1, axis=1).max()
        runs_c = np.count_nonzero(np.diff(motif.astype(np.int8), axis=0) == 1, axis=0).max()
        assert max(runs_r, runs_c) >= 2


def smallest_period(img: np.ndarray, axis: int) -> int:
    for p in range(1, img.shape[axis] + 1):
        if np.array_equal(np.roll(img, p, axis=axis), img):
            return p
    raise AssertionError("unreachable")


def test_pattern_is_periodic_within_the_tile():
    for seed in range(9):
        img = make_texture("pattern", rng(seed))
        p0, p1 = smallest_period(img, 0), smallest_period(img, 1)
        assert max(p0, p1) <= 128 and max(p0, p1) > 1  # repeats at least twice, is not constant
        assert 256 % p0 == 0 and 256 % p1 == 0


def test_texture_kinds_differ_in_statistics():
    counts = {k: np.median([n_colours(make_texture(k, rng(s))) for s in range(5)]) for k in TEXTURE_KINDS}
    assert counts["uniform"] == 1
    assert counts["smooth_noise"] > 50 and counts["gradient"] > 20
    for k in ("sharp", "motif", "pattern"):
        assert 2 <= counts[k] <= 12


def test_unknown_texture_kind_and_bad_size_are_refused():
    with pytest.raises(ValueError, match="unknown texture kind"):
        make_texture("marble", rng(0))
    with pytest.raises(ValueError):
        make_texture("uniform", rng(0), 4)


# ------------------------------------------------------------------------------ user meshes


def test_list_user_meshes_is_sorted_and_filtered(tmp_path):
    for name in ("b.obj", "A.PLY", "c.glb", "notes.txt", ".hidden.obj"):
        (tmp_path / name).write_bytes(b"x")
    (tmp_path / "sub.obj").mkdir()
    assert [p.name for p in user_assets.list_user_meshes(tmp_path)] == ["A.PLY", "b.obj", "c.glb"]
    with pytest.raises(InputError, match="missing"):
        user_assets.list_user_meshes(tmp_path / "missing")


def box_at(extents, offset) -> trimesh.Trimesh:
    m = trimesh.creation.box(extents=extents)
    m.apply_translation(offset)
    return m


@pytest.mark.parametrize("suffix", [".obj", ".ply", ".glb"])
def test_load_user_mesh_rescales_and_rests(tmp_path, suffix):
    path = tmp_path / f"thing{suffix}"
    box_at([0.5, 2.0, 1.0], [3.0, -1.0, 5.0]).export(path)
    m = user_assets.load_user_mesh(path, 0.3, up_axis="Z")
    assert m.kind == f"user:thing{suffix}"
    check_valid(m)
    assert m.triangle_count == 12
    np.testing.assert_allclose(np.ptp(m.points, axis=0), [0.075, 0.3, 0.15], rtol=1e-6)
    tm = m.to_trimesh()
    assert tm.is_watertight and tm.volume > 0
    # default up axes: glTF and OBJ +Y up (the 2 m side becomes the height), PLY +Z up
    d = user_assets.load_user_mesh(path, 0.3)
    expected_height = 0.3 if suffix in (".glb", ".obj") else 0.15
    assert d.height == pytest.approx(expected_height, rel=1e-6)


def test_glb_scene_is_merged_and_inside_out_mesh_is_fixed(tmp_path):
    scene = trimesh.Scene()
    scene.add_geometry(box_at([1, 1, 1], [0, 0, 0]), node_name="a")
    ball = trimesh.creation.icosphere(subdivisions=2, radius=0.5)
    scene.add_geometry(ball, node_name="b", transform=trimesh.transformations.translation_matrix([3, 0, 0]))
    path = tmp_path / "scene.glb"
    scene.export(path)
    m = user_assets.load_user_mesh(path, 1.0, up_axis="Z")
    check_valid(m)
    assert m.triangle_count == 12 + len(ball.faces)
    np.testing.assert_allclose(np.ptp(m.points, axis=0), [1.0, 0.25, 0.25], rtol=1e-5)
    flipped = box_at([1, 1, 1], [0, 0, 0])
    flipped.faces = flipped.faces[:, ::-1]
    p2 = tmp_path / "inside_out.ply"
    flipped.export(p2)
    fixed = user_assets.load_user_mesh(p2, 1.0)
    assert fixed.to_trimesh().volume > 0
    check_valid(fixed)


def test_uvs_from_file_are_kept(tmp_path):
    box = trimesh.creation.box(extents=[1, 1, 1])
    uv = np.stack([box.vertices[:, 0] + 0.5, box.vertices[:, 1] * 0.25 + 0.5], axis=1)
    box.visual = trimesh.visual.TextureVisuals(uv=uv, image=Image.new("RGB", (4, 4), (200, 10, 10)))
    path = tmp_path / "uv.obj"
    box.export(path)
    m = user_assets.load_user_mesh(path, 2.0, up_axis="Z")
    check_valid(m)
    # each corner's st is the file's uv of that corner's position
    corners = m.points[m.face_vertex_indices].astype(np.float64) / 2.0 + [0.0, 0.0, -0.5]
    np.testing.assert_allclose(m.st[:, 0], corners[:, 0] + 0.5, atol=1e-5)
    np.testing.assert_allclose(m.st[:, 1], corners[:, 1] * 0.25 + 0.5, atol=1e-5)
    # without UVs: box projection (one tile per object, clipped to 0.5 m)
    plain = tmp_path / "plain.ply"
    trimesh.creation.box(extents=[1, 1, 1]).export(plain)
    q = user_assets.load_user_mesh(plain, 0.2)
    up = np.repeat(face_normals(q)[:, 2] > 0.99, 3)
    np.testing.assert_allclose(np.ptp(q.st[up], axis=0), [1.0, 1.0], rtol=1e-5)


def test_user_mesh_loading_is_deterministic(tmp_path):
    path = tmp_path / "ball.ply"
    trimesh.creation.icosphere(subdivisions=2).export(path)
    a = user_assets.load_user_mesh(path, 0.1)
    b = user_assets.load_user_mesh(path, 0.1)
    for name in ("points", "face_vertex_indices", "normals", "st"):
        assert getattr(a, name).tobytes() == getattr(b, name).tobytes()


@pytest.mark.parametrize(
    "name, content",
    [
        ("garbage.glb", b"\x00\x01 definitely not a glb file"),
        ("garbage.ply", b"this is not a ply header\n"),
        ("empty.obj", b""),
        ("nofaces.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\n"),
        ("flat.obj", b"v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n"),
    ],
)
def test_bad_mesh_files_raise_input_error_naming_the_file(tmp_path, name, content):
    path = tmp_path / name
    path.write_bytes(content)
    with pytest.raises(InputError) as info:
        user_assets.load_user_mesh(path, 0.2)
    assert name in str(info.value)
    assert "\n" not in str(info.value)


def test_too_big_user_mesh_is_refused(tmp_path, monkeypatch):
    path = tmp_path / "big.ply"
    trimesh.creation.icosphere(subdivisions=2).export(path)  # 320 triangles
    monkeypatch.setattr(user_assets, "MAX_USER_TRIANGLES", 100)
    with pytest.raises(InputError, match="big.ply.*320 triangles"):
        user_assets.load_user_mesh(path, 0.2)


def test_missing_mesh_and_bad_target_size(tmp_path):
    with pytest.raises(InputError, match="nothing.obj"):
        user_assets.load_user_mesh(tmp_path / "nothing.obj", 0.2)
    path = tmp_path / "ok.ply"
    trimesh.creation.box().export(path)
    with pytest.raises(ValueError):
        user_assets.load_user_mesh(path, 0.0)


# ------------------------------------------------------------------------------ user textures


def test_list_user_textures_is_sorted_and_filtered(tmp_path):
    for name in ("z.png", "B.JPG", "a.jpeg", "x.gif", ".h.png"):
        (tmp_path / name).write_bytes(b"x")
    assert [p.name for p in user_assets.list_user_textures(tmp_path)] == ["B.JPG", "a.jpeg", "z.png"]
    with pytest.raises(InputError):
        user_assets.list_user_textures(tmp_path / "z.png")


def test_load_user_texture_png_jpeg_modes(tmp_path):
    source = make_texture("sharp", rng(1), 64)
    same = tmp_path / "same.png"
    Image.fromarray(source).save(same)
    np.testing.assert_array_equal(user_assets.load_user_texture(same, 64), source)  # no resize: exact

    rgba = np.concatenate([source, np.full((64, 64, 1), 7, np.uint8)], axis=2)
    wide = tmp_path / "wide.png"
    Image.fromarray(np.concatenate([rgba, rgba], axis=1)).save(wide)  # 128 x 64: centre crop
    out = user_assets.load_user_texture(wide, 64)
    assert out.shape == (64, 64, 3) and out.dtype == np.uint8
    np.testing.assert_array_equal(out, np.roll(source, -32, axis=1))

    jpg = tmp_path / "photo.jpg"
    Image.fromarray(make_texture("smooth_noise", rng(2), 300)).save(jpg, quality=95)
    a, b = user_assets.load_user_texture(jpg, 256), user_assets.load_user_texture(jpg, 256)
    assert a.shape == (256, 256, 3) and a.tobytes() == b.tobytes()

    grey16 = tmp_path / "grey16.png"
    Image.fromarray(np.full((16, 16), 65535 // 2, np.uint16)).save(grey16)
    g = user_assets.load_user_texture(grey16, 16)
    assert g.shape == (16, 16, 3) and np.all(g == 127)

    grey8 = tmp_path / "grey8.png"
    Image.fromarray(np.full((16, 16), 200, np.uint8), mode="L").save(grey8)
    assert np.all(user_assets.load_user_texture(grey8, 8) == 200)


@pytest.mark.parametrize("name", ["garbage.png", "truncated.png", "empty.jpg"])
def test_bad_images_raise_input_error_naming_the_file(tmp_path, name):
    path = tmp_path / name
    if name == "truncated.png":
        path.write_bytes(encode_png(make_texture("smooth_noise", rng(0), 128))[:400])
    elif name == "garbage.png":
        path.write_bytes(b"\x89PNG but not really")
    else:
        path.write_bytes(b"")
    with pytest.raises(InputError) as info:
        user_assets.load_user_texture(path)
    assert name in str(info.value) and "\n" not in str(info.value)
    with pytest.raises(InputError, match="absent.png"):
        user_assets.load_user_texture(tmp_path / "absent.png")


# ------------------------------------------------------------------------------ across processes

_DIGEST_SCRIPT = """
import hashlib, numpy as np
from ccnord_usd.scene.meshes import MESH_KINDS, make_mesh
from ccnord_usd.scene.textures import TEXTURE_KINDS, make_texture, encode_png
h = hashlib.sha256()
for k in MESH_KINDS:
    m = make_mesh(k, np.random.Generator(np.random.PCG64(9)))
    for a in (m.points, m.face_vertex_indices, m.normals, m.st):
        h.update(a.tobytes())
for k in TEXTURE_KINDS:
    h.update(encode_png(make_texture(k, np.random.Generator(np.random.PCG64(9)), 64)))
print(h.hexdigest())
"""


def test_assets_are_identical_across_processes_and_hash_seeds():
    digests = set()
    for hash_seed in ("0", "4242"):
        env = dict(os.environ, PYTHONHASHSEED=hash_seed)
        out = subprocess.run([sys.executable, "-c", _DIGEST_SCRIPT], env=env, capture_output=True, text=True, check=True)
        digests.add(out.stdout.strip())
    assert len(digests) == 1 and len(digests.pop()) == 64
