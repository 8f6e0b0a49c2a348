"""``run_task``: the main job — a compliant-motion task on the simulated WAM, end to end.

Starts the node set of ``config/system.yaml`` (each node in its own process, from its
installed executable, as ``ros2 launch wam_bringup sim.launch.py`` would) and
``bag_recorder``, then, through the nodes' services and actions as a user's script would:

1. enables the driver's outputs (``wam/driver/enable``);
2. calibrates the JR3 (``wam/ft/calibrate``) while the controller moves the arm slowly
   through the calibration poses in free motion;
3. moves the arm to the task's start, sets the scenario's environment in the simulator and
   seats the probe on the surface (a free-motion goal pressing it lightly, so the contact
   goal starts at rest in contact);
4. plans the joint paths with the tip on the surface (``wam/plan_trajectory``) — §4.4 plane
   (default) and Example 2.3 sphere — or solves Eq. 4.5.1 on the two walls (§4.5);
5. executes the hybrid goal with its desired contact forces
   (``wam/execute_hybrid_trajectory``), showing progress;
6. leaves contact, stops every process (SIGINT, by PID) and writes the run folder: the
   rosbag2 bag, ``summary.json``, the figures (:mod:`wam_bringup.analysis`), and prints the
   summary table. Ctrl-C stops the processes too and still analyses what was recorded.

Usage: ``run_task [--scenario plane|plane_stretched|sphere|walls|transition] [--duration S]
[--law LAW] [--timing-mode lockstep|real_time] [--disturbances none|thesis|all]
[--layout single|loop|separate] [--realtime-priority N] [--cpu-latency-us US]
[--calibration run|skip|exact] [--sim-param NAME:=VALUE ...] [--driver-param NAME:=VALUE ...]
[--output-dir DIR]``. In real time the loop runs while a CPU latency request is held
(:mod:`wam_bringup.cpu_latency`; ``--cpu-latency-us -1``: none).
``transition`` approaches the plane in free motion, regulates force and leaves (the peak
contact force is reported);
``plane_stretched`` is the plane task with the arm stretched out (ill-conditioned H).
"""

from __future__ import annotations

import argparse
import json
import threading
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import rclpy
import yaml
from builtin_interfaces.msg import Duration
from geometry_msgs.msg import Point, Vector3, Wrench
from rclpy.action import ActionClient
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from wam_bringup import analysis, scenarios
from wam_bringup.cpu_latency import CpuLatencyRequest, bound_option, request_for
from wam_bringup.launcher import realtime_prefix, start_processes, stop_processes
from wam_bringup.recorder_node import ALL_SUBSCRIBED
from wam_bringup.system import (
    NodeLaunch,
    cpu_latency_us,
    default_layout,
    layouts,
    node_set,
    processes,
    recorder_launch,
)
from wam_bringup.task import Segment, min_jerk_segment, pose_tour
from wam_description import names
from wam_description.node_process import NodeProcess
from wam_description.node_support import (
    ServiceCallError,
    call_service,
    poll_until_done,
    run_script,
    seconds,
)
from wam_drivers import calibration_file
from wam_drivers.gravity_compensation import PayloadCalibration
from wam_drivers.jr3_node import CALIBRATION_LOADED, NO_CALIBRATION
from wam_drivers.poses import CALIBRATION_POSES
from wam_interfaces.action import ExecuteHybridTrajectory
from wam_interfaces.msg import ContactModel
from wam_interfaces.srv import (
    CalibrateForceSensor,
    PlanConstrainedTrajectory,
    SetDisturbances,
    SetEnvironment,
)
from wam_sim.sensors import exact_calibration

