"""A tier's episodes in several processes, the same steps bit for bit as one after another.

What makes it hard: one noise stream runs through a whole build (recipe/data/build.py), so episode
k's noise starts where episodes 0..k-1 ended, and those lengths are known only once they ran.
Episodes therefore run speculatively: each is launched with a guess of its offset in the stream
(the known lengths of the episodes before it, the episode limit for those still running), and is
kept only if its guess proves true once every episode before it is in. A wrong guess is found as
soon as the episode before it ends, and the worker drops it within 64 steps (shared memory holds
how far the build has committed), so the waste is at most the overlap with a short episode. The
noise is drawn ahead from a copy of the build's generator and sent with each episode; at the
segment's end the build's own generator is advanced by exactly the draws its episodes used.

Why not one batched policy forward over N copies, as evaluation does: the tiers' checksums were
recorded with `Actor.mode` on one episode's [1, agents, obs], and no batched form rounds as that
(n-row) matmul does (measured: 7e-7 to 3.4e-6 apart on the 2ant, 6halfcheetah and 3hopper
policies, which a 1000-step episode grows into another trajectory). Whole episodes in processes
keep every step's arithmetic as it was.

Only segments of behaviour policies (Actors) with continuous actions (MA-MuJoCo, continuous MPE);
random, scripted and discrete segments draw from the stream in other ways and run in the build's
own process. Processes are forked (Linux), so the workers inherit the loaded actors.
"""

from __future__ import annotations

import multiprocessing as mp
import signal
import sys
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

import numpy as np
import torch

from recipe.nets import Actor

_WORKER: dict = {}  # in each worker: its env, the actors, the episode function, the shared progress


def applies(spec, policies: list) -> bool:
    return not spec.discrete and all(isinstance(p, Actor) for p in policies) and sys.platform.startswith("linux")


class _Drawn:
    """One episode's noise drawn ahead (standard normals [steps, agents, actions]), standing in for
    the generator: normal(0, eps, shape) gives what the stream gives there (loc + scale * z, as numpy)."""

    def __init__(self, z: np.ndarray):
        self.z, self.t = z, 0

    def normal(self, loc: float, scale: float, shape) -> np.ndarray:
        out = loc + scale * self.z[self.t]
        self.t += 1
        return out


def _start_worker(make_env, actors: list, episode, progress) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the build's to handle: it closes the pool
    torch.set_num_threads(1)  # as the build: the same actions bit for bit
    env = make_env()
    if hasattr(env, "enable_fast_steps"):
        env.enable_fast_steps()
    _WORKER.update(env=env, actors=actors, episode=episode, progress=progress)


def _run(k: int, guess: int, actor: int, eps: float, seed: int, z: np.ndarray):
    """Episode k of the segment, assuming its noise starts at `guess`: its steps, or None once the
    build knows the guess is wrong (or no longer needs episode k)."""
    progress = _WORKER["progress"]

    def unwanted() -> bool:
        committed, offset = progress[0], progress[1]  # episodes committed, the stream offset after them
        return committed > k or (committed == k and offset != guess)

    return k, guess, _WORKER["episode"](_WORKER["env"], _WORKER["actors"][actor], eps, _Drawn(z), seed, stop=unwanted)


class EpisodePool:
    """`workers` forked processes, each with its own copy of the environment."""

    def __init__(self, make_env, workers: int, actors: list, episode):
        self.workers, self.actors = workers, actors
        self.progress = mp.get_context("fork").Array("q", 2, lock=False)  # two aligned int64s, each read whole
        self.pool = ProcessPoolExecutor(
            workers, mp_context=mp.get_context("fork"), initializer=_start_worker, initargs=(make_env, actors, episode, self.progress)
        )

    def close(self) -> None:
        self.pool.shutdown(cancel_futures=True)

    def segment(self, rng: np.random.Generator, policies, noises, episodes, transitions, first_seed: int, spec, bar) -> list[dict]:
        """The segment's episodes as `_sequential_segment` gives them; `rng` ends as it would there."""
        limit, shape = spec.episode_limit, (spec.n_agents, spec.action_dim)
        ahead = np.random.Generator(type(rng.bit_generator)())
        ahead.bit_generator.state = rng.bit_generator.state
        z = np.empty((0, *shape))
        actor_of = [self.actors.index(p) for p in policies]
        done: list[dict] = []
        offset = 0  # stream offset after the committed episodes (from the segment's start)
        results: dict[tuple[int, int], dict] = {}  # (episode, guess) -> steps, waiting for the episodes before it
        running: dict = {}  # future -> (episode, guess)

        def finished(count: int, steps: int) -> bool:
            return (episodes is not None and count >= episodes) or (transitions is not None and steps >= transitions)

        def next_launch():
            """The first episode whose current guess is neither running nor waiting, and its guess;
            None past the segment's estimated end or the speculation depth."""
            k, guess = len(done), offset
            while k < len(done) + 2 * self.workers and not finished(k, guess):
                if (k, guess) not in results and (k, guess) not in running.values():
                    return k, guess
                guess += len(results[(k, guess)]["rewards"]) if (k, guess) in results else limit
                k += 1
            return None

        self.progress[0], self.progress[1] = 0, 0
        while not finished(len(done), offset):
            while len(running) < self.workers and (launch := next_launch()) is not None:
                k, guess = launch
                while len(z) < guess + limit:  # draw ahead, in blocks
                    z = np.concatenate([z, ahead.standard_normal((max(limit, len(z)), *shape))])
                args = (actor_of[k % len(policies)], noises[k % len(noises)], first_seed + k, z[guess : guess + limit])
                running[self.pool.submit(_run, k, guess, *args)] = (k, guess)
            ready, _ = wait(running, return_when=FIRST_COMPLETED)
            for future in ready:
                del running[future]
                k, guess, steps = future.result()
                if steps is not None and k >= len(done):
                    results[(k, guess)] = steps
            while (len(done), offset) in results and not finished(len(done), offset):
                steps = results.pop((len(done), offset))
                done.append(steps)
                offset += len(steps["rewards"])
                bar.update(len(steps["rewards"]))
                self.progress[1], self.progress[0] = offset, len(done)  # offset first: a worker reads (count, offset)
            results = {key: r for key, r in results.items() if key[0] >= len(done)}
        self.progress[0] = sys.maxsize  # every episode still running is unwanted now
        wait(running)
        rng.standard_normal((offset, *shape))  # the build's generator, past exactly the draws used
        return done
