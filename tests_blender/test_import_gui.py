"""Import through the operator in a real window: a LIDaR-like tile at UTM coordinates."""

import numpy as np
import pytest

from conftest import errors_in, run_gui


@pytest.fixture(scope="module")
def session(out_dir, display):
    rng = np.random.default_rng(7)
    xy = rng.uniform(0, 300, size=(20000, 2))
    z = 20 * np.sin(xy[:, 0] / 40) * np.cos(xy[:, 1] / 55) + rng.normal(scale=0.3, size=len(xy))
    pts = np.column_stack([xy[:, 0] + 637_000.0, xy[:, 1] + 5_106_000.0, z + 140.0])
    path = out_dir / "tile.npy"
    np.save(path, pts)
    return run_gui(display, None, "gui_import.py", [path], size=(700, 500))


def test_import_operator_runs_in_the_window(session):
    assert session["operator"] == ["FINISHED"]
    assert session["object"] == "tile"
    assert not errors_in(session["log"]), errors_in(session["log"])


def test_the_tile_is_visible_once_the_view_is_on_it(session):
    """View Selected on the new object: the engine draws it (float64 origin path, clip range)."""
    seen = session["after_view_selected"]
    assert seen["centre_in_region"]
    assert seen["foreground"] > 0.05, seen


def test_the_import_frames_the_new_object(session):
    """The import itself moves the view onto the new object and fits the clip range."""
    seen = session["after_import"]
    assert seen["centre_in_region"], seen
    assert seen["foreground"] > 0.05, seen


def test_solid_attribute_colours_need_mesh_spheres(session):
    """Workbench (Solid shading, Attribute colour) draws a point cloud in one colour; with Mesh
    Spheres the elevation colours show."""
    one, mesh = session["solid_points"]["spread"], session["solid_mesh_spheres"]["spread"]
    assert one < 0.01 and mesh > 0.04 and mesh > 10 * one, (one, mesh)


def test_the_import_panel_draws_every_mode(session):
    drawn = {tuple(p) for p in session["import_panel"]}
    assert {("CONSTANT", "CONSTANT"), ("ATTRIBUTE", "ATTRIBUTE"), ("TYPES", "NONE")} <= drawn, drawn
    assert not errors_in(session["log"]), errors_in(session["log"])
