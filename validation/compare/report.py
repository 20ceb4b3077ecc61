"""Reports of the comparisons: tidy CSV, a Markdown table and PNG figures (matplotlib, Agg backend)."""
from __future__ import annotations

import logging
import math
from pathlib import Path

import numpy as np
import pandas as pd

from adapters.files import atomic_write_bytes

from .cases import model_label

log = logging.getLogger(__name__)

__all__ = ["reference_curve", "summary", "markdown_table", "write_tables", "collision_figures", "contact_law_figures",
           "write_collision_report", "write_contact_law_report", "agreement_digits", "collision_agreement",
           "contact_law_agreement", "agreement_summary", "write_agreement"]

ENGINE_STYLE = {"reference": dict(color="k", ls="-", lw=1.2), "yade": dict(color="tab:blue", ls="--", lw=1.5),
                "liggghts": dict(color="tab:red", ls=":", lw=2.0), "lammps": dict(color="tab:orange", ls="-.", lw=1.5)}
#: relative differences below this are round-off of float64: reported as 16 digits
_ROUND_OFF = 1e-16


def _style(engine: str) -> dict:
    return ENGINE_STYLE.get(engine, dict(color="tab:green", ls="-."))


def summary(table: pd.DataFrame) -> dict:
    """Counts of checks passed, failed, informative rows and not-realizable combinations."""
    checks = table["passed"].dropna().astype(bool)
    return {"checks": int(len(checks)), "passed": int(checks.sum()), "failed": int((~checks).sum()),
            "not_realizable": int((table["quantity"] == "run").sum()),
            "informative": int(table["passed"].isna().sum() - (table["quantity"] == "run").sum())}


def _fmt(v) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return ""
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "**NO**"
    if isinstance(v, (float, np.floating)):
        return f"{v:.6g}"
    return str(v).replace("|", "\\|")


def markdown_table(table: pd.DataFrame, title: str) -> str:
    """A Markdown document: title, pass/fail counts, then one row per table row (all columns)."""
    s = summary(table)
    lines = [f"# {title}", "",
             f"{s['checks']} checks: {s['passed']} passed, {s['failed']} failed; "
             f"{s['not_realizable']} combinations not realizable; {s['informative']} informative rows.", ""]
    failed = table[table["passed"].eq(False)]
    if len(failed):
        lines += ["## Failed checks", ""] + _md_rows(failed) + [""]
    lines += ["## All rows", ""] + _md_rows(table) + [""]
    return "\n".join(lines)


def _md_rows(table: pd.DataFrame) -> list[str]:
    cols = list(table.columns)
    out = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for rec in table.to_dict("records"):
        out.append("| " + " | ".join(_fmt(rec[c]) for c in cols) + " |")
    return out


