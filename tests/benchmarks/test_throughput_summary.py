"""The throughput benchmark's summary arithmetic (benchmarks/throughput.py), on made-up measurements."""
import pytest

from benchmarks.throughput import SIDE_SUFFIX, round_ratios, summarize


def row(config, grains, rnd, rate, rss=1e6):
    return {"config": config, "grains": grains, "particles": grains, "round": rnd, "pst_wall": rate, "pst_cpu": rate,
            "engine_rss_bytes": rss}


ROUNDS = [
    # round 0: a fast stretch of the machine for both engines; round 1: a slow one
    row("reference_1thread", 5000, 0, 10e6), row("liggghts_1rank", 5000, 0, 5e6),
    row("reference_2threads", 5000, 0, 16e6), row("reference_1thread" + SIDE_SUFFIX, 5000, 0, 9e6),
    row("reference_1thread", 5000, 1, 4e6), row("liggghts_1rank", 5000, 1, 1e6),
    row("reference_2threads", 5000, 1, 6e6), row("reference_1thread" + SIDE_SUFFIX, 5000, 1, 3e6),
]


def test_ratios_within_a_round_pair_figures_of_the_same_round():
    r = round_ratios(ROUNDS)[5000]
    # round ratios 2.0 and 4.0: a ratio of bests would give 10e6 / 5e6 = 2.0 and hide the second round
    assert r["reference_1thread_over_liggghts_1rank_round_min"] == pytest.approx(2.0)
    assert r["reference_1thread_over_liggghts_1rank_round_max"] == pytest.approx(4.0)
    assert r["reference_1thread_over_liggghts_1rank_round_median"] == pytest.approx(3.0)
    assert r["reference_parallel_efficiency_round_min"] == pytest.approx(0.75)      # 6 / (2 · 4)
    assert r["reference_parallel_efficiency_round_max"] == pytest.approx(0.8)       # 16 / (2 · 10)
    assert r["reference_side_by_side_efficiency_round_median"] == pytest.approx((0.9 + 0.75) / 2)
    assert not any(k.startswith("reference_2threads_over_liggghts_2ranks") for k in r)    # never measured


def test_a_ratio_needs_both_figures_of_one_round():
    lone = [row("reference_1thread", 5000, 0, 10e6), row("liggghts_1rank", 5000, 1, 5e6)]
    assert round_ratios(lone) == {}


def test_summary_sets_two_way_efficiency_against_the_side_by_side_ceiling():
    best = {}
    for m in ROUNDS:
        key = (m["grains"], m["config"])
        if key not in best or m["pst_wall"] > best[key]["pst_wall"]:
            best[key] = m
    s = summarize(best, ROUNDS)[5000]
    assert s["reference_side_by_side_efficiency"] == pytest.approx(0.9)             # 9e6 / 10e6
    assert s["reference_parallel_efficiency"] == pytest.approx(0.8)
    assert s["reference_2way_efficiency_over_side_by_side"] == pytest.approx(0.8 / 0.9)
    assert s["reference_1thread_over_liggghts_1rank_round_median"] == pytest.approx(3.0)
