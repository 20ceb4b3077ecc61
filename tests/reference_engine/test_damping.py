"""alpha_from_restitution: known values, the closed form for the free rule, and the inverse map."""
from __future__ import annotations

import math

import pytest

from reference_engine.damping import alpha_free_closed_form, alpha_from_restitution, restitution_from_alpha

# α(e) to the 5 decimals quoted in the literature / README
KNOWN = [("free", 0.5, 0.48177), ("free", 0.1, 1.32186), ("clamped", 0.5, 0.57081), ("clamped", 0.1, 2.77985)]
RESTITUTIONS = [0.05, 0.1, 0.3, 0.5, 0.7, 0.9, 0.99]


@pytest.mark.parametrize("rule,e,alpha", KNOWN)
def test_known_alpha_values(rule, e, alpha):
    assert alpha_from_restitution(e, rule) == pytest.approx(alpha, abs=6e-6)


@pytest.mark.parametrize("e", RESTITUTIONS)
def test_free_rule_equals_closed_form(e):
    """α = √5 β′, β′ = −ln e/√(ln² e + π²) is exact for the free rule (Antypov & Elliott 2011)."""
    assert alpha_from_restitution(e, "free") == pytest.approx(alpha_free_closed_form(e), rel=1e-8)


def test_closed_form_formula():
    le = math.log(0.5)
    assert alpha_free_closed_form(0.5) == pytest.approx(math.sqrt(5) * -le / math.sqrt(le * le + math.pi ** 2), rel=1e-15)
    assert alpha_free_closed_form(1.0) == 0.0


@pytest.mark.parametrize("rule", ["free", "clamped"])
@pytest.mark.parametrize("e", RESTITUTIONS)
def test_alpha_reproduces_restitution(rule, e):
    assert restitution_from_alpha(alpha_from_restitution(e, rule), rule) == pytest.approx(e, abs=1e-9)


@pytest.mark.parametrize("rule", ["free", "clamped"])
def test_alpha_decreases_with_restitution_and_clamped_needs_more(rule):
    alphas = [alpha_from_restitution(e, rule) for e in RESTITUTIONS]
    assert all(a > b for a, b in zip(alphas, alphas[1:]))
    assert alpha_from_restitution(1.0, rule) == 0.0
    if rule == "clamped":
        assert all(alpha_from_restitution(e, "clamped") > alpha_from_restitution(e, "free") for e in RESTITUTIONS)


def test_clamping_the_free_alpha_raises_restitution():
    """The free-rule α used with a clamped force gives e = 0.55028 for a target of 0.5 (validation notes H4)."""
    assert restitution_from_alpha(alpha_from_restitution(0.5, "free"), "clamped") == pytest.approx(0.55028, abs=2e-5)


def test_restitution_is_independent_of_nothing_but_alpha():
    assert restitution_from_alpha(0.0, "free") == 1.0
    assert restitution_from_alpha(0.0, "clamped") == 1.0


@pytest.mark.parametrize("e", [0.0, -0.1, 1.2, math.nan])
def test_bad_restitution_names_it(e):
    with pytest.raises(ValueError, match="restitution"):
        alpha_from_restitution(e, "clamped")


def test_bad_end_rule_names_it():
    with pytest.raises(ValueError, match="end_rule"):
        restitution_from_alpha(0.3, "sticky")


ALPHA_SCRIPT = """
from reference_engine.damping import alpha_from_restitution
print(" ".join(alpha_from_restitution(e, "clamped").hex() for e in (0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7,
                                                                     0.8, 0.85, 0.9, 0.95)))
"""


@pytest.mark.parametrize("coretype", ["Prescott", "Sandybridge"])
def test_alpha_is_the_same_whatever_blas_kernel(coretype):
    """α's bits under the clamped rule (every preset's) do not depend on the BLAS kernel SciPy's ODE solver
    reaches (OpenBLAS picks one by the CPU; unrounded, the roots differ by up to 2e-14 between kernels): the
    kernel OpenBLAS picks here and two older ones that run on any x86-64 CPU give the same α's.  (The free
    rule's roots differ by up to 2e-10, beyond what rounding can hide: see ``alpha_from_restitution``.)"""
    import os
    import subprocess
    import sys

    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    env.pop("OPENBLAS_CORETYPE", None)
    run = [sys.executable, "-c", ALPHA_SCRIPT]
    native = subprocess.run(run, env=env, capture_output=True, text=True, check=True).stdout
    forced = subprocess.run(run, env={**env, "OPENBLAS_CORETYPE": coretype}, capture_output=True, text=True,
                            check=True).stdout
    assert forced == native and len(native.split()) == 12