STARTUP_TIMEOUT = 60.0  # s for every node to come up
CALL_TIMEOUT = 60.0  # s per service call (planning included)
IDEMPOTENT_ATTEMPTS = 3  # tries of a call that may be repeated (see call_service)
MIN_REAL_TIME_FACTOR = 0.02  # wall-clock limits of robot-time work assume at least this speed
# --calibration other than "run": how the step is announced
CALIBRATION_CHOICES = {"skip": "skipped", "exact": "exact (the simulator's probe and bias)"}
DISTURBANCES = {
    "none": SetDisturbances.Request(),
    # §4.4: white-noise joint torques; plus the sensor noise a real JR3 has
    "thesis": SetDisturbances.Request(torque_noise=True, sensor_noise=True),
    "all": SetDisturbances.Request(
        torque_ripple=True, joint_friction=True, torque_noise=True, sensor_noise=True
    ),
}


class TaskClient(Node):
    """The main job's ROS side: service and action clients, the latest estimated state."""

    def __init__(self) -> None:
        super().__init__("run_task")
        self.state: np.ndarray | None = None
        self.action = ActionClient(
            self, ExecuteHybridTrajectory, names.EXECUTE_HYBRID_TRAJECTORY_ACTION
        )
        self.create_subscription(
            JointState,
            names.JOINT_STATES_ESTIMATED_TOPIC,
            self._on_state,
            QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT),
        )
        self.executor_ = SingleThreadedExecutor()
        self.executor_.add_node(self)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop.is_set() and rclpy.ok():
            self.executor_.spin_once(timeout_sec=0.05)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self.destroy_node()

    def _on_state(self, msg: JointState) -> None:
        self.state = np.asarray(msg.position, dtype=float)

    def wait_for_state(self, timeout: float) -> np.ndarray:
        deadline = time.monotonic() + timeout
        while self.state is None:
            if time.monotonic() > deadline:
                raise RuntimeError("no estimated joint state arrived: is the loop running?")
            time.sleep(0.05)
        return self.state.copy()

    def call(
        self,
        srv_type: Any,
        name: str,
        request: Any,
        timeout: float = CALL_TIMEOUT,
        attempts: int = IDEMPOTENT_ATTEMPTS,
    ) -> Any:
        """Call a service (retried ``attempts`` times: pass 1 for a non-idempotent call)."""
        try:
            return call_service(
                self, srv_type, name, request, timeout, attempts=attempts, wait=poll_until_done
            )
        except ServiceCallError as err:
            raise RuntimeError(str(err)) from None

    def execute(self, segment: Segment, contact: ContactModel, progress) -> Any:
        """Send ``segment`` as a goal and wait for its result, reporting progress."""
        if not self.action.wait_for_server(timeout_sec=CALL_TIMEOUT):
            raise RuntimeError(f"action {names.EXECUTE_HYBRID_TRAJECTORY_ACTION} not available")
        goal = goal_message(segment, contact)
        sent = self.action.send_goal_async(
            goal, feedback_callback=lambda m: progress(seconds(m.feedback.time_from_start))
        )
        if not poll_until_done(sent, CALL_TIMEOUT) or not sent.result().accepted:
            raise RuntimeError(f"the controller refused the goal '{segment.name}'")
        result = sent.result().get_result_async()
        while not result.done():  # as long as the task runs (lockstep: load-dependent)
            time.sleep(0.05)
        return result.result().result


