"""Fault injection: after any fault a result folder holds one complete run, and nothing is lost.

Each test starts from a folder holding a complete earlier run plus a file of the user's
(``notes.txt``), injects one fault (SIGKILL at a stage boundary, a file-size limit, a full disk,
a failed write at close, a truncated write, a failed rename, a concurrent run) and checks:
the exit status, that the folder is one complete run (every file readable, every ``run_id``
equal to the manifest's), which run it is, that the user's file is untouched, and that the
next run leaves no temporary folder behind.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import rasterio
from click.testing import CliRunner
from PIL import Image

from conftest import make_theatre, write_raster
from ngnrmm_map.cli.main import cli
from ngnrmm_map.io import folder as folder_mod

DRIVER = Path(__file__).with_name("fault_driver.py")
NOTES = b"the analyst's own notes\n"


# --------------------------------------------------------------------------- helpers
def one_run(folder: Path) -> str:
    """Assert ``folder`` holds exactly one complete run; return its run_id."""
    m = json.loads((folder / "manifest.json").read_text())
    rid = m["run_id"]
    assert rid and m["outputs"][-1] == "manifest.json"
    for name in m["outputs"]:
        p = folder / name
        assert p.is_file(), f"{name} missing"
        if name.endswith(".tif"):
            with rasterio.open(p) as ds:
                assert ds.tags()["run_id"] == rid, f"{name} is from another run"
                a = ds.read(1)                                  # every tile decodes
                assert a.shape == (ds.height, ds.width)
        elif name.endswith(".png"):
            with Image.open(p) as im:
                assert im.info.get("run_id") == rid
                im.load()
        elif name.endswith(".qml"):
            assert f"<!-- run_id: {rid} -->" in p.read_text()
        elif name == "stac-item.json":
            assert json.loads(p.read_text())["id"] == rid
    ours = set(m["outputs"])
    stale = [n for n in os.listdir(folder) if n.endswith(".tif") and n not in ours]
    assert not stale, f"outputs of another run left: {stale}"
    return rid


def temp_entries(folder: Path) -> list:
    return sorted(p.name for p in folder.parent.iterdir() if p.name.startswith(f".{folder.name}.ngnrmm-"))


def run_cli(*args):
    return CliRunner().invoke(cli, [str(a) for a in args])


def driver(fault, arg, *args, env=None, timeout=120):
    return subprocess.run([sys.executable, str(DRIVER), fault, str(arg), "--", *map(str, args)],
                          capture_output=True, text=True, timeout=timeout, env={**os.environ, **(env or {})},
                          cwd=Path(__file__).parent)


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    """A theatre and a folder holding one complete earlier run (with intermediates)."""
    root = tmp_path_factory.mktemp("faults")
    cfg = make_theatre(root / "theatre")
    out = root / "base"
    r = run_cli("run", cfg, "--out", out, "--quiet")
    assert r.exit_code == 0, r.output
    (out / "notes.txt").write_bytes(NOTES)
    return cfg, out, one_run(out)


@pytest.fixture
def prev(base, tmp_path):
    """A private copy of the earlier run's folder: (config, folder, its run_id)."""
    cfg, out, rid = base
    f = tmp_path / "maps"
    shutil.copytree(out, f)
    return cfg, f, rid


def rerun_cleans_up(cfg, f, old_id):
    """The next run into the folder succeeds, leaves no temporary folder and keeps the notes."""
    r = run_cli("run", cfg, "--out", f, "--overwrite", "--quiet")
    assert r.exit_code == 0, r.output
    rid = one_run(f)
    assert rid != old_id
    assert temp_entries(f) == []
    assert (f / "notes.txt").read_bytes() == NOTES


# --------------------------------------------------------------------------- kill -9
BEFORE_SWAP = ["computed", "cog:go_nogo.tif", "cog:speed_made_good_kph.tif", "staged", "carried"]
AFTER_SWAP = ["exchanged", "cleaned"]


@pytest.mark.parametrize("point", BEFORE_SWAP + AFTER_SWAP)
def test_kill_at_each_stage_boundary(prev, point):
    cfg, f, old = prev
    p = driver("kill-at", point, "run", cfg, "--out", f, "--overwrite", "--quiet")
    assert p.returncode == -9, p.stderr
    rid = one_run(f)
    assert (rid == old) if point in BEFORE_SWAP else (rid != old)
    assert (f / "notes.txt").read_bytes() == NOTES
    rerun_cleans_up(cfg, f, rid)


