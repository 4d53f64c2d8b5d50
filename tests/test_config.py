"""The one typed config system (dataclasses <-> YAML <-> ROS parameters)."""

from __future__ import annotations

from dataclasses import dataclass, field

import pytest

from dsgnav.config import (
    ConfigError,
    Range,
    check_ranges,
    field_range,
    from_dict,
    from_ros_parameters,
    load_yaml,
    ranged,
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


@dataclass
class Ranged:
    rate: float = ranged(0.5, gt=0)
    count: int = ranged(2, ge=1, le=10**10)
    share: float = ranged(0.0, ge=0, le=1)
    cap: float | None = ranged(None, gt=0)
    seeds: list[int] = ranged(default_factory=lambda: [0], ge=0)

    def __post_init__(self) -> None:
        check_ranges(self)


@dataclass
class HasRanged:
    inner: Ranged = field(default_factory=Ranged)


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"rate": -0.001}, "inner.rate: must be > 0, got -0.001"),
        ({"rate": 0}, "inner.rate: must be > 0, got 0"),
        ({"rate": float("nan")}, "inner.rate: must be > 0, got nan"),
        ({"count": 0}, "inner.count: must be in [1, 10^10], got 0"),
        ({"count": 10**30}, "inner.count: must be in [1, 10^10], got 10^30"),
        ({"share": 1.5}, "inner.share: must be in [0, 1], got 1.5"),
        ({"cap": 0.0}, "inner.cap: must be > 0, got 0"),
        ({"seeds": [3, -1]}, "inner.seeds[1]: must be >= 0, got -1"),
    ],
)
def test_a_value_out_of_its_fields_range_names_the_dotted_key(data, message):
    """`ranged` declares a field's range once; `from_dict` checks it where the value is
    parsed (the message names the dotted key), a config built in code by `check_ranges`."""
    with pytest.raises(ConfigError) as e:
        from_dict(HasRanged, {"inner": data})
    assert str(e.value) == message
    with pytest.raises(ValueError) as e:
        Ranged(**data)
    assert str(e.value) == message.removeprefix("inner.")


def test_values_in_range_and_optional_none_pass():
    cfg = from_dict(HasRanged, {"inner": {"rate": 1e9, "count": 10**10, "share": 1, "cap": None}})
    assert cfg.inner.count == 10**10 and cfg.inner.cap is None and cfg.inner.share == 1.0
    assert field_range(Ranged, "share") == Range(ge=0, le=1)
    assert field_range(Ranged, "seeds").describe() == ">= 0"


@pytest.mark.parametrize("text", ["", "\n\n", "# only comments\n# here\n", "{}\n"])
def test_an_empty_config_file_is_refused(tmp_path, text):
    """Before: an empty file (or one of comments) loaded as every default, e.g. the
    default 10^6-step training where a config was meant."""
    p = tmp_path / "c.yaml"
    p.write_text(text)
    with pytest.raises(ConfigError, match=r"c\.yaml: empty config") as e:
        load_yaml(Outer, p)
    assert "\n" not in str(e.value)


def test_a_binary_or_unreadable_config_is_one_config_error(tmp_path):
    (tmp_path / "b.yaml").write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(ConfigError, match="not a text file"):
        load_yaml(Outer, tmp_path / "b.yaml")
    with pytest.raises(ConfigError, match="cannot read the config"):
        load_yaml(Outer, tmp_path)  # a directory


def test_command_line_numbers_use_the_same_ranges():
    """The argparse types of dsgnav_lab.cli.options refuse what the config system would,
    with the same words; argparse names the flag."""
    import argparse

    from dsgnav_lab.cli.options import positive_float, positive_int, seed_int, steps_int

    assert seed_int("0") == 0 and steps_int("10000000000") == 10**10
    assert positive_float("0.5") == 0.5
    for parse, text, message in (
        (seed_int, "-1", "must be in [0, 4294967295], got -1"),
        (steps_int, "1" + "0" * 30, "must be in [1, 10^10], got 10^30"),
        (positive_int, "0", "must be in [1, 10^7], got 0"),
        (positive_int, "2.5", "expected an integer, got '2.5'"),
        (positive_float, "0", "must be > 0, got 0"),
    ):
        with pytest.raises(argparse.ArgumentTypeError) as e:
            parse(text)
        assert str(e.value) == message
