"""SMAC-style discrete battles through SMAX (jaxmarl's JAX re-implementation of SMAC).

Real SMAC needs the StarCraft II binary; SMAX needs only `pip install -e '.[smax]'` (jaxmarl, jax).
Our agents are the allied team; the enemy team is SMAX's built-in heuristic (attack the closest
visible unit). The env is `HeuristicEnemySMAX(use_self_play_reward=False, walls_cause_death=True,
see_enemy_actions=False)`, every other setting is SMAX's default (32x32 map, unit-list
observations, 8 world steps of 1/16 s per env step, max_steps=100).

Task names (`MAPS`) and what each one is here:

- "3m" -> SMAX scenario "3m": 3 marines vs 3 marines, both teams spawned as clusters (+-2 units of
  noise) at the same two points on the map's mid-line.
- "2s3z" -> SMAX scenario "2s3z": 2 stalkers + 3 zealots a side, same fixed layout as "3m".
- "terran_5_vs_5" -> SMAX scenario "smacv2_5_units" with the unit types restricted to Terran: each
  allied unit is a marine or a marauder with probability 1/2 each, and the enemy team mirrors the
  allied composition unit for unit. Start positions are SMAX's SMACv2 "surrounded and reflect"
  generator (probability 1/2 each: the teams mirrored across the map's vertical axis, or one team
  in the centre with the other arriving in up to four groups from the corners).
- "zerg_5_vs_5" -> the same with Zerg: each unit a zergling or a hydralisk with probability 1/2.

SMAX's own "smacv2_5_units" draws every unit uniformly from all six SMAX types (marine, marauder,
stalker, zealot, zergling, hydralisk), so it mixes races; the race restriction is done here by
replacing the inner SMAX env's `unit_type_generator` (the one object its reset() asks for unit
types) with `_RaceUnitTypes`. Observation and state sizes are unchanged by it: all six type bits are
still there, only the unused ones stay zero.

How this differs from real SMAC / SMACv2 (so results are not comparable to SMAC numbers, and
OG-MARL's SMAC/SMACv2 datasets do not fit these envs - different observation and state layouts,
sizes and dynamics):

- Layouts: obs per agent is SMAX's unit list, (n_allies - 1 + n_enemies) x 13 features (health,
  relative x/y, last movement x/y, last targeted, weapon cooldown, 6 unit-type bits) + 10 own
  features; SMAC's obs has different features (move feasibility, shields, ...) in another order.
  The world state is 12 features per unit (health, x, y, cooldown, 6 type bits) then all teams then
  all types (raw type ids), not SMAC's state.
- Actions: 0-3 move north/east/south/west (+y, +x, -y, -x), 4 stop, 5 + j attack enemy j; there is no separate no-op for
  dead units: a dead agent's only legal action is 4 (stop). SMAC: 0 no-op, 1 stop, 2-5 move, 6+ attack.
- Rewards: per step, the fraction of the enemy team's total health removed (divided by team size)
  plus 1 for winning: an episode's return is at most 2. SMAC: damage + 10 per kill + 200 for a
  win, scaled to a maximum of 20. All allies get the same reward (dead ones included).
- Episode limit: 100 steps on every map by default (SMAC: 3m 60, 2s3z 120; SMACv2 5-unit maps
  200; `SMAX(name, episode_limit=...)` changes it). No timeout penalty.
- Units: SMAX's own simplified stats (no shields: a stalker's and a zealot's shields are folded
  into health), no terrain, and units touching the map edge die (walls_cause_death=True).
- SMACv2's terran and zerg maps also field medivacs (healers) and banelings (suicide splash) with
  probability 0.1 each; SMAX has neither, so here the two remaining types are 1/2 each.
- Enemy: SMAX's scripted heuristic, not the SC2 built-in AI. A both-teams-dead step is a draw
  (terminated, no win bonus), which cannot happen in SC2.

Ends of episodes: `terminated` when a team is wiped out (battle won, lost or drawn), `truncated`
after episode_limit steps with both teams still standing (counted by the adapter: SMAX's own
max_steps check ends an episode only after max_steps + 1 steps). The adapter steps with
SMAX's non-resetting `step_env`, so the last TimeStep holds the episode's true final observation
and state; step() after the end raises until reset() is called.
"""

from __future__ import annotations

import numpy as np

from recipe.envs.base import EnvSpec, MultiAgentEnv, TimeStep

# task name -> (SMAX scenario, allowed unit type names or None for the scenario's own types)
MAPS: dict[str, tuple[str, tuple[str, ...] | None]] = {
    "3m": ("3m", None),
    "2s3z": ("2s3z", None),
    "terran_5_vs_5": ("smacv2_5_units", ("marine", "marauder")),
    "zerg_5_vs_5": ("smacv2_5_units", ("zergling", "hydralisk")),
}