def test_kill_while_computing_chunks(prev):
    cfg, f, old = prev
    p = driver("kill-chunk", 2, "run", cfg, "--out", f, "--overwrite", "--quiet")
    assert p.returncode == -9, p.stderr
    assert temp_entries(f), "the killed run's stage should be there for the next run to clean"
    assert one_run(f) == old
    rerun_cleans_up(cfg, f, old)


def test_kill_between_the_two_renames_without_rename_exchange(prev):
    cfg, f, old = prev
    p = driver("kill-retired", "-", "run", cfg, "--out", f, "--overwrite", "--quiet")
    assert p.returncode == -9, p.stderr
    assert not f.exists()               # the one moment the fallback cannot cover ...
    r = run_cli("run", cfg, "--out", f, "--quiet")   # ... the next run puts the previous run back
    assert r.exit_code == 2 and "--overwrite" in r.output
    assert one_run(f) == old and (f / "notes.txt").read_bytes() == NOTES
    assert temp_entries(f) == []


def test_commit_without_rename_exchange(prev):
    cfg, f, old = prev
    p = driver("no-exchange", "-", "run", cfg, "--out", f, "--overwrite", "--quiet")
    assert p.returncode == 0, p.stderr
    assert one_run(f) != old and temp_entries(f) == []
    assert (f / "notes.txt").read_bytes() == NOTES


def test_first_run_killed_leaves_no_folder(base, tmp_path):
    cfg = base[0]
    f = tmp_path / "new" / "maps"
    p = driver("kill-at", "staged", "run", cfg, "--out", f, "--quiet")
    assert p.returncode == -9
    assert not f.exists()
    r = run_cli("run", cfg, "--out", f, "--quiet")
    assert r.exit_code == 0, r.output
    one_run(f)
    assert temp_entries(f) == []


# --------------------------------------------------------------------------- write failures
@pytest.mark.parametrize("limit", [3_000, 12_000, 60_000])
def test_file_size_limit(prev, limit):
    """ulimit -f: writes fail with EFBIG part-way through one file or another."""
    cfg, f, old = prev
    before = {n: (f / n).read_bytes() for n in os.listdir(f)}
    p = driver("fsize", limit, "run", cfg, "--out", f, "--overwrite", "--quiet")
    assert p.returncode == 2, p.stderr
    # libtiff prints its own lines before ours ("_tiffWriteProc: File too large.")
    assert p.stderr.splitlines()[-1].startswith("error:") and "Traceback" not in p.stderr, p.stderr
    assert {n: (f / n).read_bytes() for n in os.listdir(f)} == before
    rerun_cleans_up(cfg, f, old)


