"""One policy spec (policy_node.spec): `--policy TEXT` resolved once, its checkpoint loaded
once, in every command that takes a policy."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from dsg_node.observation import ObservationConfig
from dsgnav_lab.cli import main
from policy_node.explorer import ExplorerPolicy
from policy_node.model import GraphPolicy, ModelConfig
from policy_node.policies import GnnPolicy, save_checkpoint
from policy_node.spec import (
    PRIVILEGED,
    SCRIPTED,
    PolicyKind,
    PolicySpecError,
    named_kind,
    policy_names,
    resolve_policy,
)


@pytest.fixture
def gcn(tmp_path: Path) -> Path:
    torch.manual_seed(0)
    path = tmp_path / "gcn.pt"
    save_checkpoint(
        path, GraphPolicy(ModelConfig()), ObservationConfig(hops=3), {"generator_version": 2}
    )
    return path


def count_loads(monkeypatch, path: Path) -> list[str]:
    """Every torch.load of `path` in this process, from now on."""
    calls: list[str] = []
    real = torch.load

    def counting(f, *a, **k):
        if Path(f).resolve() == path.resolve():
            calls.append(str(f))
        return real(f, *a, **k)

    monkeypatch.setattr(torch, "load", counting)
    return calls


def test_every_name_has_one_kind_and_a_path_is_a_learned_policy(gcn: Path) -> None:
    assert set(policy_names()) == {*SCRIPTED, *PRIVILEGED}
    for name in SCRIPTED:
        spec = resolve_policy(name)
        assert spec.kind is PolicyKind.SCRIPTED and not spec.learned and not spec.privileged
        assert spec.path is None and spec.generator is None and spec.visual == ""
        assert type(spec.make()) is SCRIPTED[name]
    assert resolve_policy("explorer").observation == ExplorerPolicy.observation_config
    assert resolve_policy("random").observation is None  # it takes any observation
    for name in PRIVILEGED:
        assert named_kind(name) is PolicyKind.PRIVILEGED and resolve_policy(name).privileged
    assert named_kind(str(gcn)) is None  # a path: no file is read to say so
    spec = resolve_policy(str(gcn))
    assert spec.kind is PolicyKind.GCN and spec.learned and spec.path == gcn
    assert spec.generator == 2 and spec.observation == ObservationConfig(hops=3)
    assert spec.reads_action_layer and spec.visual == ""


def test_the_policies_of_one_spec_share_its_network(gcn: Path, monkeypatch) -> None:
    loads = count_loads(monkeypatch, gcn)
    spec = resolve_policy(str(gcn))
    a, b = spec.make(), spec.make(greedy=True)
    assert isinstance(a, GnnPolicy) and a is not b and a.model is b.model
    assert (a.greedy, b.greedy) == (False, True)
    assert loads == [str(gcn)]


@pytest.mark.parametrize(
    ("text", "error"),
    [
        ("nosuch", "neither a policy name (random, bump, explorer, frontier, oracle, sweeper)"),
        ("{tmp}", "a directory, not a checkpoint file"),
        ("{tmp}/missing.pt", "neither a policy name"),
        ("{tmp}/bad.pt", "not a readable checkpoint"),
    ],
)
def test_a_bad_policy_is_one_line_naming_the_fix(tmp_path: Path, text: str, error: str) -> None:
    (tmp_path / "bad.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(PolicySpecError, match=error.replace("(", r"\(").replace(")", r"\)")):
        resolve_policy(text.format(tmp=tmp_path))


def test_dsgnav_eval_loads_the_checkpoint_once_for_every_scene(
    gcn: Path, tmp_path: Path, monkeypatch
) -> None:
    """Before the policy spec: once to resolve it, once per scene after the first, and once
    each for its generator and its image input."""
    loads = count_loads(monkeypatch, gcn)
    argv = ["eval", "--policy", str(gcn), "--scenes", "office-1,office-2", "--episodes", "1"]
    assert main([*argv, "--num-envs", "1", "--quiet", "--generator", "2"]) == 0
    assert loads == [str(gcn)]


@pytest.mark.ros
def test_dsgnav_run_opens_the_checkpoint_once_in_the_launcher(
    gcn: Path, tmp_path: Path, monkeypatch, capsys
) -> None:
    """`dsgnav run --policy CKPT`: the launcher reads the file once (policy_node, its own
    process, reads it again); before, it read it three times."""
    loads = count_loads(monkeypatch, gcn)
    out = tmp_path / "r.json"
    argv = ["run", "--policy", str(gcn), "--scene", "office-1", "--json", str(out)]
    assert main(argv) == 0, capsys.readouterr().err
    assert loads == [str(gcn)]
    assert out.is_file()
