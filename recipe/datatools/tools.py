"""Dataset tools in the manner of OG-MARL's vault utilities: statistics (with a figure), subsampling
to a size or a return profile, and combining datasets. Inputs are any dataset the project reads
(a built tier TASK/QUALITY, one of our dataset folders, a vault quality folder, a published OG-MARL
name); outputs are our format, with the sources and their checksums in meta.json.

Everything works on whole episodes (an episode ends at a terminated or truncated step); an
unfinished last episode (a vault's row cut, say) is never split or glued to another dataset's.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from recipe.data.steps import STEP_FIELDS, episode_stats, steps_checksum
from recipe.data.store import is_dataset, load_dataset, save_dataset

BY_RETURN = ("random", "top", "bottom", "like", "target")


def open_steps(target: str, task=None, size: int = 0) -> tuple[dict[str, np.ndarray], dict]:
    """A dataset's steps and metadata. `task`: the Task, in its layout, that a vault or published
    name is read for (its time-limit rule); None reads a vault as recorded. `size`: of a built tier."""
    from recipe.data.build import build
    from recipe.data.vault import in_vault, read_vault
    from recipe.datasets import _folder, _published
    from recipe.tasks import _FACTORIES, get_task

    if is_dataset(target):
        return load_dataset(target)
    folder = _folder(target) if _published(target) else Path(target)
    if in_vault(folder) and folder.is_dir():
        return read_vault(folder, time_limit=task.current.time_limit if task is not None else None)
    task_name, sep, quality = str(target).rpartition("/")
    if sep and task_name in _FACTORIES:
        return load_dataset(build(task_name, quality, get_task(task_name).make_env, size=size))
    raise ValueError(f"dataset '{target}': neither a dataset folder, a vault quality folder, a published name nor TASK/QUALITY")


def episodes(steps: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per finished episode: first step, one past its last step, team return."""
    ends = np.flatnonzero(np.asarray(steps["terminated"], bool) | np.asarray(steps["truncated"], bool)) + 1
    starts = np.concatenate([[0], ends[:-1]])
    returns, _, _ = episode_stats(steps["rewards"], steps["terminated"], steps["truncated"])
    return starts, ends, returns[: len(ends)]


def _take(steps: dict[str, np.ndarray], starts: np.ndarray, ends: np.ndarray) -> dict[str, np.ndarray]:
    index = np.concatenate([np.arange(s, e) for s, e in zip(starts, ends, strict=True)]) if len(starts) else np.arange(0)
    return {k: np.asarray(steps[k])[index] for k in STEP_FIELDS}


def stats(steps: dict[str, np.ndarray], discrete: bool | None = None) -> dict:
    """Episode returns and lengths (count, mean, std, min, quartiles, max) and per-agent action
    statistics: mean and std over steps and action dimensions (continuous), or each action's
    frequency (discrete: one-hot actions)."""
    starts, ends, returns = episodes(steps)
    lengths = ends - starts

    def describe(x: np.ndarray) -> dict:
        if not len(x):
            return {"count": 0}
        q = np.percentile(x, [0, 25, 50, 75, 100])
        return {"count": int(len(x)), "mean": float(x.mean()), "std": float(x.std()), "min": float(q[0]), "q25": float(q[1]),
                "median": float(q[2]), "q75": float(q[3]), "max": float(q[4])}  # fmt: skip

    actions = np.asarray(steps["actions"], np.float64)  # [T, N, A]
    if discrete is None:
        discrete = bool(np.isin(actions, (0.0, 1.0)).all() and np.allclose(actions.sum(-1), 1.0))
    if discrete:
        per_agent = [{"frequency": (actions[:, i].mean(0)).round(4).tolist()} for i in range(actions.shape[1])]
    else:
        per_agent = [{"mean": float(actions[:, i].mean()), "std": float(actions[:, i].std()),
                      "min": float(actions[:, i].min()), "max": float(actions[:, i].max())} for i in range(actions.shape[1])]  # fmt: skip
    return {
        "transitions": int(len(steps["terminated"])),
        "episode_return": describe(returns),
        "episode_length": describe(lengths.astype(float)),
        "unfinished_transitions": int(len(steps["terminated"]) - (ends[-1] if len(ends) else 0)),
        "discrete": discrete,
        "actions_per_agent": per_agent,
    }


