"""Packed runs: each member's results equal the same run trained alone, members are isolated (a
NaN in one leaves the others unchanged), and only runs that share a computation graph pack."""

import math

import pytest
import torch

from recipe.agent import Agent
from recipe.config import RunConfig
from recipe.packed import PackedAgent, pack_key, sample_members, train_packed
from recipe.train import train
from tests.conftest import CONTINUOUS, random_data, tiny_config, without_timings


def _quick(**overrides) -> RunConfig:
    base = dict(task="two_step_game", num_updates=60, log_every=20, eval_every=30, hidden_dim=32, hidden_layers=2, device="cpu")
    return RunConfig(**{**base, **overrides})


def _assert_same_run(packed, alone) -> None:
    """Bit for bit: every row a packed member logs is the row of its run alone (recipe.flat)."""
    assert packed.status == alone.status, (packed.status, alone.status, packed.error)
    assert [r["step"] for r in packed.rows] == [r["step"] for r in alone.rows]
    for p, a in zip(without_timings(packed.rows), without_timings(alone.rows), strict=True):
        assert p.keys() == a.keys()
        for key in p:
            if isinstance(a[key], float) and math.isnan(a[key]):
                assert math.isnan(p[key]), key
            else:
                assert p[key] == a[key], (p["step"], key, p[key], a[key])
    assert packed.provenance == alone.provenance


@pytest.mark.parametrize(
    "axes",
    [
        dict(decomposition="mix", value_learning="td", extraction="brac"),
        dict(decomposition="vdn", value_learning="iql", extraction="awr"),
        dict(decomposition="dec", value_learning="sarsa", extraction="awr", normalization="none"),
        dict(decomposition="cen", value_learning="iql", extraction="brac"),
        dict(decomposition="lin", value_learning="omiga", extraction="omiga"),  # a target V of its own
        dict(decomposition="mix", value_learning="omiga", extraction="omiga", omiga_grad_clip=0.05),  # clipped per member
    ],
    ids=["mix-td-brac", "vdn-iql-awr", "dec-sarsa-awr", "cen-iql-brac", "lin-omiga-omiga", "mix-omiga-clipped"],
)
def test_a_packed_member_equals_the_run_trained_alone(axes):
    configs = [_quick(**axes, seed=s, alpha=a, expectile=e) for s, a, e in [(0, 1.0, 0.7), (1, 3.0, 0.9), (5, 0.3, 0.6)]]
    packed = train_packed(configs)
    assert [r.config for r in packed] == configs
    for result, cfg in zip(packed, configs, strict=True):
        alone = train(cfg)
        _assert_same_run(result, alone)
        assert result.summary()["run_id"] == alone.summary()["run_id"] and result.pack_size == 3
        # the member's agent view holds its own final parameters
        for (name, p), q in zip(result.agent.named_parameters(), alone.agent.parameters(), strict=True):
            assert torch.equal(p, q), name


# Every decomposition, value learning and packing extraction, on the discrete two-step game and on
# continuous simple_spread (its Gaussian actor): 3,000 updates, where drift of the last bits used to
# show (q_tot_mean 18% apart mid-run, issue 38) before recipe.flat and nets.batched_linear.
LONG = [
    ("two_step_game", dict(decomposition="mix", value_learning="td", extraction="brac")),
    ("two_step_game", dict(decomposition="cen", value_learning="sarsa", extraction="brac")),
    ("two_step_game", dict(decomposition="vdn", value_learning="iql", extraction="awr")),
    ("two_step_game", dict(decomposition="dec", value_learning="iql", extraction="awr", normalization="none")),
    ("two_step_game", dict(decomposition="lin", value_learning="omiga", extraction="omiga")),
    ("two_step_game", dict(decomposition="mix", value_learning="omiga", extraction="omiga", omiga_grad_clip=0.05)),
    ("simple_spread", dict(decomposition="mix", value_learning="iql", extraction="awr")),
    ("simple_spread", dict(decomposition="vdn", value_learning="td", extraction="brac")),
]


