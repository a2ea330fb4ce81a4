"""Outside PointAO: the colour material in Cycles, EEVEE and Workbench, georeferenced tiles near the
world origin so Cycles' float32 spheres stay round, tiles of one survey lining up, and the
command line framing data at UTM coordinates as it frames them at the origin. Renders are
64 x 48, 4 samples."""

import numpy as np
import pytest


def run_import(bpy, path, **kw):
    return bpy.ops.import_scene.pointao_points(filepath=str(path), **kw)


def render(bpy, scene, path, engine="CYCLES"):
    from pointao.pointao_addon.core.images import read_png

    scene.render.engine = engine
    if engine == "CYCLES":
        scene.cycles.samples, scene.cycles.device = 4, "CPU"
        scene.cycles.use_denoising = False
    if engine == "BLENDER_WORKBENCH":
        scene.display.shading.light, scene.display.shading.color_type = "FLAT", "VERTEX"
    scene.render.film_transparent = True
    scene.render.image_settings.file_format, scene.render.image_settings.color_mode = "PNG", "RGBA"
    scene.render.filepath = str(path)
    bpy.ops.render.render(write_still=True)
    return read_png(path).astype(np.float64) / 255.0


def light(bpy, scene):
    sun = bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", "SUN"))
    sun.data.energy = 4.0
    scene.collection.objects.link(sun)
    if scene.world is None:
        scene.world = bpy.data.worlds.new("World")
    scene.world.color = (0.3, 0.3, 0.3)


def two_colour_ply(path, base=(0.0, 0.0, 0.0)):
    """Red points on the left (x < 0), blue on the right, in a 4 x 2 plane."""
    g = np.stack(np.meshgrid(np.linspace(-2, 2, 17), np.linspace(-1, 1, 9)), -1).reshape(-1, 2)
    n = len(g)
    rows = np.zeros(n, [("p", "<f8", 3), ("c", "u1", 3)])
    rows["p"] = np.column_stack([g, np.zeros(n)]) + np.asarray(base)
    rows["c"] = np.where(g[:, :1] < 0, [255, 0, 0], [0, 0, 255])
    head = (
        f"ply\nformat binary_little_endian 1.0\nelement vertex {n}\nproperty double x\nproperty double y\n"
        "property double z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n"
    )
    path.write_bytes(head.encode() + rows.tobytes())


def look_down(scene, centre, height=6.0):
    cam = scene.camera
    cam.location = (centre[0], centre[1], centre[2] + height)
    cam.rotation_euler = (0, 0, 0)
    cam.data.clip_start, cam.data.clip_end = 0.1, 100


def eevee_engine(scene):
    """EEVEE's identifier: BLENDER_EEVEE_NEXT in 4.2-4.5, BLENDER_EEVEE again from 5.0."""
    names = [e.identifier for e in scene.render.bl_rna.properties["engine"].enum_items]
    return "BLENDER_EEVEE_NEXT" if "BLENDER_EEVEE_NEXT" in names else "BLENDER_EEVEE"