def test_truncated_output_is_caught_before_commit(prev, monkeypatch):
    """A GeoTIFF that GDAL wrote short without an error never reaches the folder."""
    from ngnrmm_map.io import writers

    cfg, f, old = prev
    real = writers.to_cog

    def short(src, dst, spec, grid):
        real(src, dst, spec, grid)
        if spec.name == "speed_made_good_kph.tif":
            with open(dst, "r+b") as fh:
                fh.truncate(os.path.getsize(dst) * 2 // 3)
    monkeypatch.setattr(writers, "to_cog", short)
    r = run_cli("run", cfg, "--out", f, "--overwrite", "--quiet")
    assert r.exit_code == 2 and "speed_made_good_kph.tif" in r.output and "read back" in r.output, r.output
    assert one_run(f) == old and temp_entries(f) == []


def test_write_failure_at_close(prev, monkeypatch):
    """GDAL reports the failed flush of the last tiles only when the file is closed."""
    from ngnrmm_map import pipeline

    cfg, f, old = prev
    real_open = pipeline.rasterio.open

    class FailingClose:
        def __init__(self, ds):
            self._ds = ds

        def __getattr__(self, k):
            return getattr(self._ds, k)

        def close(self):
            self._ds.close()
            raise rasterio.errors.RasterioIOError("Write failed. See previous exception for details.")

    def opener(path, mode="r", **kw):
        ds = real_open(path, mode, **kw)
        return FailingClose(ds) if mode == "w" and "stage-limiting" in str(path) else ds
    monkeypatch.setattr(pipeline.rasterio, "open", opener)
    r = run_cli("run", cfg, "--out", f, "--overwrite", "--quiet")
    assert r.exit_code == 2 and "failed" in r.output and "disk may be full" in r.output, r.output
    assert one_run(f) == old and temp_entries(f) == []


def test_failed_rename_leaves_the_previous_run(prev, monkeypatch):
    cfg, f, old = prev

    def broken(a, b):
        raise OSError(5, "Input/output error", str(a))
    monkeypatch.setattr(folder_mod, "_exchange", broken)
    r = run_cli("run", cfg, "--out", f, "--overwrite", "--quiet")
    assert r.exit_code == 2 and "still holds the previous results" in r.output, r.output
    assert one_run(f) == old and temp_entries(f) == []


def test_failed_second_rename_puts_the_folder_back(prev, monkeypatch):
    cfg, f, old = prev
    monkeypatch.setattr(folder_mod, "_exchange", lambda a, b: False)
    real, calls = os.rename, []

    def rename(a, b):
        calls.append((a, b))
        if len(calls) == 2:
            raise OSError(28, "No space left on device", str(a))
        return real(a, b)
    monkeypatch.setattr(folder_mod.os, "rename", rename)
    r = run_cli("run", cfg, "--out", f, "--overwrite", "--quiet")
    monkeypatch.setattr(folder_mod.os, "rename", real)
    assert r.exit_code == 2, r.output
    assert one_run(f) == old and temp_entries(f) == []


def _mount_tmpfs(path: Path, size: str) -> bool:
    path.mkdir(parents=True)
    try:
        return subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)],
                              capture_output=True, timeout=10).returncode == 0
    except (OSError, subprocess.TimeoutExpired):
        return False


def test_disk_full(base, tmp_path, monkeypatch):
    """A disk that fills up while the run writes (another process filling it): exit 2, the
    earlier run intact. Needs root to mount a small tmpfs."""
    cfg, out, _ = base
    disk = tmp_path / "disk"
    if not _mount_tmpfs(disk, "4m"):
        pytest.skip("cannot mount a tmpfs here")
    try:
        f = disk / "maps"
        shutil.copytree(out, f)
        old = one_run(f)
        before = {n: (f / n).read_bytes() for n in os.listdir(f)}

        def fill(name):
            if name == "computed":
                with open(disk / "filler", "wb") as fh:
                    try:
                        while True:
                            fh.write(b"\0" * 65536)
                            fh.flush()
                    except OSError:
                        pass
        monkeypatch.setattr(folder_mod, "checkpoint_hook", fill)
        r = run_cli("run", cfg, "--out", f, "--overwrite", "--quiet")
        assert r.exit_code == 2 and "disk may be full" in r.output, r.output
        assert {n: (f / n).read_bytes() for n in os.listdir(f)} == before and one_run(f) == old
        assert temp_entries(f) == []
        monkeypatch.setattr(folder_mod, "checkpoint_hook", None)
        # with the disk still full, the free-space estimate refuses before anything is computed
        r = run_cli("run", cfg, "--out", f, "--overwrite", "--quiet")
        assert r.exit_code == 2 and "MiB free" in r.output, r.output
        (disk / "filler").unlink()
        rerun_cleans_up(cfg, f, old)
    finally:
        subprocess.run(["umount", str(disk)], capture_output=True)


# --------------------------------------------------------------------------- races
def test_concurrent_run_into_one_folder(prev, tmp_path):
    cfg, f, old = prev
    ready, go = tmp_path / "ready", tmp_path / "go"
    a = subprocess.Popen([sys.executable, str(DRIVER), "pause-at", "computed", "--", "run", str(cfg), "--out", str(f),
                          "--overwrite", "--quiet"], env={**os.environ, "FAULT_READY": str(ready), "FAULT_GO": str(go)},
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=Path(__file__).parent)
    try:
        t0 = time.time()
        while not ready.exists():
            assert a.poll() is None, a.communicate()
            assert time.time() - t0 < 60
            time.sleep(0.05)
        for extra in ([], ["--overwrite"]):
            r = run_cli("run", cfg, "--out", f, "--quiet", *extra)
            assert r.exit_code == 2 and "lock" in r.output and "another process" in r.output, r.output
        assert one_run(f) == old
    finally:
        go.touch()
        out, err = a.communicate(timeout=120)
    assert a.returncode == 0, err
    rid = one_run(f)
    assert rid != old and temp_entries(f) == []


