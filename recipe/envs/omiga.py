"""The OMIGA layout of the paper's MA-MuJoCo tasks: the environment its datasets were recorded in
(OMIGA on gym 0.17.2 / MuJoCo 2.0, republished by OG-MARL as `omiga/mamujoco/<task>`), rebuilt
on gymnasium's v4 bodies. Sources: ZhengYinan-AIR/OMIGA (envs/ma_mujoco/multiagent_mujoco/
mujoco_multi.py: get_obs, get_state, step; datasets/offline_dataset.py), gym 0.17.2's ant.py,
hopper.py and half_cheetah.py, gymnasium's *_v4.py; OG-MARL's dataset card for the sizes.

- Agent i observes x_i = concat(the whole single-agent gym observation, one_hot_N(i)),
  standardised over that one vector: o_i = (x_i - mean(x_i)) / std(x_i) (population std).
  The global state is built the same way from agent 0's vector (OMIGA's `get_state`).
- Ant: v4 with use_contact_forces=False (27 dims, and no contact cost in the reward), then the
  84 contact-force dims that MuJoCo 2.0 left at zero in the recording: 111 + 2 = 113.
  Hopper 11 + 3 = 14; HalfCheetah 17 + 6 = 23.
- Actions: the agents' actions concatenated in agent order drive the actuators (2ant: agent 0
  -> actuators 0-3; gymnasium-robotics maps it differently); all bounds are [-1, 1].
- Reward: the single gym reward, the same for every agent. Episodes end on the body's own
  termination (Ant, Hopper fall) or at 1000 steps (a truncation here; the recorded data stores
  it as a terminal, which the dataset reader undoes: recipe/data/vault.py).

Dynamics are not bit-identical to MuJoCo 2.0; `recipe data check` measures how far a dataset's
rewards are from this environment's, by replaying recorded steps from their own states.
"""

from __future__ import annotations

import warnings

import numpy as np

from recipe.envs.base import EnvSpec, MultiAgentEnv, TimeStep
from recipe.envs.mamujoco import _mujoco_warnings_to_logger

# task -> (gymnasium id, keyword arguments, agents, zero dims appended to the gym observation,
# leading qpos entries the observation leaves out: the position on the ground)
BODIES: dict[str, tuple[str, dict, int, int, int]] = {
    "2ant": ("Ant-v4", {"use_contact_forces": False}, 2, 84, 2),
    "3hopper": ("Hopper-v4", {}, 3, 0, 1),
    "6halfcheetah": ("HalfCheetah-v4", {}, 6, 0, 1),
}
EPISODE_LIMIT = 1000


def standardise(x: np.ndarray) -> np.ndarray:
    """(x - mean) / std over the last axis, population std, as OMIGA's env does."""
    return (x - x.mean(-1, keepdims=True)) / x.std(-1, keepdims=True)


def unstandardise(z: np.ndarray, n_agents: int) -> np.ndarray:
    """Invert `standardise` from the one-hot slots (the last n_agents dims) of agent-ordered
    observations [..., N, O]: agent i's slot i holds (1 - m) / s and the others -m / s."""
    n = n_agents
    slots = z[..., -n:]  # [..., N, N]
    eye = np.eye(n, dtype=bool)
    z_one = slots[..., eye]  # [..., N]: slot i of agent i
    z_zero = slots[..., ~eye].reshape(*slots.shape[:-2], n, n - 1).mean(-1) if n > 1 else np.zeros_like(z_one)
    scale = 1.0 / (z_one - z_zero)
    shift = -z_zero * scale
    return z * scale[..., None] + shift[..., None]


