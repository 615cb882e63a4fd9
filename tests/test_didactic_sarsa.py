import pytest

from recipe.didactic import run_didactic


@pytest.mark.slow
def test_sarsa_cannot_find_eight_on_uniform_data():
    """SARSA values the risky state at the dataset's average payoff 2.5 < 7: both settle for 7."""
    out = run_didactic(seeds=5, value_learning="sarsa", progress=False)
    for decomposition in ("mix", "vdn"):
        assert sum(p == 7.0 for p in out[decomposition]["payoffs"]) >= 4, (decomposition, out[decomposition]["payoffs"])
    assert out["mix"]["q_mean"][0, 1].max() < out["mix"]["q_mean"][0, 0].min()  # s1: risky < safe