# --------------------------------------------------------------------------- folder policy
def test_overwrite_keeps_exactly_this_runs_outputs_and_the_users_files(prev):
    cfg, f, old = prev
    (f / "go_nogo.tif.aux.xml").write_text("<PAMDataset/>")     # QGIS statistics of the old map
    (f / "project.qgz").write_bytes(b"qgis")
    (f / "mine").mkdir()
    (f / "mine" / "a.txt").write_text("a")
    r = run_cli("run", cfg, "--out", f, "--overwrite", "--no-intermediates", "--quiet")
    assert r.exit_code == 0, r.output
    rid = one_run(f)
    m = json.loads((f / "manifest.json").read_text())
    assert set(os.listdir(f)) == set(m["outputs"]) | {"notes.txt", "project.qgz", "mine"}
    assert "sinkage_m.tif" not in m["outputs"] and rid != old
    assert (f / "mine" / "a.txt").read_text() == "a" and (f / "notes.txt").read_bytes() == NOTES


def test_refuses_without_overwrite_and_an_input_in_the_output_folder(prev, tmp_path):
    cfg, f, old = prev
    r = run_cli("run", cfg, "--out", f, "--quiet")
    assert r.exit_code == 2 and "--overwrite" in r.output
    # an input named like an output, in the output folder: refused before computing
    theatre = cfg.parent
    clash = tmp_path / "clash"
    shutil.copytree(theatre, clash)
    os.rename(clash / "moisture_pct.tif", clash / "saturation.tif")
    text = (clash / "run.yaml").read_text().replace("moisture_pct.tif", "saturation.tif")
    (clash / "run.yaml").write_text(text)
    before = (clash / "saturation.tif").read_bytes()
    r = run_cli("run", clash / "run.yaml", "--out", clash, "--overwrite", "--quiet")
    assert r.exit_code == 2 and "saturation.tif" in r.output and "would be replaced" in r.output, r.output
    assert (clash / "saturation.tif").read_bytes() == before
    assert not (clash / "manifest.json").exists()


def test_failed_run_creates_no_folder_and_old_temp_folders_are_cleaned(prev, tmp_path):
    cfg, f, old = prev
    bad = make_theatre(tmp_path / "bad")
    write_raster(bad.parent / "dry_density_g_cm3.tif", np.full((48, 64), 9.0, np.float32))
    target = tmp_path / "a" / "b" / "maps"
    r = run_cli("run", bad, "--out", target, "--quiet")
    assert r.exit_code == 2 and "density" in r.output
    assert not (tmp_path / "a").exists()
    # temporary folders of killed runs of earlier versions inside the folder, and stages beside it
    (f / ".ngnrmm-tmp-1234abcd").mkdir()
    (f / ".ngnrmm-tmp-1234abcd" / "stage-go_nogo.tif").write_bytes(b"\0" * 1000)
    (f.parent / f".{f.name}.ngnrmm-stage-20200101T000000Z-deadbeef").mkdir()
    rerun_cleans_up(cfg, f, old)
    assert not (f / ".ngnrmm-tmp-1234abcd").exists()


@pytest.mark.parametrize("value", [-np.inf, np.inf])
def test_non_finite_cell_is_an_error(tmp_path, value):
    cfg = make_theatre(tmp_path / "t")
    with rasterio.open(cfg.parent / "temperature_c.tif") as ds:
        a = ds.read(1)
    a[10, 20] = value
    write_raster(cfg.parent / "temperature_c.tif", a)
    r = run_cli("run", cfg, "--out", tmp_path / "o", "--quiet")
    assert r.exit_code == 2, r.output
    assert "temperature" in r.output and "non-finite" in r.output and "1 cell in a chunk" in r.output
    assert "row 10, column 20" in r.output
    assert not (tmp_path / "o").exists()


def test_out_of_range_names_the_first_cell(tmp_path):
    cfg = make_theatre(tmp_path / "t")
    with rasterio.open(cfg.parent / "layer_depth_m.tif") as ds:
        a = ds.read(1)
    a[33, 5] = a[40, 7] = -2.0
    write_raster(cfg.parent / "layer_depth_m.tif", a)
    r = run_cli("run", cfg, "--out", tmp_path / "o", "--quiet", "--chunks", "16")
    assert r.exit_code == 2, r.output
    assert "layer_depth" in r.output and "out of physical range" in r.output and "row 33, column 5" in r.output