def halves(img):
    """Mean RGB of the foreground's left and right halves."""
    fg = img[..., 3] > 0.5
    left, right = fg.copy(), fg.copy()
    left[:, img.shape[1] // 2 :], right[:, : img.shape[1] // 2] = False, False
    assert left.sum() > 50 and right.sum() > 50
    return img[left][:, :3].mean(0), img[right][:, :3].mean(0)


@pytest.mark.parametrize("engine", ["CYCLES", "EEVEE", "BLENDER_WORKBENCH", "POINTAO"])
def test_every_engine_shows_the_imported_colours(blender, clean_scene, tmp_path, engine):
    """One imported file, red on the left and blue on the right, in each engine. Workbench
    (Attribute colour) needs Mesh Spheres: it draws a point cloud in one colour."""
    bpy = blender
    two_colour_ply(tmp_path / "two.ply")
    run_import(bpy, tmp_path / "two.ply", mesh_spheres=engine == "BLENDER_WORKBENCH")
    light(bpy, clean_scene)
    look_down(clean_scene, (0, 0, 0))
    if engine == "EEVEE":
        engine = eevee_engine(clean_scene)
        clean_scene.eevee.taa_render_samples = 1
        clean_scene.eevee.use_shadows = False  # 7 s instead of 23 s of shader compiles on llvmpipe
        bpy.data.objects["Sun"].data.use_shadow = False
    (lr, lg, lb), (rr, rg, rb) = halves(render(bpy, clean_scene, tmp_path / "out.png", engine))
    assert lr > 2 * lb and lr > 1.5 * lg, (lr, lg, lb)  # red left
    assert rb > 2 * rr and rb > 1.5 * rg, (rr, rg, rb)  # blue right: the material reads 'color'


def test_workbench_draws_a_point_cloud_in_one_colour_and_mesh_spheres_switch_at_once(blender, clean_scene, tmp_path):
    """Why Mesh Spheres exists: Blender's Workbench point-cloud shader takes its colour from
    the material only. The switch on the object takes effect without a new import."""
    bpy = blender
    two_colour_ply(tmp_path / "two.ply")
    run_import(bpy, tmp_path / "two.ply")
    look_down(clean_scene, (0, 0, 0))
    left, right = halves(render(bpy, clean_scene, tmp_path / "a.png", "BLENDER_WORKBENCH"))
    assert np.abs(left - right).max() < 0.02  # one colour
    spheres = render(bpy, clean_scene, tmp_path / "p.png", "POINTAO")
    ob = bpy.data.objects["two"]
    ob.pointao_import.mesh_spheres = True
    mesh = ob.evaluated_get(bpy.context.evaluated_depsgraph_get()).data
    assert len(mesh.polygons) == 20 * 153 and mesh.color_attributes.active_color_name == "color"
    left, right = halves(render(bpy, clean_scene, tmp_path / "b.png", "BLENDER_WORKBENCH"))
    assert left[0] > 2 * left[2] and right[2] > 2 * right[0]
    # PointAO draws the points as spheres whatever the display mesh
    assert np.abs(render(bpy, clean_scene, tmp_path / "q.png", "POINTAO") - spheres).max() < 1e-6


def test_points_without_colours_take_the_object_colour_in_cycles(blender, clean_scene, tmp_path):
    bpy = blender
    two_colour_ply(tmp_path / "two.ply")
    run_import(bpy, tmp_path / "two.ply", color_mode="NONE")
    bpy.data.objects["two"].color = (0.0, 1.0, 0.0, 1.0)
    light(bpy, clean_scene)
    look_down(clean_scene, (0, 0, 0))
    for rgb in halves(render(bpy, clean_scene, tmp_path / "g.png")):
        assert rgb[1] > 1.4 * rgb[0] and rgb[1] > 1.4 * rgb[2], rgb  # green, not black
    run_import(bpy, tmp_path / "two.ply", color_mode="CONSTANT", color_constant=(1.0, 0.5, 0.0, 1.0))
    bpy.data.objects.remove(bpy.data.objects["two"])
    (r, g, b), _ = halves(render(bpy, clean_scene, tmp_path / "o.png"))
    assert r > g > 1.5 * b, (r, g, b)  # orange


def _mask(bpy, scene, tmp_path, base, name):
    np.save(
        tmp_path / f"{name}.npy",
        np.column_stack([np.array([[-1.5, 0, 0], [0, 0, 0], [1.5, 0, 0.2]]) + np.asarray(base), np.full(3, 0.6)]),
    )
    run_import(bpy, tmp_path / f"{name}.npy")
    ob = bpy.data.objects[name]
    world = np.array(ob.location)  # the object's origin lies at the centre of the set
    look_down(scene, world)
    img = render(bpy, scene, tmp_path / f"{name}.png")
    bpy.data.objects.remove(ob)
    return img[..., 3] > 0.5


@pytest.mark.parametrize(
    "base", [(612_345.0, 5_123_456.0, 120.0), (4_201_234.0, 171_234.0, 4_780_123.0)], ids=["utm", "ecef"]
)
def test_georeferenced_spheres_render_round_in_cycles(blender, clean_scene, tmp_path, base):
    bpy = blender
    light(bpy, clean_scene)
    at_origin = _mask(bpy, clean_scene, tmp_path, (0.0, 0.0, 0.0), "origin")
    for k in ("crs x", "crs y", "pointao crs z"):
        assert k not in clean_scene  # data near the origin set no georeference
    far = _mask(bpy, clean_scene, tmp_path, base, "far")
    assert "crs x" in clean_scene and abs(clean_scene["crs x"] - base[0]) < 2
    assert at_origin.sum() > 100
    iou = (at_origin & far).sum() / (at_origin | far).sum()
    assert iou > 0.97, iou  # the same round spheres (float32 at 5e6 m would step by 0.5 m)


def test_adjacent_tiles_line_up_to_a_millimetre(blender, clean_scene, tmp_path):
    bpy = blender
    rng = np.random.default_rng(4)
    edge = np.column_stack([np.full(20, 612_100.0), 5_123_000 + rng.uniform(0, 100, 20), rng.uniform(80, 90, 20)])
    a = np.concatenate(
        [
            edge,
            np.column_stack(
                [612_000 + rng.uniform(0, 100, 500), 5_123_000 + rng.uniform(0, 100, 500), rng.uniform(80, 90, 500)]
            ),
        ]
    )
    b = np.concatenate([edge, a[20:] + [100.0, 0.0, 0.0]])
    np.savetxt(tmp_path / "tile_a.csv", a, delimiter=",", header="x,y,z", comments="", fmt="%.4f")
    np.savetxt(tmp_path / "tile_b.csv", b, delimiter=",", header="x,y,z", comments="", fmt="%.4f")
    run_import(bpy, tmp_path / "tile_a.csv")
    crs = (clean_scene["crs x"], clean_scene["crs y"])
    run_import(bpy, tmp_path / "tile_b.csv")
    assert (clean_scene["crs x"], clean_scene["crs y"]) == crs  # once per scene
    worlds = []
    for name in ("tile_a", "tile_b"):
        ob = bpy.data.objects[name]
        n = len(ob.data.vertices)
        local = np.empty(3 * n, np.float32)
        ob.data.attributes["position"].data.foreach_get("vector", local)
        world = np.array(ob.matrix_world, np.float32) @ np.column_stack([local.reshape(n, 3), np.ones(n)]).T.astype(
            np.float32
        )  # float32, as Blender's world space is
        worlds.append(world[:3].T[:20])
        assert np.abs(world[:2]).max() < 200  # near the world origin
    assert np.abs(worlds[0] - worlds[1]).max() < 1e-3  # the shared edge points coincide


def test_command_line_frames_utm_data_as_it_frames_the_same_data_at_the_origin(blender, tmp_path):
    from pointao.pointao_addon.blender.blender_scene import bounds_of

    rng = np.random.default_rng(2)
    pts = rng.uniform(0, 2.6, (50, 3))
    lo0, hi0 = bounds_of(pts, np.full(50, 0.05))
    lo1, hi1 = bounds_of(pts + [612_345.0, 5_123_456.0, 0.0], np.full(50, 0.05))
    np.testing.assert_allclose(hi1 - lo1, hi0 - lo0, rtol=1e-9, atol=1e-9)  # no magnitude-sized padding
    import bpy as _bpy

    from pointao.importers import read
    from pointao.pointao_addon import cli

    cams = []
    for name, base in (("near", (0.0, 0.0, 0.0)), ("utm", (612_345.0, 5_123_456.0, 0.0))):
        np.save(tmp_path / f"{name}.npy", np.column_stack([pts + base, np.full(50, 0.05)]))
        args = cli.build_parser().parse_args(
            ["render", str(tmp_path / f"{name}.npy"), "-o", "x.png", "--width", "64", "--height", "48"]
        )
        scene = cli.build_scene(("points", read(tmp_path / f"{name}.npy")), args)
        ob = next(o for o in scene.objects if o.type == "MESH")
        rel = np.array(scene.camera.matrix_world) - np.pad(np.array(ob.location)[:, None], ((0, 1), (3, 0)))
        cams.append((rel, scene.camera.data.clip_start, scene.camera.data.clip_end))
    _bpy.ops.wm.read_homefile(use_empty=True)
    np.testing.assert_allclose(cams[0][0], cams[1][0], atol=1e-3)  # the same view of the data
    assert cams[0][1] == pytest.approx(cams[1][1], rel=1e-3) and cams[0][2] == pytest.approx(cams[1][2], rel=1e-3)
