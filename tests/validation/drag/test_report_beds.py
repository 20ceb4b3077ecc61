"""The campaign report: verdicts per bed size (never pooled), the kernels a verdict rests on, and the finite-size
table built from a results store's rows."""
import hashlib
import json
import math

import numpy as np
import pandas as pd
import pytest

from adapters.identity import KEY_DIGITS
from adapters.files import file_digest, seal
from validation.drag.analysis import analyse
from validation.drag.presets import PRESETS
from validation.drag.report import bed_claims, build_report, claims, finite_size, results_table, separate_origins

LINEAR = "Frictional beds: F̄ linear in Fr above Fr = 1 with R² > 0.99"
KAPPA = "κ = 1 + 0.2·Fr (Fig. 6; κ by Eq. 6 as printed)"


def bed_rows(preset, intercept, slope, fr=(1.0, 1.5, 2.0, 3.0, 4.0), wiggle=0.0, fingerprint="aaaa1111"):
    """Frictional rows of one bed: F̄ = intercept + slope·Fr above Fr = 1 (± wiggle, alternating)."""
    rows = []
    for k, f in enumerate(fr):
        force = intercept + slope * f + wiggle * (-1) ** k
        rows.append({"engine": "reference", "preset": preset, "friction_angle": 15.0, "radius": 0.1, "froude": f,
                     "speed": f * math.sqrt(9.8 * 0.1) / 2, "normalised_force": force, "normalised_force_ci": 0.5,
                     "normalised_stderr": 0.25, "kappa": 1 + f / 5, "power_per_contact": 2 + 3 * f, "contacts": 5.0,
                     "mean_force": force, "mean_force_ci": 1.0, "converged": True, "drifting": False,
                     "bed_key": f"bed-{preset}", "source_fingerprint": fingerprint, "wall_time": 1.0})
    return rows


def test_two_beds_each_linear_are_each_reproduced_and_never_pooled():
    # each bed is a perfect line, but with another intercept and slope: pooled, the points scatter about one
    # line (R² < 0.99) and the verdict would be "not reproduced"
    df = pd.DataFrame(bed_rows("paper-half", 100.0, 10.0) + bed_rows("paper", 40.0, 30.0))
    analysis = analyse(df)
    groups = [g for g in analysis["groups"] if g["friction_angle"] == 15.0]
    assert sorted(g["bed_size"] for g in groups) == ["paper", "paper-half"] and all(g["points"] == 5 for g in groups)
    per_bed = {b: {c.claim: c for c in cl} for b, cl in bed_claims(df, analysis).items()}
    assert per_bed["paper-half"][LINEAR].verdict == "reproduced" and per_bed["paper"][LINEAR].verdict == "reproduced"
    assert "slope 10 ±" in per_bed["paper-half"][LINEAR].numbers and "slope 30 ±" in per_bed["paper"][LINEAR].numbers
    pooled = df.assign(preset="one")            # the same points as one bed: what pooling would say
    assert {c.claim: c.verdict for c in claims(pooled, analyse(pooled))}[LINEAR] == "not reproduced"
    with pytest.raises(ValueError, match="2 bed sizes"):
        claims(df, analysis)                    # one verdict for two beds is refused


def test_the_verdict_differs_per_bed():
    df = pd.DataFrame(bed_rows("paper-mini", 100.0, 10.0, wiggle=6.0)       # scattered: R² < 0.99
                      + bed_rows("paper-half", 100.0, 10.0, wiggle=0.05)    # a clean line
                      + bed_rows("paper", 100.0, 10.0, fr=(1.0, 2.0)))      # two points: not tested
    per_bed = {b: {c.claim: c.verdict for c in cl} for b, cl in bed_claims(df, analyse(df)).items()}
    assert per_bed["paper-mini"][LINEAR] == "not reproduced"
    assert per_bed["paper-half"][LINEAR] == "reproduced"
    assert per_bed["paper"][LINEAR].startswith("not tested")
    # a two-point line has no interval on α and β: the power law is undecided there, not refuted
    power = next(c for c in per_bed["paper"] if c.startswith("F√(gR)/n"))
    assert per_bed["paper"][power] == "inconclusive (2 points: no interval)"
    # the two-point line above Fr = 1 is weighted by the points' σ: its intercept has an interval from them
    # (analysis.fit_model), 90 ± 1 here, so the nonzero intercept is decided
    zero = next(c for c in per_bed["paper"] if c.startswith("Nonzero drag"))
    assert per_bed["paper"][zero] == "reproduced"
    assert per_bed["paper-half"][power] in ("reproduced", "partly", "not reproduced")


