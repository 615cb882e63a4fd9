"""Checkpoints: when a run writes them, where, and how a run alone, a pack and `sweep status` read
them. A run alone's is `<checkpoint_dir>/<run_id>.pt`; a pack's is a folder named by its members'
run ids, one file per member and generation, so that a study's checkpoints stay small enough to
commit. Writes are atomic; a file that cannot be read, or is another run's, is set aside, never
trained from."""

from __future__ import annotations

import errno
import hashlib
import os
import warnings
from pathlib import Path

import torch

from recipe.config import RunConfig, phases
from recipe.io import atomic_write

AUTO_CHECKPOINT_UPDATES = 20_000  # runs this long checkpoint by default: minutes of work even at the study size


def checkpoint_every(cfg: RunConfig) -> int:
    """Updates between checkpoints: checkpoint_every where set (part of the run's identity, as it
    always was), else checkpoint_interval, whose auto (-1) is every 10% of a long run (0: never)."""
    if cfg.checkpoint_every:
        return cfg.checkpoint_every
    if cfg.checkpoint_interval >= 0:
        return cfg.checkpoint_interval
    total = phases(cfg)[-1][1]
    return total // 10 if total >= AUTO_CHECKPOINT_UPDATES else 0


def checkpoint_path(cfg: RunConfig) -> Path | None:
    return Path(cfg.checkpoint_dir) / f"{cfg.run_id()}.pt" if cfg.checkpoint_dir and checkpoint_every(cfg) else None


def load_checkpoint(path: Path | None, device: torch.device, run_id: str | None = None) -> dict | None:
    """The checkpoint at `path`, or None: there is none, or it cannot be loaded (a file cut short,
    say), or it is another run's (`run_id` given: a file copied or renamed under this run's name),
    and is then moved aside to `<name>.corrupt` or `<name>.foreign` with a warning, so the run
    starts again from update 0 rather than failing on it at every retry."""
    if path is None or not path.exists():
        return None
    try:
        payload = torch.load(path, weights_only=True, map_location=device)
    except Exception as exc:  # noqa: BLE001 - unpickling errors have no common type
        return _aside(path, "corrupt", f"cannot be loaded ({type(exc).__name__}: {exc})")
    if run_id is not None and payload.get("run_id") != run_id:
        return _aside(path, "foreign", f"belongs to run {payload.get('run_id')}, not {run_id}")
    return payload


def _aside(path: Path, why: str, said: str) -> None:
    aside = path.with_name(f"{path.name}.{why}")
    os.replace(path, aside)
    warnings.warn(f"checkpoint {path} {said}; moved to {aside}; starting from update 0", stacklevel=3)


def save_checkpoint(path: Path, payload: dict) -> None:
    atomic_write(path, lambda tmp: _save(payload, tmp))  # a crash leaves the previous checkpoint intact


def _save(payload: dict, tmp: str) -> None:
    with open(tmp, "wb") as f:  # through a Python file: a full disk is OSError(ENOSPC), not torch's "enforce fail"
        torch.save(payload, f)


def full_disk(exc: BaseException) -> bool:
    """A full disk: the study stops cleanly (recipe sweep run says so; the run resumes from its last
    checkpoint) rather than storing the run as failed."""
    return isinstance(exc, OSError) and exc.errno == errno.ENOSPC


def pack_checkpoint_path(configs: list[RunConfig]) -> Path | None:
    """The pack's checkpoint folder, named by its members' run ids (`checkpoint_every`/`_dir` are shared)."""
    cfg = configs[0]
    if not (cfg.checkpoint_dir and checkpoint_every(cfg)):
        return None
    ids = hashlib.sha256(" ".join(c.run_id() for c in configs).encode()).hexdigest()[:16]
    return Path(cfg.checkpoint_dir) / f"pack-{ids}"


# A pack's checkpoint is one file per member (`<step>-<member>.pt`, each about a run alone's size),
# so a study's checkpoints stay small enough to commit. A generation counts once all its files are
# written; the older one is removed only then, so a crash between two files loses nothing.


def member_file(folder: Path, step: int, member: int) -> Path:
    return folder / f"{step:09d}-{member}.pt"


