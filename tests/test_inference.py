"""The GCN's numpy forward for acting (policy_node.inference) against the torch module."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from dsg_node.observation import ObservationConfig
from dsgnav.config import replace
from dsgnav_lab.env import EnvConfig, ObjectSearchEnv, ObjectSearchVectorEnv
from dsgnav_lab.ppo import PPOConfig
from dsgnav_lab.privileged import PRIVILEGED_SIZE
from dsgnav_lab.rollout import RolloutBuffer, RolloutCollector
from policy_node.inference import GcnInference, inverse_cdf, log_prob_of, softmax
from policy_node.model import GraphPolicy, ModelConfig
from sim_node.sim import SimConfig

SIM = SimConfig(sensors=(), generator=2)
# every observation kind and model option the fast path must follow
KINDS = {
    "pruned": (ObservationConfig(), ModelConfig()),
    "unpruned": (ObservationConfig(prune=False), ModelConfig()),
    "onehot_unit": (
        ObservationConfig(),
        ModelConfig(class_encoding="onehot", feature_scaling="unit"),
    ),
    "onehot_raw": (ObservationConfig(), ModelConfig(class_encoding="onehot")),
    "unit_only": (ObservationConfig(), ModelConfig(feature_scaling="unit")),
    "no_action_layer": (
        ObservationConfig(no_action_layer=True),
        ModelConfig(readout="mean_pool", class_encoding="onehot", feature_scaling="unit"),
    ),
    "four_layers": (ObservationConfig(hops=4), ModelConfig(gcn_layers=4, gcn_channels=32)),
    "no_hierarchy": (ObservationConfig(no_hierarchy=True), ModelConfig(mlp_hidden=(64,))),
    "privileged_critic": (
        ObservationConfig(),
        ModelConfig(feature_scaling="unit", critic_privileged=PRIVILEGED_SIZE),
    ),
    # the committed model's (configs/dsgnav_gcn.yaml): two room-memory columns, unscaled
    "room_memory_revealed": (
        ObservationConfig(reveal_neighbours=True, room_memory=True),
        ModelConfig(class_encoding="onehot", feature_scaling="unit", in_features=12),
    ),
}


def recorded(obs_cfg: ObservationConfig, steps: int = 30) -> list[list]:
    """Observations of three environments over a few random steps (office-5, gen-3000)."""
    out = []
    rng = np.random.default_rng(0)
    for scene, seed in (("office-5", 0), ("gen-3000", 1), ("office-2", 2)):
        env = ObjectSearchEnv(EnvConfig(scenes=(scene,), sim=SIM, observation=obs_cfg))
        obs, _ = env.reset(seed=seed)
        for _ in range(steps):
            out.append(obs)
            obs, *_ = env.step(int(rng.integers(3)))
    return [out[i : i + 8] for i in range(0, len(out), 8)]


def torch_forward(
    model: GraphPolicy, obs: list, privileged: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    with torch.inference_mode():
        hidden = model.hidden(model.collate(obs))
        priv = None if privileged is None else torch.from_numpy(privileged)
        return model.actor(hidden).numpy(), model.value_head(hidden, priv).reshape(-1).numpy()


@pytest.mark.parametrize("kind", list(KINDS))
def test_logits_and_values_equal_the_torch_forward(kind: str) -> None:
    obs_cfg, model_cfg = KINDS[kind]
    torch.manual_seed(0)
    model = GraphPolicy(model_cfg).eval()
    with torch.no_grad():  # a trained network's scale, not the heads' small init
        model.actor.weight.mul_(100.0)
    fast = GcnInference(model)
    batches = recorded(obs_cfg)
    if kind == "unpruned":
        assert fast.collate(batches[0]).layers is not None  # the plan over whole graphs
    seen = []
    k = model_cfg.critic_privileged
    rng = np.random.default_rng(7)
    for obs in [*batches, batches[0][:1]]:
        logits, values = fast.decide(obs)
        seen.append(logits)
        want_logits, want_values = torch_forward(model, obs)
        np.testing.assert_allclose(logits, want_logits, rtol=0, atol=1e-5)
        np.testing.assert_allclose(values, want_values, rtol=0, atol=1e-5)
        assert logits.dtype == values.dtype == np.float32
        if k:  # the asymmetric critic's value with its privileged inputs, as torch's
            priv = rng.uniform(0, 1, (len(obs), k)).astype(np.float32)
            p_logits, p_values = fast.forward(fast.collate(obs), priv)
            want_logits, want_values = torch_forward(model, obs, priv)
            np.testing.assert_allclose(p_values, want_values, rtol=0, atol=1e-5)
            np.testing.assert_array_equal(p_logits, logits)  # the actor reads none of it
            assert np.abs(p_values - values).max() > 1e-3
    assert np.ptp(np.concatenate(seen), axis=0).max() > 1e-3  # the observations differ


def test_every_weight_is_copied_and_read() -> None:
    """Each tensor of the state dict, changed in the module and loaded, changes the fast
    path's output exactly as it changes torch's (a weight not copied, or not read, fails)."""
    torch.manual_seed(1)
    model = GraphPolicy(ModelConfig(class_encoding="onehot", feature_scaling="unit")).eval()
    fast = GcnInference(model)
    obs = recorded(ObservationConfig(), steps=8)[0]
    before = fast.decide(obs)
    for name, p in model.state_dict().items():
        with torch.no_grad():
            p.add_(0.5 * torch.randn_like(p))
        stale = fast.decide(obs)
        np.testing.assert_array_equal(stale[0], before[0])  # nothing read from the module...
        fast.load(model)  # ...until loaded
        logits, values = fast.decide(obs)
        want_logits, want_values = torch_forward(model, obs)
        moved = np.abs(logits - before[0]).max() + np.abs(values - before[1]).max()
        assert moved > 1e-4, f"{name}: changing it changed nothing"
        np.testing.assert_allclose(logits, want_logits, rtol=1e-5, atol=1e-4, err_msg=name)
        np.testing.assert_allclose(values, want_values, rtol=1e-5, atol=1e-4, err_msg=name)
        before = (logits, values)
    with pytest.raises(ValueError, match="another config"):
        fast.load(GraphPolicy(ModelConfig(gcn_channels=32)))


def test_probabilities_match_torch() -> None:
    logits = np.random.default_rng(0).normal(0, 5, (6, 3)).astype(np.float32)
    t = torch.from_numpy(logits)
    np.testing.assert_allclose(softmax(logits), torch.softmax(t, -1).numpy(), atol=1e-7)
    want = torch.distributions.Categorical(logits=t).logits.numpy()
    for a in range(3):  # every action's log-probability, as the collector stores it
        actions = np.full(len(logits), a, np.int64)
        np.testing.assert_allclose(log_prob_of(logits, actions), want[:, a], atol=1e-6)


def test_the_sampler_draws_by_the_inverse_cdf_rule() -> None:
    """`inverse_cdf` (the one sampler of both paths) is the float64 rule written with
    numpy, draw for draw on 10^5 rows (near-ties included), and `log_prob_of` is torch's
    Categorical log-probability of the drawn action."""
    rng = np.random.default_rng(3)
    logits = rng.normal(0, 4, (100_000, 3)).astype(np.float32)
    logits[:1000, 1] = logits[:1000, 0]  # ties
    u = rng.random(100_000)
    z = logits.astype(np.float64)
    p = np.exp(z - z.max(axis=1, keepdims=True))
    cdf = np.cumsum(p / p.sum(axis=1, keepdims=True), axis=1)
    want = np.minimum((cdf <= (u * cdf[:, -1])[:, None]).sum(axis=1), 2)
    got = inverse_cdf(logits, u)
    np.testing.assert_array_equal(got, want)
    assert np.bincount(got).min() > 10_000  # every action drawn
    ref = torch.distributions.Categorical(logits=torch.from_numpy(logits))
    np.testing.assert_allclose(
        log_prob_of(logits, got), ref.log_prob(torch.from_numpy(got)).numpy(), atol=1e-6
    )


@pytest.mark.parametrize("privileged", [0, PRIVILEGED_SIZE])
def test_the_collector_acts_the_same_with_and_without_the_fast_path(privileged: int) -> None:
    """The same environments, seed and action generators: the same actions, and the
    torch path's log-probabilities and values to float rounding (an asymmetric critic's
    values too, with the privileged inputs the collector stores)."""
    cfg = PPOConfig(num_envs=4, batch_size=4 * 24, minibatch_size=32, seed=3)
    # an asymmetric critic's run truncates episodes: the bootstrap reads final_privileged
    sim = replace(SIM, max_steps=20) if privileged else SIM
    env_cfg = EnvConfig(scenes=("office-5", "gen-3000"), sim=sim)
    torch.manual_seed(2)
    model = GraphPolicy(
        ModelConfig(class_encoding="onehot", feature_scaling="unit", critic_privileged=privileged)
    )
    with torch.no_grad():
        model.actor.weight.mul_(100.0)  # decisive policies: a flip would show
    buffers = []
    for fast in (True, False):
        collector = RolloutCollector(ObjectSearchVectorEnv(4, env_cfg), model, model.collate, cfg)
        assert (collector.fast is not None) is True
        if not fast:
            collector.fast = None
        buffer = RolloutBuffer(cfg.rollout_steps, cfg.num_envs)
        collector.collect(buffer)
        buffers.append(buffer)
    a, b = buffers
    np.testing.assert_array_equal(a.actions, b.actions)
    assert len(np.unique(a.actions)) == 3
    np.testing.assert_allclose(a.logprobs, b.logprobs, atol=1e-5)
    np.testing.assert_allclose(a.values, b.values, atol=1e-5)
    np.testing.assert_allclose(a.advantages, b.advantages, atol=1e-4)
    assert (a.privileged is None) == (not privileged)
    if privileged:
        np.testing.assert_array_equal(a.privileged, b.privileged)
        np.testing.assert_allclose(a.rewards, b.rewards, atol=1e-5)  # truncation bootstraps


def test_the_learner_update_is_the_one_of_collating_each_minibatch() -> None:
    """`ppo_update` gathers its minibatches from the batch packed once (`GraphPolicy.pack`):
    the same batches as `collate` of each minibatch's observations, so one update on a
    fixed batch leaves the same weights (and statistics) as the old path, bit for bit."""
    import copy

    from dsgnav_lab.ppo import make_optimizer, ppo_update
    from policy_node.gcn import batch_graphs

    cfg = PPOConfig(num_envs=4, batch_size=4 * 32, minibatch_size=48, update_epochs=2, seed=5)
    env_cfg = EnvConfig(scenes=("office-5", "gen-3000"), sim=SIM)
    torch.manual_seed(4)
    model = GraphPolicy(ModelConfig(class_encoding="onehot", feature_scaling="unit"))
    collector = RolloutCollector(ObjectSearchVectorEnv(4, env_cfg), model, model.collate, cfg)
    buffer = RolloutBuffer(cfg.rollout_steps, cfg.num_envs)
    collector.collect(buffer)
    packed = model.pack(buffer.flat_obs())
    picks = np.random.default_rng(0).permutation(cfg.batch_size)[:48]
    a, b = packed.batch(picks), batch_graphs([buffer.flat_obs()[i] for i in picks])
    assert torch.equal(a.x, b.x) and torch.equal(a.action_rows, b.action_rows)
    for la, lb in zip([a.full, *a.layers], [b.full, *b.layers], strict=True):
        assert la.shape == lb.shape and all(map(np.array_equal, la.csr, lb.csr))
    results, packs = [], []
    for packed_path in (True, False):
        m = copy.deepcopy(model)
        pack = m.pack
        m.pack = lambda obs, pack=pack, p=packed_path: packs.append(p) or pack(obs)
        collate = m.collate if packed_path else (lambda obs, m=m: m.collate(obs))  # as before
        stats = ppo_update(
            m, make_optimizer(m, 1e-3), buffer, cfg, collate, np.random.default_rng(1)
        )
        results.append((m.state_dict(), stats))
    assert packs == [True]  # the first update gathered its minibatches, the second collated
    (w_packed, s_packed), (w_plain, s_plain) = results
    assert s_packed == s_plain
    for k in w_plain:
        assert torch.equal(w_packed[k], w_plain[k]), k
    assert not torch.equal(w_plain["actor.weight"], model.state_dict()["actor.weight"])
