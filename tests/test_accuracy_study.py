"""A tiny run of the accuracy study (benchmarks/accuracy_vs_time.py), so the script cannot rot:
small image, one scene, few samples."""

import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))


def test_tiny_study_runs_and_ranks_methods(gpu, tmp_path):
    import accuracy_vs_time as study

    results = study.study(
        ["cluster + sphere"], 64, 36, spp_list=[1], eevee_samples=(), out=tmp_path, repeats=1, ref_spp=(32, 8)
    )
    res = results["cluster + sphere"]
    rows = {r["label"]: r for r in res["rows"]}
    for label in ("Phong", "SSAO (tuned)", "GTAO Medium", "PointAO Medium", "Cycles 1 spp"):
        assert label in rows and np.isfinite(rows[label]["rmse"]) and rows[label]["ms"] > 0
        assert 0 <= rows[label]["affine"] <= rows[label]["rmse"] + 1e-9 <= 1
    # the reference has occlusion; any AO estimate beats no AO at all
    assert rows["PointAO Medium"]["rmse"] < rows["Phong"]["rmse"]
    # each preset is compared with Cycles at its own AO distance, which grows with the preset
    dist = [rows[f"PointAO {p}"]["distance"] for p in ("Draft", "Medium", "High", "Ultra")]
    assert dist == sorted(dist) and dist[1] == res["medium"]
    assert len(res["distances"]) >= 6 and set(rows["PointAO Medium"]["by_distance"]) == set(res["distances"])
    # silhouette pixels are left out of the comparison
    assert 0 < res["mask"].sum() < (np.asarray(res["ref"]) < 1.5).sum()

    class Args:
        width, height = 64, 36

    presets = tmp_path / "measured.json"
    study.write_report(results, Args, out=tmp_path, presets_path=presets)
    assert (tmp_path / "pareto.png").stat().st_size > 1000 and (tmp_path / "grid.png").exists()
    assert "PointAO Medium" in (tmp_path / "README.md").read_text()
    assert set(json.loads(presets.read_text())) == {"DRAFT", "MEDIUM", "HIGH", "ULTRA"}


def test_metrics_split_the_error_and_ignore_silhouettes():
    import accuracy_vs_time as study

    rng = np.random.default_rng(0)
    ref = rng.uniform(0.2, 1.0, size=(40, 50))
    mask = np.zeros((40, 50), bool)
    mask[5:35, 5:45] = True
    m = study.metrics(0.5 * ref + 0.3, ref, mask)  # an affine distortion: the fit removes it entirely
    assert m["rmse"] > 0.05 and m["affine"] < 1e-9 and m["corr"] > 0.999
    # a constant offset is all low-pass error
    c = study.metrics(ref + 0.1, ref, mask)
    assert abs(c["bias"] - 0.1) < 1e-9
    assert c["low"] > 5 * c["high"]
    blob = np.ones((6, 6), bool)
    assert study.interior(np.pad(blob, 1)).sum() == 16  # a 6 x 6 blob keeps its 4 x 4 inside


def test_preset_note_scales_with_the_image(tmp_path, monkeypatch):
    from pointao.pointao_addon.blender import panels

    panels.measured_presets.cache_clear()
    monkeypatch.setattr(panels, "MEASURED", tmp_path / "m.json")
    (tmp_path / "m.json").write_text(json.dumps({"MEDIUM": {"ms_per_megapixel": 100.0, "rmse": 0.15}}))
    assert panels.preset_note("MEDIUM", 1000, 1000).startswith("~100 ms at 1000 x 1000")
    assert "error medium" in panels.preset_note("MEDIUM", 2000, 1000)
    assert panels.preset_note("ULTRA", 10, 10) is None
    # measured at the default 3 x 3 anti-aliasing: Off is an estimate a ninth of it, and says so
    off = panels.preset_note("MEDIUM", 1500, 1000, antialias=1)
    assert off.startswith("~17 ms at 1500 x 1000") and "scaled from 3 x 3" in off
    panels.measured_presets.cache_clear()


def test_surface_ao_undoes_each_passes_coverage_mix():
    """A pixel 60 % covered by a surface of AO 0.4: Cycles' premultiplied pass reads 0.24,
    a screen-space pass with AO 1 on the background 0.64; both give back 0.4."""
    import accuracy_vs_time as study

    alpha = np.array([0.6, 1.0, 0.0])
    cycles = np.array([0.6 * 0.4, 0.7, 0.0])
    ours = np.array([0.6 * 0.4 + 0.4, 0.7, 1.0])
    np.testing.assert_allclose(study.surface_ao(cycles, alpha, 0.0), [0.4, 0.7, 0.0], atol=1e-6)
    np.testing.assert_allclose(study.surface_ao(ours, alpha, 1.0), [0.4, 0.7, 1.0], atol=1e-6)
