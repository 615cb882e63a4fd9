"""Datasets the project builds itself: roll out committed behaviour policies in the task's real
environment, deterministically (seeded resets and noise, one CPU thread), into the cache.

Each task with behaviour policies has `recipe/data/policies/<task>/tiers.json`:
    {"version": 2,                      # the tiers' dataset version (absent: 1); in each meta.json
     "tiers": {"<quality>": {"policies": ["actor_....pt", ...], "transitions": N, "noise": sigma},
               "<replay quality>": {"schedule": [["random", steps], ["actor_....pt", steps], ...], "noise": sigma}},
     "combined": {"medium_expert": ["expert", "medium"]},
     "reference": {"min": ..., "max": ...}}   # the paper's rule over the full-size tiers
A tier rolls whole episodes until it holds `transitions` (or `episodes` episodes), cycling over its
policies and, if `noise` is a list, its noise levels. A `schedule` tier replays a training run: each
policy in order for as many environment steps as it collected there, so the tier is that run's
replay buffer recorded again ("random" = uniform random actions, the run's warm-up). The policy
"scripted" is the environment's own controller (SMAX's heuristic, simple_spread's assignment and
PD steering).
Continuous actions get Gaussian noise of std `noise` (clipped to [-1, 1]); discrete ones a random
legal action with probability `noise`. The same command gives the same checksum. A build of `size`
transitions (tests, quick studies) holds the first whole episodes reaching it; a schedule tier
shrinks each policy's share in proportion.
"""

from __future__ import annotations

import json
import platform
import sys
import time
import warnings
from importlib import metadata as importlib_metadata
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from recipe.data import parallel
from recipe.data.meta import _recorded, cache_dir, dataset_path, policy_folder, qualities, tier_version, tiers_of
from recipe.data.steps import STEP_FIELDS
from recipe.data.store import CorruptDataset, is_dataset, load_dataset, save_dataset
from recipe.envs.base import MultiAgentEnv
from recipe.evaluate import random_legal_actions
from recipe.io import atomic_write
from recipe.policy import load_policy


def _versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for lib in ("mujoco", "gymnasium", "gymnasium-robotics", "mpe2", "pettingzoo", "jaxmarl", "torch"):
        try:
            out[lib] = importlib_metadata.version(lib)
        except importlib_metadata.PackageNotFoundError:
            pass
    return out


@torch.no_grad()
def _episode(env: MultiAgentEnv, actor, eps: float, rng, seed: int, stop=None) -> dict[str, np.ndarray] | None:
    """One episode of `actor` (an Actor, "scripted" or "random") with noise `eps`: its steps, field
    by field. `rng`: the build's generator, or an episode's noise drawn ahead (`_Drawn`). `stop`:
    asked every 64 steps whether the episode is still wanted (a parallel build's speculation); None
    once it said no."""
    spec = env.spec
    out: dict[str, list] = {k: [] for k in STEP_FIELDS}
    ts = env.reset(seed=seed)
    for t in range(spec.episode_limit):
        if stop is not None and t % 64 == 63 and stop():
            return None
        if actor == "random":
            action = random_legal_actions(ts.legal, spec.discrete, rng)
            stored = np.eye(spec.action_dim, dtype=np.float32)[action] if spec.discrete else action.astype(np.float32)
        else:
            if actor == "scripted":  # the environment's controller: action indices (discrete) or actions in [-1, 1]
                scripted = env.scripted_actions()
                greedy = np.eye(spec.action_dim, dtype=np.float32)[scripted] if spec.discrete else np.asarray(scripted, np.float32)
            else:
                obs, legal = torch.as_tensor(ts.obs).unsqueeze(0), torch.as_tensor(ts.legal).unsqueeze(0)
                greedy = actor.mode(obs, legal)[0].numpy()
            if spec.discrete:
                action = greedy.argmax(-1)
                explore = rng.random(spec.n_agents) < eps
                action = np.where(explore, random_legal_actions(ts.legal, True, rng), action)
                stored = np.eye(spec.action_dim, dtype=np.float32)[action]
            else:
                action = stored = np.clip(greedy + rng.normal(0.0, eps, greedy.shape), -1.0, 1.0).astype(np.float32)
        nxt = env.step(action)
        truncated = nxt.truncated or (t == spec.episode_limit - 1 and not nxt.terminated)
        for key, value in zip(STEP_FIELDS, (ts.obs, ts.state, stored, ts.legal, nxt.rewards, nxt.terminated, truncated), strict=True):
            out[key].append(value)
        if nxt.terminated or truncated:
            break
        ts = nxt
    return {k: np.asarray(v) for k, v in out.items()}


