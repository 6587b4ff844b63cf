"""File-level validate: read the measurements, run the analysis, write JSON, report and model config."""

from __future__ import annotations

from pathlib import Path

import yaml

from ..atomic import check_output, jsonable, write_csv_atomic, write_json_atomic
from ..config import ModelOptions, load_model_options
from ..errors import InputError
from ..io.folder import ResultFolder
from ..io.verify import writing
from ..soil.database import SoilDatabase
from ..table import default_config_path, read_table
from .core import N_PERM, extension_specs, validate_steps
from .report import write_report

#: Significant digits of the numbers validate writes (JSON, extended model): reruns on the same
#: data give the same files.
REPORT_DIGITS = 6

#: Files a report folder holds (to recognise one written before manifests).
REPORT_FILES = ("report.md", "extended_model.yaml", "measured_vs_predicted.png", "residuals_vs_covariates.png",
                "manifest.json", *(f"step{i}" for i in range(2, 6)))


def validate_file(measured_csv, json_out, report_dir, n_folds=5, seed=0, database=None, vehicles_dir=None,
                  model_config=None, n_perm=N_PERM, n_boot=50, overwrite=False, steps=1, noise=None,
                  design_out=None, design_rows=None, design_ranges=None) -> dict:
    """Validate a measurement file; with ``steps`` > 1 each finding's calibration and extension are
    added to the model and the analysis repeats on what remains (stopping at 'none',
    'unexplained', 'ambiguous' or 'calibration': nothing named is left to build on).

    The top-level finding, extension and gain are those of the first step; ``steps`` lists all;
    the extended model config holds every extension found. ``noise``: {quantity: sd} (``--noise``);
    ``design_out``: write the next experiment's conditions table there (for the last step's
    finding), with ``design_rows`` rows and ``design_ranges`` {column: (lo, hi)}.
    """
    src = Path(measured_csv)
    if not src.exists():
        raise InputError("file not found", path=src, layer="measurements")
    json_out, report_dir = Path(json_out), Path(report_dir)
    json_in_report = json_out.resolve().parent == report_dir.resolve()
    if not json_in_report:
        check_output(json_out, overwrite)
    if json_out.resolve() == src.resolve():
        raise InputError("the result JSON would replace the measurements (--json names the input)",
                         path=src, layer="measurements")
    if design_out is not None:
        design_out = Path(design_out)
        if design_out.resolve() in (src.resolve(), json_out.resolve()):
            raise InputError("the design table would replace the measurements or the result JSON", path=design_out,
                             layer="--design")
        if design_out.resolve().parent == report_dir.resolve():
            raise InputError("write the design table outside the report folder (it is replaced as a whole)",
                             path=design_out, layer="--design")
        check_output(design_out, overwrite)
    folder = ResultFolder(report_dir, known=REPORT_FILES, overwrite=overwrite, inputs=[src, model_config, database],
                          what="report")
    with folder:
        design = {"rows": design_rows, "ranges": design_ranges or {}} if design_out is not None else None
        result, plot, step_results, plots, all_ext, base_options = _analyse(
            src, database, vehicles_dir, model_config, steps, n_folds=n_folds, seed=seed, n_perm=n_perm,
            n_boot=n_boot, noise=noise, design=design)
        tmp = folder.stage
        assert tmp is not None
        model_cfg = report_dir / "extended_model.yaml"
        result["model_config"] = str(model_cfg)
        extended = base_options.model_dump(mode="json")
        extended["extensions"] = list(extended.get("extensions", [])) + jsonable(all_ext, digits=REPORT_DIGITS)
        header = (f"# Extended model fitted by `ngnrmm-map validate` on {src.name}\n"
                  f"# finding: {result['finding']['cause']} ({result['finding']['covariate']})\n"
                  f"# use: ngnrmm-map run CONFIG --model-config {model_cfg}\n")
        with writing(tmp / "extended_model.yaml"):
            (tmp / "extended_model.yaml").write_text(header + yaml.safe_dump({"model": extended}, sort_keys=False))
            write_report(tmp, result, plot, title=src.name)
            for i, (r, pl) in enumerate(zip(step_results[1:], plots[1:]), start=2):
                sub = tmp / f"step{i}"
                sub.mkdir()
                write_report(sub, {**r, "model_config": str(model_cfg)}, pl, title=f"{src.name}, step {i}")
        result["run_id"] = folder.run_id
        clean = jsonable(result, digits=REPORT_DIGITS)
        if json_in_report:
            write_json_atomic(tmp / json_out.name, clean)
        outputs = sorted(f.name for f in tmp.iterdir())
        with writing(tmp / "manifest.json"):
            folder.commit(outputs + ["manifest.json"], {"kind": "validate", "measurements": str(src)})
    if not json_in_report:
        with writing(json_out):
            write_json_atomic(json_out, clean)
    table = plots[-1].get("design_table") if design_out is not None else None
    if table is not None:
        with writing(design_out):
            write_csv_atomic(design_out, table)
    return clean


def _analyse(src, database, vehicles_dir, model_config, steps, **kw):
    """The validate steps on the measurements of ``src`` (no files written)."""
    df = read_table(src, "measurements")
    options = load_model_options(model_config) if model_config else ModelOptions()
    db = None
    if "uscs" in df.columns:
        dbp = Path(database) if database else default_config_path("st_database.csv")
        if not dbp.exists():
            raise InputError("soil database not found (pass --database)", path=dbp, layer="database")
        db = SoilDatabase.from_csv(dbp)
    vdir = Path(vehicles_dir) if vehicles_dir else default_config_path("vehicles")
    base_options = options
    step_results, plots = validate_steps(df, steps, db=db, vehicles_dir=vdir, options=options, source=str(src), **kw)
    result, plot = dict(step_results[0]), plots[0]
    if len(step_results) > 1 and step_results[-1].get("design"):
        result["design"] = step_results[-1]["design"]
    if steps > 1:
        result["steps"] = [{"finding": r["finding"], "calibration": r.get("calibration"), "extension": r["extension"],
                            "gain": r["gain"], "covariate_scan": r.get("covariate_scan"),
                            "quantities": {q: {k: v for k, v in m.items() if k != "top_covariates"}
                                           for q, m in r["quantities"].items()}} for r in step_results]
    all_ext = [e for r in step_results for e in extension_specs(r)]
    return result, plot, step_results, plots, all_ext, base_options
