"""Our datasets out as OG-MARL vaults (`recipe data export`): a built tier, or any dataset folder of
ours, written as `DIR/<scenario>.vlt/<Quality>/` in flashbax's Vault layout (recipe.data.vault's
writer), which OG-MARL, Oryx and any flashbax code read.

The leaves are OG-MARL's: `observations` [1, T, N, O], `actions` ([1, T, N, A] continuous, or
[1, T, N] int32 indices for discrete tasks), `rewards` [1, T, N], `terminals` and `truncations`
[1, T, N] (every agent flagged where the episode ends, as OG-MARL's writers do), `infos.state`
[1, T, S] and, for discrete tasks, `infos.legals` [1, T, N, A]. Quality folders take OG-MARL's
capitalised names (medium_replay -> Medium-Replay). metadata.json names the task, its layout,
the source, the tier's version and our checksum, so the vault says where it came from.

Reading the export back (recipe.data.vault.read_vault) gives the tier's steps bit for bit
(tests/test_vault.py), so `recipe train dataset=<vault>` trains as from the tier.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from recipe.data.store import load_dataset
from recipe.data.vault import write_vault


def vault_quality(quality: str) -> str:
    """OG-MARL's folder name of a quality: expert -> Expert, medium_replay -> Medium-Replay."""
    return "-".join(part.capitalize() for part in quality.split("_"))


def vault_leaves(steps: dict[str, np.ndarray], discrete: bool) -> dict[str, np.ndarray]:
    """A dataset's steps as one batch row of OG-MARL's leaves."""
    n = steps["obs"].shape[1]

    def every_agent(flag: np.ndarray) -> np.ndarray:
        return np.repeat(np.asarray(flag, np.float32)[:, None], n, axis=1)

    actions = steps["actions"].argmax(-1).astype(np.int32) if discrete else np.asarray(steps["actions"], np.float32)
    leaves = {
        "observations": np.asarray(steps["obs"], np.float32),
        "actions": actions,
        "rewards": np.asarray(steps["rewards"], np.float32),
        "terminals": every_agent(steps["terminated"]),
        "truncations": every_agent(steps["truncated"]),
        "infos.state": np.asarray(steps["state"], np.float32),
    }
    if discrete:
        leaves["infos.legals"] = np.asarray(steps["legal"], np.float32)
    return {k: v[None] for k, v in leaves.items()}


def export_vault(dataset: str | Path, out: str | Path, scenario: str = "", quality: str = "") -> Path:
    """Write the dataset folder `dataset` as `out/<scenario>.vlt/<Quality>/` (scenario and quality
    default to its meta.json's task and quality); returns the quality folder. An existing target
    is refused, and a crash leaves nothing half-written (write_vault renames a finished folder)."""
    steps, meta = load_dataset(dataset)
    scenario = scenario or str(meta.get("task") or Path(dataset).parent.name)
    quality = quality or str(meta.get("quality") or Path(dataset).name)
    target = Path(out) / f"{scenario.replace(':', '_')}.vlt" / vault_quality(quality)
    if target.exists():
        raise FileExistsError(f"export: {target} exists; remove it or choose another --vault folder")
    discrete = bool(meta.get("environment", {}).get("discrete", not np.all(steps["legal"])))
    env = meta.get("environment", {})
    return write_vault(
        target,
        vault_leaves(steps, discrete),
        task=scenario,
        layout=str(meta.get("layout", "recipe")),
        source=str(meta.get("source", "marl-recipe")),
        tier=quality,
        dataset_version=meta.get("dataset_version", 1),
        checksum=meta["checksum"],
        environment=env,
        exported_from=str(Path(dataset).resolve()),
    )
