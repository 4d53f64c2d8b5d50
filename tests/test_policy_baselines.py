"""Scripted baselines on the one Policy interface (policy_node.baselines)."""

from __future__ import annotations

import numpy as np
import pytest

from dsgnav.actions import Action
from policy_node.baselines import BumpConfig, BumpPolicy, Policy, RandomPolicy
from policy_node.spec import PolicySpecError, resolve_policy


def test_random_policy_uses_only_the_given_rng() -> None:
    """Same seed, same actions; all three actions occur about equally often."""
    p = resolve_policy("random").make()
    assert isinstance(p, Policy) and isinstance(p, RandomPolicy)
    p.reset(0)
    a = [p.act(None, np.random.default_rng(5)) for _ in range(3)]
    assert len(set(a)) == 1
    rng = np.random.default_rng(7)
    acts = np.array([p.act(None, rng) for _ in range(3000)])
    counts = np.bincount(acts, minlength=3)
    assert counts.min() > 900


def test_bump_goes_forward_then_turns_one_way_after_a_collision() -> None:
    """Forward until a bump, then k turns of one random direction, then forward again."""
    cfg = BumpConfig(min_turns=3, max_turns=6)
    p = BumpPolicy(cfg)
    rng = np.random.default_rng(0)
    directions = set()
    for episode in range(20):
        p.reset(episode)
        assert [p.act(None, rng, collided=False) for _ in range(5)] == [Action.FORWARD] * 5
        seq = [p.act(None, rng, collided=True)]
        # two more bumps while turning (ignored), then free space
        seq += [p.act(None, rng, collided=i < 2) for i in range(10)]
        turns = seq[: seq.index(Action.FORWARD)] if Action.FORWARD in seq else seq
        assert cfg.min_turns <= len(turns) <= cfg.max_turns
        assert len(set(turns)) == 1 and turns[0] in (Action.TURN_LEFT, Action.TURN_RIGHT)
        directions.add(turns[0])
    assert directions == {Action.TURN_LEFT, Action.TURN_RIGHT}


def test_bump_reset_clears_a_pending_turn() -> None:
    """A new episode starts by going forward even if the last one ended mid-turn."""
    p = BumpPolicy()
    rng = np.random.default_rng(1)
    p.act(None, rng, collided=True)
    p.reset(1)
    assert p.act(None, rng) == Action.FORWARD


def test_unknown_baseline_and_bad_config() -> None:
    """Unknown names and impossible turn ranges are refused with a clear message."""
    with pytest.raises(PolicySpecError, match="neither a policy name"):
        resolve_policy("explorer2")
    with pytest.raises(ValueError, match="min_turns"):
        BumpConfig(min_turns=5, max_turns=2)


def test_gnn_policy_samples_its_distribution_with_the_drivers_rng() -> None:
    """Sampling follows softmax(logits), replays per seed; greedy takes the argmax."""
    import torch

    from dsgnav_lab.synthetic import synthetic_observation
    from policy_node.model import GraphPolicy
    from policy_node.policies import GnnPolicy

    model = GraphPolicy()
    with torch.no_grad():  # a policy whose distribution is fixed: [0.2, 0.5, 0.3]
        model.actor.weight.zero_()
        model.actor.bias.copy_(torch.log(torch.tensor([0.2, 0.5, 0.3])))
    obs = synthetic_observation(np.random.default_rng(0))
    p = GnnPolicy(model)
    assert isinstance(p, Policy)
    acts = [p.act(obs, np.random.default_rng(s)) for s in range(3000)]
    freq = np.bincount(acts, minlength=3) / len(acts)
    np.testing.assert_allclose(freq, [0.2, 0.5, 0.3], atol=0.03)
    assert p.act(obs, np.random.default_rng(9)) == p.act(obs, np.random.default_rng(9))
    assert GnnPolicy(model, greedy=True).act(obs, np.random.default_rng(0)) == 1
