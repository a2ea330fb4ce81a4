"""Automatic radius from nearest-neighbour spacing, colour fallbacks (elevation for LIDaR, CPK
for elements, never black) and the view's clip range: pure NumPy parts and the import."""

import numpy as np
import pytest

from pointao.importers import read
from pointao.importers.elements import element_color
from pointao.importers.spacing import automatic_radius, nearest_distances

from helpers import data


def brute_nearest(points, q):
    d = np.sqrt(((points[q][:, None] - points[None]) ** 2).sum(-1))
    d[d == 0] = np.inf
    return d.min(1)


@pytest.mark.parametrize("kind", ["volume", "plane", "clustered", "duplicates"])
def test_grid_search_finds_the_exact_nearest_neighbours(kind):
    rng = np.random.default_rng(1)
    p = {
        "volume": lambda: rng.uniform(0, 10, (6000, 3)),
        "plane": lambda: np.column_stack([rng.uniform(0, 100, (6000, 2)), rng.normal(0, 0.01, 6000)]),
        "clustered": lambda: np.concatenate([rng.normal(0, 1e-3, (3000, 3)), rng.uniform(0, 1000, (3000, 3))]),
        "duplicates": lambda: np.repeat(rng.uniform(0, 1, (3000, 3)), 2, axis=0),
    }[kind]()
    d = nearest_distances(p, 300, seed=5)
    q = np.sort(np.random.default_rng(5).choice(len(p), 300, replace=False))
    np.testing.assert_allclose(np.sort(d), np.sort(brute_nearest(p, q)), rtol=1e-12)


def test_no_spacing_without_two_distinct_points():
    assert automatic_radius(np.zeros((5, 3))) is None and automatic_radius(np.ones((1, 3))) is None


@pytest.mark.parametrize(
    "source,name",
    [
        ("laspy", "autzen_trim.laz"),
        ("laspy", "vegetation_1_3.las"),
        ("e57", "pipeSpherical.e57"),
        ("assimp", "Wuson.ply"),
    ],
)
def test_automatic_radius_is_half_to_one_nearest_neighbour_spacing_on_real_scans(source, name):
    ps = read(data(source, name))
    spacing = np.median(nearest_distances(ps.positions, sample=min(ps.count, 20000), seed=9))
    ratio = automatic_radius(ps.positions) / spacing
    assert 0.5 <= ratio <= 1.0, ratio


def test_cpk_colours_are_jmol_s():
    assert element_color("O") == (1.0, 13 / 255, 13 / 255) and element_color("c") == element_color("C")
    assert element_color("OW") is None


def test_blender_import_colour_fallbacks(blender, clean_scene, tmp_path):
    import laspy

    bpy = blender
    las = laspy.create(point_format=3, file_version="1.2")  # RGB fields, all zero
    rng = np.random.default_rng(0)
    las.header.scales, las.header.offsets = [0.01] * 3, [600_000, 5_000_000, 0]
    las.x, las.y = 600_000 + rng.uniform(0, 50, 400), 5_000_000 + rng.uniform(0, 50, 400)
    las.z = np.linspace(100, 140, 400)
    las.write(tmp_path / "zero_rgb.las")
    bpy.ops.import_scene.pointao_points(filepath=str(tmp_path / "zero_rgb.las"))
    ob = bpy.data.objects["zero_rgb"]
    c = np.empty(1600, np.float32)
    ob.data.attributes["color"].data.foreach_get("color", c)
    c = c.reshape(400, 4)
    assert c[:, :3].max(1).min() > 0.01  # never black
    assert ob["pointao_color_attribute"] == "z" and list(ob["pointao_color_range"]) == pytest.approx(
        [100, 140], abs=0.01
    )
    assert np.abs(c[0] - c[-1]).max() > 0.3  # low and high points differ: colour by elevation
    # elements: CPK colours (a LAMMPS dump naming its elements)
    from helpers import DUMP

    (tmp_path / "w.dump").write_text(DUMP)
    bpy.ops.import_scene.pointao_points(filepath=str(tmp_path / "w.dump"))
    mesh = bpy.data.objects["w"].data
    c = np.empty(4 * len(mesh.vertices), np.float32)
    mesh.attributes["color"].data.foreach_get("color", c)
    from pointao.importers.pointset import srgb_to_linear

    h, o = (srgb_to_linear(element_color(e)) for e in ("H", "O"))
    np.testing.assert_allclose(c.reshape(-1, 4)[:, :3], [h, h, o], atol=1e-6)  # the dump's atoms: H, H, O


def test_view_clip_range_fits_the_data(blender, clean_scene):
    from pointao.pointao_addon.blender.importer import frame_new_object
    from pointao.pointao_addon.core.points import view_clip_range

    start, end = view_clip_range(5_000.0)  # a LIDaR tile of 5 km: the default 1,000 m clip end hides it
    assert end >= 20 * 5_000 and start == pytest.approx(5.0)  # depth steps ~ d^2 / (start 2^24): 1.2 m from 10 km
    assert view_clip_range(10.0) == pytest.approx((0.01, 1000.0))  # Blender's defaults fit a 10 m scene
    assert view_clip_range(1e-8)[0] < 1e-8 / 100  # nanometre particles
    ob = blender.data.objects["Camera"]
    frame_new_object(blender.context, ob)  # the bpy module has no 3D view to frame: no error