_INSTALL_HINT = "SMAX needs jaxmarl and jax: pip install -e '.[smax]'"


class _RaceUnitTypes:
    """Unit types for a SMACv2-style map restricted to some types: each ally drawn uniformly from
    `type_ids`, the enemy team mirroring the allies (requires as many enemies as allies)."""

    def __init__(self, type_ids: list[int], n_allies: int, n_enemies: int) -> None:
        if n_allies != n_enemies:
            raise ValueError("a mirrored composition needs as many enemies as allies")
        self.type_ids = type_ids
        self.n_allies = n_allies

    def generate(self, key):
        import jax
        import jax.numpy as jnp

        choice = jax.random.randint(key, (self.n_allies,), 0, len(self.type_ids))
        allies = jnp.asarray(self.type_ids, dtype=jnp.uint8)[choice]
        return jnp.concatenate([allies, allies])


def _key_from_seed(seed: int | None) -> np.ndarray:
    """A raw jax PRNG key (uint32[2]) from any non-negative int seed, or fresh entropy for None."""
    return np.random.SeedSequence(seed).generate_state(2, dtype=np.uint32)


class SMAX(MultiAgentEnv):
    """One SMAX battle, allies controlled by the caller. `SMAX("3m")`; see the module docstring.

    episode_limit: SMAX's max_steps (default 100, SMAX's own, on every map).
    """

    def __init__(self, map_name: str, episode_limit: int | None = None) -> None:
        if map_name not in MAPS:
            raise ValueError(f"unknown SMAX map {map_name!r}; known maps: {', '.join(MAPS)}")
        try:
            import jax
            import jax.numpy as jnp
            from jaxmarl import make
            from jaxmarl.environments.smax import map_name_to_scenario
            from jaxmarl.environments.smax.heuristic_enemy import create_heuristic_policy, get_heuristic_policy_initial_state
        except ImportError as e:
            raise ImportError(f"{_INSTALL_HINT} ({e})") from e

        scenario_name, unit_types = MAPS[map_name]
        self.map_name = map_name
        self.scenario_name = scenario_name
        limit = {} if episode_limit is None else {"max_steps": int(episode_limit)}
        env = make(
            "HeuristicEnemySMAX",
            scenario=map_name_to_scenario(scenario_name),
            use_self_play_reward=False,
            walls_cause_death=True,
            see_enemy_actions=False,
            **limit,
        )
        if unit_types is not None:
            inner = env._env  # the SMAX instance whose reset() draws the unit types
            ids = [inner.unit_type_names.index(t) for t in unit_types]
            inner.unit_type_generator = _RaceUnitTypes(ids, inner.num_allies, inner.num_enemies)
        self._env = env
        self.agents: list[str] = list(env.agents)
        n, n_allies = len(self.agents), env.num_allies
        n_actions = int(env.action_spaces[self.agents[0]].n)
        self.spec = EnvSpec(
            n_agents=n,
            obs_dims=(int(env.obs_size),) * n,
            state_dim=int(env.state_size),
            action_dim=n_actions,
            discrete=True,
            episode_limit=int(env.max_steps),
        )
        self.n_movement_actions = int(env.num_movement_actions)

        # Everything the host needs after a reset/step, as one float32 vector (one transfer):
        # obs [N*O], world state [S], legal [N*A], rewards [N], allies wiped out, enemies wiped out.
        sizes = [n * self.spec.obs_dim, self.spec.state_dim, n * n_actions, n, 1, 1]
        self._splits = np.cumsum(sizes)[:-1]

        def pack(obs, state, rewards):
            alive = state.state.unit_alive
            avail = env.get_avail_actions(state)
            parts = [
                jnp.stack([obs[a] for a in self.agents]).ravel(),
                obs["world_state"],
                jnp.stack([avail[a] for a in self.agents]).ravel(),
                rewards,
                ~jnp.any(alive[:n_allies], keepdims=True),
                ~jnp.any(alive[n_allies:], keepdims=True),
            ]
            return jnp.concatenate([x.astype(jnp.float32) for x in parts])

        def reset_fn(key):
            key, sub = jax.random.split(key)
            obs, state = env.reset(sub)
            return key, state, pack(obs, state, jnp.zeros(n)), jnp.stack([obs[a] for a in self.agents])

        def step_fn(key, state, actions):
            key, sub = jax.random.split(key)
            obs, state, rewards, _, _ = env.step_env(sub, state, {a: actions[i] for i, a in enumerate(self.agents)})
            return key, state, pack(obs, state, jnp.stack([rewards[a] for a in self.agents])), jnp.stack([obs[a] for a in self.agents])

        # SMAX's own scripted controller (the one that drives the enemy), here for our team: a
        # behaviour policy for the datasets of these maps ("where an environment ships one").
        heuristic = create_heuristic_policy(env._env, 0, shoot=True, attack_mode="closest")
        self._heuristic_initial = jax.tree.map(lambda *xs: jnp.stack(xs), *([get_heuristic_policy_initial_state()] * n))

        def scripted_fn(key, policy_state, obs):
            key, sub = jax.random.split(key)
            actions, policy_state = jax.vmap(heuristic)(jax.random.split(sub, n), policy_state, obs)
            return key, policy_state, actions

        self._jax = jax
        self._reset = jax.jit(reset_fn)
        self._step = jax.jit(step_fn)
        self._scripted = jax.jit(scripted_fn)
        self._obs = None  # the allies' raw observations, kept on the JAX side for the heuristic
        self._heuristic_state = None
        self._key = None
        self._state = None
        self._legal: np.ndarray | None = None
        self._done = True
        self._t = 0  # steps taken in the current episode
        self.info: dict = {}

    def _timestep(self, packed) -> TimeStep:
        n, spec = self.spec.n_agents, self.spec
        obs, state, legal, rewards, allies_dead, enemies_dead = np.split(np.asarray(packed), self._splits)
        lost, won = bool(allies_dead[0]), bool(enemies_dead[0])
        terminated = lost or won
        # SMAX's own time limit fires one step late (its is_terminal sees the step counter before
        # the increment: max_steps + 1 steps), so the limit is counted here.
        truncated = not terminated and self._t >= spec.episode_limit
        self._legal = legal.reshape(n, spec.action_dim) > 0.5
        self._done = terminated or truncated
        self.info = {"battle_won": won and not lost, "battle_lost": lost and not won, "draw": won and lost}
        return TimeStep(
            obs=obs.reshape(n, spec.obs_dim).copy(),
            state=state.copy(),
            legal=self._legal.copy(),
            rewards=rewards.copy(),
            terminated=terminated,
            truncated=truncated,
        )

    def reset(self, seed: int | None = None) -> TimeStep:
        """Same seed -> same battle. seed=None continues the adapter's key stream (fresh entropy if
        the adapter was never seeded)."""
        if seed is not None or self._key is None:
            self._key = self._jax.numpy.asarray(_key_from_seed(seed))
        self._key, self._state, packed, self._obs = self._reset(self._key)
        self._heuristic_state = self._heuristic_initial
        self._t = 0
        return self._timestep(packed)

    def step(self, actions: np.ndarray) -> TimeStep:
        if self._state is None or self._done:
            raise RuntimeError("the episode has ended (or never started): call reset() first")
        a = np.asarray(actions)
        n, n_actions = self.spec.n_agents, self.spec.action_dim
        if a.shape != (n,):
            raise ValueError(f"expected {n} discrete actions, got an array of shape {a.shape}")
        if not np.issubdtype(a.dtype, np.integer):
            if not np.all(np.isfinite(a)) or np.any(a != np.round(a)):
                raise ValueError(f"discrete actions must be integers, got {a}")
        a = a.astype(np.int64)
        ok = (a >= 0) & (a < n_actions)
        ok[ok] = self._legal[np.flatnonzero(ok), a[ok]]
        if not ok.all():
            i = int(np.flatnonzero(~ok)[0])
            u = a[i]
            raise ValueError(
                f"illegal action {int(u)} ({self.action_name(int(u))}) for agent {i} ({self.agents[i]}); "
                f"legal actions: {np.flatnonzero(self._legal[i]).tolist()}"
            )
        self._key, self._state, packed, self._obs = self._step(self._key, self._state, a.astype(np.int32))
        self._t += 1
        return self._timestep(packed)

    def scripted_actions(self) -> np.ndarray:
        """SMAX's heuristic for our team (attack the closest enemy in range, else advance), [N]
        ints; an action the mask forbids (a dead unit's) becomes the first legal one."""
        if self._state is None or self._done:
            raise RuntimeError("the episode has ended (or never started): call reset() first")
        self._key, self._heuristic_state, actions = self._scripted(self._key, self._heuristic_state, self._obs)
        a = np.asarray(actions).astype(np.int64)
        bad = ~self._legal[np.arange(len(a)), a]
        a[bad] = self._legal[bad].argmax(-1)
        return a

    def action_name(self, u: int) -> str:
        m = self.n_movement_actions
        if 0 <= u < m - 1:
            return "move " + ("north (+y)", "east (+x)", "south (-y)", "west (-x)")[u]
        if u == m - 1:
            return "stop"
        if m - 1 < u < self.spec.action_dim:
            return f"attack enemy {u - m}"
        return "out of range"
