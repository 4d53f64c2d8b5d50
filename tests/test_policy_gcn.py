"""The batched sparse GCN and the paper's network (policy_node.gcn, policy_node.model)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from dsgnav_lab.synthetic import prune_k_hop, synthetic_observations
from policy_node.gcn import batch_graphs
from policy_node.model import GraphPolicy, ModelConfig


def _dense(obs) -> np.ndarray:
    """Dense adjacency A[i, j] = w for edge j -> i."""
    n = obs.features.shape[0]
    a = np.zeros((n, n), np.float32)
    np.add.at(a, (obs.edge_index[1], obs.edge_index[0]), obs.edge_weight)
    return a


def test_batch_is_block_diagonal_with_offsets() -> None:
    """Batching three graphs gives their adjacencies on the diagonal and shifted action rows."""
    obs = synthetic_observations(3, seed=1)
    b = batch_graphs(obs, readout_layers=None)
    sizes = [o.features.shape[0] for o in obs]
    dense = b.adj.to_dense().numpy()
    off = 0
    for o, n in zip(obs, sizes, strict=True):
        np.testing.assert_array_equal(dense[off : off + n, off : off + n], _dense(o))
        assert dense[off : off + n].sum() == pytest.approx(
            dense[off : off + n, off : off + n].sum()
        )
        off += n
    starts = np.cumsum([0] + sizes[:-1])
    np.testing.assert_array_equal(
        b.action_rows.numpy(), (starts[:, None] + np.arange(8)).reshape(-1)
    )
    np.testing.assert_array_equal(b.node_graph.numpy(), np.repeat(np.arange(3), sizes))
    np.testing.assert_array_equal(
        b.x.numpy(), np.nan_to_num(np.concatenate([o.features for o in obs]), nan=0.0)
    )


def test_synthetic_coefficients_are_gcn_norm() -> None:
    """Synthetic edge weights equal torch_geometric's gcn_norm with self loops."""
    from torch_geometric.nn.conv.gcn_conv import gcn_norm

    o = synthetic_observations(1, seed=2)[0]
    ei, w = gcn_norm(torch.from_numpy(o.edge_index), None, o.features.shape[0], add_self_loops=True)
    ref = {(int(s), int(t)): float(x) for s, t, x in zip(ei[0], ei[1], w, strict=True)}
    triples = zip(*o.edge_index, o.edge_weight, strict=True)
    ours = {(int(s), int(t)): float(x) for s, t, x in triples}
    assert ours.keys() == ref.keys()
    assert max(abs(ours[k] - ref[k]) for k in ref) < 1e-6


def test_pruned_action_embeddings_match_pyg_full() -> None:
    """Ours on 3-hop-pruned graphs equals PyG GCNConv on the full graphs to 1e-5."""
    from torch_geometric.data import Batch

    from dsgnav_lab.bench.policy import PygPolicy, to_pyg

    torch.manual_seed(0)
    full = synthetic_observations(16, seed=3)
    pruned = [prune_k_hop(o, 3) for o in full]
    assert sum(o.features.shape[0] for o in pruned) < sum(o.features.shape[0] for o in full)
    ours = GraphPolicy()
    pyg = PygPolicy(ours)
    with torch.no_grad():
        b = ours.collate(pruned)
        pb = Batch.from_data_list(to_pyg(full))
        diff = (ours.action_embeddings(b) - pyg.node_embeddings(pb)[pyg.action_rows(pb)]).abs()
        assert float(diff.max()) < 1e-5
        assert float((ours.logits(b) - pyg(pb)[0]).abs().max()) < 1e-5


def test_receptive_field_plan_gives_same_values_and_gradients() -> None:
    """The per-layer row plan changes neither outputs nor parameter gradients."""
    torch.manual_seed(1)
    obs = synthetic_observations(6, seed=4)
    model = GraphPolicy()
    planned = batch_graphs(obs, readout_layers=3)
    plain = batch_graphs(obs, readout_layers=None)
    assert planned.layers is not None and plain.layers is None
    assert planned.layers[-1].adj.shape[0] == 6 * 8
    grads = []
    for b in (planned, plain):
        model.zero_grad()
        _, logp, ent, value = model.get_action_and_value(b, torch.ones(6, dtype=torch.long))
        (logp.sum() + ent.sum() + value.square().sum()).backward()
        grads.append([p.grad.clone() for p in model.gcn.parameters()])
    for g1, g2 in zip(*grads, strict=True):
        torch.testing.assert_close(g1, g2, rtol=1e-4, atol=1e-6)


def test_sparse_backward_matches_dense_autograd() -> None:
    """Gradients through our CSR product equal those of a dense adjacency matmul."""
    torch.manual_seed(2)
    obs = synthetic_observations(3, seed=5)
    model = GraphPolicy()
    b = batch_graphs(obs, readout_layers=None)
    dense = b.adj.to_dense()
    h = model.node_embeddings(b)[b.action_rows]
    h.square().sum().backward()
    ours = [p.grad.clone() for p in model.gcn.parameters()]
    model.zero_grad()
    x = b.x
    for layer in model.gcn:
        x = torch.relu(dense @ x @ layer.lin.weight.t() + layer.bias)
    x[b.action_rows].square().sum().backward()
    for g1, p in zip(ours, model.gcn.parameters(), strict=True):
        torch.testing.assert_close(g1, p.grad, rtol=1e-4, atol=1e-5)


def test_nan_features_become_zero() -> None:
    """NULL features given as NaN cannot poison the network's outputs."""
    o = synthetic_observations(1, seed=6)[0]
    assert np.isnan(o.features).any()
    model = GraphPolicy()
    with torch.no_grad():
        assert torch.isfinite(model.logits(model.collate([o]))).all()


