"""The QGIS provider's logic that needs no QGIS (``ngnrmm_map/qgis``: runner, commands, configs).

The provider runs ``ngnrmm-map`` in a subprocess and reads its ``--progress json``; these tests
run the same functions against the real command on the tiny theatre: the command lines it builds
parse, the run configuration it writes from layers maps, a cancel (SIGTERM) leaves the earlier run
whole and nothing beside it. The QGIS side is exercised by tests/test_qgis_process.py and
``make qgis-processing-check``.
"""

from __future__ import annotations

import ast
import json
import sys
from pathlib import Path

import pytest
import rasterio

from ngnrmm_map.cli.main import cli
from ngnrmm_map.qgis import commands, configs, runner

from conftest import REPO

PLUGIN = REPO / "ngnrmm_map" / "qgis"
#: the plugin's modules that QGIS is not needed for
PLAIN = ("__init__.py", "runner.py", "commands.py", "configs.py")
#: what the plugin's QGIS modules may import beyond the standard library: QGIS and its Processing
HOST = {"qgis", "processing"}


def _imports(path):
    out = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0:
            out.add(node.module.split(".")[0])
    return out - {"__future__"}


def test_the_plugin_imports_only_the_standard_library_and_qgis():
    files = sorted(PLUGIN.glob("*.py"))
    assert {f.name for f in files} >= set(PLAIN) | {"provider.py", "algorithms.py"}
    for f in files:
        beyond = _imports(f) - set(sys.stdlib_module_names)
        allowed = set() if f.name in PLAIN else HOST
        assert beyond <= allowed, f"{f.name} imports {sorted(beyond - allowed)}"
        up = [n.module for n in ast.walk(ast.parse(f.read_text(encoding="utf-8")))
              if isinstance(n, ast.ImportFrom) and n.level > 1]
        assert not up, f"{f.name} imports from the package around the plugin: {up}"   # the zip has no package


def test_the_vehicle_and_model_choices_are_the_packaged_ones():
    from ngnrmm_map.resources import packaged_vehicles_dir

    assert set(configs.VEHICLES) == {p.stem for p in Path(packaged_vehicles_dir()).glob("*.yaml")}
    run = cli.commands["run"]
    model = next(p for p in run.params if p.name == "model_name")
    assert tuple(model.type.choices) == configs.MODELS
    objective = next(p for p in cli.commands["route"].params if p.name == "objective")
    from ngnrmm_map.routes.risk import OBJECTIVES

    assert tuple(objective.type.choices) == configs.OBJECTIVES == OBJECTIVES


@pytest.mark.parametrize("line, event", [
    ('{"event": "progress", "fraction": 0.42, "phase": "compute"}',
     {"event": "progress", "fraction": 0.42, "phase": "compute"}),
    ('{"event": "progress", "fraction": 1.7}', {"event": "progress", "fraction": 1.0}),
    ('  {"event": "done", "outputs": ["/a"]}\n', {"event": "done", "outputs": ["/a"]}),
    ("compiling the model kernels (once after an install) ...", None),
    ("{not json", None), ('{"fraction": 0.5}', None), ('["event"]', None),
    ('{"event": "progress", "fraction": "x"}', None)])
def test_json_progress_lines_are_parsed_and_other_lines_left_as_text(line, event):
    assert runner.parse_event(line) == event


def test_the_executable_is_the_setting_or_found_on_path_or_beside_python(tmp_path):
    exe = tmp_path / "ngnrmm-map"
    exe.write_text("#!/bin/sh\n")
    exe.chmod(0o755)
    assert runner.find_executable(str(exe), environ={}) == str(exe)
    assert runner.find_executable("", environ={runner.ENV_VAR: str(exe)}) == str(exe)
    assert runner.find_executable("", environ={"PATH": str(tmp_path)}) == str(exe)
    beside = Path(sys.executable).parent / "ngnrmm-map"          # the venv's console script
    assert runner.find_executable("", environ={"PATH": ""}) == str(beside)
    with pytest.raises(runner.ExecutableNotFound, match="provider setting"):
        runner.find_executable(str(tmp_path / "nothing"), environ={})


def test_the_child_environment_leaves_qgis_python_and_gdal_out():
    env = runner.child_env({"PATH": "/bin", "PYTHONPATH": "/usr/share/qgis/python", "GDAL_DATA": "/x", "HOME": "/h"})
    assert env == {"PATH": "/bin", "HOME": "/h"}


def test_the_command_lines_parse_as_the_cli_options(tmp_path):
    """Every command line the algorithms build is accepted by that command's options."""
    lines = [commands.run_args("c.yaml", "o", vehicle="tracked_m113", model="cone_index", intermediates=True,
                               quicklook=False),
             commands.run_args("c.yaml", "o", by_heading=True),
             commands.run_args("c.yaml", "o", by_heading=False),
             commands.route_args("r", (1.5, 2), (3, 4.25), "x.gpkg", crs="EPSG:4326"),
             commands.route_args("r", (1, 2), (3, 4), "x.gpkg", via=[(5, 6.5), (7, 8)], avoid="a.gpkg",
                                 min_p_go=0.9, objective="p10", vehicles=10),
             commands.travel_time_args("r", (1, 2), "t.tif", overwrite=False),
             commands.travel_time_args("r", (1, 2), "t.tif", avoid="a.gpkg", isochrones="300,600",
                                       isochrones_out="i.gpkg"),
             commands.compare_args("a", "b", "o", quicklook=False),
             commands.predict_args("c.csv", "p.csv", model="cone_index", samples=20, seed=3)]
    for args in lines:
        cmd = cli.commands[args[0]]
        ctx = cmd.make_context(args[0], list(args[1:]))
        assert "progress_kind" not in ctx.params or ctx.params["progress_kind"] == "json" or args[0] == "compare"
    assert "--progress" in lines[0] and "json" in lines[0] and "--no-quicklook" in lines[0]


