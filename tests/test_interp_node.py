"""interp_node over DDS: a valid Galileo request, and each kind of malformed request."""

from __future__ import annotations

import math

import numpy as np
import pytest
from geometry_msgs.msg import Quaternion, Vector3
from scipy.spatial.transform import Rotation

from wam_description.names import INTERPOLATE_ORIENTATION_SERVICE
from wam_interfaces.srv import InterpolateOrientation

S2 = math.sqrt(2) / 2
GALILEO = np.array(
    [np.eye(3), [[S2, 0, S2], [0, 1, 0], [-S2, 0, S2]], [[0, -1, 0], [1, 0, 0], [0, 0, 1]]]
)


def galileo_request(**changes) -> InterpolateOrientation.Request:
    request = InterpolateOrientation.Request()
    request.orientations = [
        Quaternion(x=x, y=y, z=z, w=w) for x, y, z, w in Rotation.from_matrix(GALILEO).as_quat()
    ]
    request.times = [0.0, 0.5, 1.0]
    request.initial_angular_velocity = Vector3(x=5.0)
    request.final_angular_velocity = Vector3(z=5.0)
    request.chart = ""
    request.sample_times = [0.0, 0.25, 0.5, 1.0]
    for name, value in changes.items():
        setattr(request, name, value)
    return request


def scaled(q: Quaternion, factor: float) -> Quaternion:
    return Quaternion(x=q.x * factor, y=q.y * factor, z=q.z * factor, w=q.w * factor)


def malformed_requests() -> list[tuple[str, InterpolateOrientation.Request, str]]:
    base = galileo_request()
    q = list(base.orientations)
    return [
        ("one keyframe", galileo_request(orientations=q[:1], times=[0.0]), "orientations:"),
        ("length mismatch", galileo_request(times=[0.0, 1.0]), "times: 2 times for 3"),
        ("times not increasing", galileo_request(times=[0.0, 0.5, 0.5]), "times: not strictly"),
        ("nan time", galileo_request(times=[0.0, math.nan, 1.0]), "times[1]: not a finite"),
        ("inf velocity", galileo_request(final_angular_velocity=Vector3(x=math.inf)),
         "final_angular_velocity[0]: not a finite"),
        ("nan quaternion", galileo_request(orientations=[q[0], Quaternion(x=math.nan), q[2]]),
         "orientations[1]: not finite"),
        ("non-unit quaternion", galileo_request(orientations=[q[0], scaled(q[1], 0.5), q[2]]),
         "orientations[1]: quaternion norm 0.5"),
        ("sample outside", galileo_request(sample_times=[0.2, 1.5]), "sample_times[1]: 1.5"),
        ("nan sample", galileo_request(sample_times=[math.nan]), "sample_times[0]: not a finite"),
        ("unknown chart", galileo_request(chart="cayley"), "chart: unknown 'cayley'"),
        ("outside exp chart", galileo_request(
            orientations=[q[0], q[2], Quaternion(x=1.0, w=0.0)], times=[0.0, 0.5, 1.0]),
         "orientations: rotations: last keyframe"),
        ("outside GS chart", galileo_request(
            orientations=[q[0], Quaternion(z=math.sin(1.25), w=math.cos(1.25)), q[0]],
            chart="gram_schmidt"), "orientations: rotations[1]"),
    ]  # fmt: skip


@pytest.fixture
def interp_node(start_node):
    return start_node("wam_interp", "interp_node")


def as_array(vectors) -> np.ndarray:
    return np.array([[v.x, v.y, v.z] for v in vectors])


