"""The GCN policy on real observations of the simulator and the scene-graph builder."""

from __future__ import annotations

import numpy as np
import pytest
import torch

pytest.importorskip("sim_node.sim")
pytest.importorskip("dsg_node.observation")


@pytest.fixture(scope="module")
def office_obs():
    from dsgnav_lab.bench.policy import office_observations

    return office_observations(12, "office-1", seed=3)


def test_real_observations_fit_the_policy(office_obs) -> None:
    """Builder output is symmetric, pruned as the contract says, and matches PyG on the full."""
    from torch_geometric.data import Batch

    from dsgnav_lab.bench.policy import PygPolicy, to_pyg
    from policy_node.gcn import is_symmetric
    from policy_node.model import GraphPolicy

    full, pruned = office_obs
    assert all(is_symmetric(o) for o in full + pruned)
    assert all(o.pruned and o.num_action_nodes == 8 for o in pruned)
    assert all(o.features.shape[1] == 10 and not np.isnan(o.features).any() for o in full)
    torch.manual_seed(0)
    ours = GraphPolicy()
    pyg = PygPolicy(ours)
    with torch.no_grad():
        b = ours.collate(pruned)
        pb = Batch.from_data_list(to_pyg(full))
        diff = ours.action_embeddings(b) - pyg.node_embeddings(pb)[pyg.action_rows(pb)]
    assert float(diff.abs().max()) < 1e-5
    from policy_node.policies import GnnPolicy

    assert GnnPolicy(ours).act(pruned[0], np.random.default_rng(0)) in (0, 1, 2)