@pytest.mark.slow
@pytest.mark.parametrize("task, axes", LONG, ids=[f"{t}-{a['decomposition']}-{a['value_learning']}-{a['extraction']}" for t, a in LONG])
def test_a_packed_member_is_its_run_alone_bit_for_bit_over_3000_updates(task, axes):
    extra = dict(dataset_size=3000) if task != "two_step_game" else {}
    common = dict(task=task, num_updates=3000, log_every=100, eval_every=1500, **extra, **axes)
    configs = [_quick(**common, seed=s, alpha=a, expectile=e) for s, a, e in [(0, 1.0, 0.7), (3, 3.0, 0.9)]]
    packed = train_packed(configs)
    _assert_same_run(packed[1], train(configs[1]))


def test_a_diverging_member_ends_alone_and_leaves_the_others_unchanged():
    # alpha = 1e38 overflows BRAC's gradient to inf on the first update: that member's Adam state and
    # parameters turn NaN, it diverges at the first log step and leaves the pack; the others go on.
    configs = [_quick(seed=0), _quick(seed=1, alpha=1e38), _quick(seed=2, alpha=0.5)]
    packed = train_packed(configs)
    assert [r.status for r in packed] == ["ok", "diverged", "ok"]
    bad = packed[1]
    assert len(bad.rows) == 1 and bad.rows[0]["step"] == 20 and not math.isfinite(bad.rows[0]["grad_norm"])
    _assert_same_run(bad, train(configs[1]))
    for k in (0, 2):
        _assert_same_run(packed[k], train(configs[k]))


def test_an_interrupted_pack_resumes_from_its_checkpoint_to_the_rows_of_one_left_alone(tmp_path):
    # Member 1 diverges at update 20, before the checkpoint at 30: the resumed pack must keep it out.
    ckpt = dict(checkpoint_every=30, checkpoint_dir=str(tmp_path))
    configs = [_quick(seed=0, **ckpt), _quick(seed=1, alpha=1e38, **ckpt), _quick(seed=2, alpha=0.5, **ckpt)]
    assert len({pack_key(c) for c in configs}) == 1 and pack_key(configs[0])[0] != "alone"  # checkpoints pack
    first = train_packed(configs, stop_at=30)
    assert [r.status for r in first] == ["interrupted", "diverged", "interrupted"]
    assert [r["step"] for r in first[0].rows] == [20, 30]  # stopped at the checkpoint, after its row
    (folder,) = tmp_path.glob("pack-*")
    # one file per member, so that a study's checkpoint stays small enough to commit
    assert sorted(f.name for f in folder.iterdir()) == ["000000030-0.pt", "000000030-1.pt", "000000030-2.pt"]
    saved = folder / "000000030-0.pt"
    payload = torch.load(saved, weights_only=True)
    true_loss, payload["member"]["rows"][0]["loss"] = payload["member"]["rows"][0]["loss"], -123.0
    torch.save(payload, saved)
    (folder / "000000040-0.pt").write_bytes(saved.read_bytes())  # a generation cut short is passed over
    resumed = train_packed(configs)
    assert resumed[0].rows[0]["loss"] == -123.0  # its first rows came from the checkpoint: resumed, not restarted
    resumed[0].rows[0]["loss"] = true_loss
    assert not folder.exists()  # finished: the rows hold it
    for result, alone in zip(resumed, train_packed(configs), strict=True):
        _assert_same_run(result, alone)
        for p, q in zip(result.agent.parameters(), alone.agent.parameters(), strict=True):
            torch.testing.assert_close(p, q, rtol=0, atol=0)  # the same process and kernels: bit for bit
    assert [r.status for r in resumed] == ["ok", "diverged", "ok"]


def test_checkpoints_keep_the_optimizer_state_per_tensor_as_before_flat_buffers(tmp_path):
    # Studies in flight when recipe.flat landed hold per-tensor Adam states, and a pack's checkpoint
    # splits by member: checkpoints keep that layout (one entry per trainable tensor, in its shape).
    cfg = _quick(checkpoint_every=30, checkpoint_dir=str(tmp_path), num_updates=90)
    straight = train(cfg.model_copy(update={"checkpoint_dir": ""}))
    assert train(cfg, stop_at=30).status == "interrupted"
    (saved,) = tmp_path.glob("*.pt")
    state = torch.load(saved, weights_only=True)["optimizer"]["state"]
    trainable = straight.agent.trainable
    assert sorted(state) == list(range(len(trainable)))
    assert all(state[i]["exp_avg"].shape == p.shape for i, p in enumerate(trainable))
    _assert_same_run(train(cfg), straight)


