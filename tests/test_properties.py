"""Property-based: over camera pose, scale, resolution and parameters, no pass ever holds
NaN or Inf and every value stays inside its documented range."""

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pointao.pointao_addon.core import demos
from pointao.pointao_addon.core.frame import (
    ChainConfig,
    FrameInput,
    look_at,
    orthographic,
    perspective,
    three_quarter_view,
)

from helpers import BG_DEPTH, assert_finite

BLOB = np.column_stack([demos.argon(800).positions, demos.argon(800).radii])


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    azimuth=st.floats(-180, 180),
    elevation=st.floats(-89, 89),
    distance=st.floats(0.05, 20.0),  # x the framing distance: inside the blob up to far away
    log_scale=st.floats(-3, 4),
    width=st.integers(1, 96),
    height=st.integers(1, 96),
    ortho=st.booleans(),
    method=st.sampled_from(["PHONG", "SSAO", "GTAO", "POINTAO"]),
    levels=st.integers(1, 8),
    samples=st.integers(1, 64),
    r0=st.floats(0, 8),
    radius_scale=st.floats(0, 8),
    strength=st.floats(0, 8),
    thickness=st.floats(0, 32),
    blur=st.booleans(),
)
def test_passes_are_finite_and_in_range(
    gpu,
    azimuth,
    elevation,
    distance,
    log_scale,
    width,
    height,
    ortho,
    method,
    levels,
    samples,
    r0,
    radius_scale,
    strength,
    thickness,
    blur,
):
    k = 10.0**log_scale
    pts = BLOB.copy()
    pts *= k
    lo, hi = pts[:, :3].min(0), pts[:, :3].max(0)
    aspect = width / height
    eye, _, _, _ = three_quarter_view(lo, hi, 0.7, aspect, azimuth, elevation)
    centre = 0.5 * (lo + hi)
    eye = centre + (eye - centre) * distance
    view = look_at(eye, centre)
    dist = float(np.linalg.norm(eye - centre))
    size = float(np.linalg.norm(hi - lo))
    near, far = max(dist * 1e-3, 1e-6 * k), dist + 2 * size
    proj = orthographic(size, aspect, near, far) if ortho else perspective(0.7, aspect, near, far)
    fr = FrameInput(width, height, view, proj, near, far, ortho, pts)
    cfg = ChainConfig(
        method=method,
        levels=levels,
        samples=samples,
        r0=r0,
        radius_scale=radius_scale,
        strength=strength,
        thickness=thickness,
        blur=blur,
    )
    p = gpu(fr, cfg)
    assert_finite(p)
    assert np.all((p["AO"] >= 0) & (p["AO"] <= 1))
    fg = p["Depth"] < BG_DEPTH
    assert np.all(p["Depth"][~fg] == BG_DEPTH)
    if fg.any():
        z = p["Depth"][fg]
        assert z.min() >= near * (1 - 1e-4) and z.max() <= far * (1 + 1e-4)
        np.testing.assert_allclose(np.linalg.norm(p["Normal"][fg], axis=-1), 1, atol=2e-3)
    assert np.all(p["Normal"][~fg] == 0)
    assert np.all((p["Combined"] >= 0) & (p["Combined"] <= 2))