def write_tables(table: pd.DataFrame, out: Path, stem: str, title: str) -> list[Path]:
    """``stem``.csv (tidy) and ``stem``.md in ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    csv, md = out / f"{stem}.csv", out / f"{stem}.md"
    atomic_write_bytes(csv, table.to_csv(index=False).encode())
    atomic_write_bytes(md, markdown_table(table, title).encode())
    return [csv, md]


def _figure(rows: int, cols: int, size=(4.2, 3.2)):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(rows, cols, figsize=(size[0] * cols, size[1] * rows), squeeze=False)
    return plt, fig, axes


def _save(plt, fig, path: Path) -> Path:
    from adapters.files import write_figure

    fig.tight_layout()
    write_figure(fig, path, format="png", dpi=110)       # atomic: a symlink at path is replaced, not followed
    plt.close(fig)
    return path


def _contact_start(curve: pd.DataFrame) -> float:
    """Time of the first upward zero crossing of the overlap (linear interpolation)."""
    t, d = curve["time"].to_numpy(), curve["overlap"].to_numpy()
    k = int(np.argmax(d > 0))
    if k == 0:
        return float(t[0])
    return float(t[k - 1] + (t[k] - t[k - 1]) * -d[k - 1] / (d[k] - d[k - 1]))


# ----------------------------------------------------------------------------------------- agreement
def agreement_digits(rel_diff: float) -> float:
    """Agreeing significant digits of a relative difference d: −log10(d), 16 at or below float64 round-off,
    NaN when d is not finite."""
    if not math.isfinite(rel_diff):
        return float("nan")
    return 16.0 if rel_diff <= _ROUND_OFF else float(-math.log10(rel_diff))


def _pairs(names) -> list[tuple[str, str]]:
    names = sorted(names, key=lambda n: (n != "reference", n))
    return [(a, b) for i, a in enumerate(names) for b in names[i + 1:]]


def collision_agreement(outcome) -> pd.DataFrame:
    """Every pair of engines that ran a case with the same model (end rule, tangential family, cap), per
    compared quantity (the case's cross-engine quantities, else its expectations): both values, the relative
    difference |a − b| / max(|a|, |b|) and the agreeing digits.  Quantities whose both values are ~0 (below
    1e-12 of the case's other values) are left out: their relative difference means nothing."""
    by_case: dict[tuple[str, str], dict[str, object]] = {}
    for (engine, name, family), run in outcome.runs.items():
        if run.values is not None:
            by_case.setdefault((name, model_label(run.spec, run.case.frictional)), {})[engine] = run
    rows = []
    for (name, model), runs in sorted(by_case.items()):
        case = next(iter(runs.values())).case
        quantities = case.cross_engine or tuple(case.expectations)
        for a, b in _pairs(runs):
            va, vb = runs[a].values, runs[b].values
            for q in quantities:
                if q not in va or q not in vb:
                    continue
                x, y = float(va[q]), float(vb[q])
                scale = max(abs(x), abs(y))
                if scale < 1e-12:
                    continue
                d = abs(x - y) / scale
                rows.append({"case": name, "model": model, "quantity": q, "engine_a": a, "engine_b": b,
                             "value_a": x, "value_b": y, "rel_diff": d, "digits": agreement_digits(d)})
    return pd.DataFrame(rows, columns=["case", "model", "quantity", "engine_a", "engine_b", "value_a", "value_b",
                                       "rel_diff", "digits"])


def contact_law_agreement(outcome) -> pd.DataFrame:
    """Every pair of engines that ran a contact-law case (same options): max |F_a − F_b| over the samples
    of the normal and the tangential force, over the largest closed-form force, and the agreeing digits."""
    by_case: dict[str, dict[str, pd.DataFrame]] = {}
    for (engine, name), curve in outcome.curves.items():
        by_case.setdefault(name, {})[engine] = curve
    rows = []
    for name, curves in sorted(by_case.items()):
        cf = outcome.closed_forms[name]
        for term, cols in (("normal_force", ["fn"]), ("tangential_force", ["ft_x", "ft_y", "ft_z"])):
            scale = float(np.max(np.linalg.norm(cf[cols].to_numpy(), axis=1)))
            if scale <= 0:
                continue
            for a, b in _pairs(curves):
                fa, fb = curves[a][cols].to_numpy(), curves[b][cols].to_numpy()
                d = float(np.max(np.linalg.norm(fa - fb, axis=1))) / scale
                rows.append({"case": name, "model": "", "quantity": term, "engine_a": a, "engine_b": b,
                             "value_a": float(np.max(np.abs(fa))), "value_b": float(np.max(np.abs(fb))),
                             "rel_diff": d, "digits": agreement_digits(d)})
    return pd.DataFrame(rows, columns=["case", "model", "quantity", "engine_a", "engine_b", "value_a", "value_b",
                                       "rel_diff", "digits"])


def agreement_summary(table: pd.DataFrame) -> pd.DataFrame:
    """Per engine pair: how many (case, quantity) comparisons, the worst and the median agreeing digits, and
    the comparison of the worst."""
    rows = []
    for (a, b), g in table.groupby(["engine_a", "engine_b"], sort=False):
        worst = g.loc[g["digits"].idxmin()]
        rows.append({"engine_a": a, "engine_b": b, "comparisons": len(g), "worst_digits": float(worst["digits"]),
                     "median_digits": float(g["digits"].median()),
                     "worst": f"{worst['case']} {worst['quantity']}"})
    return pd.DataFrame(rows, columns=["engine_a", "engine_b", "comparisons", "worst_digits", "median_digits",
                                       "worst"])


def write_agreement(table: pd.DataFrame, out: Path, stem: str, title: str) -> list[Path]:
    """``stem``.csv (every comparison) and ``stem``.md (the per-pair summary, then every comparison)."""
    out.mkdir(parents=True, exist_ok=True)
    csv, md = out / f"{stem}.csv", out / f"{stem}.md"
    atomic_write_bytes(csv, table.to_csv(index=False).encode())
    summ = agreement_summary(table)
    lines = [f"# {title}", "",
             "Digits: -log10 of the relative difference (16: round-off).  Only pairs that ran the same options.", "",
             "## Per engine pair", ""] + _md_rows(summ) + ["", "## Every comparison", ""] + _md_rows(table) + [""]
    atomic_write_bytes(md, "\n".join(lines).encode())
    return [csv, md]


# ----------------------------------------------------------------------------------------- collisions
def reference_curve(case) -> pd.DataFrame:
    """The closed-form (time, overlap, force) curve a figure draws for ``case``: the curve of the very
    reduction its checks were computed from (:class:`validation.theory.ImpactReduction`)."""
    if case.reduction is None:
        raise ValueError(f"case {case.name!r} has no closed-form reduction to draw")
    return case.reduction.curve()


def collision_figures(outcome, out: Path) -> list[Path]:
    """force_time.png, force_overlap.png (head-on cases with the closed form), restitution.png (Chung & Ooi T3:
    e_out against e_in), oblique.png (T4: e_t and ω against the impact angle, with impulse theory) and
    chung_ooi_5_6_8.png (T5, T6, T8 recoil against normalised incidence, with impulse theory)."""
    out.mkdir(parents=True, exist_ok=True)
    files = []
    cases = {c.name: c for c in outcome.cases}
    headon = [c for c in outcome.cases if c.group in ("headon", "layer", "t1", "t2") and c.reduction is not None]
    if headon:
        ncol = min(3, len(headon))
        nrow = math.ceil(len(headon) / ncol)
        for kind in ("time", "overlap"):
            plt, fig, axes = _figure(nrow, ncol)
            for ax, case in zip(axes.flat, headon):
                cf = reference_curve(case)
                x = cf["time"] * 1e3 if kind == "time" else cf["overlap"] * 1e6
                ax.plot(x, cf["force"], color="0.6", lw=5, alpha=0.5, label="closed form")
                for (engine, name, _family), curve in outcome.curves.items():
                    if name != case.name:
                        continue
                    t0 = _contact_start(curve)
                    x = (curve["time"] - t0) * 1e3 if kind == "time" else curve["overlap"] * 1e6
                    ax.plot(x, curve["force"], label=engine, **_style(engine))
                ax.set_title(case.name, fontsize=9)
                ax.set_xlabel("time since contact [ms]" if kind == "time" else "overlap [µm]")
                ax.set_ylabel("normal force [N]")
                if kind == "time":
                    ax.set_xlim(left=-0.05 * float(cf["time"].max()) * 1e3, right=1.1 * float(cf["time"].max()) * 1e3)
                else:
                    ax.set_xlim(left=0)
                ax.legend(fontsize=7)
            for ax in list(axes.flat)[len(headon):]:
                ax.set_visible(False)
            files.append(_save(plt, fig, out / f"force_{kind}.png"))
    t3 = [(k, v) for k, v in outcome.measured.items() if cases[k[1]].group == "t3"]
    if t3:
        plt, fig, axes = _figure(1, 1, (5.0, 4.0))
        ax = axes[0, 0]
        ax.plot([0, 1], [0, 1], color="0.6", lw=4, alpha=0.5, label="e_out = e_in")
        series = {}
        for (engine, name, _f), (_spec, values) in t3:
            p = cases[name].params
            series.setdefault((engine, p["rule"], p["material"]), []).append((p["e_in"], values["restitution"]))
        markers = {"clamped": "o", "free": "s"}
        for (engine, rule, material), pts in sorted(series.items()):
            pts.sort()
            st = _style(engine)
            ax.plot(*zip(*pts), marker=markers.get(rule, "^"), color=st["color"], ls="none", mfc="none",
                    label=f"{engine} {rule} ({material})")
        ax.set_xlabel("e_in")
        ax.set_ylabel("e_out")
        ax.set_title("Chung & Ooi test 3: restitution")
        ax.legend(fontsize=7)
        files.append(_save(plt, fig, out / "restitution.png"))
    t4 = [(k, v) for k, v in outcome.measured.items() if cases[k[1]].group == "t4"]
    if t4:
        from ..theory import sliding_spin, sliding_tangential_restitution
        plt, fig, axes = _figure(1, 2, (5.0, 4.0))
        any_spec = t4[0][1][0]
        mu, e = math.tan(math.radians(any_spec.friction_angle)), any_spec.restitution
        theta = np.linspace(33.0, 89.0, 100)
        vn = any_spec.speed * np.cos(np.radians(theta))
        axes[0, 0].plot(theta, [sliding_tangential_restitution(mu, e, a) for a in theta], color="0.6", lw=4,
                        alpha=0.5, label="gross sliding theory")
        axes[0, 1].plot(theta, [-sliding_spin(mu, e, v, any_spec.radius) for v in vn], color="0.6", lw=4,
                        alpha=0.5, label="gross sliding theory")
        series = {}
        for (engine, name, family), (_spec, values) in t4:
            series.setdefault((engine, family), []).append(
                (cases[name].params["angle"], values["tangential_restitution"], values["angular_velocity"]))
        markers = {"incremental": "o", "total": "s"}
        for (engine, family), pts in sorted(series.items()):
            pts.sort()
            a, et, w = zip(*pts)
            st = _style(engine)
            kw = dict(marker=markers.get(family, "^"), color=st["color"], ls=st["ls"], mfc="none",
                      label=f"{engine} ({family})")
            axes[0, 0].plot(a, et, **kw)
            axes[0, 1].plot(a, w, **kw)
        axes[0, 0].set_ylabel("tangential restitution e_t")
        axes[0, 1].set_ylabel("angular velocity after impact [rad/s]")
        for ax in axes.flat:
            ax.set_xlabel("impact angle from the normal [deg]")
            ax.legend(fontsize=7)
        fig.suptitle("Chung & Ooi test 4: oblique impact on a rigid plane")
        files.append(_save(plt, fig, out / "oblique.png"))
    sweep = [(k, v) for k, v in outcome.measured.items() if cases[k[1]].group in ("t5", "t6", "t8")]
    if sweep:
        files.append(_sweep_figure(sweep, cases, out))
    return files


def _sweep_figure(sweep, cases, out: Path) -> Path:
    """chung_ooi_5_6_8.png: T5 Rω'/(μV_n) against x = V_t/(μV_n) (impulse theory −2.5(1+e) for x > 7) and
    T6, T8 β = −V'_st/V_st against x = 3.5μ(1+e)V_n/V_st (impulse theory x − 1 for x < 1), every engine."""
    plt, fig, axes = _figure(1, 3, (4.6, 3.8))
    panels = {"t5": axes[0, 0], "t6": axes[0, 1], "t8": axes[0, 2]}
    x5 = np.linspace(7.0, 50.0, 50)
    axes[0, 0].plot(x5, np.full_like(x5, -5.0), color="0.6", lw=4, alpha=0.5, label="gross sliding theory (e = 1)")
    for ax in (axes[0, 1], axes[0, 2]):
        x = np.geomspace(0.1, 1.0, 20)
        ax.plot(x, x - 1.0, color="0.6", lw=4, alpha=0.5, label="gross sliding theory")
    series = {}
    for (engine, name, family), (spec, values) in sweep:
        case = cases[name]
        if case.group == "t5":
            mu = math.tan(math.radians(spec.friction_angle))
            y = spec.radius * values["angular_velocity"] / (mu * spec.normal_speed)
        else:
            y = values["beta"]
        series.setdefault((case.group, case.params["material"], engine, family), []).append((case.params["x"], y))
    markers = {"incremental": "o", "total": "s"}
    for (group, material, engine, family), pts in sorted(series.items()):
        pts.sort()
        st = _style(engine)
        panels[group].plot(*zip(*pts), marker=markers.get(family, "^"), color=st["color"], ls=st["ls"], mfc="none",
                           label=f"{engine} ({family}) {material}")
    axes[0, 0].set_xscale("log")
    axes[0, 0].set_xlabel("x = V_t / (mu V_n)")
    axes[0, 0].set_ylabel("R omega' / (mu V_n)")
    axes[0, 0].set_title("test 5: sphere on a plane, V_t swept", fontsize=9)
    for ax, title in ((axes[0, 1], "test 6: spinning sphere on a plane"), (axes[0, 2], "test 8: on a 5R sphere")):
        ax.set_xscale("log")
        ax.set_xlabel("x = 3.5 mu (1+e) V_n / (omega R)")
        ax.set_ylabel("beta = -V'_st / V_st")
        ax.set_title(title, fontsize=9)
    for ax in axes.flat:
        ax.legend(fontsize=5)
    fig.suptitle("Chung & Ooi tests 5, 6, 8: recoil against normalised incidence")
    return _save(plt, fig, out / "chung_ooi_5_6_8.png")


# ----------------------------------------------------------------------------------------- contact law
def contact_law_figures(outcome, out: Path) -> list[Path]:
    """normal_force_overlap.png (elastic and damped ramps), tangential_cycle.png (F_t against ξ) and
    oblique_ramp.png (F_t against time), each engine over its family's closed form."""
    out.mkdir(parents=True, exist_ok=True)
    files = []
    groups = [("normal_force_overlap", [n for n in outcome.closed_forms if n.startswith("normal")], "delta", "fn"),
              ("tangential_cycle", [n for n in outcome.closed_forms if n.startswith("tangential-cycle")], "xi_y", "ft_y"),
              ("oblique_ramp", [n for n in outcome.closed_forms if n.startswith("oblique-ramp")], "time", "ft_y")]
    scale = {"delta": (1e6, "overlap [µm]"), "xi_y": (1e6, "tangential displacement [µm]"),
             "time": (1e3, "time [ms]")}
    for stem, names, xcol, ycol in groups:
        if not names:
            continue
        ncol = min(4, len(names))
        plt, fig, axes = _figure(math.ceil(len(names) / ncol), ncol)
        for ax in list(axes.flat)[len(names):]:
            ax.set_visible(False)
        k, xlabel = scale[xcol]
        for ax, name in zip(axes.flat, names):
            cf = outcome.closed_forms[name]
            ax.plot(cf[xcol] * k, cf[ycol], color="0.6", lw=5, alpha=0.5, label="closed form")
            for (engine, case_name), curve in outcome.curves.items():
                if case_name == name:
                    ax.plot(curve[xcol] * k, curve[ycol if ycol != "fn" else "fn"], label=engine, **_style(engine))
            ax.set_title(name, fontsize=7)
            ax.set_xlabel(xlabel)
            ax.set_ylabel("normal force on probe [N]" if ycol == "fn" else "tangential force on probe [N]")
            ax.legend(fontsize=7)
        files.append(_save(plt, fig, out / f"{stem}.png"))
    return files


def _write_staged_report(outcome, out: str | Path, name: str, command: str, agreement, figures) -> list[Path]:
    """``<name>.csv``, ``<name>.md``, the pairwise agreement and the figures of an outcome, in ``out``, built in a
    temporary directory and moved in together (:func:`validation.staged.commit_files`): a build that fails
    midway (a full disk) leaves the previous report's files as they were."""
    from ..staged import commit_files

    def build(tmp: Path) -> list[Path]:
        files = write_tables(outcome.table, tmp, name, command)
        files += write_agreement(agreement(outcome), tmp, f"{name}_agreement", f"{command}: pairwise engine agreement")
        return files + figures(outcome, tmp)

    files = commit_files(out, build)
    log.info("%s report: %s", name, ", ".join(str(f) for f in files))
    return files


def write_collision_report(outcome, out: str | Path) -> list[Path]:
    """collisions.csv, collisions.md and the collision figures of a suite outcome, in ``out``, built and moved
    in together (:func:`_write_staged_report`)."""
    return _write_staged_report(outcome, out, "collisions", "dragbench compare collisions", collision_agreement,
                                collision_figures)


def write_contact_law_report(outcome, out: str | Path) -> list[Path]:
    """contact_law.csv, contact_law.md and the contact-law figures of an outcome, in ``out``, built and moved
    in together (:func:`_write_staged_report`)."""
    return _write_staged_report(outcome, out, "contact_law", "dragbench compare contact-law", contact_law_agreement,
                                contact_law_figures)
