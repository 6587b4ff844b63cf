"""Configurations and options that were accepted and wrong, or ended in a traceback: duplicate YAML
keys, vehicle values against each other and against physical bounds, options with no effect for
the chosen model, and command-line numbers outside their range. Each exits 2 naming the key or
option and the problem (docs/reliability.md, "Values against each other")."""

from __future__ import annotations

import pytest
import yaml
from click.testing import CliRunner

from ngnrmm_map.cli.main import cli
from ngnrmm_map.config import load_vehicle, read_yaml
from ngnrmm_map.errors import ConfigError

from conftest import REPO, make_theatre

VEHICLE = yaml.safe_load((REPO / "configs/vehicles/light_utility_4x4.yaml").read_text())


def _vehicle(tmp_path, **changes):
    v = yaml.safe_load(yaml.safe_dump(VEHICLE))
    for path, value in changes.items():
        d = v
        *head, last = path.split("__")
        for k in head:
            d = d[k]
        d[last] = value
    p = tmp_path / "v.yaml"
    p.write_text(yaml.safe_dump(v))
    return p


def test_a_key_given_twice_is_refused_with_both_lines(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text("name: a\nvehicle: light_utility_4x4\nchunks: 64\nvehicle: hmmwv_m1097\n")
    with pytest.raises(ConfigError, match=r"c\.yaml.*'vehicle' is given twice \(lines 2 and 4\)"):
        read_yaml(p)
    p.write_text("name: a\nmodel:\n  pass_number: 1\n  pass_number: 2\n")
    with pytest.raises(ConfigError, match=r"'pass_number' is given twice"):
        read_yaml(p)


@pytest.mark.parametrize("changes, message", [
    ({"wheel__tire_deflection_m": 0.4}, r"tire_deflection_m \(0.4 m\) must be below radius_m"),
    ({"min_speed_kph": 90.0}, r"min_speed_kph \(90\) must be below max_speed_kph"),
    ({"powertrain__engine_power_kW": 1e308}, r"engine_power_kW"),
])
def test_vehicle_values_against_each_other_and_their_bounds(tmp_path, changes, message):
    with pytest.raises(ConfigError, match=message):
        load_vehicle(_vehicle(tmp_path, **changes))


def test_a_tile_longer_than_any_theatre_is_refused(tmp_path):
    cfg = make_theatre(tmp_path / "t", overrides={"uncertainty": {"samples": 2, "correlation": {"length_m": 1e308}}})
    r = CliRunner().invoke(cli, ["run", str(cfg), "--quiet"])
    assert r.exit_code == 2 and "length_m" in r.output and "Traceback" not in r.output


def test_samples_for_a_model_that_draws_none_is_refused(tmp_path):
    cfg = make_theatre(tmp_path / "t")
    r = CliRunner().invoke(cli, ["run", str(cfg), "--model", "cone_index", "--samples", "5", "--quiet"])
    assert r.exit_code == 2 and "cone_index model draws no Monte Carlo samples" in r.output
    assert not (tmp_path / "t" / "out").exists()


@pytest.mark.parametrize("args, option", [
    (["validate", "{runs}", "--json", "{tmp}/v.json", "--report", "{tmp}/r", "--seed", "-1"], "--seed"),
    (["identify", "{runs}", "--json", "{tmp}/i.json", "--wheel-radius", "1e-9"], "--wheel-radius"),
    (["identify", "{runs}", "--json", "{tmp}/i.json", "--weight-n", "1e308"], "--weight-n"),
    (["fit-bevameter", "{plates}", "--json", "{tmp}/f.json", "--seed", "-3"], "--seed"),
])
def test_command_line_numbers_outside_their_range(tmp_path, args, option):
    where = {"runs": REPO / "examples/identify/vehicle_runs.csv", "plates": REPO / "examples/identify/plates.csv",
             "tmp": tmp_path}
    r = CliRunner().invoke(cli, [a.format(**where) for a in args])
    assert r.exit_code == 2 and f"Invalid value for '{option}'" in r.output and "Traceback" not in r.output


def test_a_pmax_below_every_pressure_names_the_option(tmp_path):
    r = CliRunner().invoke(cli, ["fit-bevameter", str(REPO / "examples/identify/plates.csv"), "--json",
                                 str(tmp_path / "f.json"), "--pmax", "1e-9"])
    assert r.exit_code == 2
    assert "--pmax 1e-09 kPa keeps" in r.output and "raise --pmax" in r.output


@pytest.mark.parametrize("key, value, message", [
    ("moisture_sd_pct", 1e308, "at most 100"),
    ("density_sd_g_cm3", 5.0, "at most 1"),
])
def test_state_spreads_beyond_any_soils_are_refused(tmp_path, key, value, message):
    cfg = make_theatre(tmp_path / "t", overrides={"uncertainty": {"samples": 2, key: value}})
    r = CliRunner().invoke(cli, ["run", str(cfg), "--quiet"])
    assert r.exit_code == 2 and f"uncertainty.{key}" in r.output and message in r.output, r.output


@pytest.mark.parametrize("rut, mr, message", [
    (0.5, 0.05, "is at least the wheel radius"),
    (1e306, 0.05, "outside the physical range"),
    (0.05, 1e306, "outside the physical range"),
])
def test_identify_refuses_ruts_and_resistances_no_wheel_makes(tmp_path, rut, mr, message):
    p = tmp_path / "runs.csv"
    p.write_text("run,rut_depth_m,mr_coef\na,0.05,0.05\nb,%r,%r\n" % (rut, mr))
    r = CliRunner().invoke(cli, ["identify", str(p), "--json", str(tmp_path / "i.json"), "--vehicle",
                                 "light_utility_4x4"])
    assert r.exit_code == 2 and message in r.output and "Traceback" not in r.output, r.output
    assert not (tmp_path / "i.json").exists()


def test_a_predict_row_naming_a_vehicle_and_a_wheel_is_refused(tmp_path):
    p = tmp_path / "c.csv"
    p.write_text("uscs,moisture_pct,dry_density_g_cm3,vehicle,wheel_radius_m,wheel_width_m,load_N\n"
                 "CL,20,1.4,light_utility_4x4,,,\n"
                 "CL,20,1.4,light_utility_4x4,0.5,0.3,3000\n")
    r = CliRunner().invoke(cli, ["predict", str(p), "--out", str(tmp_path / "o.csv")])
    assert r.exit_code == 2, r.output
    assert "row 2: names a 'vehicle' and gives 'wheel_radius_m' too" in r.output and "'load_N'" in r.output
    assert not (tmp_path / "o.csv").exists()


def test_a_negative_coast_down_distance_names_its_own_column(tmp_path):
    p = tmp_path / "runs.csv"
    p.write_text("run,rut_depth_m,coast_initial_speed_mps,coast_distance_m\na,0.05,8,60\nb,0.05,8,-5\n")
    r = CliRunner().invoke(cli, ["identify", str(p), "--json", str(tmp_path / "i.json"), "--vehicle",
                                 "light_utility_4x4"])
    assert r.exit_code == 2, r.output
    assert "column 'coast_distance_m'" in r.output and "row 2" in r.output and "mr_coef" not in r.output