def test_valid_and_malformed_requests(interp_node, service_caller):
    for chart in ("", "gram_schmidt"):
        reply = service_caller(
            InterpolateOrientation, INTERPOLATE_ORIENTATION_SERVICE, galileo_request(chart=chart)
        )
        assert reply.success, reply.message
        R = Rotation.from_quat([[q.x, q.y, q.z, q.w] for q in reply.orientations]).as_matrix()
        np.testing.assert_allclose(R[[0, 2, 3]], GALILEO, atol=1e-9)
        w = as_array(reply.angular_velocities)
        np.testing.assert_allclose(w[0], [5, 0, 0], atol=1e-9)
        np.testing.assert_allclose(w[-1], [0, 0, 5], atol=1e-9)
        assert len(reply.angular_accelerations) == 4
        assert reply.angular_acceleration_cost > 0.0

    # A near-unit quaternion is normalised, not rejected.
    q = list(galileo_request().orientations)
    nearly = galileo_request(orientations=[q[0], scaled(q[1], 1.001), q[2]])
    reply = service_caller(InterpolateOrientation, INTERPOLATE_ORIENTATION_SERVICE, nearly)
    assert reply.success, reply.message

    cases = malformed_requests()
    for label, request, expected in cases:
        reply = service_caller(InterpolateOrientation, INTERPOLATE_ORIENTATION_SERVICE, request)
        assert not reply.success, label
        assert expected in reply.message, f"{label}: {reply.message}"

    reply = service_caller(
        InterpolateOrientation, INTERPOLATE_ORIENTATION_SERVICE, galileo_request()
    )
    assert reply.success, "node keeps serving after rejections"
    assert interp_node.alive()
    assert interp_node.output().count("rejected request") == len(cases)


def test_out_of_range_parameter_stops_the_node_with_one_line(start_node):
    node = start_node(
        "wam_interp", "interp_node", "--ros-args", "-p", "quaternion_norm_tolerance:=-1.0"
    )
    assert node.process.wait(120) == 2
    assert "error: parameter quaternion_norm_tolerance: -1.0 outside [0.0, 0.5]" in node.output()
    assert "Traceback" not in node.output()


def test_live_parameters_take_effect_or_are_refused(interp_node, service_caller, parameters):
    three_samples = galileo_request(sample_times=[0.0, 0.5, 1.0])
    call = lambda request: service_caller(  # noqa: E731
        InterpolateOrientation, INTERPOLATE_ORIENTATION_SERVICE, request
    )
    assert call(three_samples).success
    (result,) = parameters.set("interp_node", max_sample_times=2)
    assert result.successful, result.reason
    reply = call(three_samples)
    assert not reply.success and "exceed max_sample_times=2" in reply.message

    (result,) = parameters.set("interp_node", quaternion_norm_tolerance=-1.0)
    assert not result.successful
    assert "quaternion_norm_tolerance" in result.reason and "-1.0" in result.reason
    (result,) = parameters.set("interp_node", max_sample_times="many")
    assert not result.successful  # wrong type
    q = list(galileo_request().orientations)
    nearly_unit = galileo_request(
        orientations=[q[0], scaled(q[1], 1.001), q[2]], sample_times=[0.5]
    )
    assert call(nearly_unit).success  # the refused tolerance did not take effect

    (descriptor,) = parameters.describe("interp_node", "quaternion_norm_tolerance")
    assert "normalised" in descriptor.description
    assert descriptor.floating_point_range[0].from_value == 0.0
    assert descriptor.floating_point_range[0].to_value == 0.5
    assert interp_node.output().count("refused parameter change") == 2


def test_namespaces_do_not_collide_and_remaps_are_obeyed(start_node, ros_node, namespace):
    from wam_description.node_support import call_service

    start_node("wam_interp", "interp_node", "--ros-args", "-r", "__ns:=" + namespace + "/a")
    remapped = start_node(
        "wam_interp",
        "interp_node",
        "--ros-args",
        "-r",
        "__ns:=" + namespace + "/b",
        "-r",
        f"{INTERPOLATE_ORIENTATION_SERVICE}:=orientation_service",
        "-p",
        "max_sample_times:=2",
    )
    one_sample = galileo_request(sample_times=[0.5])
    three = galileo_request(sample_times=[0.0, 0.5, 1.0])
    a = f"a/{INTERPOLATE_ORIENTATION_SERVICE}"
    b = "b/orientation_service"
    call = lambda name, r: call_service(ros_node, InterpolateOrientation, name, r, 30.0)  # noqa: E731
    assert call(a, three).success  # node a: default max_sample_times
    assert call(b, one_sample).success
    assert not call(b, three).success  # node b, reached by its remapped name only
    assert ros_node.count_services(f"{namespace}/b/{INTERPOLATE_ORIENTATION_SERVICE}") == 0
    assert f"serves: {namespace}/b/orientation_service" in remapped.output()
