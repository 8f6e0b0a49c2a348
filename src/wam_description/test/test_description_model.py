"""The Pinocchio model against independent DH kinematics, energy and structure checks."""

import numpy as np
import pinocchio as pin
import pytest

from wam_description import names
from wam_description.model import WamModel, shared_model
from wam_description.reference import dh_rows, dh_transform, payload_names, payloads, tool_row
from wam_description.urdf import build_urdf, combine_parts, urdf_path

RNG = np.random.default_rng(20261213)


def random_configurations(model: WamModel, count: int) -> np.ndarray:
    return RNG.uniform(model.lower, model.upper, size=(count, model.nq))


def dh_tool_plate(q: np.ndarray) -> np.ndarray:
    """T_0^tool(q) = A_1 A_2 A_3 A_4 T_tool, straight from the YAML rows."""
    tf = np.eye(4)
    for qi, row in zip(q, dh_rows(), strict=True):
        tf = tf @ dh_transform(row["a"], row["alpha"], row["d"], qi + row["theta_offset"])
    tool = tool_row()
    return tf @ dh_transform(tool["a"], tool["alpha"], tool["d"], tool["theta"])


@pytest.fixture(scope="module", params=payload_names())
def model(request) -> WamModel:
    return WamModel(request.param)


def test_forward_kinematics_matches_dh_at_random_configurations(model):
    for q in random_configurations(model, 200):
        expected = dh_tool_plate(q)
        placement = model.frame_placement(q, names.TOOL_PLATE_FRAME)
        assert np.abs(placement.translation - expected[:3, 3]).max() < 1e-9
        assert np.abs(placement.rotation - expected[:3, :3]).max() < 1e-12


def test_tip_is_probe_offset_along_tool_axis(model):
    spec = payloads()["payloads"][model.payload]
    offset = np.add(payloads()["jr3_sensor"]["offset_from_tool_plate"], spec["tip"])
    for q in random_configurations(model, 20):
        tool = dh_tool_plate(q)
        expected = tool[:3, 3] + tool[:3, :3] @ offset
        assert np.abs(model.frame_position(q, names.TIP_FRAME) - expected).max() < 1e-9


def test_zero_pose_points_straight_up(model):
    q = np.zeros(4)
    assert np.allclose(model.frame_position(q, names.TOOL_PLATE_FRAME), [0, 0, 0.90], atol=1e-12)
    assert np.allclose(model.frame_position(q, names.LINK_FRAMES[3]), [0.045, 0, 0.55], atol=1e-12)


def test_mass_matrix_is_symmetric_positive_definite(model):
    for q in random_configurations(model, 200):
        H = model.mass_matrix(q)
        assert np.array_equal(H, H.T)
        assert np.linalg.eigvalsh(H).min() > 1e-3


def test_mass_matrix_includes_drive_armature(model):
    q = random_configurations(model, 1)[0]
    bare = pin.Model(model.model)
    bare.armature[:] = 0.0
    diff = np.diag(model.mass_matrix(q)) - np.diag(pin.crba(bare, bare.createData(), q))
    assert np.allclose(diff, [0.20517, 0.18884, 0.06691, 0.03462], atol=1e-12)


def test_gravity_is_gradient_of_potential_energy(model):
    eps = 1e-6
    for q in random_configurations(model, 30):
        numeric = np.array(
            [
                (model.potential_energy(q + eps * e) - model.potential_energy(q - eps * e))
                / (2 * eps)
                for e in np.eye(4)
            ]
        )
        assert np.allclose(model.gravity_torque(q), numeric, atol=1e-7)


def test_coriolis_matrix_makes_hdot_minus_2c_skew(model):
    eps = 1e-7
    for q in random_configurations(model, 20):
        v = RNG.uniform(-1, 1, 4)
        h_dot = (model.mass_matrix(q + eps * v) - model.mass_matrix(q - eps * v)) / (2 * eps)
        n = h_dot - 2 * model.coriolis_matrix(q, v)
        assert np.abs(n + n.T).max() < 1e-6
        assert np.allclose(
            model.coriolis_matrix(q, v) @ v + model.gravity_torque(q),
            model.nonlinear_effects(q, v),
            atol=1e-12,
        )


def test_inverse_dynamics_is_h_qdd_plus_nonlinear_effects(model):
    q, v, a = random_configurations(model, 1)[0], RNG.normal(size=4), RNG.normal(size=4)
    expected = model.mass_matrix(q) @ a + model.nonlinear_effects(q, v)
    assert np.allclose(model.inverse_dynamics(q, v, a), expected, atol=1e-12)


def test_frame_jacobian_matches_finite_difference(model):
    eps = 1e-7
    for frame in (names.TIP_FRAME, names.SENSOR_FRAME):
        q = random_configurations(model, 1)[0]
        numeric = np.column_stack(
            [
                (
                    model.frame_position(q + eps * e, frame)
                    - model.frame_position(q - eps * e, frame)
                )
                / (2 * eps)
                for e in np.eye(4)
            ]
        )
        assert np.allclose(model.frame_jacobian(q, frame)[:3], numeric, atol=1e-8)


def test_payload_beyond_sensor_has_thesis_mass_properties():
    """Eqs. C.3.2-C.3.5: m = 0.200 kg, m·CoM = (0, 0, 0.00405) kg·m in the sensor frame."""
    for name in payload_names():
        mass, com, inertia = combine_parts(payloads()["payloads"][name]["parts"])
        assert mass == pytest.approx(0.200, abs=1e-12)
        assert np.allclose(mass * com, [0, 0, 0.00405], atol=1e-12)
        assert np.linalg.eigvalsh(inertia).min() > 0


def test_dumbbell_has_sphere_frames_and_pawn_does_not():
    dumbbell, pawn = shared_model("dumbbell"), shared_model("pawn")
    for frame in names.DUMBBELL_SPHERE_FRAMES:
        dumbbell.frame_id(frame)
        with pytest.raises(ValueError, match="unknown frame"):
            pawn.frame_id(frame)


def test_committed_urdf_files_are_up_to_date():
    for name in payload_names():
        assert urdf_path(name).read_text() == build_urdf(name), "run generate_urdf"


def test_unknown_payload_is_rejected():
    with pytest.raises(ValueError, match="unknown payload"):
        shared_model("hammer")