def test_output_that_is_a_file_and_a_corrupt_run_for_compare(prev, tmp_path):
    cfg, f, old = prev
    afile = tmp_path / "afile"
    afile.write_text("x")
    for out in (afile, afile / "sub"):
        r = run_cli("run", cfg, "--out", out, "--quiet")
        assert r.exit_code == 2 and ("not a folder" in r.output or "is a file" in r.output), r.output
        assert "Traceback" not in r.output
    # a run folder with a truncated map, and one whose map comes from another run
    bad = tmp_path / "bad"
    shutil.copytree(f, bad)
    with open(bad / "go_nogo.tif", "r+b") as fh:
        fh.truncate(600)
    r = run_cli("compare", f, bad, "--out", tmp_path / "cmp")
    assert r.exit_code == 2 and "go_nogo.tif" in r.output, r.output
    mixed = tmp_path / "mixed"
    shutil.copytree(f, mixed)
    m = json.loads((mixed / "manifest.json").read_text())
    m["run_id"] = "20000101T000000Z-00000000"
    (mixed / "manifest.json").write_text(json.dumps(m))
    r = run_cli("compare", f, mixed, "--out", tmp_path / "cmp")
    assert r.exit_code == 2 and "not one run" in r.output, r.output
    assert not (tmp_path / "cmp").exists()


def test_read_only_output_folder(prev, tmp_path):
    """A folder on a read-only mount (root ignores permission bits, so a bind mount is used)."""
    cfg, f, old = prev
    ro = tmp_path / "ro"
    ro.mkdir()
    shutil.copytree(f, ro / "maps")
    ok = subprocess.run(["mount", "--bind", str(ro), str(ro)], capture_output=True).returncode == 0
    ok = ok and subprocess.run(["mount", "-o", "remount,bind,ro", str(ro)], capture_output=True).returncode == 0
    if not ok and os.geteuid() == 0:
        subprocess.run(["umount", str(ro)], capture_output=True)
        pytest.skip("cannot make a read-only mount here")
    if not ok:
        os.chmod(ro, 0o555)
    try:
        r = run_cli("run", cfg, "--out", ro / "maps", "--overwrite", "--quiet")
        assert r.exit_code == 2 and "not writable" in r.output and "Traceback" not in r.output, r.output
        assert one_run(ro / "maps") == old
    finally:
        subprocess.run(["umount", str(ro)], capture_output=True)
        os.chmod(ro, 0o755)


def test_validate_refuses_an_earlier_report(tmp_path):
    from synth_measurements import conditions, hidden_truth   # the validate tests' synthetic data
    from ngnrmm_map.soil.database import SoilDatabase
    from ngnrmm_map.table import default_config_path

    csv = tmp_path / "m.csv"
    db = SoilDatabase.from_csv(default_config_path("st_database.csv"))
    hidden_truth(conditions(60, 3), db, "none", noise=1.0).to_csv(csv, index=False)
    rep = tmp_path / "rep"
    args = ["validate", csv, "--json", tmp_path / "r.json", "--report", rep, "--permutations", "19",
            "--bootstrap", "0"]
    assert run_cli(*args).exit_code == 0
    rid = json.loads((rep / "manifest.json").read_text())["run_id"]
    assert json.loads((tmp_path / "r.json").read_text())["run_id"] == rid
    first_json = json.loads((tmp_path / "r.json").read_text())
    (tmp_path / "r.json").unlink()
    r = run_cli(*args)
    assert r.exit_code == 2 and "--overwrite" in r.output and "extended_model.yaml" in r.output, r.output
    # a report folder of an earlier version (no manifest) holding only extended_model.yaml
    old = tmp_path / "old"
    old.mkdir()
    (old / "extended_model.yaml").write_text("model: {}\n")
    r = run_cli("validate", csv, "--json", tmp_path / "r2.json", "--report", old)
    assert r.exit_code == 2 and "extended_model.yaml" in r.output
    assert (old / "extended_model.yaml").read_text() == "model: {}\n"
    before_model = (rep / "extended_model.yaml").read_text()
    assert run_cli(*args, "--overwrite").exit_code == 0
    assert json.loads((rep / "manifest.json").read_text())["run_id"] != rid
    # the same data give the same numbers, to the digit (only the run's id differs)
    assert (rep / "extended_model.yaml").read_text() == before_model
    after_json = json.loads((tmp_path / "r.json").read_text())
    first_json.pop("run_id"), after_json.pop("run_id")
    assert first_json == after_json


