"""The only place where option strings become objects."""

from __future__ import annotations

from typing import assert_never

import torch

from recipe.config import RunConfig
from recipe.decompose.base import Decomposition
from recipe.decompose.centralized import Centralized
from recipe.decompose.decentralized import Decentralized
from recipe.decompose.mix import Mix
from recipe.decompose.vdn import VDN
from recipe.envs.base import EnvSpec
from recipe.value.base import ValueLearning
from recipe.value.iql import IQL
from recipe.value.sarsa import SARSA
from recipe.value.td import TD


def build_decomposition(cfg: RunConfig, spec: EnvSpec) -> Decomposition:
    net = dict(hidden_dim=cfg.hidden_dim, hidden_layers=cfg.hidden_layers, heads=cfg.critic_heads, layernorm=cfg.critic_layernorm)
    match cfg.decomposition:
        case "cen":
            return Centralized(spec, **net)
        case "mix":
            return Mix(spec, **net, embed_dim=cfg.mixer_embed_dim, hypernet_hidden_dim=cfg.hypernet_hidden_dim, frozen=cfg.freeze_mixer)
        case "vdn":
            return VDN(spec, **net)
        case "dec":
            return Decentralized(spec, **net)
        case _:
            assert_never(cfg.decomposition)


def build_value_learning(cfg: RunConfig, critic: Decomposition) -> ValueLearning:
    match cfg.value_learning:
        case "td":
            return TD()
        case "sarsa":
            return SARSA()
        case "iql":
            return IQL(critic, cfg.expectile, cfg.hidden_dim, cfg.hidden_layers, cfg.critic_layernorm)
        case _:
            assert_never(cfg.value_learning)


def normalization_flags(cfg: RunConfig) -> tuple[bool, bool]:
    """(SVN on the critic, remedy on the actor)."""
    match cfg.normalization:
        case "none":
            return False, False
        case "actor":
            return False, True
        case "svn":
            return True, True
        case _:
            assert_never(cfg.normalization)


def resolve_device(name: str) -> torch.device:
    match name:
        case "auto":
            return torch.device("cuda" if torch.cuda.is_available() else "cpu")
        case "cuda":
            if not torch.cuda.is_available():
                raise ValueError("device: 'cuda' was asked for but torch sees no CUDA device; use device=cpu or auto")
            return torch.device("cuda")
        case "cpu":
            return torch.device("cpu")
        case _:
            raise ValueError(f"device: '{name}' is not one of cpu, cuda, auto")
