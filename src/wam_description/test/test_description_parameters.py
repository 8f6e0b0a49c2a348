"""Parameter defaults from YAML, and rejection counting."""

import pytest

from wam_description.parameters import declare_defaults, node_defaults
from wam_description.rejections import InputError, RejectionCounter

YAML = """
demo_node:
  ros__parameters:
    rate: 1000.0
    mode: lockstep
    gains:
      kp: [1.0, 2.0]
"""


class FakeNode:
    def __init__(self, overrides):
        self.overrides = overrides

    def declare_parameter(self, name, value):
        class Param:
            pass

        param = Param()
        param.value = self.overrides.get(name, value)
        return param


def test_nested_parameters_are_flattened(tmp_path):
    path = tmp_path / "p.yaml"
    path.write_text(YAML)
    assert node_defaults("demo", "demo_node", path) == {
        "rate": 1000.0,
        "mode": "lockstep",
        "gains.kp": [1.0, 2.0],
    }


def test_missing_node_section_names_the_file(tmp_path):
    path = tmp_path / "p.yaml"
    path.write_text(YAML)
    with pytest.raises(KeyError, match="other_node"):
        node_defaults("demo", "other_node", path)


def test_declare_defaults_returns_values_in_effect(monkeypatch, tmp_path):
    path = tmp_path / "p.yaml"
    path.write_text(YAML)
    monkeypatch.setattr("wam_description.parameters.config_path", lambda package: path)
    values = declare_defaults(FakeNode({"rate": 500.0}), "demo", "demo_node")
    assert values["rate"] == 500.0
    assert values["mode"] == "lockstep"


def test_rejection_counter_counts_per_kind():
    counter = RejectionCounter()
    counter.count("times")
    counter.count("times")
    counter.count("chart")
    assert counter.total == 3
    assert counter.as_dict() == {"times": 2, "chart": 1}
    assert ("rejected.times", "2") in counter.diagnostic_values()


def test_out_of_range_parameter_is_rejected_by_name(monkeypatch, tmp_path):
    path = tmp_path / "p.yaml"
    path.write_text(YAML)
    monkeypatch.setattr("wam_description.parameters.config_path", lambda package: path)
    with pytest.raises(InputError, match=r"parameter rate: -1.0 outside \[0.0, None\]"):
        declare_defaults(FakeNode({"rate": -1.0}), "demo", "demo_node", {"rate": (0.0, None)})
    with pytest.raises(InputError, match=r"parameter gains\.kp"):
        declare_defaults(FakeNode({}), "demo", "demo_node", {"gains.kp": (0.0, 1.5)})
