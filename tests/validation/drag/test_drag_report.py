"""The report's verdicts on synthetic tables that do and do not follow the paper."""
import numpy as np
import pandas as pd
import pytest

from validation.drag.analysis import analyse
from validation.drag.report import claims


def paper_like(noise: float = 0.0, seed: int = 0) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    rows = []
    fr = np.array([0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 4.0])
    for th in (0.0, 15.0):
        if th > 0:
            f = np.where(fr < 1, 60.0, 60 + 15 * (fr - 1))
        else:
            f = 20 + 25 * np.sqrt(fr)
        f = f + rng.normal(0, noise, len(fr))
        v = fr * np.sqrt(9.8 * 0.075) / 2
        for k in range(len(fr)):
            rows.append({"engine": "reference", "friction_angle": th, "radius": 0.075, "froude": fr[k], "speed": v[k],
                         "normalised_force": f[k], "kappa": 1 + fr[k] / 5, "power_per_contact": 2 + 3 * v[k],
                         "bed_key": f"b{th}", "mean_force": f[k], "mean_force_ci": 1.0, "normalised_force_ci": 1.0, "normalised_stderr": 0.51, "contacts": 5.0,
                         "wall_time": 1.0, "converged": True})
    return pd.DataFrame(rows)


def verdicts(df):
    return {c.claim: c.verdict for c in claims(df, analyse(df))}


def test_a_paper_like_table_reproduces_every_claim():
    v = verdicts(paper_like(noise=0.05))
    assert v["Frictional beds: F̄ linear in Fr above Fr = 1 with R² > 0.99"] == "reproduced"
    assert v["Frictional beds: plateau below Fr = 1 (slope there < half the slope above)"] == "reproduced"
    # the hinge does not describe a √Fr curve (χ²_red = 2.96 on 5 dof): its Birge-scaled interval on d = 13.8 ± 3.2
    # covers 0.916 of the parametric bootstrap's draws, and the report says so beside the (clear) verdict
    assert v["Frictionless bed: no plateau below Fr = 1"] == "reproduced (bootstrap disagrees on 1 fit: see numbers)"
    assert v["Frictionless bed: F̄ − c ∝ √Fr (and better than a straight line)"] == "reproduced"
    assert v["κ = 1 + 0.2·Fr (Fig. 6; κ by Eq. 6 as printed)"] == "reproduced"
    assert v["F√(gR)/n = α + βv (R² > 0.95), α > 0 and β > 0 beyond their intervals, every θ (θ = 0 included)"] == "reproduced"
    assert v["Nonzero drag as Fr → 0 (fitted intercept > 0 beyond its interval)"] == "reproduced"


def test_a_table_against_the_paper_is_reported_as_not_reproduced():
    df = paper_like()
    fr = df["froude"].to_numpy()
    frictional = df["friction_angle"] > 0
    wiggle = 15.0 * (-1.0) ** np.arange(frictional.sum())
    df.loc[frictional, "normalised_force"] = 10 + 30 * fr[frictional] + np.where(fr[frictional] >= 1, wiggle, 0)
    # ^ no plateau (as steep below Fr = 1 as above) and scattered above Fr = 1
    df["kappa"] = 2.0 - 0.3 * fr                                                  # falling κ
    df.loc[~frictional, "normalised_force"] = 80 - 5 * fr[~frictional]            # falling drag
    v = verdicts(df)
    assert v["Frictional beds: F̄ linear in Fr above Fr = 1 with R² > 0.99"] == "not reproduced"
    # one hinge over all points: the ±15 scatter above Fr = 1 widens its joint interval (Birge factor) so much
    # that the slope below cannot be told from half the slope above — the honest verdict is inconclusive
    # (tests/validation/drag/test_fit_rules.py: a straight line through Fr = 1 is "not reproduced")
    assert v["Frictional beds: plateau below Fr = 1 (slope there < half the slope above)"].startswith("inconclusive")
    assert v["Frictionless bed: F̄ − c ∝ √Fr (and better than a straight line)"] == "not reproduced"
    assert v["κ = 1 + 0.2·Fr (Fig. 6; κ by Eq. 6 as printed)"].startswith("not reproduced")


