"""The paper's didactic result with the real trainer: on uniformly covered data, Mix (TD) finds
the coordinated payoff 8 and VDN settles for the safe 7, in at least 4 of 5 seeds."""

from recipe.didactic import run_didactic


def test_mix_finds_eight_and_vdn_settles_for_seven():
    out = run_didactic(seeds=5, value_learning="td", progress=False)
    assert sum(p == 8.0 for p in out["mix"]["payoffs"]) >= 4, out["mix"]["payoffs"]
    assert sum(p == 7.0 for p in out["vdn"]["payoffs"]) >= 4, out["vdn"]["payoffs"]
    # Mix represents the risky state's payoffs; VDN's additive fit underestimates the 8.
    assert abs(out["mix"]["q_mean"][2, 1, 1] - 8.0) < 0.5
    assert out["vdn"]["q_mean"][2, 1, 1] < 7.0