def test_the_planner_options_reach_route_and_travel_time_as_given():
    """The via points in order, the areas, P, objective and column size, and the isochrone times,
    as the commands parse them (click's own parsing: what the CLI will act on)."""
    args = commands.route_args("r", (1, 2), (3, 4), "x.gpkg", via=[(5, 6.5), (7, 8)], avoid="a.gpkg", min_p_go=0.9,
                               objective="p10", vehicles=10)
    p = cli.commands["route"].make_context("route", args[1:]).params
    assert p["via"] == ((5.0, 6.5), (7.0, 8.0)) and p["avoid"] == "a.gpkg"
    assert (p["min_p_go"], p["objective"], p["vehicles"]) == (0.9, "p10", 10)
    p = cli.commands["route"].make_context("route", commands.route_args("r", (1, 2), (3, 4), "x.gpkg")[1:]).params
    assert (p["via"], p["avoid"], p["min_p_go"], p["objective"], p["vehicles"]) == ((), None, None, None, None)
    args = commands.travel_time_args("r", (1, 2), "t.tif", avoid="a.gpkg", isochrones=" 600,300 ",
                                     isochrones_out="i.gpkg")
    p = cli.commands["travel-time"].make_context("travel-time", args[1:]).params
    assert p["isochrones"] == [300.0, 600.0] and p["isochrones_out"] == "i.gpkg" and p["avoid"] == "a.gpkg"
    with pytest.raises(ValueError, match="isochrones_out"):
        commands.travel_time_args("r", (1, 2), "t.tif", isochrones="300")


def test_a_layer_source_is_its_file_and_layer(tmp_path):
    gpkg = tmp_path / "soils.gpkg"
    gpkg.write_bytes(b"")
    assert configs.file_source(f"{gpkg}|layername=soils", "soil") == (str(gpkg.resolve()), "soils")
    assert configs.file_source(str(gpkg), "soil") == (str(gpkg.resolve()), None)
    with pytest.raises(ValueError, match="filtered"):
        configs.file_source(f"{gpkg}|layername=soils|subset=\"USCS\" = 'CL'", "soil")
    with pytest.raises(ValueError, match="soil: .* not a file"):
        configs.file_source("dbname='gis' table=\"soils\"", "soil")


def _layers_config(theatre, out, **kw):
    t = theatre.parent
    cfg = configs.map_config(str(t / "dem.tif"), out, str(t / "moisture_pct.tif"), 1.45, "light_utility_4x4",
                             uscs_raster=str(t / "uscs.tif"), temperature=str(t / "temperature_c.tif"), **kw)
    return configs.write_config(cfg, t / "tmp")


def test_a_config_built_from_layers_is_a_valid_run_configuration(theatre, tmp_path):
    from ngnrmm_map.config import load_run

    path = _layers_config(theatre, tmp_path / "o", model="cone_index", intermediates=True)
    r = load_run(path)
    assert r.config.inputs.density == 1.45 and r.model.name == "cone_index" and r.config.outputs.intermediates
    assert Path(r.config.inputs.dem).is_absolute() and r.config.inputs.layer_depth is None
    with pytest.raises(ValueError, match="either"):
        configs.map_config("d", "o", 10, 1.5, "light_utility_4x4")
    with pytest.raises(ValueError, match="packaged vehicle"):
        configs.map_config(str(theatre), "o", 10, 1.5, "bicycle", uscs_raster=str(theatre))


def _exe():
    return runner.find_executable("", environ={"PATH": ""})


def test_a_map_from_layers_runs_with_json_progress(theatre, tmp_path):
    out = tmp_path / "o"
    events, texts = [], []
    res = runner.run_cli([_exe(), *commands.run_args(_layers_config(theatre, out), out, quicklook=False)],
                         on_event=events.append, on_text=lambda s, t: texts.append((s, t)))
    assert res.returncode == 0, res.lines
    assert res.outputs == [str(out.resolve())] and events[-1]["event"] == "done"
    fractions = [e["fraction"] for e in events if e["event"] == "progress"]
    assert len(fractions) >= 3 and fractions == sorted(fractions)
    assert any("GO" in t for s, t in texts if s == "stdout")
    with rasterio.open(out / "go_nogo.tif") as ds:
        assert ds.shape == (48, 64)
    assert (out / "go_nogo.qml").exists()


def test_cancel_ends_the_run_with_sigterm_and_leaves_the_earlier_run_whole(theatre, tmp_path):
    out = tmp_path / "o"
    first = runner.run_cli([_exe(), *commands.run_args(theatre, out, quicklook=False)])
    assert first.returncode == 0
    run_id = json.loads((out / "manifest.json").read_text())["run_id"]
    before = sorted(p.name for p in out.iterdir())
    seen = []

    def canceled():            # once chunks are being staged (a slow stochastic run: time to be stopped)
        return any(e["event"] == "progress" and e["phase"] == "compute" and e["fraction"] > 0.05 for e in seen)

    res = runner.run_cli([_exe(), *commands.run_args(theatre, out, quicklook=False), "--samples", "400"],
                         on_event=seen.append, is_canceled=canceled)
    assert res.canceled and res.returncode == runner.TERMINATED, res.lines
    assert not any(e["event"] == "done" for e in res.events)
    assert json.loads((out / "manifest.json").read_text())["run_id"] == run_id
    assert sorted(p.name for p in out.iterdir()) == before
    assert [p.name for p in out.parent.iterdir() if p.name.startswith(".")] == []    # no stage, no lock