def test_mean_pool_readout_for_no_action_layer() -> None:
    """Without action nodes the readout averages each graph's node embeddings."""
    obs = synthetic_observations(4, seed=7, action_layer=False)
    assert all(o.num_action_nodes == 0 for o in obs)
    model = GraphPolicy(ModelConfig(readout="mean_pool"))
    b = model.collate(obs)
    with torch.no_grad():
        h = model.node_embeddings(b)
        pooled = model.readout(b)
    sizes = [o.features.shape[0] for o in obs]
    ref = torch.stack([c.mean(0) for c in torch.split(h, sizes)])
    torch.testing.assert_close(pooled, ref)
    action, logp, ent, value = model.get_action_and_value(b)
    assert action.shape == (4,) and value.shape == (4, 1)
    with pytest.raises(ValueError, match="action nodes"):
        GraphPolicy().readout(b)


def test_agent_api_and_init() -> None:
    """CleanRL API shapes; given actions are scored; heads initialised with std 0.01 / 1."""
    torch.manual_seed(3)
    model = GraphPolicy()
    b = model.collate(synthetic_observations(5, seed=8))
    action, logp, ent, value = model.get_action_and_value(b)
    assert action.shape == logp.shape == ent.shape == (5,) and value.shape == (5, 1)
    given = torch.tensor([0, 1, 2, 0, 1])
    _, logp2, _, _ = model.get_action_and_value(b, given)
    ref = torch.log_softmax(model.logits(b), 1).gather(1, given[:, None]).squeeze(1)
    torch.testing.assert_close(logp2, ref)
    torch.testing.assert_close(model.get_value(b), value)
    sv_actor = torch.linalg.svdvals(model.actor.weight.detach())
    sv_critic = torch.linalg.svdvals(model.critic.weight.detach())
    torch.testing.assert_close(sv_actor, torch.full((3,), 0.01))
    torch.testing.assert_close(sv_critic, torch.ones(1))
    assert model.readout_mlp[0].in_features == 8 * 64
    assert [m.out_features for m in model.readout_mlp if hasattr(m, "out_features")] == [512, 512]


def test_prune_keeps_exactly_the_k_hop_field() -> None:
    """Pruning keeps the action nodes first and every node within 3 hops, nothing else."""
    import scipy.sparse as sp
    from scipy.sparse.csgraph import shortest_path

    o = synthetic_observations(1, seed=9)[0]
    p = prune_k_hop(o, 3)
    n = o.features.shape[0]
    a = sp.coo_matrix(
        (np.ones(o.edge_index.shape[1]), (o.edge_index[0], o.edge_index[1])), shape=(n, n)
    )
    d = shortest_path(a, unweighted=True, indices=np.arange(8)).min(0)
    assert p.features.shape[0] == int((d <= 3).sum())
    assert (p.node_layer[:8] == 0).all() and p.pruned
    np.testing.assert_array_equal(p.features, o.features[d <= 3])


def test_model_config_uses_the_config_system() -> None:
    """ModelConfig loads from a dict (strictly) and refuses impossible shapes."""
    from dsgnav.config import ConfigError, from_dict, to_dict

    cfg = from_dict(ModelConfig, {"readout": "mean_pool", "mlp_hidden": [256, 128]})
    assert cfg.mlp_hidden == (256, 128) and from_dict(ModelConfig, to_dict(cfg)) == cfg
    with pytest.raises(ConfigError, match="readout"):
        from_dict(ModelConfig, {"readout": "sum"})
    with pytest.raises(ConfigError, match="num_action_nodes"):
        from_dict(ModelConfig, {"num_action_nodes": 0})
    assert GraphPolicy(cfg).readout_mlp[0].in_features == 64


def test_onehot_class_encoding_feeds_one_input_per_class(tmp_path) -> None:
    """`class_encoding: onehot`: the class id becomes one input per class (NULL: none),
    the other nine features pass unchanged, the planned and the plain batch still agree,
    and a checkpoint keeps the encoding."""
    from dsg_node.observation import F_CLASS, ObservationConfig
    from policy_node.model import NUM_NODE_CLASSES
    from policy_node.policies import load_checkpoint, save_checkpoint

    torch.manual_seed(3)
    obs = synthetic_observations(5, seed=2)
    model = GraphPolicy(ModelConfig(class_encoding="onehot"))
    assert model.gcn[0].lin.in_features == 9 + NUM_NODE_CLASSES
    x = torch.tensor([[0.5] * 7 + [3.0, 1.0, 0.2], [0.5] * 7 + [-1.0, 0.0, 0.2]])
    enc = model.encode(x)
    assert enc.shape == (2, 9 + NUM_NODE_CLASSES)
    torch.testing.assert_close(enc[:, :9], torch.cat([x[:, :F_CLASS], x[:, F_CLASS + 1 :]], 1))
    assert enc[0, 9:].tolist() == [1.0 if k == 3 else 0.0 for k in range(NUM_NODE_CLASSES)]
    assert enc[1, 9:].sum() == 0  # NULL class: no input set
    with torch.no_grad():
        planned = model.logits(batch_graphs(obs, readout_layers=3))
        plain = model.logits(batch_graphs(obs, readout_layers=None))
    torch.testing.assert_close(planned, plain, rtol=1e-4, atol=1e-6)
    save_checkpoint(tmp_path / "p.pt", model, ObservationConfig())
    back = load_checkpoint(tmp_path / "p.pt")
    assert back.model.config.class_encoding == "onehot"
    with torch.no_grad():
        torch.testing.assert_close(back.model.logits(back.model.collate(obs)), planned)
    with pytest.raises(ValueError, match="class_encoding"):
        ModelConfig(class_encoding="embedding")  # type: ignore[arg-type]
