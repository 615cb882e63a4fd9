"""Online interaction: the same agent acts in the environment (its actor's mode plus exploration
noise) and its transitions go into the replay buffer."""

from __future__ import annotations

import numpy as np
import torch

from recipe.data.replay import ReplayBuffer
from recipe.envs.base import MultiAgentEnv, TimeStep
from recipe.evaluate import random_legal_actions
from recipe.nets import Actor


class Collector:
    def __init__(self, env: MultiAgentEnv, actor: Actor, buffer: ReplayBuffer, noise: float, seed: int, device: torch.device):
        self.env, self.actor, self.buffer, self.noise, self.device = env, actor, buffer, noise, device
        self.seed, self.rng = seed, np.random.default_rng(seed)
        self.episode, self.env_steps = 0, 0
        self.ts: TimeStep | None = None  # None: the next step starts a new episode
        self._return, self._length = 0.0, 0
        self.finished: list[float] = []  # returns of episodes finished since the last log

    @property
    def at_episode_start(self) -> bool:
        return self.ts is None

    @torch.no_grad()
    def _policy(self, ts: TimeStep) -> np.ndarray:
        obs = torch.as_tensor(ts.obs, device=self.device).unsqueeze(0)
        legal = torch.as_tensor(ts.legal, device=self.device).unsqueeze(0)
        return self.actor.mode(obs, legal)[0].cpu().numpy()  # [N, A]

    def _act(self, ts: TimeStep, random_policy: bool) -> np.ndarray:
        """Env action: [N] int, or [N, A] in [-1, 1]."""
        spec = self.env.spec
        if random_policy:
            return random_legal_actions(ts.legal, spec.discrete, self.rng)
        greedy = self._policy(ts)
        if not spec.discrete:
            return np.clip(greedy + self.rng.normal(0.0, self.noise, greedy.shape), -1.0, 1.0).astype(np.float32)
        action = greedy.argmax(-1)
        explore = self.rng.random(spec.n_agents) < self.noise
        if explore.any():
            action = np.where(explore, random_legal_actions(ts.legal, True, self.rng), action)
        return action

    def collect(self, steps: int, random_policy: bool = False) -> None:
        spec = self.env.spec
        for _ in range(steps):
            if self.ts is None:
                self.ts, self._return, self._length = self.env.reset(seed=self.seed + self.episode), 0.0, 0
            action = self._act(self.ts, random_policy)
            nxt = self.env.step(action)
            self._length += 1
            if self._length >= spec.episode_limit and not nxt.last:
                nxt.truncated = True  # the adapter's limit and ours agree; never run past it
            stored = np.eye(spec.action_dim, dtype=np.float32)[action] if spec.discrete else action
            self.buffer.add(self.ts, stored, nxt)
            self._return += float(np.mean(nxt.rewards))
            self.env_steps += 1
            if nxt.last:
                if not nxt.terminated:  # a time-limit end bootstraps from the policy's next action
                    self.buffer.set_last_next_actions(self._policy(nxt))
                self.finished.append(self._return)
                self.episode += 1
                self.ts = None
            else:
                self.ts = nxt

    def state_dict(self) -> dict:
        if not self.at_episode_start:
            raise RuntimeError("a collector is checkpointed only between episodes")
        return {"episode": self.episode, "env_steps": self.env_steps, "rng": self.rng.bit_generator.state, "finished": list(self.finished)}

    def load_state_dict(self, state: dict) -> None:
        self.episode, self.env_steps = int(state["episode"]), int(state["env_steps"])
        self.rng.bit_generator.state = state["rng"]
        self.finished = list(state["finished"])
