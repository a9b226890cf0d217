"""pytest for the Fig. 6 / Fig. 8 verdicts: python3 -m pytest bench/quality/test_streams.py"""
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import streams  # noqa: E402


def cell(a, s):
    mode = lambda v: {"ssim": v[0], "aapd": v[1], "flip": v[2]}  # noqa: E731
    return {"adaptive": mode(a), "subsample": mode(s)}


def test_a_win_is_strict():
    assert streams.beats(cell((0.99, 0.2, 0.01), (0.98, 0.3, 0.02)))["pass"]
    assert not streams.beats(cell((0.99, 0.2, 0.03), (0.98, 0.3, 0.02)))["pass"], "FLIP must be lower too"
    assert not streams.beats(cell((0.98, 0.2, 0.01), (0.98, 0.3, 0.02)))["pass"], "equal SSIM is no win"


def test_only_the_full_render_in_both_passes_as_a_tie():
    tie = streams.beats(cell((1.0, 0.0, 0.0), (1.0, 0.0, 0.0)))
    assert tie["pass"] and tie["full_render_tie"]
    # Equal, but not the full render: no pass.
    assert not streams.beats(cell((0.99, 0.1, 0.01), (0.99, 0.1, 0.01)))["pass"]
    # Subsampling shows the full render, adaptive does not: a loss.
    assert not streams.beats(cell((0.9999, 0.001, 0.0001), (1.0, 0.0, 0.0)))["pass"]
    # Adaptive shows it, subsampling does not: a win, not a tie.
    win = streams.beats(cell((1.0, 0.0, 0.0), (0.9993, 0.05, 0.0015)))
    assert win["pass"] and not win["full_render_tie"]


def test_a_refused_mode_fails():
    c = cell((0.99, 0.2, 0.01), (0.98, 0.3, 0.02))
    c["subsample"]["ssim"] = None
    assert not streams.beats(c)["pass"]


def test_reuse_is_weighed_against_adaptive_on_the_object():
    mode = lambda so, fo: {"ssim_object": so, "flip_object": fo}  # noqa: E731
    g = streams.reuse_gain({"reuse": mode(0.95, 0.04), "adaptive": mode(0.90, 0.08)})
    assert abs(g["ssim_object_gain"] - 0.05) < 1e-12 and abs(g["flip_object_ratio"] - 0.5) < 1e-12
    assert streams.reuse_gain({"adaptive": mode(0.9, 0.08)}) is None, "--reuse off: nothing to weigh"


def test_reuse_off_leaves_the_reuse_streams_out():
    class Args:
        reuse = "off"
    assert streams.modes_of(Args) == ("adaptive", "subsample")
    Args.reuse = "on"
    assert streams.modes_of(Args) == ("reuse", "adaptive", "subsample")
    assert streams.BENCH_MODE["reuse"] == ("adaptive", "on") and streams.BENCH_MODE["adaptive"] == ("adaptive", "off")