def test_a_verdict_resting_on_an_unconverged_or_drifting_point_is_inconclusive():
    df = paper_like(noise=0.05)
    df.loc[(df["friction_angle"] > 0) & (df["froude"] == 2.0), "converged"] = False
    df["drifting"] = False
    df.loc[(df["friction_angle"] == 0) & (df["froude"] == 0.5), "drifting"] = True
    v = verdicts(df)
    assert v["Frictional beds: F̄ linear in Fr above Fr = 1 with R² > 0.99"].startswith("inconclusive")
    assert "1 unconverged" in v["Frictional beds: plateau below Fr = 1 (slope there < half the slope above)"]
    assert v["Frictionless bed: F̄ − c ∝ √Fr (and better than a straight line)"].startswith("inconclusive")
    assert "1 drifting" in v["Frictionless bed: no plateau below Fr = 1"]
    assert v["(method) every mean converged: window ≥ 30 autocorrelation times"] == "no"
    assert v["(method) no run drifts: the drag's slope against time is zero within its 95 % interval"] == "no"


def test_the_line_above_fr_1_rests_only_on_its_own_points():
    """An unconverged mean below Fr = 1 withholds the plateau verdict, not the line fitted above Fr = 1."""
    df = paper_like(noise=0.05)
    decided = verdicts(df)
    df.loc[(df["friction_angle"] > 0) & (df["froude"] == 0.5), "converged"] = False
    v = verdicts(df)
    line = "Frictional beds: F̄ linear in Fr above Fr = 1 with R² > 0.99"
    assert v[line] == decided[line] == "reproduced"
    assert "1 unconverged" in v["Frictional beds: plateau below Fr = 1 (slope there < half the slope above)"]


def test_a_verdict_resting_on_a_bed_not_at_rest_is_inconclusive_and_says_so():
    """A run on a bed that ended settling above its kinetic-energy threshold (it kept compacting under the
    intruder) decides no claim; the claims on the other beds' points are unaffected."""
    df = paper_like(noise=0.05)
    df["bed_at_rest"] = True
    decided = verdicts(df)
    df.loc[df["friction_angle"] == 0, "bed_at_rest"] = False
    v = verdicts(df)
    frictionless = "Frictionless bed: F̄ − c ∝ √Fr (and better than a straight line)"
    assert v[frictionless] == f"inconclusive (would be '{decided[frictionless]}'; rests on " \
        f"{int((df['friction_angle'] == 0).sum())} means on beds not at rest)"
    assert v["Frictional beds: F̄ linear in Fr above Fr = 1 with R² > 0.99"] == \
        decided["Frictional beds: F̄ linear in Fr above Fr = 1 with R² > 0.99"]
    assert v["(method) every bed at rest: settling ended below its kinetic-energy threshold"] == "no"
    assert decided["(method) every bed at rest: settling ended below its kinetic-energy threshold"] == "yes"


def test_wall_times_have_two_significant_figures():
    from validation.drag.report import two_sig

    assert [two_sig(x) for x in (0.03137, 1.46, 123.4, 8.0, 12345.0)] == ["0.031", "1.5", "120", "8", "12000"]


def test_rows_from_an_older_measurement_are_measured_again(tmp_path):
    import dataclasses
    import json

    from validation.drag.presets import preset
    from validation.drag.report import results_table

    setup = dataclasses.asdict(preset("ci-tiny"))
    del setup["transient_diameters"]                      # a job.json written before the travel rule
    job = tmp_path / "jobs" / "old"
    (job / "result").mkdir(parents=True)
    from adapters.files import seal

    (job / "job.json").write_text(json.dumps(seal({"setup": setup}, "old")))
    t = (np.arange(140) + 1) * 5e-4
    drag = 100 + 10 * np.sin(t * 600)
    pd.DataFrame({"time": t, "fx_4": -drag, "contacts_4": 5.0, "coordination": 3.0}).to_csv(
        job / "result" / "timeseries.csv", index=False)
    old = {"key": "old", "engine": "reference", "intruder": 4, "friction_angle": 15.0, "radius": 0.05, "speed": 0.5,
           "mean_force": 1.0, "mean_force_ci": 0.1, "converged": True}
    (job / "measurement.json").write_text(json.dumps(seal(old, "old")))   # sealed, but before `dof` existed
    row = results_table(tmp_path).iloc[0]
    assert row["dof"] > 0 and row["transient"] == 0.02 and row["code"] == "reference"
    assert row["mean_force"] == pytest.approx(np.mean(drag[t > 0.02]))


