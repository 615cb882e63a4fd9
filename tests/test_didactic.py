"""The paper's didactic result with the real trainer: on uniformly covered data, Mix (TD) finds
the coordinated payoff 8 and VDN settles for the safe 7, in at least 4 of 5 seeds."""

import pytest

from recipe.didactic import run_didactic


@pytest.mark.slow  # ~25-30 s on an AVX2 core: in .ci/run's `pytest -m slow`, out of the default suite
def test_mix_finds_eight_and_vdn_settles_for_seven():
    out = run_didactic(seeds=5, value_learning="td", progress=False)
    assert sum(p == 8.0 for p in out["mix"]["payoffs"]) >= 4, out["mix"]["payoffs"]
    assert sum(p == 7.0 for p in out["vdn"]["payoffs"]) >= 4, out["vdn"]["payoffs"]
    # Mix represents the risky state's payoffs; VDN's additive fit underestimates the 8.
    assert abs(out["mix"]["q_mean"][2, 1, 1] - 8.0) < 0.5
    assert out["vdn"]["q_mean"][2, 1, 1] < 7.0


def test_ctrl_c_stops_the_didactic_study_with_one_line(tmp_path):
    import os
    import signal
    import subprocess
    import time

    from tests.test_train import _recipe

    env = {**os.environ, "OMP_NUM_THREADS": "1", "COLUMNS": "120"}
    # SIGINT's default restored in the child: a shell's background job (`pytest &`) starts with it ignored
    restore = lambda: signal.signal(signal.SIGINT, signal.SIG_DFL)  # noqa: E731
    pipes = dict(stderr=subprocess.PIPE, stdout=subprocess.PIPE)
    proc = subprocess.Popen([*_recipe(), "didactic", "--seeds", "2"], **pipes, env=env, preexec_fn=restore)
    seen, end = b"", time.time() + 120
    while b"didactic: VDN, then Mix" not in seen and b"upd" not in seen:  # the overall bar is up: training has begun
        assert time.time() < end and proc.poll() is None, seen.decode(errors="replace")
        seen += proc.stderr.read1(4096)
    proc.send_signal(signal.SIGINT)
    _, rest = proc.communicate(timeout=60)
    err = (seen + rest).decode(errors="replace")
    assert proc.returncode == 130 and "recipe didactic: interrupted" in err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err
