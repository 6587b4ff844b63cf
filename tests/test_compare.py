"""compare: agreement and SMG-difference maps of two runs, the summary, and a run against itself."""

import json
import shutil

import numpy as np
import pandas as pd
import pytest
import rasterio
from affine import Affine
from click.testing import CliRunner
from rio_cogeo.cogeo import cog_validate

from ngnrmm_map.cli.main import cli
from ngnrmm_map.compare import agreement_codes, compare_runs

from conftest import make_theatre


def _run(*args):
    return CliRunner().invoke(cli, list(map(str, args)), catch_exceptions=False)


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("cmp")
    cfg = make_theatre(folder / "theatre")
    st, ci = folder / "st", folder / "ci"
    assert _run("run", cfg, "--out", st, "--quiet").exit_code == 0
    assert _run("run", cfg, "--model", "cone_index", "--out", ci, "--quiet").exit_code == 0
    return folder, cfg, st, ci


def _read(path):
    with rasterio.open(path) as ds:
        a = ds.read(1).astype(float)
        tags = ds.tags()
        if ds.nodata is not None:
            a[a == ds.nodata] = np.nan
    return a, tags


def test_agreement_codes():
    a = np.array([1, 1, 0, 0, np.nan, 1])
    b = np.array([1, 0, 0, 1, 1, np.nan])
    assert list(agreement_codes(a, b)) == [1, 3, 2, 4, 255, 255]


def test_a_run_against_itself_is_all_agreement(two_runs):
    folder, _cfg, st, _ci = two_runs
    out = folder / "self"
    r = _run("compare", st, st, "--out", out)
    assert r.exit_code == 0, r.output
    agree, _ = _read(out / "go_agreement.tif")
    diff, _ = _read(out / "smg_difference_kph.tif")
    go, _ = _read(st / "go_nogo.tif")
    assert set(np.unique(agree[np.isfinite(agree)])) <= {1, 2}
    assert np.array_equal(np.isfinite(agree), np.isfinite(go))
    assert np.all(diff[np.isfinite(diff)] == 0) and np.isfinite(diff).sum() == np.isfinite(go).sum()
    s = pd.read_csv(out / "summary.csv")
    assert np.all(s["agreement"] == 1) and np.all(s["mean_smg_diff_kph"] == 0)
    m = json.loads((out / "compare.json").read_text())
    assert m["agreement"]["a_only_go"] == m["agreement"]["b_only_go"] == 0 and m["agreement"]["agreement"] == 1


def test_st_against_cone_index(two_runs):
    folder, cfg, st, ci = two_runs
    out = folder / "st_ci"
    res = compare_runs(st, ci, out)
    agree, tags = _read(out / "go_agreement.tif")
    diff, _ = _read(out / "smg_difference_kph.tif")
    go_a, _ = _read(st / "go_nogo.tif")
    go_b, _ = _read(ci / "go_nogo.tif")
    smg_a, _ = _read(st / "speed_made_good_kph.tif")
    smg_b, _ = _read(ci / "speed_made_good_kph.tif")
    for name in ("go_agreement.tif", "smg_difference_kph.tif"):
        assert cog_validate(str(out / name))[0]
    assert json.loads(tags["code_table"])["3"] == "a_only_go" and tags["model_b"] == "cone_index"
    both = np.isfinite(go_a) & np.isfinite(go_b)
    expect = np.where(go_a == 1, np.where(go_b == 1, 1, 3), np.where(go_b == 1, 4, 2))
    assert np.array_equal(agree[both], expect[both]) and np.all(np.isnan(agree[~both]))
    np.testing.assert_allclose(diff[both], (smg_a - smg_b)[both], atol=1e-4)
    # the two models disagree somewhere on this theatre (peat is NOGO by RCI, GO in ST)
    assert {3, 4} & set(np.unique(agree[both]).astype(int))
    with rasterio.open(cfg.parent / "uscs.tif") as u:
        cls = u.read(1)
    s = pd.read_csv(out / "summary.csv")
    tot = s[(s.uscs == "all") & (s.moisture_band == "all")].iloc[0]
    assert tot["cells"] == both.sum() == res["cells_compared"]
    pt = s[(s.uscs == "PT") & (s.moisture_band == "all")].iloc[0]
    assert pt["cells"] == (both & (cls == 15)).sum()
    assert pt["frac_a_only_go"] == pytest.approx(np.mean(agree[both & (cls == 15)] == 3), abs=1e-5)
    by_class = s[(s.moisture_band == "all") & (s.uscs != "all")]
    assert by_class["cells"].sum() == tot["cells"]
    fr = s[[c for c in s.columns if c.startswith("frac_")]].sum(axis=1)
    np.testing.assert_allclose(fr, 1.0, atol=1e-4)
    assert res["go_fraction_a"] == pytest.approx(np.mean(go_a[both] == 1), abs=1e-5)
    assert sum(r["cells"] for r in res["by_slope_band"]) == tot["cells"]
    assert (out / "quicklook.png").stat().st_size > 10_000


def test_grids_must_match_and_outputs_are_not_overwritten(two_runs):
    folder, _cfg, st, ci = two_runs
    moved = folder / "moved"
    shutil.copytree(ci, moved)
    for name in ("go_nogo.tif", "speed_made_good_kph.tif"):   # the same run, shifted: only the grid differs
        with rasterio.open(moved / name) as ds:
            a, prof, tags = ds.read(1), ds.profile, ds.tags()
        prof.update(driver="GTiff", transform=prof["transform"] @ Affine.translation(3, 0))
        with rasterio.open(moved / name, "w", **prof) as ds:
            ds.write(a, 1)
            ds.update_tags(**tags)
    r = _run("compare", st, moved, "--out", folder / "x")
    assert r.exit_code == 2 and "different grids" in r.output
    r = _run("compare", st, folder / "nowhere", "--out", folder / "x")
    assert r.exit_code == 2 and "not a folder" in r.output
    out = folder / "twice"
    assert _run("compare", st, ci, "--out", out, "--no-quicklook").exit_code == 0
    r = _run("compare", st, ci, "--out", out)
    assert r.exit_code == 2 and "--overwrite" in r.output
    assert _run("compare", st, ci, "--out", out, "--overwrite").exit_code == 0
