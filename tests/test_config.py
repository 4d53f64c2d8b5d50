"""The one typed config system (dataclasses <-> YAML <-> ROS parameters)."""

from __future__ import annotations

from dataclasses import dataclass, field

import pytest

from dsgnav.config import (
    ConfigError,
    from_dict,
    from_ros_parameters,
    load_yaml,
    ros_parameters,
    save_yaml,
    to_dict,
)


@dataclass
class Inner:
    fov_deg: float = 90.0
    max_range: float | None = None
    hops: int = 3


@dataclass
class Outer:
    name: str = "x"
    flag: bool = False
    sizes: tuple[int, ...] = (1, 2)
    inner: Inner = field(default_factory=Inner)


def test_yaml_round_trip(tmp_path):
    """A config saved to YAML loads back equal, partial files keep defaults."""
    cfg = Outer(name="y", flag=True, sizes=(3,), inner=Inner(fov_deg=60.0, max_range=5.0))
    save_yaml(cfg, tmp_path / "c.yaml")
    assert load_yaml(Outer, tmp_path / "c.yaml") == cfg
    (tmp_path / "p.yaml").write_text("inner:\n  hops: 2\n")
    assert load_yaml(Outer, tmp_path / "p.yaml") == Outer(inner=Inner(hops=2))


@pytest.mark.parametrize(
    "data, key",
    [
        ({"nmae": "typo"}, "nmae"),
        ({"flag": "yes"}, "flag"),
        ({"inner": {"hops": 2.5}}, "inner.hops"),
        ({"inner": {"fov": 1}}, "inner.fov"),
        ({"sizes": "abc"}, "sizes"),
    ],
)
def test_bad_values_name_the_key(data, key):
    """Unknown keys and wrong types are errors that name the key."""
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        from_dict(Outer, data)


def test_missing_and_invalid_files(tmp_path):
    """Missing files and non-mapping YAML give a ConfigError naming the file."""
    with pytest.raises(ConfigError, match="no such config file"):
        load_yaml(Outer, tmp_path / "nope.yaml")
    (tmp_path / "list.yaml").write_text("- 1\n- 2\n")
    with pytest.raises(ConfigError, match="mapping"):
        load_yaml(Outer, tmp_path / "list.yaml")


def test_ros_parameter_mapping():
    """Nested fields flatten to dotted ROS parameters and come back typed, None included."""
    cfg = Outer(inner=Inner(max_range=None))
    params = ros_parameters(cfg)
    assert params["inner.fov_deg"] == 90.0 and params["sizes"] == [1, 2]
    assert params["inner.max_range"] != params["inner.max_range"]  # None -> NaN
    assert from_ros_parameters(Outer, params) == cfg
    params["inner.max_range"] = 4.0
    params["flag"] = True
    back = from_ros_parameters(Outer, params)
    assert back.inner.max_range == 4.0 and back.flag is True
    assert to_dict(back)["inner"]["max_range"] == 4.0


def test_ros_parameters_declared_on_a_real_node():
    """declare_ros_parameters reads overrides given as ROS arguments on a real rclpy node."""
    import rclpy

    from dsgnav.config import declare_ros_parameters

    ctx = rclpy.Context()
    rclpy.init(context=ctx, args=["x", "--ros-args", "-p", "inner.hops:=5", "-p", "flag:=true"])
    try:
        node = rclpy.create_node("cfg_test", context=ctx)
        cfg = declare_ros_parameters(node, Outer())
        assert cfg.inner.hops == 5 and cfg.flag is True and cfg.inner.fov_deg == 90.0
        node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)


def test_train_config_chooses_the_office_generator(tmp_path):
    """`env: {sim: {generator: N}}` in a train config picks the office generator version
    (default: the current one); an unknown version is one ConfigError naming the key."""
    from dsgnav_lab.train_config import TrainConfig
    from sim_node.layout import GENERATOR_VERSION

    p = tmp_path / "c.yaml"
    p.write_text("env: {scenes: [office-5], sim: {generator: 1}}\n")
    assert load_yaml(TrainConfig, p).env.sim.generator == 1
    assert TrainConfig().env.sim.generator == GENERATOR_VERSION
    p.write_text("env: {sim: {generator: 9}}\n")
    with pytest.raises(ConfigError, match=r"env\.sim: generator version 9 is unknown") as e:
        load_yaml(TrainConfig, p)
    assert "\n" not in str(e.value)
