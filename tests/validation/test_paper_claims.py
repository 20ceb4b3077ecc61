"""The paper's stated results (Figs. 4–7) come from one data file, every entry with its provenance."""
import pandas as pd
import pytest

from validation.paper import CLAIMS_FILE, NOT_GIVEN, PAPER_CLAIMS, load_paper_claims


def test_every_claim_has_provenance_and_only_printed_numbers():
    assert set(PAPER_CLAIMS) == {"linear_above", "plateau", "frictionless_no_plateau", "frictionless_sqrt",
                                 "nonzero_intercept", "kappa", "power"}
    for c in PAPER_CLAIMS.values():
        assert c.where.startswith("Sec. ") and c.quote and c.tolerance and c.stated and c.applies_to
        assert all(isinstance(v, float) for v in c.values.values())
        assert c.values or c.not_given, f"{c.name}: neither a printed number nor what the paper gives none for"
        assert (NOT_GIVEN in c.summary()) == bool(c.not_given)
    assert PAPER_CLAIMS["kappa"].values == {"intercept": 1.0, "slope": 0.2} and not PAPER_CLAIMS["kappa"].not_given
    assert PAPER_CLAIMS["linear_above"].values == {"r2_min": 0.99, "fr_split": 1.0}
    # the paper prints no α, β, slope or intercept: none is invented
    assert PAPER_CLAIMS["power"].values == {} and set(PAPER_CLAIMS["power"].not_given) == {"alpha", "beta"}
    assert {"slope", "intercept"} == set(PAPER_CLAIMS["linear_above"].not_given)
    text = CLAIMS_FILE.read_text(encoding="utf-8")
    assert "Phys. Rev. E 88, 062203 (2013)" in text and "provenance" in text


def test_an_entry_without_provenance_or_with_a_value_in_words_is_refused(tmp_path):
    text = CLAIMS_FILE.read_text(encoding="utf-8")
    bad = tmp_path / "no_where.yaml"
    bad.write_text(text.replace('    where: "Sec. III, Fig. 6, Eq. 6; Sec. IV"\n', ""), encoding="utf-8")
    with pytest.raises(ValueError, match=r"claims.kappa.where = None"):
        load_paper_claims(bad)
    worded = tmp_path / "worded.yaml"
    worded.write_text(text.replace("slope: 0.2 ", "slope: about a fifth "), encoding="utf-8")
    with pytest.raises(ValueError, match=r"claims.kappa.values.slope = 'about a fifth'"):
        load_paper_claims(worded)


def test_the_report_compares_every_paper_claim_with_the_file():
    from validation.drag.analysis import analyse
    from validation.drag.report import claims

    fr = [0.5, 1.0, 2.0, 3.0]
    df = pd.DataFrame([{"engine": "reference", "friction_angle": th, "radius": 0.1, "froude": f, "speed": f,
                        "normalised_force": 10 + f, "normalised_force_ci": 0.1, "kappa": 1 + f / 5, "bed_key": "b",
                        "power_per_contact": 1 + f, "contacts": 5.0, "mean_force": 10 + f, "mean_force_ci": 0.1,
                        "converged": True} for th in (0.0, 15.0) for f in fr])
    papers = {c.claim: c.paper for c in claims(df, analyse(df))}
    stated = {c.summary() for c in PAPER_CLAIMS.values()}
    assert stated == {p for p in papers.values() if p}      # every paper claim shown, from the file
    assert papers["(method) every mean converged: window ≥ 30 autocorrelation times"] == ""