def test_a_chunk_finishing_after_a_failure_does_not_write_into_a_closed_output(tmp_path):
    """After one chunk fails, chunks already running in the pool still reach their writers: the
    run closes its outputs under the writers' lock, and a writer whose file is closed skips the
    write instead of touching a freed GDAL handle (a crash, or bytes in a file being removed)."""
    import threading

    from rasterio.windows import Window

    from ngnrmm_map.io.writers import WindowWriter

    path = tmp_path / "stage.tif"
    ds = rasterio.open(path, "w", driver="GTiff", width=4, height=4, count=1, dtype="uint8")
    ds.write(np.full((4, 4), 7, np.uint8), 1, window=Window(0, 0, 4, 4))
    lock = threading.Lock()
    w = WindowWriter(ds, lock, lambda v: np.asarray(v, np.uint8))
    with lock:
        ds.close()
    w[(slice(0, 2), slice(0, 2))] = np.zeros((2, 2))       # no exception, nothing written
    with rasterio.open(path) as back:
        assert (back.read(1) == 7).all()


def test_a_file_named_as_an_output_that_no_manifest_lists_is_never_replaced(prev, tmp_path):
    # the user's own p_go.tif (this run's previous manifest lists no p_go.tif) and a hand-made
    # quicklook.png in a folder with no manifest: --overwrite stops, naming them, and keeps them
    cfg, f, old = prev
    mine = b"my own file"
    (f / "p_go.tif").write_bytes(mine)
    manifest_before = (f / "manifest.json").read_bytes()
    r = run_cli("run", cfg, "--out", f, "--overwrite", "--quiet")
    assert r.exit_code == 2 and "p_go.tif" in r.output and "no manifest of this folder lists" in r.output, r.output
    assert (f / "p_go.tif").read_bytes() == mine and (f / "manifest.json").read_bytes() == manifest_before
    plain = tmp_path / "plain"
    plain.mkdir()
    (plain / "quicklook.png").write_bytes(mine)
    r = run_cli("run", cfg, "--out", plain, "--overwrite", "--quiet")
    assert r.exit_code == 2 and "quicklook.png" in r.output
    assert (plain / "quicklook.png").read_bytes() == mine and not (plain / "manifest.json").exists()
    # once the user's file is gone, the run replaces its own files as before
    (f / "p_go.tif").unlink()
    assert run_cli("run", cfg, "--out", f, "--overwrite", "--quiet").exit_code == 0


# --------------------------------------------------------------------------- links and mounts
def test_an_output_folder_that_is_a_link_stays_a_link(base, tmp_path):
    """A symlink naming the results folder: the run goes into its target (the link is kept, the
    target holds the new run and nothing of the old one)."""
    cfg, out, _ = base
    target = tmp_path / "real_maps"
    shutil.copytree(out, target)
    old = one_run(target)
    link = tmp_path / "maps"
    link.symlink_to(target, target_is_directory=True)
    r = run_cli("run", cfg, "--out", link, "--overwrite", "--quiet")
    assert r.exit_code == 0, r.output
    assert link.is_symlink() and link.resolve() == target.resolve()
    new = one_run(target)
    assert new != old and one_run(link) == new
    assert temp_entries(target) == [] and sorted(p.name for p in tmp_path.iterdir()) == ["maps", "real_maps"]


def test_a_mount_point_inside_the_output_folder_is_refused(base, tmp_path):
    """A mount inside the results folder cannot move with the folder's swap: exit 2 naming it,
    before anything is computed; the mount, its files and the earlier run stay. Needs root."""
    cfg, out, _ = base
    f = tmp_path / "maps"
    shutil.copytree(out, f)
    old = one_run(f)
    mnt = f / "field_photos"
    if not _mount_tmpfs(mnt, "1m"):
        pytest.skip("cannot mount a tmpfs here")
    try:
        (mnt / "photo.jpg").write_bytes(b"jpeg")
        r = run_cli("run", cfg, "--out", f, "--overwrite", "--quiet")
        assert r.exit_code == 2, r.output
        assert "mount point(s) field_photos" in r.output and "unmount it" in r.output
        assert os.path.ismount(mnt) and (mnt / "photo.jpg").read_bytes() == b"jpeg"
        assert one_run(f) == old and temp_entries(f) == []
    finally:
        subprocess.run(["umount", str(mnt)], capture_output=True)