def stats_figure(steps: dict[str, np.ndarray], summary: dict, title: str = ""):
    """Histograms of episode returns and lengths, and per-agent actions, as one Figure."""
    from matplotlib.figure import Figure

    starts, ends, returns = episodes(steps)
    fig = Figure(figsize=(13, 3.6), layout="constrained")
    ret_ax, len_ax, act_ax = fig.subplots(1, 3)
    ret_ax.hist(returns, bins=min(50, max(5, len(returns) // 5)), color="#005F86")
    ret_ax.axvline(summary["episode_return"].get("mean", np.nan), color="#BF5700", label="mean")
    ret_ax.set(xlabel="episode team return", ylabel="episodes", title="returns")
    ret_ax.legend(fontsize=8)
    len_ax.hist(ends - starts, bins=min(50, max(5, len(returns) // 5)), color="#333F48")
    len_ax.set(xlabel="episode length (steps)", ylabel="episodes", title="lengths")
    per_agent = summary["actions_per_agent"]
    if summary["discrete"]:
        freq = np.array([a["frequency"] for a in per_agent])
        image = act_ax.imshow(freq, aspect="auto", cmap="viridis")
        act_ax.set(xlabel="action", ylabel="agent", title="action frequency per agent")
        fig.colorbar(image, ax=act_ax)
    else:
        x = np.arange(len(per_agent))
        act_ax.errorbar(x, [a["mean"] for a in per_agent], yerr=[a["std"] for a in per_agent], fmt="o", color="#005F86", capsize=4)
        act_ax.set(xlabel="agent", ylabel="action (mean ± std over steps and dims)", title="actions per agent", xticks=x)
    if title:
        fig.suptitle(title)
    return fig


def subsample(
    steps: dict[str, np.ndarray],
    transitions: int | None = None,
    n_episodes: int | None = None,
    by_return: str = "random",
    like: np.ndarray | None = None,
    seed: int = 0,
    histogram: dict | None = None,
) -> dict[str, np.ndarray]:
    """Whole episodes up to `transitions` transitions or `n_episodes` episodes, chosen by return:
    random (uniformly, seeded), top (highest first), bottom (lowest first), like (matching the
    return histogram of the episode returns `like`, as OG-MARL's subsample_similar) or target
    (matching `histogram`, {"edges", "weights"} as `read_histogram` gives it: see `_target_order`).
    Kept in their original order."""
    if (transitions is None) == (n_episodes is None):
        raise ValueError("subsample: give exactly one of --transitions N and --episodes N")
    for flag, n in (("--transitions", transitions), ("--episodes", n_episodes)):
        if n is not None and n < 1:
            raise ValueError(f"subsample: {flag} must be at least 1, got {n}")
    if by_return not in BY_RETURN:
        raise ValueError(f"--by-return: '{by_return}' is not one of {', '.join(BY_RETURN)}")
    if (by_return == "target") != (histogram is not None):
        raise ValueError("--by-return target and --histogram FILE go together")
    starts, ends, returns = episodes(steps)
    lengths = ends - starts
    order = _order(returns, lengths, by_return, like, histogram, np.random.default_rng(seed), n_episodes, transitions)
    if n_episodes is not None:
        if n_episodes > len(returns):
            raise ValueError(f"--episodes: {n_episodes} asked, the dataset has {len(returns)} finished episodes")
        chosen = order[:n_episodes]
    else:
        total = int(ends[-1]) if len(ends) else 0
        if transitions > total:
            raise ValueError(f"--transitions: {transitions} asked, the dataset's finished episodes hold {total}")
        chosen = order[: int(np.searchsorted(np.cumsum(lengths[order]), transitions)) + 1]  # whole episodes reaching N
    chosen = np.sort(chosen)
    return _take(steps, starts[chosen], ends[chosen])


def _order(returns, lengths, by_return: str, like, histogram, rng: np.random.Generator, n_episodes, transitions) -> np.ndarray:
    """The episodes in the order `subsample` keeps them (a prefix of it, to the budget)."""
    if by_return == "top":
        return np.argsort(-returns, kind="stable")
    if by_return == "bottom":
        return np.argsort(returns, kind="stable")
    if by_return == "like":
        if like is None or not len(like):
            raise ValueError("--by-return like needs --like DATASET with finished episodes")
        return _like_order(returns, np.asarray(like), rng)
    if by_return == "target":
        order, short = _target_order(returns, histogram, rng)
        if (n_episodes or 0) > len(order) or (transitions or 0) > lengths[order].sum():
            raise ValueError(_target_short(histogram, short, returns, order, lengths, n_episodes, transitions))
        return order
    return rng.permutation(len(returns))


def _like_order(returns: np.ndarray, target: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Episodes in an order whose every prefix follows `target`'s return histogram: each pick draws
    a bin by target's frequencies, then an unused episode from that bin (the nearest bin if empty)."""
    edges = np.histogram_bin_edges(np.concatenate([returns, target]), bins=20)
    weights = np.histogram(target, bins=edges)[0].astype(float)
    bins = np.clip(np.searchsorted(edges, returns, side="right") - 1, 0, len(edges) - 2)
    pools = {b: list(rng.permutation(np.flatnonzero(bins == b))) for b in range(len(edges) - 1)}
    order = []
    while len(order) < len(returns):
        wanted = rng.choice(len(weights), p=weights / weights.sum())
        nonempty = [b for b in pools if pools[b]]
        b = min(nonempty, key=lambda c: (abs(c - wanted), c))
        order.append(pools[b].pop())
    return np.array(order, dtype=int)


def read_histogram(path: str | Path) -> dict:
    """A target return histogram from a JSON file: {"edges": [e0, e1, ..., eK], "weights": [w1, ..., wK]},
    bin i holding returns in [e(i-1), e(i)) (the last bin also its right edge), weights any
    non-negative numbers (counts or shares: only their proportions count), not all zero."""
    where = f"--histogram {path}"
    try:
        data = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise ValueError(f"{where}: no such file") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{where}: not a JSON file ({exc})") from None
    if not isinstance(data, dict):
        raise ValueError(f'{where}: expected a JSON object {{"edges": [...], "weights": [...]}}, got {type(data).__name__}')
    for key in ("edges", "weights"):
        value = data.get(key)
        if not isinstance(value, list) or not all(_finite(v) for v in value):
            raise ValueError(f"{where}: field '{key}' must be a list of finite numbers, got {value!r}")
    edges, weights = [float(e) for e in data["edges"]], [float(w) for w in data["weights"]]
    if len(edges) < 2:
        raise ValueError(f"{where}: field 'edges' needs at least 2 values (one bin), got {len(edges)}")
    if any(b <= a for a, b in zip(edges[:-1], edges[1:], strict=True)):
        raise ValueError(f"{where}: field 'edges' must be strictly increasing, got {edges}")
    if len(weights) != len(edges) - 1:
        raise ValueError(f"{where}: field 'weights' has {len(weights)} values, 'edges' ({len(edges)} values) make {len(edges) - 1} bins")
    if any(w < 0 for w in weights) or not sum(weights) > 0:
        raise ValueError(f"{where}: field 'weights' must be non-negative and not all zero, got {weights}")
    extra = sorted(set(data) - {"edges", "weights"})
    if extra:
        raise ValueError(f"{where}: unknown field(s) {', '.join(extra)} (expected 'edges' and 'weights')")
    return {"file": str(path), "edges": edges, "weights": weights}


def _finite(v) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def return_bins(returns: np.ndarray, edges) -> np.ndarray:
    """Each return's bin of `edges` ([e(i-1), e(i)), the last bin closed); -1 outside [e0, eK]."""
    edges = np.asarray(edges, float)
    bins = np.searchsorted(edges, returns, side="right") - 1
    bins[returns == edges[-1]] = len(edges) - 2
    return np.where((returns >= edges[0]) & (returns <= edges[-1]), bins, -1)


def _target_order(returns: np.ndarray, histogram: dict, rng: np.random.Generator) -> tuple[np.ndarray, int | None]:
    """Episodes in an order whose every prefix follows the target histogram as closely as counts
    can: the k-th pick comes from the bin furthest below its share (k * weight / total weights),
    a seeded random unused episode of it. Episodes outside the edges or in zero-weight bins are
    never picked. The order stops where the bin due next has no episode left (then a longer
    prefix could only follow the target by duplicating episodes, which we never do); also that
    bin, or None where every episode was placed. A weighted bin without any episode is refused."""
    edges, weights = np.asarray(histogram["edges"]), np.asarray(histogram["weights"])
    share = weights / weights.sum()
    bins = return_bins(returns, edges)
    pools = [list(rng.permutation(np.flatnonzero(bins == b))) for b in range(len(weights))]
    empty = [b for b in np.flatnonzero(weights > 0) if not pools[b]]
    if empty:
        span = f"returns span {returns.min():.4g} to {returns.max():.4g}" if len(returns) else "no finished episodes"
        named = "; ".join(f"bin {b} {_bin_text(edges, b)} (weight {weights[b]:g})" for b in empty)
        raise ValueError(
            f"--histogram {histogram['file']}: field 'weights' gives weight to bins without any episode of the dataset ({span}): "
            f"{named}; refused rather than rescaled: give those bins weight 0 or move the edges"
        )
    taken = np.zeros(len(weights))
    order = []
    while True:
        deficit = np.where(weights > 0, (len(order) + 1) * share - taken, -np.inf)
        b = int(np.argmax(deficit))  # ties: the lowest bin
        if not pools[b]:
            return np.array(order, dtype=int), b
        order.append(pools[b].pop())
        taken[b] += 1


def _bin_text(edges, b: int) -> str:
    return f"[{edges[b]:g}, {edges[b + 1]:g}{']' if b == len(edges) - 2 else ')'}"


def _target_short(histogram: dict, b: int, returns: np.ndarray, order: np.ndarray, lengths: np.ndarray, n_episodes, transitions) -> str:
    """Why a budget is more than the target histogram can be followed for: the bin that ran out."""
    edges, weights = histogram["edges"], histogram["weights"]
    asked = f"--episodes {n_episodes}" if n_episodes is not None else f"--transitions {transitions}"
    has = int((return_bins(returns, edges) == b).sum())
    return (
        f"{asked}: the target --histogram {histogram['file']} is followed by at most {len(order)} episodes "
        f"({int(lengths[order].sum())} transitions) of this dataset: its bin {b} {_bin_text(edges, b)} (weight {weights[b]:g}, "
        f"{weights[b] / sum(weights):.1%} of the target) holds {has} episode{'s' * (has != 1)}, "
        "and no episode is kept twice; ask for fewer, or lower that bin's weight"
    )


def combine(parts: list[dict[str, np.ndarray]]) -> tuple[dict[str, np.ndarray], list[int]]:
    """The parts' finished episodes one after another; also how many unfinished transitions each
    part left out. Every part must have the same agents and sizes."""
    first = {k: np.shape(parts[0][k])[1:] for k in STEP_FIELDS}
    for i, part in enumerate(parts[1:], start=2):
        wrong = [f"{k} {np.shape(part[k])[1:]} vs {first[k]}" for k in STEP_FIELDS if np.shape(part[k])[1:] != first[k]]
        if wrong:
            raise ValueError(f"combine: dataset {i} does not match dataset 1: {'; '.join(wrong)}")
    kept, dropped = [], []
    for part in parts:
        _, ends, _ = episodes(part)
        end = int(ends[-1]) if len(ends) else 0
        kept.append({k: np.asarray(part[k])[:end] for k in STEP_FIELDS})
        dropped.append(len(part["terminated"]) - end)
    return {k: np.concatenate([p[k] for p in kept]) for k in STEP_FIELDS}, dropped


def _cache_folders(cache: Path) -> set[str]:
    """The cache's own top folders: each task's built tiers (as recipe.data.build names them) and OG-MARL's downloads."""
    from recipe.tasks import _FACTORIES

    return {"og-marl", *_FACTORIES} | {p.name for p in cache.glob("mamujoco_*")}


def write(out: str | Path, steps: dict[str, np.ndarray], tool: str, sources: list[tuple[str, dict, dict]], **details) -> dict:
    """Save `steps` in our format with provenance: the tool, its arguments and each source's name,
    checksum and own metadata (task, quality, layout, dataset version where it has them)."""
    from recipe.data.meta import cache_dir

    cache, target = cache_dir().resolve(), Path(out).resolve()
    if target.is_relative_to(cache):
        top = target.relative_to(cache).parts[:1]
        if not top or top[0] in _cache_folders(cache):  # the built tiers and downloads are the project's
            raise ValueError(f"--out {out}: inside the dataset cache's built tiers or downloads ({cache}); write the dataset elsewhere")
    described = []
    for name, source_steps, meta in sources:
        keep = {k: meta[k] for k in ("task", "quality", "layout", "dataset_version", "source", "environment") if k in meta}
        described.append({"name": name, "checksum": meta.get("checksum") or steps_checksum(source_steps), **keep})
    first = sources[0][2]
    metadata = {
        "source": f"marl-recipe data {tool}",
        **{k: first[k] for k in ("task", "layout", "environment") if k in first},
        "sources": described,
        tool: details,
    }
    return save_dataset(out, steps, metadata)
