"""The `pointao` command line contract, run as a user runs it (a subprocess)."""

import json
import os

import numpy as np
import pytest

from pointao.pointao_addon.core.images import linear_to_srgb, read_png

from helpers import BG_DEPTH, run_cli


@pytest.fixture(scope="module")
def points_file(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli")
    rng = np.random.default_rng(5)
    pts = np.column_stack([rng.normal(size=(3000, 3)) * (1, 1, 0.3) + (600_000, 5_000_000, 30), np.full(3000, 0.05)])
    path = d / "cloud.npy"
    np.save(path, pts)
    return path


def test_render_npy_with_passes_and_stats(points_file, tmp_path):
    out, passes, stats = tmp_path / "o.png", tmp_path / "passes", tmp_path / "s.json"
    r = run_cli(
        "render",
        points_file,
        "--output",
        out,
        "--width",
        96,
        "--height",
        64,
        "--passes",
        passes,
        "--stats",
        stats,
        "--repeat",
        2,
        "--method",
        "pointao",
        "--preset",
        "draft",
    )
    assert r.returncode == 0, r.stderr
    img = read_png(out)
    assert img.shape[:2] == (64, 96)
    arrays = {n: np.load(passes / f"{n}.npy") for n in ("Combined", "AO", "Depth", "Normal")}
    assert arrays["Combined"].shape == (64, 96, 4) and arrays["Normal"].shape == (64, 96, 3)
    assert arrays["AO"].shape == (64, 96) and arrays["Depth"].shape == (64, 96)
    assert all(a.dtype == np.float32 and np.all(np.isfinite(a)) for a in arrays.values())
    for n in ("Combined", "AO", "Depth", "Normal"):
        assert read_png(passes / f"{n}.png").shape[:2] == (64, 96)
    # row 0 is the top of the image: the PNG Blender wrote agrees with Combined.npy
    srgb = np.round(linear_to_srgb(arrays["Combined"][..., :3]) * 255)
    assert np.abs(srgb - img[..., :3]).mean() < 2.0
    assert np.abs(srgb[::-1] - img[..., :3]).mean() > np.abs(srgb - img[..., :3]).mean()
    s = json.loads(stats.read_text())
    assert {"width", "height", "points", "method", "preset", "frame_ms_median", "stages"} <= set(s)
    assert (s["width"], s["height"], s["points"], s["method"], s["preset"]) == (96, 64, 3000, "pointao", "draft")
    assert s["frames"] == 2 and s["frame_ms_median"] > 0
    names = [st["name"] for st in s["stages"]]
    # the timed frames reuse the uploaded points: upload ran once, in the warm-up frame
    # a new scene's final render is anti-aliased (3 x 3 sub-pixels), resolved on the GPU before read-back
    assert names == ["gbuffer", "pyramid", "pointao_outer", "pointao", "blur", "shade", "readback"]
    assert s["antialias"] == 3 and s["filter_size"] == 1.5  # weighed by Blender's default pixel filter
    assert s["upload_ms"] > 0
    assert all(st["ms_median"] >= 0 for st in s["stages"])


def test_render_blend_uses_its_settings_and_flags_override(blender, clean_scene, tmp_path):
    bpy = blender
    from pointao.pointao_addon.blender.blender_scene import frame_camera, points_object

    points_object("p", np.random.default_rng(2).normal(size=(500, 3)), 0.1)
    clean_scene.pointao.method = "SSAO"
    clean_scene.render.resolution_x, clean_scene.render.resolution_y = 80, 40
    clean_scene.render.filter_size = 0.75
    frame_camera(clean_scene, (-3, -3, -3), (3, 3, 3))
    blend = tmp_path / "scene.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend), copy=True)
    s1, s2 = tmp_path / "a.json", tmp_path / "b.json"
    r = run_cli("render", blend, "-o", tmp_path / "a.png", "--stats", s1)
    assert r.returncode == 0, r.stderr
    a = json.loads(s1.read_text())
    assert (a["method"], a["width"], a["height"], a["points"], a["filter_size"]) == ("ssao", 80, 40, 500, 0.75)
    flags = ("--method", "phong", "--width", 40, "--filter-size", 0)
    r = run_cli("render", blend, "-o", tmp_path / "b.png", "--stats", s2, *flags)
    assert r.returncode == 0, r.stderr
    b = json.loads(s2.read_text())
    assert (b["method"], b["width"], b["height"], b["filter_size"]) == ("phong", 40, 20, 0.0)
    assert [st["name"] for st in b["stages"]] == ["upload", "gbuffer", "shade", "readback"]  # one frame
    # a view flag replaces the .blend's camera view: from the top the points frame differently
    r = run_cli("render", blend, "-o", tmp_path / "c.png", "--method", "phong", "--width", 40, "--view", "top")
    assert r.returncode == 0, r.stderr
    top, own = read_png(tmp_path / "c.png").astype(int), read_png(tmp_path / "b.png").astype(int)
    assert top.shape == own.shape and np.abs(top - own).mean() > 5


def test_render_demo(tmp_path):
    r = run_cli("render", "--demo", "vortex", "--demo-size", 2000, "-o", tmp_path / "v.png", "--width", 64)
    assert r.returncode == 0, r.stderr
    assert read_png(tmp_path / "v.png").shape[:2] == (36, 64)
    assert "2,000 points" in r.stdout


def bad(tmp_path):
    garbage = tmp_path / "garbage.npy"
    garbage.write_bytes(b"\x93NUMPY broken")
    flat = tmp_path / "flat.npy"
    np.save(flat, np.zeros((10, 2)))
    fake = tmp_path / "fake.blend"
    fake.write_text("not a blend file")
    truncated = tmp_path / "truncated.blend"
    truncated.write_bytes(b"BLENDER-v405" + b"\x00" * 40)
    other = tmp_path / "points.xyz_unknown"
    other.write_text("1 2 3")
    return [
        (["render", tmp_path / "missing.npy", "-o", tmp_path / "o.png"], "missing.npy"),
        (["render", garbage, "-o", tmp_path / "o.png"], "garbage.npy"),
        (["render", flat, "-o", tmp_path / "o.png"], "flat.npy"),
        (["render", fake, "-o", tmp_path / "o.png"], "fake.blend"),
        (["render", truncated, "-o", tmp_path / "o.png"], "truncated.blend"),
        (["render", other, "-o", tmp_path / "o.png"], "points.xyz_unknown"),
        (["render", "--demo", "argon", "-o", tmp_path / "o.jpg"], "o.jpg"),
        (["render", "--demo", "nope", "-o", tmp_path / "o.png"], "nope"),
        (["render", "--demo", "argon", "--width", "-3", "-o", tmp_path / "o.png"], "--width"),
    ]


def test_bad_input_exits_2_with_one_line_naming_the_file(tmp_path):
    for args, name in bad(tmp_path):
        r = run_cli(*args)
        assert r.returncode == 2, (args, r.stdout, r.stderr)
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1, r.stderr
        assert name in lines[0] and "Traceback" not in r.stderr
        assert not (tmp_path / "o.png").exists()


def test_info_json(tmp_path):
    p = tmp_path / "a.csv"
    p.write_text("x,y,z,intensity\n0,1,2,7\n3.5,-4.25,5,8\n600000.5,5000000.25,-7,9\n")
    r = run_cli("info", p, "--json")
    assert r.returncode == 0, r.stderr
    info = json.loads(r.stdout)
    assert info == {
        "format": "text",
        "points": 3,
        "frames": 1,
        "bounds": [[0.0, -4.25, -7.0], [600000.5, 5000000.25, 5.0]],
        "attributes": ["intensity"],
    }
    bad = tmp_path / "bad.ply"
    bad.write_text("not ply")
    r = run_cli("info", bad, "--json")
    assert r.returncode == 2 and "bad.ply" in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_info_json_on_real_files():
    from helpers import data

    traj = data("mdanalysis", "2r9r-1b.xyz.bz2")  # compressed, ten frames
    info = json.loads(run_cli("info", traj, "--json").stdout)
    assert (info["format"], info["points"], info["frames"]) == ("xyz", 1284, 10)
    assert "species" in info["attributes"]
    gsd1 = json.loads(run_cli("info", data("mdanalysis", "example_longer.gsd"), "--json").stdout)
    assert (gsd1["points"], gsd1["frames"]) == (5832, 8)
    lo, hi = np.array(gsd1["bounds"])
    assert np.all(lo >= -10.8) and np.all(hi <= 10.8) and np.all(hi - lo > 18)  # a lattice filling its 21.6 box
    bunny = json.loads(run_cli("info", data("e57", "bunnyFloat.e57"), "--json").stdout)  # float32 values
    assert bunny["bounds"] == [[-0.094689, 0.040011, -0.061873], [0.061009, 0.187321, 0.058799]]  # no float noise
    pond = data("assimp", "pond.0.ply")  # truncated
    r = run_cli("info", pond, "--json")
    assert r.returncode == 2
    assert r.stderr.strip() == f"pointao: {pond}: file is truncated: 70051 vertices announced, 70048 present"


def test_render_accepts_reader_formats(tmp_path):
    rows = "\n".join(f"{x},{y},{(x * y) % 3}" for x in range(20) for y in range(20))
    (tmp_path / "grid.csv").write_text("x,y,z\n" + rows + "\n")
    stats = tmp_path / "s.json"
    r = run_cli("render", tmp_path / "grid.csv", "-o", tmp_path / "g.png", "--width", 48, "--stats", stats)
    assert r.returncode == 0, r.stderr
    assert json.loads(stats.read_text())["points"] == 400


def exr_channels(path):
    """Channel names in an OpenEXR header (every part), read without an EXR library."""
    import struct

    data = open(path, "rb").read()
    assert data[:4] == b"\x76\x2f\x31\x01", f"{path}: not OpenEXR"
    multipart = bool(struct.unpack("<I", data[4:8])[0] & 0x1000)
    pos, names = 8, []
    while True:
        if data[pos] == 0:  # end of a header
            pos += 1
            if not multipart or data[pos] == 0:
                break
            continue
        name_end = data.index(b"\0", pos)
        type_end = data.index(b"\0", name_end + 1)
        attr, kind = data[pos:name_end], data[name_end + 1 : type_end]
        (size,) = struct.unpack("<i", data[type_end + 1 : type_end + 5])
        value = data[type_end + 5 : type_end + 5 + size]
        if attr == b"channels" and kind == b"chlist":
            at = 0
            while value[at] != 0:
                end = value.index(b"\0", at)
                names.append(value[at:end].decode())
                at = end + 1 + 16
        pos = type_end + 5 + size
    return names


def test_frames_of_a_time_series_and_multilayer_exr(tmp_path):
    from helpers import DUMP

    (tmp_path / "run.lammpstrj").write_text(DUMP)
    r = run_cli("render", tmp_path / "run.lammpstrj", "--frames", "1-2", "-o", tmp_path / "f_####.png", "--width", 64)
    assert r.returncode == 0, r.stderr
    a, b = read_png(tmp_path / "f_0001.png"), read_png(tmp_path / "f_0002.png")
    assert a.shape == b.shape and np.abs(a.astype(int) - b.astype(int)).max() > 50  # frame 2 has other atoms
    last = r.stdout.strip().splitlines()[-1]  # the summary names the files written, not the template
    assert "2 frames" in last and "f_0001.png" in last and "f_0002.png" in last and "#" not in last
    r = run_cli("render", tmp_path / "run.lammpstrj", "-o", tmp_path / "all.exr", "--width", 48)
    assert r.returncode == 0, r.stderr
    names = exr_channels(tmp_path / "all.exr")
    for want in ("Combined.R", "Combined.A", "AO.X", "Depth.Z", "Normal.X", "Normal.Z"):
        assert any(n.endswith(want) for n in names), (want, names)
    assert run_cli("render", "--demo", "argon", "--frames", "3-1", "-o", tmp_path / "x.png").returncode == 2


def test_help_lists_the_formats_and_the_outputs():
    r = run_cli("render", "--help")
    assert r.returncode == 0
    for ending in (".las", ".laz", ".ply", ".pcd", ".e57", ".gsd", ".lammpstrj", ".xyz", ".npy", ".exr", ".gz"):
        assert ending in r.stdout, ending


def plane_csv(path, flip_to_y_up=False):
    """A 4 x 2 grid in the xy plane, v = 0 on the left half and 1 on the right. With
    ``flip_to_y_up`` the same plane as a Y-up file stores it: (x, 0, -y)."""
    g = np.stack(np.meshgrid(np.linspace(-2, 2, 33), np.linspace(-1, 1, 17)), -1).reshape(-1, 2)
    xyz = np.column_stack([g, np.zeros(len(g))])
    if flip_to_y_up:
        xyz = np.column_stack([xyz[:, 0], xyz[:, 2], -xyz[:, 1]])
    v = (g[:, 0] > 0).astype(float)
    np.savetxt(path, np.column_stack([xyz, v]), delimiter=",", header="x,y,z,v", comments="", fmt="%.6f")
    return path


def render_view(tmp_path, name, src, *flags):
    """A 64 x 48 Phong render; returns (sRGB image / 255, foreground mask from the depth)."""
    r = run_cli(
        "render",
        src,
        "-o",
        tmp_path / f"{name}.png",
        "--width",
        64,
        "--height",
        48,
        "--method",
        "phong",
        "--passes",
        tmp_path / name,
        *flags,
    )
    assert r.returncode == 0, r.stderr
    return read_png(tmp_path / f"{name}.png")[..., :3] / 255.0, np.load(tmp_path / name / "Depth.npy") < BG_DEPTH


def extent(mask):
    rows, cols = np.flatnonzero(mask.any(1)), np.flatnonzero(mask.any(0))
    return (rows[-1] - rows[0] + 1, cols[-1] - cols[0] + 1) if len(rows) else (0, 0)


def test_render_colour_by_attribute_with_map_and_range_from_named_views(tmp_path):
    src = plane_csv(tmp_path / "plane.csv")
    img, top = render_view(
        tmp_path,
        "top",
        src,
        "--color-by",
        "v",
        "--colormap",
        "coolwarm",
        "--color-range",
        -1,
        2,
        "--radius",
        0.1,
        "--view",
        "top",
    )
    h, w = extent(top)
    assert w > 50 and 20 < h < 36  # the 2:1 plane fills the frame from the top
    left, right = top.copy(), top.copy()
    left[:, 32:], right[:, :32] = False, False
    lc, rc = img[left].mean(0), img[right].mean(0)
    assert lc[2] > lc[0] + 0.1 and rc[0] > rc[2] + 0.1, (lc, rc)  # coolwarm: 0 blue-ish, 1 red-ish
    # over the range -1..2 neither half reaches the map's ends (deep blue 0x3b4cc0, red 0xb40426)
    assert lc[0] > 0.35 and rc[2] > 0.35, (lc, rc)
    _, front = render_view(tmp_path, "front", src, "--radius", 0.1, "--view", "front")
    assert extent(front)[0] < 8  # edge-on
    _, far = render_view(tmp_path, "far", src, "--radius", 0.1, "--view", "top", "--zoom", 0.5)
    assert abs(extent(far)[1] / w - 0.5) < 0.1  # twice as far: half the size
    # a Y-up file of the same plane with Blender's PLY importer's axis options comes in the same
    _, up = render_view(
        tmp_path,
        "yup",
        plane_csv(tmp_path / "yup.csv", True),
        "--radius",
        0.1,
        "--view",
        "top",
        "--up-axis",
        "Y",
        "--forward-axis=-Z",
    )
    assert (up ^ top).sum() <= 4


def test_render_constant_radius_scale_and_colour(tmp_path):
    src = plane_csv(tmp_path / "plane.csv")
    a, ma = render_view(tmp_path, "a", src, "--radius", 0.12, "--color", "#ff8000", "--elevation", 90)
    b, mb = render_view(
        tmp_path, "b", src, "--radius", 0.06, "--radius-scale", 2, "--color", "1,0.50196,0", "--elevation", 90
    )
    assert (ma ^ mb).sum() <= 2 and np.abs(a - b).max() < 2 / 255  # 0.06 x 2 is 0.12; #ff8000 is 1, 0.502, 0
    r, g, bl = a[ma].mean(0)
    assert r > g > bl + 0.1, (r, g, bl)  # orange
    _, small = render_view(tmp_path, "s", src, "--radius", 0.03, "--elevation", 90)
    assert small.sum() < 0.6 * ma.sum()  # smaller spheres cover less


def test_bad_render_options_exit_2_with_one_line(tmp_path):
    src = plane_csv(tmp_path / "plane.csv")
    out = ["-o", tmp_path / "o.png", "--width", 32]
    for flags, words in [
        (["--radius", 0], "--radius must be > 0"),
        (["--radius-scale", -1], "--radius-scale must be > 0"),
        (["--color", "orange"], "--color must be #rrggbb"),
        (["--color", "#ff0000", "--color-by", "v"], "--color is one colour"),
        (["--color-range", 2, 1], "MIN < MAX"),
        (["--forward-axis", "Y", "--up-axis=-Y"], "must differ"),
        (["--view", "top", "--azimuth", 10], "either --view or --azimuth"),
        (["--elevation", 100], "--elevation must be in -90..90"),
        (["--zoom", 0], "--zoom must be > 0"),
        (["--filter-size", -1], "--filter-size must be 0 or in 0.5..3 pixels"),
        (["--filter-size", "nan"], "--filter-size must be 0 or in 0.5..3 pixels"),
        (["--filter-size", 10], "--filter-size must be 0 or in 0.5..3 pixels, got 10"),
        (["--color-by", "nothere"], "plane.csv: no attribute 'nothere' to colour by (there are: v, x, y, z)"),
    ]:
        r = run_cli("render", src, *out, *flags)
        assert r.returncode == 2 and words in r.stderr and len(r.stderr.strip().splitlines()) == 1, (flags, r.stderr)
        assert not (tmp_path / "o.png").exists()
    r = run_cli("render", "--demo", "argon", "--radius", 1, *out)
    assert r.returncode == 2 and "--radius: for a point file INPUT only" in r.stderr


def test_info_names_a_cut_last_frame(tmp_path):
    from helpers import data

    whole = data("mdanalysis", "example_longer.gsd").read_bytes()
    part = tmp_path / "cut.gsd"
    part.write_bytes(whole[:-1000])  # the last frame cut short
    info = json.loads(run_cli("info", part, "--json").stdout)
    assert info["frames"] == 7 and "of 8 is incomplete" in info["frames_note"]
    r = run_cli("info", part)
    assert r.returncode == 0 and "note: frame 8 of 8 is incomplete" in r.stdout


def test_a_successful_render_prints_nothing_on_stderr(tmp_path):
    """Blender's GPU start on Mesa prints EGL_BAD_MATCH lines; the CLI holds back those alone."""
    r = run_cli(
        "render", "--demo", "argon", "--demo-size", "300", "--width", "48", "--height", "32", "-o", tmp_path / "a.png"
    )
    assert r.returncode == 0 and (tmp_path / "a.png").exists()
    assert r.stderr == "", r.stderr


def test_a_failed_save_is_said_in_a_few_words():
    """An image Blender cannot save after the output checks passed (a disk filling up during
    the render) raises RuntimeError with Blender's words; the CLI keeps only the reason."""
    from pointao.pointao_addon.cli import save_words

    blender = "Error: Render error (No space left on device) cannot save: '/mnt/full/x.png'\n"
    assert save_words(blender) == "no space left on device"
    assert save_words("Error: Cannot render, no camera\n") == "Cannot render, no camera"


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs /dev/full")
def test_a_full_standard_output_is_one_line(tmp_path):
    """`pointao info` printing into a full disk (here /dev/full): exit 2 and one line, no
    traceback."""
    import subprocess
    import sys
    from pathlib import Path

    np.save(tmp_path / "p.npy", np.zeros((10, 3), np.float32))
    exe = Path(sys.executable).parent / "pointao"
    with open("/dev/full", "w") as full:
        r = subprocess.run(
            [str(exe), "info", str(tmp_path / "p.npy")], stdout=full, stderr=subprocess.PIPE, text=True, timeout=120
        )
    assert r.returncode == 2
    assert r.stderr.splitlines() == ["pointao: cannot write the output: no space left on device"]
