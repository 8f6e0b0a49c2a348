"""Parameter defaults from YAML, Specs, LiveParameters, and rejection counting."""

from types import SimpleNamespace

import pytest

from wam_description.parameters import LiveParameters, Spec, node_defaults
from wam_description.rejections import InputError, RejectionCounter

YAML = """
demo_node:
  ros__parameters:
    rate: 1000.0
    mode: lockstep
    gains:
      kp: [1.0, 2.0]
"""
SPECS = {
    "rate": Spec("Loop rate (Hz).", low=0.0),
    "mode": Spec("Timing.", choices=("lockstep", "real_time"), read_only=True),
    "gains.kp": Spec("Gains.", low=0.0, high=1.5),
}


class FakeNode:
    """The part of rclpy.node.Node that LiveParameters uses, with command-line overrides."""

    def __init__(self, overrides):
        self.overrides = overrides
        self.descriptors = {}
        self.pre_set = self.on_set = None
        self.logged = []

    def declare_parameter(self, name, value):
        return SimpleNamespace(value=self.overrides.get(name, value))

    def describe_parameter(self, name):
        return SimpleNamespace(type=3)

    def set_descriptor(self, name, descriptor):
        self.descriptors[name] = descriptor

    def add_pre_set_parameters_callback(self, callback):
        self.pre_set = callback

    def add_on_set_parameters_callback(self, callback):
        self.on_set = callback

    def get_logger(self):
        return SimpleNamespace(info=self.logged.append, warning=self.logged.append)

    def set(self, **values):
        """What rclpy does on set_parameters: pre-set hook, then the on-set callback."""
        parameters = [SimpleNamespace(name=k, value=v) for k, v in values.items()]
        return self.on_set(self.pre_set(parameters))


@pytest.fixture
def demo_yaml(monkeypatch, tmp_path):
    path = tmp_path / "p.yaml"
    path.write_text(YAML)
    monkeypatch.setattr("wam_description.parameters.config_path", lambda package: path)
    return path


def test_nested_parameters_are_flattened(demo_yaml):
    assert node_defaults("demo", "demo_node", demo_yaml) == {
        "rate": 1000.0,
        "mode": "lockstep",
        "gains.kp": [1.0, 2.0],
    }


def test_missing_node_section_names_the_file(demo_yaml):
    with pytest.raises(KeyError, match="other_node"):
        node_defaults("demo", "other_node", demo_yaml)


def test_values_in_effect_and_descriptors(demo_yaml):
    applied = []
    node = FakeNode({"rate": 500.0, "gains.kp": [1.0]})
    params = LiveParameters(node, "demo", "demo_node", SPECS, applied.append)
    assert params["rate"] == 500.0 and params["mode"] == "lockstep"
    assert applied == [params.values]
    kp = node.descriptors["gains.kp"]
    assert kp.description == "Gains." and kp.additional_constraints == "every value in [0.0, 1.5]"
    assert node.descriptors["mode"].read_only
    assert node.descriptors["rate"].floating_point_range == []  # one-sided: text only
    assert "one of ['lockstep', 'real_time']" in node.descriptors["mode"].additional_constraints


def test_specs_and_yaml_must_name_the_same_parameters(demo_yaml):
    with pytest.raises(KeyError, match=r"without a Spec \['rate'\].*yaml \['x'\]"):
        specs = {k: v for k, v in SPECS.items() if k != "rate"} | {"x": Spec("?")}
        LiveParameters(FakeNode({}), "demo", "demo_node", specs)


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"rate": -1.0}, r"parameter rate: -1.0 outside \[0.0, None\]"),
        ({"gains.kp": [1.0, 2.0]}, r"parameter gains\.kp"),
        ({"mode": "fast"}, r"parameter mode: 'fast' is not one of"),
        ({"rate": float("nan")}, r"parameter rate: nan is not finite"),
    ],
)
def test_bad_start_up_values_raise_input_error(demo_yaml, overrides, message):
    specs = SPECS | {"gains.kp": Spec("Gains.", low=0.0, high=1.5)}
    with pytest.raises(InputError, match=message):
        LiveParameters(FakeNode({"gains.kp": [1.0]} | overrides), "demo", "demo_node", specs)


def test_live_changes_are_checked_applied_or_refused_and_counted(demo_yaml):
    applied, counter = [], RejectionCounter()

    def apply(values):
        if values["rate"] > 5000.0:
            raise InputError("parameter rate: above the card's 5 kHz")
        applied.append(values)

    node = FakeNode({"gains.kp": [1.0]})
    params = LiveParameters(node, "demo", "demo_node", SPECS, apply, counter)
    assert node.set(rate=2000.0).successful and params["rate"] == 2000.0
    assert applied[-1]["rate"] == 2000.0
    for bad in ({"rate": 9000.0}, {"rate": -1.0}, {"rate": "fast"}, {"gains.kp": [2.0]}):
        result = node.set(**bad)
        assert not result.successful and "parameter" in result.reason
    assert params["rate"] == 2000.0 and params["gains.kp"] == [1.0]
    assert counter.as_dict() == {"parameter": 4}
    assert node.set(use_sim_time=True).successful  # not ours: left to rclpy


def test_rejection_counter_counts_per_kind():
    counter = RejectionCounter()
    counter.count("times")
    counter.count("times")
    counter.count("chart")
    assert counter.total == 3
    assert counter.as_dict() == {"times": 2, "chart": 1}
    assert ("rejected.times", "2") in counter.diagnostic_values()


def test_arrays_arrive_as_array_array_from_set_parameters(demo_yaml):
    import array

    node = FakeNode({"gains.kp": [1.0]})
    params = LiveParameters(node, "demo", "demo_node", SPECS)
    assert node.set(**{"gains.kp": array.array("d", [0.5, 1.0])}).successful
    assert params["gains.kp"] == [0.5, 1.0] and isinstance(params["gains.kp"], list)
    assert not node.set(**{"gains.kp": array.array("d", [9.0])}).successful
    assert not node.set(**{"gains.kp": array.array("q", [1])}).successful  # ints, not floats