Segment = tuple[list, list[float], int | None, int | None]  # policies, noise levels, episodes, transitions


# A build takes minutes to an hour: into a log (not a terminal) the bar still writes, once a minute.
_LOGGED = {"mininterval": 0.1 if sys.stderr.isatty() else 60.0}


def rollout(env: MultiAgentEnv, segments: list[Segment], seed: int, desc: str = "", workers: int = 1, make_env=None) -> dict:
    """Whole episodes, segment after segment. A segment cycles over its policies and noise levels
    and ends at `episodes` episodes or once it holds `transitions` transitions. Episode k resets
    with seed `seed + k` and one noise stream runs through all, so a smaller build is a prefix.
    `workers` > 1 (with `make_env`): segments of behaviour policies with continuous actions run
    their episodes in that many processes (recipe.data.parallel), the same steps bit for bit."""
    rng = np.random.default_rng(seed)
    episodes_out: list[dict[str, np.ndarray]] = []
    episode = 0
    total = sum(t or 0 for *_, t in segments) or None
    pool = None
    try:
        with tqdm(total=total, desc=desc or "rollout", unit="step", leave=False, **_LOGGED) as bar:
            for policies, noises, episodes, transitions in segments:
                if workers > 1 and make_env is not None and parallel.applies(env.spec, policies):
                    if pool is None:  # every behaviour policy of the build, which the forked workers inherit
                        actors = list(dict.fromkeys(p for seg in segments for p in seg[0] if not isinstance(p, str)))
                        pool = parallel.EpisodePool(make_env, workers, actors, _episode)
                    done = pool.segment(rng, policies, noises, episodes, transitions, seed + episode, env.spec, bar)
                else:
                    done = _sequential_segment(env, rng, policies, noises, episodes, transitions, seed + episode, bar)
                episodes_out += done
                episode += len(done)
    finally:
        if pool is not None:
            pool.close()
    return {k: np.concatenate([e[k] for e in episodes_out]) for k in STEP_FIELDS}


def _sequential_segment(env, rng, policies, noises, episodes, transitions, first_seed, bar) -> list[dict[str, np.ndarray]]:
    done: list[dict[str, np.ndarray]] = []
    steps = 0
    while (episodes is None or len(done) < episodes) and (transitions is None or steps < transitions):
        k = len(done)
        done.append(_episode(env, policies[k % len(policies)], noises[k % len(noises)], rng, first_seed + k))
        steps += len(done[-1]["rewards"])
        bar.update(len(done[-1]["rewards"]))
    return done


def segments(tier: dict, actors: dict, size: int = 0) -> list[Segment]:
    """A tier's rollout plan, shrunk to about `size` transitions where asked (0: full size)."""
    noises = tier["noise"] if isinstance(tier["noise"], list) else [tier["noise"]]
    if "schedule" in tier:
        planned = sum(steps for _, steps in tier["schedule"])
        scale = min(1.0, size / planned) if size else 1.0
        return [([actors[f]], noises, None, max(1, round(steps * scale))) for f, steps in tier["schedule"]]
    policies = [actors[f] for f in tier["policies"]]
    if "transitions" in tier:
        return [(policies, noises, None, min(size, tier["transitions"]) if size else tier["transitions"])]
    return [(policies, noises, tier["episodes"], size or None)]


