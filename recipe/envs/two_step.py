"""The paper's two-step coordination game (appendix "Two-step coordination game").

Two agents, three states, binary actions, two steps. In s1 agent A's action picks the next state:
0 -> s2-1, the safe state (payoff 7 for every joint action); 1 -> s2-2, the risky state with
payoffs [[0, 1], [1, 8]] indexed by (u_A, u_B). Agent B's first action changes nothing.
Both agents observe the state one-hot, which is also the global state.
"""

from __future__ import annotations

import itertools

import numpy as np

from recipe.envs.base import EnvSpec, MultiAgentEnv, TimeStep

STATE_NAMES = ("s1", "s2-1 (safe)", "s2-2 (risky)")
PAYOFFS = {1: np.full((2, 2), 7.0), 2: np.array([[0.0, 1.0], [1.0, 8.0]])}
SPEC = EnvSpec(n_agents=2, obs_dims=(3, 3), state_dim=3, action_dim=2, discrete=True, episode_limit=2)


def _one_hot(state: int) -> np.ndarray:
    return np.eye(3, dtype=np.float32)[state]


class TwoStepGame(MultiAgentEnv):
    spec = SPEC

    def __init__(self) -> None:
        self._state = 0

    def _timestep(self, reward: float = 0.0, terminated: bool = False) -> TimeStep:
        s = _one_hot(self._state)
        return TimeStep(
            obs=np.stack([s, s]),
            state=s,
            legal=np.ones((2, 2), dtype=bool),
            rewards=np.full(2, reward, dtype=np.float32),
            terminated=terminated,
        )

    def reset(self, seed: int | None = None) -> TimeStep:
        self._state = 0
        return self._timestep()

    def step(self, actions: np.ndarray) -> TimeStep:
        u_a, u_b = (int(a) for a in np.asarray(actions).reshape(2))
        if self._state == 0:
            self._state = 1 + u_a
            return self._timestep()
        return self._timestep(float(PAYOFFS[self._state][u_a, u_b]), terminated=True)


def uniform_dataset_arrays() -> dict[str, np.ndarray]:
    """Every joint action equally covered: the 16 episodes (u1_A, u1_B, u2_A, u2_B), 32 steps."""
    steps: dict[str, list] = {k: [] for k in ("obs", "state", "actions", "legal", "rewards", "terminated", "truncated")}
    env = TwoStepGame()
    for u1a, u1b, u2a, u2b in itertools.product((0, 1), repeat=4):
        ts = env.reset()
        for joint in ((u1a, u1b), (u2a, u2b)):
            nxt = env.step(np.array(joint))
            steps["obs"].append(ts.obs)
            steps["state"].append(ts.state)
            steps["actions"].append(np.eye(2, dtype=np.float32)[list(joint)])
            steps["legal"].append(ts.legal)
            steps["rewards"].append(nxt.rewards)
            steps["terminated"].append(nxt.terminated)
            steps["truncated"].append(nxt.truncated)
            ts = nxt
    return {k: np.asarray(v) for k, v in steps.items()}


# The two-step game's learned Q_tot in a results store: q_tot_<state>_<u_A><u_B> (states 0 = s1, 1 = safe, 2 = risky).
Q_TOT_COLUMNS = [f"q_tot_{s}_{a}{b}" for s in range(3) for a in (0, 1) for b in (0, 1)]


def q_tot_matrices(result) -> np.ndarray:
    """[3 states, 2 (u_A), 2 (u_B)] of a trained run's min-over-heads Q_tot (mean over groups for dec)."""
    import torch  # here: the environment itself needs none

    agent = result.agent
    device = next(agent.parameters()).device
    with torch.no_grad():
        states = torch.eye(3, device=device).repeat_interleave(4, 0)  # [12, 3]
        joint = torch.tensor([[a, b] for a in (0, 1) for b in (0, 1)] * 3, device=device)  # [12, 2]
        obs = states.unsqueeze(1).expand(12, 2, 3)
        actions = torch.nn.functional.one_hot(joint, 2).float()
        q = agent.critic(obs, states, actions).min(0).values.mean(-1)  # [12]
    return q.reshape(3, 2, 2).cpu().numpy()


def run_extras(result) -> tuple[dict[str, float], str]:
    """The two-step game's learned Q_tot: store columns `q_tot_<state>_<u_A><u_B>` (states 0 = s1,
    1 = safe, 2 = risky; the didactic figure reads them) and the matrices as text."""
    if result.agent is None:
        return {}, ""
    q = q_tot_matrices(result)
    cfg = result.config
    columns = dict(zip(Q_TOT_COLUMNS, map(float, q.reshape(-1)), strict=True))
    return columns, f"Learned Q_tot ({cfg.decomposition}, {cfg.value_learning}, seed {cfg.seed}):\n{format_matrices(q)}"


def format_matrices(mean: np.ndarray, two_std: np.ndarray | None = None) -> str:
    lines = []
    for s, name in enumerate(STATE_NAMES):
        lines.append(f"  {name:<14} u_B=0            u_B=1")
        for a in (0, 1):
            cells = [f"{mean[s, a, b]:7.2f}" + (f" ± {two_std[s, a, b]:5.2f}" if two_std is not None else "") for b in (0, 1)]
            lines.append(f"    u_A={a}      " + "   ".join(cells))
    return "\n".join(lines)