def test_rows_of_another_engine_identity_or_bed_are_kept_apart():
    import pandas as pd

    from validation.drag.report import separate_origins

    base = dict(preset="ci-tiny", radius=0.05, friction_angle=15.0, version="v1")
    df = pd.DataFrame([
        {**base, "engine": "reference", "speed": 0.5, "source_fingerprint": "aaaa1111", "bed_key": "bed1"},
        {**base, "engine": "reference", "speed": 1.0, "source_fingerprint": "bbbb2222", "bed_key": "bed1"},
        {**base, "engine": "yade", "speed": 0.5, "source_fingerprint": "cccc3333", "bed_key": "bed1"},
        {**base, "engine": "yade", "speed": 0.5, "source_fingerprint": "cccc3333", "bed_key": "bed2"},
        {**base, "engine": "yade", "speed": 1.0, "source_fingerprint": "cccc3333", "bed_key": "bed3"},
    ])
    finished = pd.Series([1.0, 2.0, 3.0, 4.0, 5.0])
    out = separate_origins(df, finished)
    # the reference engine's older fingerprint is relabelled, the newest keeps the plain name
    assert list(out["engine"][:2]) == ["reference [aaaa1111]", "reference"]
    # YADE at v = 0.5 ran on two beds: the older bed is kept apart; v = 1.0 on a third bed is its own point
    assert list(out["engine"][2:]) == ["yade [bed bed1]", "yade", "yade"]
    assert len(out.attrs["separated"]) == 2 and all("shown as" in n for n in out.attrs["separated"])
    # one identity and one bed per point: nothing changes
    same = separate_origins(df.iloc[[1, 3, 4]].reset_index(drop=True), finished.iloc[[1, 3, 4]].reset_index(drop=True))
    assert list(same["engine"]) == ["reference", "yade", "yade"] and same.attrs["separated"] == []


def test_pair_verdicts_use_the_same_three_words_in_the_report_the_json_and_the_cli(tmp_path):
    """A paired cross-engine row and a stored branch comparison on synthetic ratios: report.md bullets, the
    --json records and the CLI's branch line (drag_cli.run_branch_studies prints report.branch_verdict) all say
    analysis.pair_verdict's words — never the former "same" / "different"."""
    import json

    from validation.drag.analysis import PAIR_RULE, pair_verdict
    from validation.drag.report import branch_verdict, branch_verdict_lines, pair_summaries, verdict_lines

    cases = [(0.99859, 0.00034, 7, "different but within 2 %"), (0.99999, 0.00017, 7, "equivalent within ±2 %"),
             (0.95, 0.004, 7, "different beyond 2 %"), (0.98751, 0.033, 22.4, "undecided")]
    cross = pd.DataFrame([{"engine": f"e{k}", "reference": "reference", "comparison": "two codes, two models",
                           "radius": 0.1, "speed": 0.25, "friction_angle": 15.0, "paired_ratio": r,
                           "paired_ratio_ci": ci, "paired_ratio_dof": dof, "ratio": r, "ratio_ci": 0.2,
                           "verdict": pair_verdict(r, ci, dof), "rule": PAIR_RULE}
                          for k, (r, ci, dof, _) in enumerate(cases)])
    text = "\n".join(verdict_lines(cross))
    for k, (*_, words) in enumerate(cases):
        assert f"- e{k} vs reference" in text and f"**{words}**" in text.split(f"- e{k} vs reference")[1].split("\n")[0]
    assert PAIR_RULE in text and "the same drag" not in text and "different drag" not in text
    (tmp_path / "report").mkdir()
    (tmp_path / "report" / "analysis.json").write_text(json.dumps({"cross_engine": cross.to_dict("records")}))
    assert [p["verdict"] for p in pair_summaries(tmp_path)] == [c[3] for c in cases]
    assert all(p["rule"] == PAIR_RULE for p in pair_summaries(tmp_path))
    # a branch study stored before the words changed ("same") is judged again from its ratio and K − 1 dof
    comps = [{"engine": f"e{k}", "reference": "reference", "comparison": "two codes, two models", "ratio": r,
              "ratio_ci": ci, "branches": dof + 1, "unpaired_ratio_ci": 0.2, "verdict": "same"}
             for k, (r, ci, dof, _) in enumerate(cases[:3])]
    study = {"preset": "paper", "radius": 0.1, "speed": 0.25, "friction_angle": 15.0, "window": 0.03, "count": 8,
             "spacing": 0.05, "cpu_time": {"reference": 1.0}, "chain_wall_time": 1.0, "wall_time": 2.0,
             "comparisons": comps}
    lines = branch_verdict_lines([study])
    for c, (*_, words) in zip(comps, cases):
        assert branch_verdict(c) == words and any(f"- {c['engine']} vs" in x and f"**{words}**" in x for x in lines)