# --------------------------------------------------------------------------- signals
def _popen_with_default_sigint(*args, **kwargs):
    """``subprocess.Popen`` whose child starts with SIGINT at its default, as a command started
    from a terminal does.

    A process started in the background by a non-interactive shell (``make test &``, a CI runner)
    ignores SIGINT, and a child inherits an ignored signal across exec, so Python would not turn
    SIGINT into KeyboardInterrupt there. A handled signal is reset to its default by exec, so the
    parent handles SIGINT for the moment of the spawn."""
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        return subprocess.Popen(*args, **kwargs)
    finally:
        signal.signal(signal.SIGINT, old)


@pytest.mark.parametrize("scheduler", ["threads", "local:2"])
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGKILL], ids=["INT", "TERM", "KILL"])
def test_a_signalled_run_leaves_no_process_behind(prev, tmp_path, sig, scheduler):
    """A run held with its outputs staged (and, with local:2, its cluster up) gets SIGINT, SIGTERM
    or SIGKILL: within 10 s no process of it is left; after INT and TERM nothing is left beside
    the folder (the stage and the lock are removed) and the status says so; after KILL the next
    run cleans up. The earlier run stays whole throughout."""
    import psutil

    cfg, f, old = prev
    ready, go = tmp_path / "ready", tmp_path / "go"
    proc = _popen_with_default_sigint(
        [sys.executable, str(DRIVER), "main-pause-at", "staged", "--", "run", str(cfg), "--out", str(f),
         "--overwrite", "--quiet", "--scheduler", scheduler],
        env={**os.environ, "FAULT_READY": str(ready), "FAULT_GO": str(go)}, cwd=Path(__file__).parent,
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        t0 = time.time()
        while not ready.exists() and time.time() - t0 < 120 and proc.poll() is None:
            time.sleep(0.05)
        assert ready.exists(), proc.communicate()[0]
        family = [proc.pid] + [c.pid for c in psutil.Process(proc.pid).children(recursive=True)]
        os.kill(proc.pid, sig)
        status = proc.wait(timeout=10)
        deadline = time.time() + 10
        while time.time() < deadline and any(psutil.pid_exists(p) and psutil.Process(p).status() != "zombie"
                                             for p in family):
            time.sleep(0.1)
        left = [p for p in family if psutil.pid_exists(p) and psutil.Process(p).status() != "zombie"]
        assert not left, f"processes left: {[' '.join(psutil.Process(p).cmdline()[:4]) for p in left]}"
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert one_run(f) == old
    if sig == signal.SIGKILL:
        assert status == -signal.SIGKILL
        rerun_cleans_up(cfg, f, old)
    else:
        assert status == (143 if sig == signal.SIGTERM else 1)
        assert temp_entries(f) == []
        assert not (f.parent / f".{f.name}.ngnrmm-lock").exists()


def test_the_temporary_file_of_a_killed_writer_is_removed_by_the_next(tmp_path):
    """A writer killed mid-write (a ``predict`` replacing a large table) leaves
    ``.NAME.PID.XXXX.tmp``; the next write of NAME removes it, and keeps a living writer's."""
    from ngnrmm_map.atomic import write_text_atomic

    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    alive = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        out = tmp_path / "pred.csv"
        stale = tmp_path / f".pred.csv.{dead.pid}.k2j4h5g6.tmp"
        stale.write_bytes(b"x" * 1000)
        live = tmp_path / f".pred.csv.{alive.pid}.a1b2c3d4.tmp"
        live.write_bytes(b"y")
        other = tmp_path / f".other.csv.{dead.pid}.zzzzzzzz.tmp"
        other.write_bytes(b"z")
        write_text_atomic(out, "a,b\n1,2\n")
        assert out.read_text() == "a,b\n1,2\n"
        assert not stale.exists() and live.exists() and other.exists()
        assert sorted(p.name for p in tmp_path.iterdir()) == sorted([out.name, live.name, other.name])
    finally:
        alive.kill()
