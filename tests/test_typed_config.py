"""rope_planning.typed_config: the one nested, typed settings mechanism of the model and planner configs."""

from dataclasses import dataclass, field

import pytest

from rope_planning.models.config import ConfigError, config_from_dict
from rope_planning.planning.config import PlannerConfig
from rope_planning.typed_config import Wording, from_dict, leaf_paths, section_types, to_dict


@dataclass(frozen=True)
class Inner:
    rate: float = 0.5
    sizes: list[int] = field(default_factory=lambda: [2, 3])
    label: str | None = None

    def __post_init__(self) -> None:
        if not 0 <= self.rate <= 1:
            raise ConfigError(f"rate must be in [0, 1], got {self.rate}")


@dataclass(frozen=True)
class Outer:
    flag: bool = False
    count: int = 1
    inner: Inner = field(default_factory=Inner)


def test_nested_mapping_round_trips_over_the_defaults():
    built = from_dict(Outer, {"count": 4, "inner": {"rate": 1, "label": "x"}})
    assert built == Outer(count=4, inner=Inner(rate=1, label="x"))
    assert to_dict(built) == {"flag": False, "count": 4, "inner": {"rate": 1, "sizes": [2, 3], "label": "x"}}
    assert from_dict(Outer, to_dict(built)) == built
    assert from_dict(Outer, {"inner": None}) == Outer()  # an empty section: the base's
    base = Outer(inner=Inner(rate=0.25))
    assert from_dict(Outer, {"inner": {"label": "y"}}, base) == Outer(inner=Inner(rate=0.25, label="y"))
    assert leaf_paths(Outer) == ("flag", "count", "inner.rate", "inner.sizes", "inner.label")
    assert section_types(Outer) == {"inner": Inner}


@pytest.mark.parametrize("data, message", [
    ({"cuont": 1}, "unknown config config key(s): cuont"),
    ({"inner": {"rte": 1}}, "unknown inner config key(s): rte"),
    ({"inner": [1]}, "config section 'inner' must be a mapping"),
    ({"count": True}, "config count must be int, got True"),
    ({"flag": 1}, "config flag must be bool, got 1"),
    ({"inner": {"rate": float("inf")}}, "config inner.rate must be float, got inf"),
    ({"inner": {"sizes": [1, 2.5]}}, "config inner.sizes must be list[int], got [1, 2.5]"),
    ({"inner": {"label": 3}}, "config inner.label must be str | None, got 3"),
    ({"inner": {"rate": 2}}, "rate must be in [0, 1], got 2"),  # the class's own range check
    ({"inner": {"label": "x" * 10_000}}, None),
])
def test_each_bad_setting_is_one_line_naming_it(data, message):
    if message is None:  # a long value that fits its type is taken as it is
        assert from_dict(Outer, data).inner.label == "x" * 10_000
        return
    with pytest.raises(ConfigError) as e:
        from_dict(Outer, data)
    assert str(e.value) == message


def test_a_wording_names_a_family_and_previews_values():
    words = Wording(top="toy", unknown="unknown toy setting(s): {paths} (known in {section}: {known})",
                    wrong_type="toy setting {path} must be {type}, got {value}", float_name="a finite number")
    with pytest.raises(ConfigError, match=r"^unknown toy setting\(s\): inner.a, inner.b \(known in inner: rate, "
                                          r"sizes, label\)$"):
        from_dict(Outer, {"inner": {"b": 1, "a": 2}}, wording=words)
    with pytest.raises(ConfigError) as e:
        from_dict(Outer, {"inner": {"rate": list(range(100_000))}}, wording=words)
    assert str(e.value) == "toy setting inner.rate must be a finite number, got [0, 1, 2, 3, 4, ...]"


def test_models_and_planner_share_the_mechanism():
    """Both read through typed_config: the same type rules, the same one-line refusals."""
    assert config_from_dict({"kind": "dynamics", "train": {"lr": 3e-4}}, "dynamics").train.lr == 3e-4
    assert config_from_dict({"kind": "classifier"}, "classifier").train.val_fraction == 0.2  # the class's base
    with pytest.raises(ConfigError, match=r"^config train.lr must be float, got 'fast'$"):
        config_from_dict({"train": {"lr": "fast"}}, "dynamics")
    with pytest.raises(ConfigError, match=r"^unknown dynamics config key\(s\): hiden$"):
        config_from_dict({"hiden": [1]}, "dynamics")
    with pytest.raises(ConfigError, match=r"^planner setting trial.max_replans must be int, got 2.5$"):
        PlannerConfig.from_dict({"trial": {"max_replans": 2.5}})