def test_a_nan_in_one_member_does_not_reach_the_others_parameters():
    spec = CONTINUOUS
    data = random_data(spec)

    def packed_after_updates(poison: bool) -> PackedAgent:
        agents = []
        for seed in range(3):
            torch.manual_seed(seed)
            agents.append(Agent(tiny_config(seed=seed, value_learning="iql", extraction="brac"), spec))
        packed = PackedAgent(agents)
        gens = [torch.Generator().manual_seed(s) for s in range(3)]
        if poison:  # through member 1's own view: writes its slice of the stacked parameters
            with torch.no_grad():
                agents[1].critic.utilities.net.weights[0].fill_(float("nan"))
        for _ in range(3):
            metrics = packed.update(sample_members(data, gens, 4, 5))
        assert math.isnan(metrics["loss"][1]) == poison and torch.isfinite(metrics["loss"][[0, 2]]).all()
        return packed

    clean, poisoned = packed_after_updates(False), packed_after_updates(True)
    for name, p in poisoned.params.items():
        assert torch.equal(p[0], clean.params[name][0]) and torch.equal(p[2], clean.params[name][2]), name
    assert any(torch.isnan(p[1]).any() for p in poisoned.params.values())


def test_members_sample_their_own_streams_like_runs_alone():
    data = random_data(CONTINUOUS)
    stacked = sample_members(data, [torch.Generator().manual_seed(s) for s in (3, 4)], 4, 5)
    for k, seed in enumerate((3, 4)):
        alone = data.sample(4, 5, torch.Generator().manual_seed(seed))
        for field, a, b in zip(alone._fields, alone, stacked, strict=True):
            assert torch.equal(b[k], a), field


def test_only_runs_that_share_a_graph_share_a_pack_key():
    base = RunConfig(task="two_step_game")
    assert pack_key(base) == pack_key(base.model_copy(update={"seed": 3, "alpha": 2.0, "expectile": 0.9}))
    changes = ({"hidden_dim": 2 * base.hidden_dim}, {"decomposition": "vdn"}, {"lr": 2 * base.lr}, {"compile": True}, {"num_updates": 7})
    for change in changes:
        assert pack_key(base) != pack_key(base.model_copy(update=change)), change
    online = RunConfig(task="two_step_game", mode="online")
    assert pack_key(online) != pack_key(online.model_copy(update={"seed": 1}))  # trains alone
    with pytest.raises(ValueError, match="differ in more than"):
        train_packed([base, base.model_copy(update={"hidden_dim": 2 * base.hidden_dim})])


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
@pytest.mark.parametrize("cuda_graphs", [False, True], ids=["eager", "cuda-graphs"])
def test_on_a_gpu_a_packed_member_equals_the_run_trained_alone(cuda_graphs):
    configs = [_quick(device="cuda", cuda_graphs=cuda_graphs, seed=s, alpha=a) for s, a in [(0, 1.0), (1, 3.0)]]
    for result, cfg in zip(train_packed(configs), configs, strict=True):
        _assert_same_run(result, train(cfg.model_copy(update={"cuda_graphs": False})))


def test_a_resume_keeps_a_checkpointed_pack_whatever_pack_says_now(tmp_path):
    # Fault 9 of issue 41 (and issue 38's "a resume never changes a run's pack"): a pack checkpoint is
    # keyed by its members, so resuming with another pack restarted them from 0 while status said
    # "resumes at 30". The driver now packs them as they were, and they resume.
    from jobs.driver import make_packs

    ckpt = dict(checkpoint_every=30, checkpoint_dir=str(tmp_path), num_updates=90)
    configs = [_quick(seed=s, **ckpt) for s in range(3)]
    assert [r.status for r in train_packed(configs[:2], stop_at=30)] == ["interrupted", "interrupted"]
    for pack in (1, 3, "auto"):
        packs = make_packs(configs, pack, cores=1)
        assert [c.run_id() for c in configs[:2]] in [[c.run_id() for c in p] for p in packs], pack
        if pack in (1, 3):  # the third run as `pack` says (auto: as this machine measures)
            assert sorted(len(p) for p in packs) == [1, 2]
    resumed = train_packed(configs[:2])
    assert all(r.resumed_from == 30 and r.status == "ok" for r in resumed)
    for result, cfg in zip(resumed, configs[:2], strict=True):
        _assert_same_run(result, train(cfg.model_copy(update={"checkpoint_dir": ""})))
