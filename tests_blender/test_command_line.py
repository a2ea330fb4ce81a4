"""``blender -b FILE.blend -f 1`` and ``-a`` over a 3-frame time series, against the same
frames rendered by bpy.ops.render.render in this Blender (the in-process path the bpy-module
suite uses; the bpy module itself is Python 3.11 and cannot be loaded into Blender 4.3)."""

import itertools

import numpy as np
import pytest

from conftest import PNG_FRACTION, PNG_MEAN, PNG_TOL, assert_close, errors_in, load_png, run_blender
from scenes import FRAMES, build_series_scene, render_in_process, write_series


@pytest.fixture(scope="module")
def series(out_dir):
    xyz = write_series(out_dir / "series.xyz")
    blend = build_series_scene(out_dir / "series.blend", xyz)
    refs = {}
    for f in range(1, FRAMES + 1):
        render_in_process(blend, f, png=out_dir / f"ref_{f:04d}.png")
        refs[f] = load_png(out_dir / f"ref_{f:04d}.png")
    return blend, refs


def test_render_one_frame(series, out_dir):
    blend, refs = series
    proc = run_blender(["-b", str(blend), "-o", str(out_dir / "one_####"), "-F", "PNG", "-x", "1", "-f", "2"])
    assert proc.returncode == 0, proc.log[-2000:]
    assert not errors_in(proc.log), errors_in(proc.log)
    png = out_dir / "one_0002.png"
    assert png.exists(), proc.log[-2000:]
    got = load_png(png)
    background = got[0, 0, :3]
    assert (np.abs(got[..., :3] - background).max(axis=-1) > 0.05).mean() > 0.1  # points in view
    assert_close(got, refs[2], PNG_TOL, PNG_FRACTION, PNG_MEAN, "blender -b -f 2 vs in-process")


def test_render_animation(series, out_dir):
    blend, refs = series
    proc = run_blender(["-b", str(blend), "-o", str(out_dir / "anim_####"), "-F", "PNG", "-x", "1", "-a"])
    assert proc.returncode == 0, proc.log[-2000:]
    assert not errors_in(proc.log), errors_in(proc.log)
    frames = {f: load_png(out_dir / f"anim_{f:04d}.png") for f in range(1, FRAMES + 1)}
    for a, b in itertools.combinations(frames, 2):
        changed = (np.abs(frames[a] - frames[b]).max(axis=-1) > 0.05).mean()
        assert changed > 0.01, f"frames {a} and {b} differ on only {changed:.2%} of pixels"
    for f, img in frames.items():
        assert_close(img, refs[f], PNG_TOL, PNG_FRACTION, PNG_MEAN, f"blender -b -a frame {f} vs in-process")