def _speeds_file() -> Path:
    return cache_dir() / "build_speeds.json"  # steps/s of this machine's last build of each tier


def _announce(task: str, quality: str, planned: int) -> float:
    """One line before a build starts (a build can take minutes, and the bar is off when stderr is
    not a terminal), with how long the last build of this tier took here; returns the start time."""
    try:
        speed = json.loads(_speeds_file().read_text()).get(f"{task}/{quality}")
    except (OSError, ValueError):
        speed = None
    about = f", about {max(1, round(planned / speed / 60))} min (as the last build here)" if speed else ""
    print(f"building {task}/{quality}: {planned:,} transitions{about}", file=sys.stderr, flush=True)
    return time.perf_counter()


def _remember_speed(task: str, quality: str, steps_per_second: float) -> None:
    file = _speeds_file()
    try:
        speeds = json.loads(file.read_text()) if file.exists() else {}
        file.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(file, lambda tmp: Path(tmp).write_text(json.dumps({**speeds, f"{task}/{quality}": steps_per_second})))
    except (OSError, ValueError):
        pass  # an estimate for next time, never worth failing a build


def tier_files(tier: dict) -> list[str]:
    """The policies a tier rolls out, in order ("random" and "scripted" included)."""
    return [f for f, _ in tier["schedule"]] if "schedule" in tier else list(tier["policies"])