def generations(folder: Path) -> dict[int, int]:
    """The checkpoint generations in a pack's folder: update -> how many member files it has."""
    counts: dict[int, int] = {}
    for f in folder.glob("*-*.pt"):
        step = int(f.name.split("-")[0])
        counts[step] = counts.get(step, 0) + 1
    return counts


def checkpointed_packs(folder: Path) -> dict[tuple[str, ...], int]:
    """The packs checkpointed in `folder` (a study's checkpoint folder): their members' run ids, in
    pack order, -> the update of their newest complete generation. Read only: a file that does not
    load is passed over (a generation cut short, or one being written)."""
    out = {}
    for pack in sorted(folder.glob("pack-*")) if folder.is_dir() else []:
        files = generations(pack)
        for step in sorted(files, reverse=True):
            try:
                ids = torch.load(member_file(pack, step, 0), weights_only=True, map_location="cpu")["run_ids"]
            except Exception:  # noqa: BLE001 - unpickling errors have no common type
                continue
            if files[step] == len(ids):
                out[tuple(ids)] = step
                break
    return out


def save_pack_checkpoint(folder: Path, payload: dict) -> None:
    """Split `_Pack.checkpoint`'s payload into its members' slices of the stacked state."""
    step, members = int(payload["step"]), payload["members"]
    active = [i for i, m in enumerate(members) if m["status"] == "ok"]  # the stacks' rows, in order
    optimizer = payload["optimizer"]
    for i, member in enumerate(members):
        j = active.index(i) if i in active else None
        part = {"run_ids": payload["run_ids"], "step": step, "member": member}
        if j is not None:
            part["params"] = {n: p[j].clone() for n, p in payload["params"].items()}
            part["buffers"] = {n: b[j].clone() for n, b in payload["buffers"].items()}
            part["optimizer"] = {k: {n: v if n == "step" else v[j].clone() for n, v in s.items()} for k, s in optimizer["state"].items()}
        save_checkpoint(member_file(folder, step, i), part)
    for old in generations(folder).keys() - {step}:
        for f in folder.glob(f"{old:09d}-*.pt"):
            f.unlink()


def load_pack_checkpoint(folder: Path | None, device: torch.device, param_groups: list) -> dict | None:
    """The newest complete generation joined back into one payload, or None (see load_checkpoint)."""
    if folder is None or not folder.is_dir():
        return None
    files = generations(folder)
    for step in sorted(files, reverse=True):
        parts = [load_checkpoint(member_file(folder, step, i), device) for i in range(files[step])]
        if parts and all(parts) and len(parts) == len(parts[0]["run_ids"]):
            break
    else:
        return None
    stacked = [p for p in parts if p["member"]["status"] == "ok"]  # the members still in the stacks

    def stack(key: str) -> dict:
        return {n: torch.stack([p[key][n] for p in stacked]) for n in stacked[0][key]} if stacked else {}

    first = stacked[0]["optimizer"] if stacked else {}
    state = {
        k: {n: v if n == "step" else torch.stack([p["optimizer"][k][n] for p in stacked]) for n, v in kept.items()}
        for k, kept in first.items()
    }
    return {
        "run_ids": parts[0]["run_ids"],
        "step": step,
        "members": [p["member"] for p in parts],
        "params": stack("params"),
        "buffers": stack("buffers"),
        "optimizer": {"state": state, "param_groups": param_groups},
    }


def checkpointed_runs(folder: Path) -> dict[str, int]:
    """The runs that hold a checkpoint in a study's checkpoint folder: run id -> the update it is at.
    Read only (a file that does not load is passed over, never moved): a run alone's `<run_id>.pt`,
    and a pack's newest complete generation (one file per member)."""
    out = {}
    for path in sorted(folder.glob("*.pt")):
        try:
            payload = torch.load(path, weights_only=True, map_location="cpu")
        except Exception:  # noqa: BLE001 - cut short, or being written: the next status reads it
            continue
        out[payload["run_id"]] = int(payload["step"])
    for ids, step in checkpointed_packs(folder).items():
        out.update(dict.fromkeys(ids, step))
    return out
