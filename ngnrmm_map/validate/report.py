"""Markdown report with the plots a reviewer wants: measured vs predicted and residuals vs the
top covariates, before and after the extension (held-out predictions)."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _fmt(v, nd=4):
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.{nd}g}"
    return str(v)


def write_report(folder: Path, result: dict, plot: dict, title: str = ""):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sample = result.get("sample")
    sampled = (f" Decided on {sample['rows_used']} of the {sample['rows_read']} rows read: {sample['rule']}."
               if sample else "")
    lines = [f"# Validation report: {title}", "", f"Rows: {result['n_rows']}, folds: {result['n_folds']}"
             f" (grouped by {result['grouped_by'] or 'row'}).{sampled}", "", "## What the baseline model gets wrong", "",
             "| quantity | n | RMSE | bias | R^2 | top covariate (held-out explained fraction, p) |",
             "| --- | --- | --- | --- | --- | --- |"]
    for q, m in result["quantities"].items():
        tc = m.get("top_covariates") or []
        t = f"{tc[0]['name']} ({tc[0]['explained_fraction']:.2f}, p={tc[0]['p_value']:.3f})" if tc else "-"
        lines.append(f"| {q} | {m.get('n')} | {_fmt(m.get('rmse'))} | {_fmt(m.get('bias'))} | "
                     f"{_fmt(m.get('r2'), 3)} | {t} |")
    if result.get("noise"):
        lines += ["", "## Misfit against the measurement noise", "",
                  "Chi-square of the baseline's residuals against the noise (a quantity exceeds it at p < 0.05 "
                  "over the quantities, or, where the noise is only assumed, at R^2 < 0):", "",
                  "| quantity | noise | chi-square | rows | p | exceeds | most of it in |",
                  "| --- | --- | --- | --- | --- | --- | --- |"]
        for q, v in result["noise"].items():
            c = v.get("concentrated_in")
            where = f"soil {c['soil']} (chi-square {c['chi2']:.4g} on {c['rows']} rows)" if c else "-"
            lines.append(f"| {q} | {v['description']} | {v['chi2']:.4g} | {v['dof']} | {v['p_value']:.3g} | "
                         f"{'yes' if v['exceeds'] else 'no'} | {where} |")
    f = result["finding"]
    cov = ", ".join(f["covariates"]) if f.get("covariates") else f["covariate"]
    lines += ["", "## Finding", "", f"**{f['cause']}** (covariate: {cov}). {f['summary']}", ""]
    if result.get("design"):
        lines += ["## The experiment to run next", "", result["design"].get("summary") or
                  f"No experiment proposed: {result['design']['reason']}.", ""]
        if result["design"].get("ladder"):
            lines += ["| rows | repeats per level | power | false-positive rate |", "| --- | --- | --- | --- |"]
            lines += [f"| {s['rows']} | {s['repeats']} | {s['power']:.2f} | {s['false_positive_rate']:.2f} |"
                      for s in result["design"]["ladder"]]
            lines.append("")
    cal = result.get("calibration")
    lines += ["## 1. Calibration", ""]
    if cal:
        p = cal["parameters"]
        lines += [f"k x {p['k_multiplier']:.4g}, shear strength (c, tan phi) x {p['shear_multiplier']:.4g}; held-out "
                  f"gain over the baseline {100 * cal['gain']:.1f}% (paired sign-flip test, p = {cal['p_value']:.3g}). "
                  "Written to the extended model as the term `calibration`.", ""]
        if cal.get("per_soil"):
            lines += ["Per soil (used to judge mechanisms within soils; a map applies the global multipliers):", "",
                      "| soil | k multiplier | shear multiplier |", "| --- | --- | --- |"]
            for soil, m in cal["per_soil"].items():
                lines.append(f"| {soil} | {m['k_multiplier']:.4g} | {m['shear_multiplier']:.4g} |")
            lines.append("")
    else:
        lines += ["No significant global recalibration (it stays a nuisance of every term below).", ""]
    if result.get("covariate_scan"):
        lines += ["## 2. Covariate", "", "Flexible in-model term per covariate (stiffness and strength multipliers, "
                  "piecewise linear in the covariate), held-out gain over the calibrated model, family-wise p of a "
                  "paired sign-flip test over groups and, for a covariate that varies within groups, of the "
                  f"within-group permutation test ({result.get('scan_tests', 'group sign-flip')}); p is the "
                  "combined value, adjusted over the two tests (Holm):", "",
                  "| covariate | held-out gain | p (groups) | within-group gain | p (within) | p |",
                  "| --- | --- | --- | --- | --- | --- |"]
        for c in result["covariate_scan"]:
            wg, pw = c.get("within_gain"), c.get("p_within")
            lines.append(f"| {c['name']} | {100 * c['heldout_gain']:.1f}% | {c.get('p_groups', c['p_value']):.3g} | "
                         f"{'-' if wg is None else f'{100 * wg:.1f}%'} | {'-' if pw is None else f'{pw:.3g}'} | "
                         f"{c['p_value']:.3g} |")
        lines.append("")
    if result.get("candidates"):
        lines += ["## 3. Mechanism", "", "Catalogue terms (each with the calibration nuisance), held-out gain over the "
                  "calibrated model; only those on the winning covariate can be the cause:", "",
                  "| term | covariate | held-out gain | p |", "| --- | --- | --- | --- |"]
        for c in result["candidates"]:
            p = c.get("p_value")
            lines.append(f"| {c['name']} | {c['covariate']} | {100 * c['heldout_gain']:.1f}% | "
                         f"{'-' if p is None else f'{p:.3g}'} |")
        lines.append("")
    ext = result.get("extension")
    if ext:
        lines += ["## Extension", "", f"`{ext['name']}`: {ext.get('doc', '')}", ""]
        if ext["name"] != "empirical":
            lines += ["| parameter | value | 95% CI (bootstrap) |", "| --- | --- | --- |"]
            for k, v in ext["parameters"].items():
                ci = ext.get("parameter_ci", {}).get(k)
                lines.append(f"| {k} | {v:.4g} | {('%.4g .. %.4g' % tuple(ci)) if ci else '-'} |")
            lines.append("")
        lines += ["## Gain on held-out folds", "", "| quantity | RMSE before | RMSE after | relative gain |",
                  "| --- | --- | --- | --- |"]
        for q, g in result.get("gain", {}).items():
            lines.append(f"| {q} | {_fmt(g['rmse_before'])} | {_fmt(g['rmse_after'])} | {100 * g['relative_gain']:.1f}% |")
        lines.append("")
        lines.append(f"Extended model config: `{Path(result.get('model_config', 'extended_model.yaml')).name}`.")
        lines.append("")

    if not ext and result.get("gain"):
        lines += ["## Held-out RMSE with the calibration alone" if result.get("calibration") else
                  "## Held-out RMSE of the best correction tried", "",
                  "| quantity | RMSE before | RMSE after | relative gain |", "| --- | --- | --- | --- |"]
        for q, g in result["gain"].items():
            lines.append(f"| {q} | {_fmt(g['rmse_before'])} | {_fmt(g['rmse_after'])} | {100 * g['relative_gain']:.1f}% |")
        lines.append("")

    meas, base, after = plot["measured"], plot["baseline"], plot["after"]
    qs = [q for q in meas if q != "go"]
    if qs:
        fig, axes = plt.subplots(1, len(qs), figsize=(4.6 * len(qs), 4.2), squeeze=False)
        for ax, q in zip(axes[0], qs):
            ax.scatter(meas[q], base[q], s=10, alpha=0.6, label="baseline")
            if after is not None:
                ax.scatter(meas[q], after[q], s=10, alpha=0.6, label="extended (held-out)")
            fin = np.isfinite(meas[q])
            if fin.any():
                lo, hi = np.nanmin(meas[q]), np.nanmax(meas[q])
                ax.plot([lo, hi], [lo, hi], "k--", lw=0.8)
            ax.set_xlabel(f"measured {q}")
            ax.set_ylabel(f"predicted {q}")
            ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(folder / "measured_vs_predicted.png", dpi=90)
        plt.close(fig)
        lines += ["## Plots", "", "![measured vs predicted](measured_vs_predicted.png)", ""]
        covs = []
        for q in qs:
            for c in plot["structure"].get(q, [])[:2]:
                if c["name"] not in covs:
                    covs.append(c["name"])
        covs = covs[:3]
        if covs:
            fig, axes = plt.subplots(len(qs), len(covs), figsize=(4.4 * len(covs), 3.4 * len(qs)), squeeze=False)
            for i, q in enumerate(qs):
                for j, c in enumerate(covs):
                    ax = axes[i][j]
                    x = plot["covariates"][c]
                    ax.scatter(x, meas[q] - base[q], s=9, alpha=0.6, label="baseline")
                    if after is not None:
                        ax.scatter(x, meas[q] - after[q], s=9, alpha=0.6, label="extended (held-out)")
                    ax.axhline(0, color="k", lw=0.8)
                    ax.set_xlabel(c)
                    ax.set_ylabel(f"residual {q}")
                    ax.legend(fontsize=7)
            fig.tight_layout()
            fig.savefig(folder / "residuals_vs_covariates.png", dpi=80)
            plt.close(fig)
            lines += ["![residuals vs covariates](residuals_vs_covariates.png)", ""]
    (folder / "report.md").write_text("\n".join(lines))