def build(task_name: str, quality: str, make_env, force: bool = False, size: int = 0, workers: int = 1) -> Path:
    """Build (or find in the cache) TASK/QUALITY, of about `size` transitions (0: the tier's full
    size); returns its folder. `workers`: processes rolling episodes out (the same checksum for
    any number; `recipe data build` uses every core, a run building its own tier one)."""
    spec = tiers_of(task_name)
    path = dataset_path(task_name, quality, size)
    if is_dataset(path) and not force:
        try:
            _, meta = load_dataset(path)  # verified once per version of its files
            expected = {"source": "marl-recipe build", "task": task_name, "quality": quality, "dataset_version": tier_version(task_name)}
            meta.setdefault("dataset_version", 1)  # builds before tiers had versions
            wrong = {k: meta.get(k) for k, v in expected.items() if meta.get(k) != v}
            if not wrong:
                return path
            warnings.warn(f"{path} is not the build of {task_name}/{quality} (its meta.json says {wrong}): rebuilding it", stacklevel=2)
        except CorruptDataset as exc:
            warnings.warn(f"{exc}: rebuilding {task_name}/{quality}", stacklevel=2)
    if quality in spec.get("combined", {}):
        names = spec["combined"][quality]
        part_size = -(-size // len(names)) if size else 0
        parts = [load_dataset(build(task_name, q, make_env, size=part_size, workers=workers))[0] for q in names]
        steps = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
        source = {"combined": names}
    elif quality in spec["tiers"]:
        tier = spec["tiers"][quality]
        files = list(dict.fromkeys(tier_files(tier)))
        loaded = {
            f: (f, {"sha256": "", "step": 0}) if f in ("scripted", "random") else load_policy(policy_folder(task_name) / f) for f in files
        }
        env = make_env()
        if hasattr(env, "enable_fast_steps"):  # MA-MuJoCo: the same TimeSteps bit for bit (tests/test_evaluate_vectorized.py), faster
            env.enable_fast_steps()
        threads = torch.get_num_threads()
        torch.set_num_threads(1)  # bitwise the same actions, so the same checksum, on any machine's thread count
        try:
            plan = segments(tier, {f: actor for f, (actor, _) in loaded.items()}, size)
            planned = sum(t if t is not None else e * env.spec.episode_limit for _, _, e, t in plan)
            started = _announce(task_name, quality, planned)
            steps = rollout(env, plan, tier.get("seed", 12345), f"build {task_name}/{quality}", workers, make_env)
            _remember_speed(task_name, quality, len(steps["rewards"]) / max(time.perf_counter() - started, 1e-9))
        finally:
            torch.set_num_threads(threads)
            env.close()
        source = {
            "policies": [{"file": f, "sha256": m["sha256"], "trained_updates": m["step"]} for f, (_, m) in loaded.items()],
            **{k: tier[k] for k in ("episodes", "transitions", "schedule") if k in tier},
            "noise": tier["noise"],
        }
    else:
        raise ValueError(
            f"dataset: task '{task_name}' has no built quality '{quality}'; allowed: {', '.join(qualities(task_name)) or 'none'}"
        )
    env = make_env()
    env_meta = {
        "family": type(env).__name__,
        "repr": repr(env),
        "obs_dims": list(env.spec.obs_dims),
        "state_dim": env.spec.state_dim,
        "action_dim": env.spec.action_dim,
        "discrete": env.spec.discrete,
        "episode_limit": env.spec.episode_limit,
    }
    env.close()
    meta = save_dataset(
        path,
        steps,
        {
            "source": "marl-recipe build",
            "task": task_name,
            "quality": quality,
            "dataset_version": tier_version(task_name),
            **({"size": size} if size else {}),
            "behaviour": source,
            "environment": env_meta,
            "versions": _versions(),
        },
    )
    recorded = _recorded(spec.get("checksums", {}).get(quality))
    if recorded and not size and meta["checksum"] not in recorded:  # MuJoCo releases differ in the last bits
        warnings.warn(
            f"{task_name}/{quality}: checksum {meta['checksum'][:12]} differs from the recorded {', '.join(r[:12] for r in recorded)} "
            f"(libraries: {_versions()}); runs on it record its own checksum",
            stacklevel=2,
        )
    return path


def record(task_name: str, make_env, workers: int = 1) -> dict:
    """Maintainers: build every tier at full size and record in tiers.json their checksums (which
    later builds are checked against) and the reference the paper's rule gives over them (none
    where the task lacks the tiers the rule reads: a random-only task). tiers.json is written once,
    at the end: a build that fails leaves it as it was."""
    from recipe.data.store import load_meta

    file = policy_folder(task_name) / "tiers.json"
    spec = tiers_of(task_name)
    if not spec["tiers"]:
        raise ValueError(f"data record: task '{task_name}' has no tiers to build ({file} is missing or lists none)")
    spec.pop("reference", None)  # recomputed from the tiers themselves
    spec["checksums"] = {q: load_meta(build(task_name, q, make_env, workers=workers))["checksum"] for q in qualities(task_name)}
    rule = _reference_over(task_name, make_env, spec)
    if rule is not None:
        spec["reference"] = {"min": rule[0], "max": rule[1], "rule": "lowest medium_replay episode return, highest expert episode return"}
    atomic_write(file, lambda tmp: Path(tmp).write_text(json.dumps(spec, indent=1)))
    return spec


def reference(task_name: str, make_env) -> tuple[float, float] | None:
    """The paper's rule over our tiers: min = lowest medium_replay (or replay / poor) episode
    return, max = highest expert (or good) episode return, over the full-size tiers; tiers.json
    records them (`reference`) so that a run need not build those tiers to be scored."""
    spec = tiers_of(task_name)
    if "reference" in spec:
        return spec["reference"]["min"], spec["reference"]["max"]
    return _reference_over(task_name, make_env, spec)


def _reference_over(task_name: str, make_env, spec: dict) -> tuple[float, float] | None:
    """`reference` computed from the full-size tiers `spec` names (built into the cache if need be)."""
    from recipe.data.store import load_meta

    names = tuple(spec["tiers"]) + tuple(spec.get("combined", {}))
    low = next((q for q in ("medium_replay", "replay", "poor") if q in names), None)
    high = next((q for q in ("expert", "good") if q in names), None)
    if low is None or high is None:
        return None
    return load_meta(build(task_name, low, make_env))["episode_return_min"], load_meta(build(task_name, high, make_env))[
        "episode_return_max"
    ]