def _duration(t: float) -> Duration:
    ns = round(t * 1e9)
    return Duration(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def goal_message(segment: Segment, contact: ContactModel) -> ExecuteHybridTrajectory.Goal:
    """The action goal of ``segment`` (free motion: no wrenches, environment NONE)."""
    goal = ExecuteHybridTrajectory.Goal()
    goal.trajectory = JointTrajectory(joint_names=list(names.JOINT_NAMES))
    goal.trajectory.header.frame_id = names.BASE_FRAME
    goal.trajectory.points = [
        JointTrajectoryPoint(
            positions=q.tolist(),
            velocities=v.tolist(),
            accelerations=a.tolist(),
            time_from_start=_duration(float(t)),
        )
        for t, q, v, a in zip(
            segment.times,
            segment.positions,
            segment.velocities,
            segment.accelerations,
            strict=True,
        )
    ]
    if segment.in_contact:
        goal.desired_wrenches = [
            Wrench(force=Vector3(x=w[0], y=w[1], z=w[2]), torque=Vector3(x=w[3], y=w[4], z=w[5]))
            for w in segment.wrenches.tolist()
        ]
        goal.contact_model = contact
    else:
        goal.contact_model = ContactModel(type=ContactModel.NONE)
    goal.contact_model.header.frame_id = names.BASE_FRAME
    return goal


def contact_model(environment: scenarios.Surfaces) -> ContactModel:
    model = ContactModel(type=environment.type)
    model.header.frame_id = names.BASE_FRAME
    model.surface_points = [Point(x=p[0], y=p[1], z=p[2]) for p in environment.points.tolist()]
    model.surface_normals = [Vector3(x=n[0], y=n[1], z=n[2]) for n in environment.normals.tolist()]
    return model


class MainJob:
    """The steps of the main job, each printed as it starts (with progress for long ones)."""

    def __init__(self, args: argparse.Namespace, run_dir: Path) -> None:
        self.args, self.run_dir = args, run_dir
        self.scenario = scenarios.SCENARIOS[args.scenario]
        self.processes: list[NodeProcess] = []
        self.cpu_latency: CpuLatencyRequest | None = None  # held while the loop runs
        self.summary: dict[str, Any] = {
            "scenario": args.scenario,
            "law": args.law,
            "timing_mode": args.timing_mode,
            "disturbances": args.disturbances,
            "layout": args.layout,
            "segments": {},
        }
        self.client: TaskClient | None = None
        self.nodes: dict[str, NodeLaunch] = {}  # by executable, as started
        self.started = time.monotonic()

    def say(self, text: str) -> None:
        print(f"[{time.monotonic() - self.started:6.1f} s] {text}", flush=True)

    # --- processes ----------------------------------------------------------------------
    def start_nodes(self, namespace: str) -> None:
        logs = self.run_dir / "logs"
        values = {
            "payload": self.scenario.payload,
            "timing_mode": self.args.timing_mode,
            "law": self.args.law,
        }
        topics = analysis.recorded_topics(self.scenario.contacts)
        recorder_args = ["-p", f"output:={self.run_dir / 'bag'}", "-p",
                         f"topics:=[{', '.join(topics)}]"]  # fmt: skip
        self.processes += start_processes(
            [recorder_launch(recorder_args)], namespace, logs, STARTUP_TIMEOUT, self.say
        )
        recorder = self.processes[0]
        nodes = with_overrides(node_set(values, main_job=True), "sim_node", self.args.sim_param)
        nodes = with_overrides(nodes, "stg_driver_node", self.args.driver_param, "--driver-param")
        if self.args.calibration == "exact":
            sim = next(n for n in nodes if n.executable == "sim_node")
            path = self.write_exact_calibration(sim)
            nodes = with_overrides(nodes, "jr3_node", [f"calibration_file:={path}"])
        self.nodes = {n.executable: n for n in nodes}
        launches = processes(nodes, self.args.layout)
        realtime = realtime_prefix(self.args.realtime_priority, self.say)
        self.hold_cpu_latency()
        self.processes += start_processes(
            launches, namespace, logs, STARTUP_TIMEOUT, self.say, realtime
        )
        deadline = time.monotonic() + STARTUP_TIMEOUT
        while ALL_SUBSCRIBED not in recorder.output():
            if not recorder.alive() or time.monotonic() > deadline:
                raise RuntimeError(f"bag_recorder did not subscribe:\n{recorder.output()}")
            time.sleep(0.1)

    def hold_cpu_latency(self) -> None:
        """Real time: hold the CPU latency request (``--cpu-latency-us``) while the loop runs."""
        if self.args.timing_mode != "real_time":
            return
        self.cpu_latency = request_for(self.args.cpu_latency_us, self.say)
        held = self.cpu_latency is not None and self.cpu_latency.acquire().held
        self.summary["cpu_latency_us"] = self.args.cpu_latency_us if held else None
        if held:
            self.say(f"holding a CPU latency request of {self.args.cpu_latency_us} us")

    def stop_nodes(self) -> None:
        # the recorder (started first) stops last: it sees everything
        for note in stop_processes(self.processes):
            self.say(note)
        self.processes = []
        if self.cpu_latency is not None:
            self.cpu_latency.release()

    # --- steps ---------------------------------------------------------------------------
    def run(self) -> None:
        client = self.client = TaskClient()
        self.start_nodes(client.get_namespace())  # the driver enables its outputs at start
        client.call(SetDisturbances, names.SIM_SET_DISTURBANCES_SERVICE,
                    DISTURBANCES[self.args.disturbances])  # fmt: skip
        if self.args.calibration == "run":
            self.calibrate()
        else:
            label = CALIBRATION_CHOICES[self.args.calibration]
            self.say(f"JR3 calibration {label}: {self.jr3_calibration_note()}")
        environment = self.scenario.environment()
        start = self.scenario.start
        self.free_move("approach", start, 2.0)
        request = SetEnvironment.Request(environment=contact_model(environment))
        reply = client.call(SetEnvironment, names.SIM_SET_ENVIRONMENT_SERVICE, request)
        if not reply.success:
            raise RuntimeError(f"simulator refused the environment: {reply.message}")
        self.say(f"environment: {reply.message}")
        if hasattr(self.scenario, "seat"):  # the contact goal starts at rest, pressing
            hold_kp = self.nodes["controller_node"].parameter("hold_kp")
            self.free_move("seat on the surface", self.scenario.seat(hold_kp), 0.5)
        if getattr(self.scenario, "transition", False):
            self.transition(environment)
        else:
            segment = self.scenario.segment(self.plan, self.args.duration)
            self.execute(segment, environment)
        self.free_move("leave contact", self.scenario.leave(client.wait_for_state(5.0)), 1.0)

    def transition(self, environment: scenarios.Surfaces) -> None:
        """:class:`scenarios.Transition`: approach in free motion into contact, then the
        force-regulation goal from the pose the surface stopped the arm at."""
        self.execute(self.scenario.approach(self.client.wait_for_state(5.0)), None)
        self.execute(self.scenario.contact(self.client.wait_for_state(5.0)), environment)

    def calibrate(self) -> None:
        self.say("JR3 calibration: slow tour of the calibration poses, readings at rest")
        q = self.client.wait_for_state(30.0)
        self.say(f"arm at q = {np.round(q, 4).tolist()} rad")
        tour = pose_tour("calibration", q, CALIBRATION_POSES, move=1.5, dwell=0.5)
        done: dict[str, Any] = {}

        # wall-clock limit: lockstep runs as fast as the loop does (down to RTF 0.02 allowed)
        limit = tour.duration / MIN_REAL_TIME_FACTOR

        def collect() -> None:
            request = CalibrateForceSensor.Request(min_samples=0, timeout=limit)
            done["reply"] = self.client.call(
                CalibrateForceSensor, names.CALIBRATE_FORCE_SENSOR_SERVICE, request,
                timeout=limit + CALL_TIMEOUT, attempts=1,
            )  # fmt: skip

        collector = threading.Thread(target=collect, daemon=True)
        collector.start()
        self.execute(tour, None)
        collector.join(limit + CALL_TIMEOUT)
        reply = done.get("reply")
        if reply is None or not reply.success:
            raise RuntimeError(f"calibration failed: {getattr(reply, 'message', 'no reply')}")
        self.summary["calibration"] = {
            "mass": reply.mass,
            "mass_com": [reply.mass_com.x, reply.mass_com.y, reply.mass_com.z],
            "bias": [
                reply.bias.force.x, reply.bias.force.y, reply.bias.force.z,
                reply.bias.torque.x, reply.bias.torque.y, reply.bias.torque.z,
            ],
            "residual": reply.residual,
            "samples": reply.samples,
            "message": reply.message,
        }  # fmt: skip
        self.say(f"calibration: {reply.message}")

    def write_exact_calibration(self, sim: NodeLaunch) -> Path:
        """The JR3 calibration a perfect calibration run would find, the simulator's own
        probe and sensor bias (:func:`wam_sim.sensors.exact_calibration`), written to the run
        folder for ``--calibration exact``: runs whose numbers must not depend on a
        calibration (``compare_laws``)."""
        payload = self.scenario.payload
        mass, mass_com, bias = exact_calibration(payload, sim.parameter("sensor_bias"))
        path = self.run_dir / f"jr3_calibration_{payload}_exact.yaml"
        source = {"source": "sim_node's probe and sensor_bias (run_task --calibration exact)"}
        calibration_file.write(path, PayloadCalibration(mass, mass_com, bias), payload, source)
        return path

    def jr3_calibration_note(self) -> str:
        """What ``jr3_node`` logged at start about its calibration (file loaded, or none)."""
        for process in self.processes:
            for line in process.output().splitlines():
                if CALIBRATION_LOADED in line or NO_CALIBRATION in line:
                    return line.split("]: ", 1)[-1]
        return "jr3_node did not log its calibration"

    def free_move(self, name: str, target: np.ndarray, duration: float) -> None:
        q = self.client.wait_for_state(5.0)
        self.execute(min_jerk_segment(name, q, target, duration, dwell=0.3), None)

    def plan(
        self, request: PlanConstrainedTrajectory.Request
    ) -> PlanConstrainedTrajectory.Response:
        self.say(f"planning: {request.constraint} constraint, {request.duration} s")
        reply = self.client.call(PlanConstrainedTrajectory, names.PLAN_TRAJECTORY_SERVICE, request)
        if not reply.success:
            raise RuntimeError(f"planning failed: {reply.message}")
        self.say(f"planned: cost {reply.cost:.4g}, {reply.iterations} Newton iterations, "
                 f"{reply.solve_time:.2f} s")  # fmt: skip
        self.summary.setdefault("plans", []).append(
            {"cost": reply.cost, "iterations": reply.iterations, "solve_time": reply.solve_time,
             "max_constraint_violation": reply.max_constraint_violation}
        )  # fmt: skip
        return reply

    def execute(self, segment: Segment, environment: scenarios.Surfaces | None) -> None:
        duration = segment.duration
        self.say(f"executing '{segment.name}' ({duration:.1f} s of robot time)")
        shown = [-1]

        def progress(t: float) -> None:
            percent = int(100 * t / duration) // 10 * 10
            if percent > shown[0]:
                shown[0] = percent
                print(f"    {segment.name}: {percent:3d} %", flush=True)

        contact = contact_model(environment) if environment is not None else None
        result = self.client.execute(segment, contact, progress)
        self.summary["segments"][segment.name] = {
            "success": result.success,
            "message": result.message,
            "rms_position_error": result.rms_position_error,
            "max_position_error": result.max_position_error,
            "rms_force_error": result.rms_force_error,
            "max_force_error": result.max_force_error,
            "missed_control_cycles": result.missed_control_cycles,
            "executed_cycles": result.executed_cycles,
        }
        if not result.success:
            hint = ""
            if self.args.timing_mode == "real_time" and "driver outputs off" in result.message:
                hint = (
                    " (in real time: the driver's watchdog zeroes the currents when the loop "
                    "misses watchdog_cycles cycles in a row; on a loaded machine the Python "
                    "loop can: README, process layout)"
                )
            raise RuntimeError(f"'{segment.name}' failed: {result.message}{hint}")

    def finish(self, completed: bool) -> dict[str, Any]:
        if self.client is not None:
            self.client.close()
        self.stop_nodes()
        self.summary["completed"] = completed
        self.summary["wall_time"] = time.monotonic() - self.started
        bag = self.run_dir / "bag"
        if (bag / "metadata.yaml").exists():
            self.say("analysing the bag")
            try:
                self.summary["analysis"] = analysis.analyse(
                    bag, self.run_dir, self.scenario.contacts, self.scenario.payload,
                    coupling_frequencies=getattr(self.scenario, "coupling_frequencies", None),
                )  # fmt: skip
                if getattr(self.scenario, "transition", False):
                    self.summary["analysis"]["transition"] = analysis.transition_analysis(bag)
            except Exception as err:  # a partial bag (interrupted run) must still leave a summary
                self.say(f"analysis failed: {err!r}")
                self.summary["analysis"] = {"note": f"analysis failed: {err}"}
        (self.run_dir / "summary.json").write_text(json.dumps(self.summary, indent=2))
        return self.summary


def with_overrides(
    nodes: list, executable: str, assignments: list[str], option: str = "--sim-param"
) -> list:
    """``nodes`` with ``NAME:=VALUE`` parameter ``assignments`` (of command-line ``option``)
    added to ``executable``'s overrides (as ``-p NAME:=VALUE`` would set them, the value read
    as YAML, so ``10`` is an integer in a shared process's parameter file too; read-only ones
    such as ``model_mismatch.*`` or ``ripple_table_file`` need this, set before the node
    starts)."""
    extra = {}
    for assignment in assignments:
        name, sep, value = assignment.partition(":=")
        if not sep or not name:
            raise SystemExit(f"{option} {assignment!r}: use NAME:=VALUE")
        try:
            extra[name] = yaml.safe_load(value)
        except yaml.YAMLError as err:
            raise SystemExit(f"{option} {assignment!r}: {err}") from None
    return [replace(n, overrides={**n.overrides, **extra}) if n.executable == executable else n
            for n in nodes]  # fmt: skip


def run(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", choices=sorted(scenarios.SCENARIOS), default="plane")
    parser.add_argument("--duration", type=float, default=4.0, help="task motion time (s)")
    parser.add_argument("--law", default="joint_space",
                        choices=("joint_space", "fisher", "operational_space"))  # fmt: skip
    parser.add_argument("--timing-mode", default="lockstep", choices=("lockstep", "real_time"))
    parser.add_argument("--disturbances", default="thesis", choices=sorted(DISTURBANCES))
    parser.add_argument("--calibration", default="run", choices=("run", *CALIBRATION_CHOICES),
                        help="skip: keep the JR3 node's calibration (quick runs); exact: the "
                             "simulator's own probe and bias (comparisons)")  # fmt: skip
    parser.add_argument("--layout", default=default_layout(), choices=sorted(layouts()),
                        help="process layout of config/system.yaml")  # fmt: skip
    parser.add_argument("--realtime-priority", type=int, default=0, metavar="N",
                        help="run the loop's processes under SCHED_FIFO priority N (chrt -f N; "
                        "1-99, 0: normal priority) where permitted (README)")  # fmt: skip
    parser.add_argument("--cpu-latency-us", type=bound_option, default=cpu_latency_us(),
                        metavar="US",
                        help="real time: the PM QoS CPU latency bound held while the loop runs "
                        "(idle CPUs poll; -1: none; default: config/system.yaml)")  # fmt: skip
    parser.add_argument("--output-dir", type=Path, default=Path("runs"))
    parser.add_argument("--sim-param", action="append", default=[], metavar="NAME:=VALUE",
                        help="sim_node parameter override (repeatable), e.g. "
                        "model_mismatch.link_mass_scale:=[1.1,1.1,1.2,1.2]")  # fmt: skip
    parser.add_argument("--driver-param", action="append", default=[], metavar="NAME:=VALUE",
                        help="stg_driver_node parameter override (repeatable), e.g. "
                        "ripple_table_file:=ripple_table.npz")  # fmt: skip
    args = parser.parse_args(argv)
    run_dir = args.output_dir / time.strftime(f"task-{args.scenario}-%Y%m%d-%H%M%S")
    (run_dir / "logs").mkdir(parents=True)
    job = MainJob(args, run_dir)
    job.say(f"run folder {run_dir}")
    completed = False
    try:
        job.run()
        completed = True
    except RuntimeError as err:
        job.say(f"error: {err}")
    finally:
        summary = job.finish(completed)
        print(analysis.summary_table(summary))
        if "cross_coupling" in summary.get("analysis", {}):
            print(analysis.coupling_table(summary["analysis"]["cross_coupling"]))
        job.say(f"done: {run_dir}")
    if not completed:
        raise SystemExit(1)


def main() -> None:
    run_script(run)