def test_a_verdict_names_the_kernel_fingerprints_it_rests_on():
    rows = bed_rows("paper", 100.0, 10.0, fr=(1.0, 1.5, 2.0), fingerprint="aaaa1111") + \
        bed_rows("paper", 100.0, 10.0, fr=(3.0, 4.0), fingerprint="bbbb2222")
    df = separate_origins(pd.DataFrame(rows), pool=True)
    assert set(df["engine"]) == {"reference"}           # different points: pooled into one curve
    assert any("2 engine identities pooled" in n for n in df.attrs["pooled"]) and df.attrs["separated"] == []
    (bed, cl), = bed_claims(df, analyse(df)).items()
    linear = next(c for c in cl if c.claim == LINEAR)
    assert linear.verdict == "reproduced" and linear.rests_on == "aaaa1111 (3 runs), bbbb2222 (2 runs)"
    # without pooling (a sweep output) the older kernel's runs are another engine
    apart = separate_origins(pd.DataFrame(rows), finished=pd.Series(range(5), dtype=float))
    assert set(apart["engine"]) == {"reference", "reference [aaaa1111]"}


def test_pooling_keeps_only_the_newest_run_of_a_point_run_twice():
    rows = bed_rows("paper", 100.0, 10.0, fr=(1.0, 2.0, 3.0), fingerprint="aaaa1111")
    rows.append({**rows[1], "source_fingerprint": "bbbb2222", "normalised_force": 500.0})
    finished = pd.Series([1.0, 2.0, 3.0, 4.0])
    df = separate_origins(pd.DataFrame(rows), finished, pool=True)
    assert list(df["engine"]) == ["reference", "reference [aaaa1111]", "reference", "reference"]
    ref = df[df["engine"] == "reference"]
    assert sorted(ref["froude"]) == [1.0, 2.0, 3.0] and 500.0 in ref["normalised_force"].tolist()


# ------------------------------------------------------------------------------------------- a results store
BASE = {"code": "reference", "realized_model": "{}", "version": "dragbench test", "stderr": 1.0, "dof": 20.0,
        "naive_stderr": 0.5, "tau": 3.0, "error_method": "autocorrelation", "block_size": 16, "converged": True,
        "contacts": 12.0, "contacts_ci": 0.5, "coordination": 4.0, "first_half_force": 0.0, "first_half_ci": 1.0,
        "second_half_force": 0.0, "second_half_ci": 1.0, "drift_ci": 1.0, "drifting": False, "samples": 400,
        "window": 0.4, "transient": 0.1, "transient_travel": 0.2, "deviations": "", "intruder": 7}


def bed_key(preset, radius) -> str:
    """A bed key as adapters.identity.cache_key makes them (hex digits: a report reads only such keys)."""
    return hashlib.sha256(f"bed-{preset}-{radius}".encode()).hexdigest()[:KEY_DIGITS]


