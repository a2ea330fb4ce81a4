"""A tiny run of the accuracy study (benchmarks/accuracy_vs_time.py), so the script cannot rot:
small image, one scene, few samples."""

import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))


def test_tiny_study_runs_and_ranks_methods(gpu, tmp_path):
    import accuracy_vs_time as study

    results, best = study.study(["argon"], 64, 36, ref_spp=16, spp_list=[1], tune=False, sizes={"argon": 2000},
                                frames=1, out=tmp_path)  # fmt: skip
    rows = {r["label"]: r for r in results["argon"]["rows"]}
    for label in ("Phong", "SSAO radius x1.0", "PointAO Medium", "Cycles 1 spp"):
        assert label in rows and np.isfinite(rows[label]["rmse"]) and rows[label]["ms"] > 0
        assert 0 <= rows[label]["mae"] <= rows[label]["rmse"] <= 1
    # the reference has occlusion; any AO estimate beats no AO at all
    assert rows["PointAO Medium"]["rmse"] < rows["Phong"]["rmse"]

    class Args:
        width, height, ref_spp = 64, 36, 16

    best = {"pointao": study_cfg("POINTAO"), "ssao": study_cfg("SSAO")}
    presets = tmp_path / "measured.json"
    study.write_report(results, best, Args, out=tmp_path, presets_path=presets)
    assert (tmp_path / "pareto.png").stat().st_size > 1000 and (tmp_path / "grid.png").exists()
    assert "PointAO Medium" in (tmp_path / "README.md").read_text()
    assert set(json.loads(presets.read_text())) == {"DRAFT", "MEDIUM", "HIGH", "ULTRA"}


def study_cfg(method):
    from pointao.pointao_addon.frame import ChainConfig

    return ChainConfig(method=method)


def test_preset_note_scales_with_the_image(tmp_path, monkeypatch):
    from pointao.pointao_addon import panels

    panels.measured_presets.cache_clear()
    monkeypatch.setattr(panels, "MEASURED", tmp_path / "m.json")
    (tmp_path / "m.json").write_text(json.dumps({"MEDIUM": {"ms_per_megapixel": 100.0, "rmse": 0.15}}))
    assert panels.preset_note("MEDIUM", 1000, 1000).startswith("~100 ms at 1000 x 1000")
    assert "error medium" in panels.preset_note("MEDIUM", 2000, 1000)
    assert panels.preset_note("ULTRA", 10, 10) is None
    panels.measured_presets.cache_clear()