def test_every_verdict_line_names_preset_bed_froude_and_engine_options(tmp_path):
    """Two studies at Fr = 0.5, one with LIGGGHTS on 2 MPI ranks: the lines differ by the ranks and say Fr,
    not only v; the bed is named from the study's provenance (a results store's) with its size."""
    import json

    from validation.drag.report import branch_verdict_lines, verdict_lines

    comp = {"engine": "liggghts", "reference": "reference", "comparison": "two codes, two models", "ratio": 0.9986,
            "ratio_ci": 0.0003, "branches": 8, "unpaired_ratio_ci": 0.2}
    base = {"preset": "paper", "radius": 0.1, "speed": 0.24748737341529164, "froude": 0.5, "friction_angle": 15.0,
            "window": 0.03, "count": 8, "spacing": 0.05, "cpu_time": {"reference": 1.0}, "chain_wall_time": 1.0,
            "wall_time": 2.0, "comparisons": [comp]}
    for key, engines in (("one", "reference (NumPy/Numba), LIGGGHTS-PUBLIC 3.8.0 (Debian package, 1 MPI rank), "
                                 "YADE 2023.02a (Debian package, -j1)"),
                         ("two", "reference (NumPy/Numba), LIGGGHTS-PUBLIC 3.8.0 (Debian package, 2 MPI ranks)")):
        (tmp_path / "branches" / key).mkdir(parents=True)
        (tmp_path / "branches" / key / "provenance.json").write_text(
            json.dumps({"bed_key": "b6fd70050568", "engines": engines}))
    beds = {"b6fd70050568": "paper (2 × 2 m, depth 0.7 m)"}
    lines = [x for x in branch_verdict_lines([{**base, "key": "one"}, {**base, "key": "two"}], tmp_path, beds)
             if x.startswith("- liggghts vs")]
    assert len(lines) == 2 and lines[0] != lines[1]
    for line, ranks in zip(lines, ("1 MPI rank", "2 MPI ranks")):
        assert ("`paper`, bed paper (2 × 2 m, depth 0.7 m) [b6fd7005], Fr = 0.5 (R = 0.1 m, v = 0.247 m/s), "
                f"θ = 15°, liggghts on {ranks})") in line, line
        assert "0.247487" not in line
    # without provenance (a sweep's own output) the line says the options are not recorded
    (bare,) = [x for x in branch_verdict_lines([base]) if x.startswith("- liggghts vs")]
    assert "Fr = 0.5" in bare and "engine options not recorded" in bare
    cross = pd.DataFrame([{"engine": "liggghts", "reference": "reference", "comparison": "two codes, two models",
                           "bed_key": "b6fd70050568", "radius": 0.1, "speed": 0.9899494936611666, "froude": 2.0,
                           "friction_angle": 15.0, "paired_ratio": 0.99, "paired_ratio_ci": 0.04,
                           "paired_ratio_dof": 17.6, "ratio": 0.99, "ratio_ci": 0.04, "verdict": "undecided"}])
    (line,) = [x for x in verdict_lines(cross, beds) if x.startswith("- liggghts")]
    assert "bed paper (2 × 2 m, depth 0.7 m) [b6fd7005], Fr = 2 (R = 0.1 m, v = 0.99 m/s)" in line, line