def add_job(store, key, preset, radius, froude, force, kappa, fingerprint="aaaa1111", wall=100.0):
    """A sealed stored job (measurement, job and series files as validation/drag/store.py writes them)."""
    setup = PRESETS[preset]
    speed = froude * math.sqrt(9.8 * radius) / 2
    job = store / "jobs" / key
    (job / "result").mkdir(parents=True)
    t = (np.arange(500) + 1) * 1e-3
    rng = np.random.default_rng(abs(hash(key)) % 2**32)
    pd.DataFrame({"time": t, "fx_7": -(force + rng.normal(0, 0.02 * force, len(t))), "contacts_7": 12.0,
                  "coordination": 4.0}).to_csv(job / "result" / "timeseries.csv", index=False)
    # an adaptive run: it ran fewer steps than the 100 000 its scene allowed (older rows carry the latter)
    (job / "result" / "metadata.json").write_text(json.dumps({"wall_time": wall, "steps": 40000}))
    row = {**BASE, "engine": "reference", "preset": preset, "radius": radius, "speed": speed, "friction_angle": 15.0,
           "froude": froude, "mean_force": force, "mean_force_ci": 0.02 * force, "normalised_force": force / 2,
           "normalised_force_ci": 0.01 * force, "normalised_stderr": 0.005 * force, "kappa": kappa,
           "power_per_contact": force / 12, "first_half_force": force, "second_half_force": force,
           "wall_time": wall, "job_time": wall, "particle_count": {"paper-mini": 2908, "paper-half": 11300,
                                                                    "paper": 50000}[preset],
           "steps": 100000, "bed_key": bed_key(preset, radius), "scene_hash": key, "source_fingerprint": fingerprint}
    (job / "measurement.json").write_text(json.dumps(seal(row, key)))
    files = {name: file_digest(job / name) for name in ("result/metadata.json", "result/timeseries.csv")}
    spec = {"name": preset, "box_x": setup.box_x, "box_y": setup.box_y, "intruder_depth": setup.intruder_depth}
    (job / "job.json").write_text(json.dumps(seal({"engine": "reference", "setup": spec, "files": files,
                                                   "bed_key": row["bed_key"]}, key)))


@pytest.fixture
def store(tmp_path):
    store = tmp_path / "campaign"
    (store / "jobs").mkdir(parents=True)
    (store / "store.json").write_text(json.dumps({"format": 1}))
    for k, (fr, f, kap) in enumerate([(0.5, 900.0, 1.1), (1.0, 1000.0, 1.2), (2.0, 1200.0, 1.4)]):
        add_job(store, f"half{k}", "paper-half", 0.1, fr, f, kap, fingerprint="aaaa1111")
    for k, (fr, f, kap) in enumerate([(1.0, 1100.0, 1.2), (2.0, 1500.0, 1.5)]):
        add_job(store, f"full{k}", "paper", 0.1, fr, f, kap, fingerprint="bbbb2222", wall=1000.0)
    for k, (fr, f) in enumerate([(0.5, 800.0), (1.0, 850.0)]):
        add_job(store, f"mini{k}", "paper-mini", 0.075, fr, f, 1.0)
    return store


def test_a_bed_that_missed_its_intended_depth_is_a_bed_size_of_its_own(store):
    """The stored bed of the paper runs lies 0.07 m shallower than intended (more than a grain radius): its
    runs are labelled by the depth they had, and the stored paper-half bed, 0.02 m off, keeps its label."""
    for preset, depth in (("paper", 0.63), ("paper-half", 0.72)):        # sealed for its key, as the store keeps it
        key = bed_key(preset, 0.1)
        (store / "beds" / key).mkdir(parents=True)
        (store / "beds" / key / "bed.json").write_text(json.dumps(seal({"intruder_depth": depth}, key)))
    df = results_table(store)
    assert set(df["bed_size"]) == {"paper-half (1 × 1 m, depth 0.7 m)",
                                   "paper (2 × 2 m, depth 0.630 m, intended 0.7 m)",
                                   "paper-mini (1 × 0.5 m, depth 0.35 m)"}


