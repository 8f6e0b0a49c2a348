"""The suite's ROS graph and frame names: the one place they are defined.

Every node, test, example and script imports its topic, service, action and frame names
from here, so that renaming one is a one-line change.

Graph names are relative (no leading ``/``), as ROS 2 recommends: a node resolves them in its
namespace, so ``wam/joint_states`` is ``/wam/joint_states`` for a node in the root namespace
and ``/arm2/wam/joint_states`` in namespace ``/arm2``, and remapping (``-r from:=to``) works as
usual. Only the graph-wide names stay absolute: ``/clock`` and ``/diagnostics``.
"""

from typing import Final

# --- Frames (URDF link/frame names, REP 103: x forward, z up, SI units) -----------------
BASE_FRAME: Final = "wam_base"
LINK_FRAMES: Final = ("wam_link1", "wam_link2", "wam_link3", "wam_link4")
TOOL_PLATE_FRAME: Final = "wam_tool_plate"
SENSOR_FRAME: Final = "jr3_sensor"
PROBE_FRAME: Final = "wam_probe"  # the payload beyond the JR3 sensing reference
TIP_FRAME: Final = "wam_tip"
DUMBBELL_SPHERE_FRAMES: Final = ("wam_dumbbell_sphere1", "wam_dumbbell_sphere2")
JOINT_NAMES: Final = ("wam_j1", "wam_j2", "wam_j3", "wam_j4")

# --- Services ------------------------------------------------------------------------
INTERPOLATE_ORIENTATION_SERVICE: Final = "wam/interpolate_orientation"
PLAN_TRAJECTORY_SERVICE: Final = "wam/plan_trajectory"
CALIBRATE_FORCE_SENSOR_SERVICE: Final = "wam/ft/calibrate"
SIM_RESET_SERVICE: Final = "wam_sim/reset"
SIM_SET_ENVIRONMENT_SERVICE: Final = "wam_sim/set_environment"
SIM_SET_DISTURBANCES_SERVICE: Final = "wam_sim/set_disturbances"
DRIVER_ENABLE_SERVICE: Final = "wam/driver/enable"  # std_srvs/SetBool: motor outputs on/off
DRIVER_EMERGENCY_STOP_SERVICE: Final = "wam/driver/emergency_stop"  # std_srvs/Trigger, latched
# std_msgs/Bool, latched (transient local): whether the driver's motor outputs are enabled
DRIVER_OUTPUTS_ENABLED_TOPIC: Final = "wam/driver/outputs_enabled"

# --- Actions -------------------------------------------------------------------------
EXECUTE_HYBRID_TRAJECTORY_ACTION: Final = "wam/execute_hybrid_trajectory"

# --- Topics: motor-level I/O (ServoToGo card, simulated or real) ------------------------
ENCODER_COUNTS_TOPIC: Final = "wam/motors/encoder_counts"
MOTOR_CURRENT_COMMAND_TOPIC: Final = "wam/motors/current_command"
# --- Topics: joint level ---------------------------------------------------------------
JOINT_STATES_TOPIC: Final = "wam/joint_states"
JOINT_STATES_ESTIMATED_TOPIC: Final = "wam/joint_states_estimated"  # filtered q and q̇ (§C.2)
JOINT_TORQUE_COMMAND_TOPIC: Final = "wam/joint_torque_command"
# wam_interfaces/HybridReference: the controller's reference of each cycle (for recording)
HYBRID_REFERENCE_TOPIC: Final = "wam/hybrid_control/reference"
# --- Topics: force sensor ----------------------------------------------------------------
FT_RAW_TOPIC: Final = "wam/ft/raw"
FT_COMPENSATED_TOPIC: Final = "wam/ft/compensated"
FT_CONTACT_WRENCH_TOPIC: Final = "wam/ft/contact_wrench"  # on the probe, wam_base frame
CLOCK_TOPIC: Final = "/clock"
DIAGNOSTICS_TOPIC: Final = "/diagnostics"  # diagnostic_msgs/DiagnosticArray, graph-wide
HARDWARE_ID: Final = "wam"  # DiagnosticStatus.hardware_id of every node's reports
# --- Topics: simulator ground truth (evaluation only, never used by controllers) ---------
SIM_GROUND_TRUTH_NAMESPACE: Final = "wam_sim/ground_truth"
SIM_GROUND_TRUTH_JOINT_STATES_TOPIC: Final = SIM_GROUND_TRUTH_NAMESPACE + "/joint_states"
SIM_GROUND_TRUTH_JOINT_ACCELERATIONS_TOPIC: Final = (
    SIM_GROUND_TRUTH_NAMESPACE + "/joint_accelerations"
)
SIM_GROUND_TRUTH_CONTACT_WRENCH_PREFIX: Final = SIM_GROUND_TRUTH_NAMESPACE + "/contact_wrench"


SIM_GROUND_TRUTH_CONTACT_IMPULSE_PREFIX: Final = SIM_GROUND_TRUTH_NAMESPACE + "/contact_impulse"


def sim_contact_impulse_topic(index: int) -> str:
    """Ground-truth impact impulse topic of contact ``index`` (published only at impacts)."""
    return f"{SIM_GROUND_TRUTH_CONTACT_IMPULSE_PREFIX}/contact_{index}"


def sim_contact_wrench_topic(index: int) -> str:
    """Ground-truth wrench topic of contact ``index`` (0-based, the ContactModel surface order).

    ROS topic tokens may not start with a digit, so ``…/contact_wrench/contact_<i>``.
    """
    return f"{SIM_GROUND_TRUTH_CONTACT_WRENCH_PREFIX}/contact_{index}"


# --- Robot model and transforms (robot_state_publisher's names) ---------------------------
ROBOT_DESCRIPTION_TOPIC: Final = "robot_description"  # std_msgs/String, latched, the URDF
TF_TOPIC: Final = "/tf"  # graph-wide, like /clock
TF_STATIC_TOPIC: Final = "/tf_static"