class OmigaMuJoCo(MultiAgentEnv):
    """`OmigaMuJoCo("2ant")`: one of the paper's tasks in the layout its OMIGA data has."""

    def __init__(self, task: str) -> None:
        import gymnasium

        if task not in BODIES:
            raise ValueError(f"OmigaMuJoCo: no OMIGA layout for task {task!r}; it has {', '.join(BODIES)}")
        self.task = task
        env_id, kwargs, self.n_agents, self.zero_dims, self.hidden_qpos = BODIES[task]
        with _mujoco_warnings_to_logger(), warnings.catch_warnings():
            warnings.filterwarnings("ignore", message=".*is out of date")  # v4 on purpose: v2's observations and reward
            self.env = gymnasium.make(env_id, max_episode_steps=EPISODE_LIMIT, disable_env_checker=True, **kwargs)
        self.body = self.env.unwrapped
        self.gym_dim = int(self.env.observation_space.shape[0]) + self.zero_dims
        actuators = int(self.env.action_space.shape[0])
        if actuators % self.n_agents:
            raise ValueError(f"OmigaMuJoCo: {actuators} actuators do not split over {self.n_agents} agents")
        dim = self.gym_dim + self.n_agents
        self.spec = EnvSpec(
            n_agents=self.n_agents,
            obs_dims=(dim,) * self.n_agents,
            state_dim=dim,
            action_dim=actuators // self.n_agents,
            discrete=False,
            episode_limit=EPISODE_LIMIT,
        )
        self._legal = np.ones((self.n_agents, self.spec.action_dim), dtype=bool)
        self._running = False

    def __repr__(self) -> str:
        return f"OmigaMuJoCo({self.task!r})"

    def observe(self, gym_obs: np.ndarray) -> np.ndarray:
        """The gym observation [G] -> every agent's standardised observation [N, G + zeros + N]."""
        n = self.n_agents
        x = np.zeros((n, self.spec.obs_dim), np.float64)
        x[:, : len(gym_obs)] = gym_obs
        x[np.arange(n), self.gym_dim + np.arange(n)] = 1.0
        return standardise(x)

    def _timestep(self, gym_obs: np.ndarray, reward: float = 0.0, terminated: bool = False, truncated: bool = False) -> TimeStep:
        obs = self.observe(np.asarray(gym_obs, np.float64))
        return TimeStep(
            obs=obs.astype(np.float32),
            state=obs[0].astype(np.float32),
            legal=self._legal.copy(),
            rewards=np.full(self.n_agents, reward, np.float32),
            terminated=bool(terminated),
            truncated=bool(truncated),
        )

    def flat_actions(self, actions: np.ndarray) -> np.ndarray:
        """[N, A] in [-1, 1] (clipped) -> the body's actuator vector, agents in order."""
        a = np.asarray(actions, np.float64)
        if a.shape != (self.n_agents, self.spec.action_dim) or not np.isfinite(a).all():
            raise ValueError(f"{self!r}: actions must be finite with shape {(self.n_agents, self.spec.action_dim)}, got {a.shape}")
        return np.clip(a, -1.0, 1.0).reshape(-1)

    def reset(self, seed: int | None = None) -> TimeStep:
        gym_obs, _ = self.env.reset(seed=None if seed is None else int(seed))
        self._running = True
        return self._timestep(gym_obs)

    def step(self, actions: np.ndarray) -> TimeStep:
        if not self._running:
            raise RuntimeError(f"{self!r}: call reset() before step() (and again after the episode ends)")
        gym_obs, reward, terminated, truncated, _ = self.env.step(self.flat_actions(actions))
        self._running = not (terminated or truncated)
        return self._timestep(gym_obs, float(reward), terminated, truncated and not terminated)

    def signature(self, obs: np.ndarray, state: np.ndarray) -> list[tuple[str, bool, str]]:
        """What data recorded in this layout must show: (check, passed, detail) for obs [T, N, O]
        and state [T, S]. Standardised rows, the one-hot id after the features, one body seen by
        every agent, the state = agent 0's observation, and (Ant) zero contact forces."""
        n, g = self.n_agents, self.gym_dim
        obs, state = np.asarray(obs, np.float64), np.asarray(state, np.float64)
        mean, std = np.abs(obs.mean(-1)).max(), np.abs(obs.std(-1) - 1).max()
        slots = obs[..., g:]
        own = np.take_along_axis(slots, np.arange(n)[None, :, None], -1)[..., 0]  # [T, N]
        others = np.where(np.eye(n, dtype=bool), -np.inf, slots).max(-1)
        id_ok = float((own > others).mean()) if n > 1 else 1.0
        x = unstandardise(obs, n)
        spread = np.abs(x[..., :g] - x[:, :1, :g]).max()
        off_state = np.abs(state - obs[:, 0]).max()
        checks = [
            ("standardised", mean < 1e-3 and std < 1e-3, f"max |row mean| {mean:.2g}, max |row std - 1| {std:.2g}"),
            ("one-hot id after the features", id_ok == 1.0, f"{id_ok:.1%} of agent-steps have their own id slot largest"),
            ("one body seen by all agents", spread < 1e-3 * (1 + np.abs(x[..., :g]).max()), f"max spread across agents {spread:.2g}"),
            ("state = agent 0's observation", off_state < 1e-4, f"max |state - obs[0]| {off_state:.2g}"),
        ]
        if self.zero_dims:
            contact = np.abs(x[..., g - self.zero_dims : g]).max()
            checks.append((f"{self.zero_dims} contact-force dims zero", contact < 1e-3, f"max |contact force| {contact:.2g}"))
        return checks

    def replay_rewards(self, obs: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """The reward this environment gives for recorded steps: each step's body state is rebuilt
        from its observations (the position on the ground, which the observation leaves out, is
        set to 0: these bodies do not depend on it), then stepped with its recorded actions.
        obs [T, N, O], actions [T, N, A] -> [T]. Ant's contacts are recomputed, not read."""
        body = self.body
        x = unstandardise(np.asarray(obs, np.float64), self.n_agents)[:, 0]  # [T, O]: agent 0's gym vector
        nq, nv = body.model.nq, body.model.nv
        qpos_seen = nq - self.hidden_qpos
        rewards = np.empty(len(x))
        self.env.reset(seed=0)
        for t in range(len(x)):
            qpos = np.concatenate([np.zeros(self.hidden_qpos), x[t, :qpos_seen]])
            body.set_state(qpos, x[t, qpos_seen : qpos_seen + nv])
            _, rewards[t], *_ = body.step(self.flat_actions(actions[t]))
        self._running = False
        return rewards

    def close(self) -> None:
        self.env.close()
