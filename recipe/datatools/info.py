"""What the project knows of a dataset without training on it: which task it belongs to, its
statistics and how it is scored, and a task's layouts (`recipe env info`, `recipe data info /
check / stats / subsample / combine`)."""

from __future__ import annotations


def task_layouts(task) -> list[dict]:
    from recipe.references import REFERENCES

    out = []
    for layout in task.layouts:
        spec = task.in_layout(layout.name).spec
        ref = REFERENCES.get(layout.reference) if layout.reference else None
        out.append(
            {
                "name": layout.name,
                "about": layout.about,
                "obs_dim": spec.obs_dim,
                "state_dim": spec.state_dim,
                "action_dim": spec.action_dim,
                "datasets": list(layout.families) + (list(task.datasets) if layout is task.layouts[0] else []),
                "reference": ref.__dict__ if ref else None,
            }
        )
    return out


def recorded_task(target: str, task_name: str | None):
    """The task a dataset belongs to: as named, as its Vault's metadata records, or its Vault's scenario."""
    from pathlib import Path

    from recipe.data.vault import in_vault, vault_header
    from recipe.tasks import _FACTORIES, get_task

    if task_name:
        return get_task(task_name)
    if in_vault(target) and Path(target).is_dir():
        header = vault_header(target)
        for name in (header.get("task"), header.get("scenario")):
            if name in _FACTORIES:
                return get_task(name)
    return None


def dataset_info(target: str, task_name: str | None = None, layout: str | None = None, size: int = 0) -> dict:
    """Statistics of a built name TASK/QUALITY, one of our dataset folders, or a vault quality folder;
    a vault is read in its task's layout (time-limit ends), where the task is known."""
    from pathlib import Path

    import numpy as np

    from recipe.data.steps import STEP_FIELDS
    from recipe.data.store import is_dataset, load_meta, meta_sizes
    from recipe.data.vault import in_vault, vault_info

    path = Path(target)
    if in_vault(target):
        task = recorded_task(target, task_name)
        if task is None:
            return {**vault_info(target), "layout": None, "scored": "unknown task: give --task to read it in its layout"}
        task = task.resolve(layout or "auto", target)
        return {**vault_info(target, task.current.time_limit), "task": task.name, **scoring(task)}
    if not is_dataset(path):
        from recipe.data.build import build
        from recipe.tasks import get_task

        task_name, sep, quality = target.rpartition("/")
        if not sep:
            raise ValueError(f"'{target}' is neither a dataset folder nor a name TASK/QUALITY")
        path = build(task_name, quality, get_task(task_name).make_env, size=size)
    meta = load_meta(path)
    missing = [f"{k}.npy" for k in STEP_FIELDS if not (path / f"{k}.npy").is_file()]
    if missing:
        raise FileNotFoundError(f"dataset {path}: missing {', '.join(missing)} (meta.json alone is not a dataset)")
    terminated, truncated = (np.load(path / f"{k}.npy", mmap_mode="r") for k in ("terminated", "truncated"))
    return {
        "path": str(path),
        **meta_sizes(meta),
        "discrete": meta.get("environment", {}).get("discrete"),
        "terminated_episodes": int(np.sum(terminated)),
        "truncated_episodes": int(np.sum(truncated)),
        **{
            k: meta[k]
            for k in (
                "transitions",
                "episodes",
                "episode_return_mean",
                "episode_return_std",
                "episode_return_min",
                "episode_return_max",
                "episode_length_mean",
                "checksum",
                "task",
                "quality",
                "dataset_version",
                "size",
                "source",
                "layout",
            )
            if k in meta
        },
    }


def scoring(task) -> dict:
    from recipe.references import REFERENCES

    ref = REFERENCES.get(task.current.reference) if task.current.reference else None
    scored = f"against {ref.source}: min {ref.min}, max {ref.max}" if ref else f"not scored (layout '{task.current.name}' has no reference)"
    return {"layout": task.current.name, "scored": scored}


def open_any(target: str, task_name: str | None, layout: str | None) -> tuple[dict, dict]:
    """Steps and metadata of any dataset the project reads, a vault in its task's layout where known."""
    from recipe.datasets import _published
    from recipe.datatools.tools import open_steps
    from recipe.tasks import _FACTORIES

    published = _published(target)
    if task_name is None and published is not None and published[0].rsplit("/", 1)[-1] in _FACTORIES:
        task_name = published[0].rsplit("/", 1)[-1]
    task = recorded_task(target, task_name)
    return open_steps(target, task.resolve(layout or "auto", target) if task is not None else None)