def test_the_finite_size_table_comes_from_the_stored_rows(store):
    df = results_table(store)
    assert set(df["bed_size"]) == {"paper-half (1 × 1 m, depth 0.7 m)", "paper (2 × 2 m, depth 0.7 m)",
                                   "paper-mini (1 × 0.5 m, depth 0.35 m)"}
    table, lines = finite_size(df)
    main = table[(table["radius"] == 0.1) & (table["status"] == "measured")].set_index(["setting", "quantity"])
    assert main.loc[("paper-half, Fr = 1", "mean_drag"), "error"] == pytest.approx(abs(1000 / 1100 - 1))
    assert main.loc[("paper-half, Fr = 2", "kappa"), "error"] == pytest.approx(abs(1.4 / 1.5 - 1))
    assert math.isnan(main.loc[("paper-half, Fr = 0.5", "mean_drag"), "error"])      # the paper bed has no Fr = 0.5
    assert main.loc[("paper-half, Fr = 1", "mean_drag"), "interval"] == pytest.approx(20.0)
    assert main.loc[("paper, Fr = 1", "mean_drag"), "particles"] == 50000
    assert main.loc[("paper, Fr = 1", "mean_drag"), "steps"] == 40000          # the steps run, from its metadata
    assert main.loc[("paper, fit over Fr", "fit_slope"), "wall_time"] == pytest.approx(2000.0)
    refused = table[(table["radius"] == 0.1) & (table["bed"] == "paper-mini")]
    assert refused["status"].iloc[0].startswith("refused by the preset: box_y = 0.5")
    apart = table[table["radius"] == 0.075]
    assert set(apart["bed"]) == {"paper-mini"} and (apart["status"] == "measured").all()
    text = "\n".join(lines)
    assert text.index("| paper-half |") < text.index("| paper |")                 # smallest bed first
    assert "R = 0.075 m (reference; not the study's R = 0.1 m: listed apart)" in text
    half = next(line for line in lines if line.startswith("| paper-half | 1 | ") and " | 1 | " in line[18:])
    assert f"| {100 * (1000 / 1100 - 1):+.1f} % ± " in half                 # signed, with its interval
    full = next(line for line in lines if line.startswith("| paper | 4 | ") and " | 1 | " in line[12:])
    assert "| reference |" in full
    # a bed with no stored rows
    _, lines = finite_size(df[df["preset"] != "paper"])
    assert "| paper | 4 | — | — | not run yet |" in "\n".join(lines)


def test_the_store_report_has_a_verdict_per_bed_the_paper_column_and_the_size_csv(store):
    path = build_report(store, store)
    text = path.read_text()
    assert "campaign report (results store)" in text
    header = next(line for line in text.splitlines() if line.startswith("| claim | paper |"))
    # a column per bed, smallest first
    assert header.index("paper-mini (1 × 0.5 m") < header.index("paper-half (1 × 1 m") < header.index("paper (2 × 2 m")
    assert "### paper-half (1 × 1 m, depth 0.7 m)" in text and "aaaa1111 (3 runs)" in text
    assert "## Engine identities pooled" in text and "## Runs kept apart" not in text
    assert "κ = 1 + Fr/5 (Sec. III, Fig. 6, Eq. 6; Sec. IV)" in text and "the paper gives no number" in text
    assert "## What bed size costs" in text
    csv = pd.read_csv(store / "report" / "finite_size.csv")
    assert {"paper-half, Fr = 1", "paper, fit over Fr"} <= set(csv["setting"].dropna())
    assert (store / "report" / "fig6_kappa.png").exists()
    # claims.json carries the report's verdicts word for word, each decided one with its statistic's rule
    saved = json.loads((store / "report" / "claims.json").read_text())
    section = text.split("## Paper claims, per bed size")[1].split("\n## ")[0]
    assert set(saved) == {line[4:] for line in section.splitlines() if line.startswith("### ")} and len(saved) == 3
    for cs in saved.values():
        for c in cs:
            assert f"| {c['claim']} | {c['verdict']} |" in text
            assert c["rule"] or c["verdict"].startswith(("not tested", "yes", "no"))
    plateau = next(c for c in saved["paper-half (1 × 1 m, depth 0.7 m)"] if "plateau below" in c["claim"])
    assert "b_below − 0.5·b_above" in plateau["numbers"] and "hinge at Fr = 1" in plateau["rule"]