def test_notes_and_numbers_carry_no_python_reprs():
    from validation.drag.report import PLATEAU_WORDS, point_text, separate_origins
    from validation.drag.report.claims import _hinge

    text = point_text(("bed_size", "preset", "radius", "speed", "friction_angle"),
                      ("paper (2 × 2 m, depth 0.7 m)", "paper", 0.1, 0.4949747468305833, 0.0))
    assert text == "`paper`, bed paper (2 × 2 m, depth 0.7 m), R = 0.1 m, Fr = 1 (v = 0.495 m/s), θ = 0°"
    base = dict(preset="ci-tiny", radius=0.05, friction_angle=15.0, version="v1", bed_size="ci-tiny (1 × 1 m)")
    df = pd.DataFrame([{**base, "engine": "yade", "speed": 0.5, "source_fingerprint": "c", "bed_key": "bed1"},
                       {**base, "engine": "yade", "speed": 0.5, "source_fingerprint": "c", "bed_key": "bed2"}])
    for pool in (False, True):
        notes = separate_origins(df.copy(), pd.Series([1.0, 2.0]), pool=pool).attrs["separated"]
        assert notes and not any("{" in n or "'speed'" in n for n in notes), notes
    est = {"estimate": 1.0, "ci": 2.0, "dof": 5.0}
    fit = {"statistic": est, "below": est, "above": est, "flatness": 0.5, "points": 3, "plateau": None}
    assert "plateau: undecided" in _hinge(fit) and "None" not in _hinge(fit)
    assert PLATEAU_WORDS == {True: "yes", False: "no", None: "undecided"}


def test_the_adaptive_run_table_has_a_bed_column():
    from validation.drag.report import target_lines

    row = dict(engine="reference", friction_angle=15.0, radius=0.1, speed=0.2475, froude=0.5, target_ci=0.01,
               achieved_ci=0.009, simulated_time=2.0, planned_time=4.0, target_applied=True, target_reached=True,
               wall_time=10.0)
    lines = target_lines(pd.DataFrame([{**row, "bed_size": "paper (2 × 2 m, depth 0.7 m)"},
                                       {**row, "bed_size": "ci-tiny (0.3 × 0.3 m, depth 0.1 m)"}]))
    header = next(x for x in lines if x.startswith("| engine"))
    assert header.split(" | ")[1] == "bed"
    assert any("| paper (2 × 2 m, depth 0.7 m) |" in x for x in lines)
    assert any("| ci-tiny (0.3 × 0.3 m, depth 0.1 m) |" in x for x in lines)


def test_cross_engine_figure_is_drawn_from_the_branch_studies(tmp_path):
    from validation.drag.report import branch_ratio_points, fig_cross

    comps = [{"engine": "liggghts", "reference": "reference", "comparison": "two codes, two models", "ratio": 0.9986,
              "ratio_ci": 0.0003, "branches": 8},
             {"engine": "liggghts", "reference": "reference (liggghts model)", "comparison": "same model, two codes",
              "ratio": 1.0, "ratio_ci": 0.0002, "branches": 8}]
    studies = [{"preset": "paper", "radius": 0.1, "speed": s, "froude": fr, "friction_angle": 15.0, "comparisons": comps}
               for s, fr in ((0.2475, 0.5), (0.99, 2.0))]
    points = branch_ratio_points(studies)
    assert points["froude"].tolist() == [0.5, 0.5, 2.0, 2.0]
    assert points["same_model"].tolist() == [False, True, False, True]
    path = fig_cross(pd.DataFrame(), tmp_path / "cross.png", points)       # no full-run pair: branches alone
    assert path is not None and path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_figure_point_is_split_by_bed():
    from validation.drag.report import by_bed

    row = dict(radius=0.1, speed=0.99, friction_angle=15.0, froude=2.0)
    rows = pd.DataFrame([{**row, "engine": "reference", "bed_size": "paper (2 × 2 m)", "bed_key": "aaaa1111xx"},
                         {**row, "engine": "liggghts", "bed_size": "paper (2 × 2 m)", "bed_key": "aaaa1111xx"},
                         {**row, "engine": "reference", "bed_size": "paper-small (0.6 × 0.6 m)", "bed_key": "bbbb2222"}])
    beds = by_bed(rows)
    assert [b for b, _ in beds] == ["paper (2 × 2 m) [aaaa1111]", "paper-small (0.6 × 0.6 m) [bbbb2222]"]
    assert all(g["engine"].is_unique for _, g in beds)
