"""Analysis of a run's rosbag2 bag: figures and the summary numbers, from the bag alone.

Works on any bag holding the recorded topics (:func:`recorded_topics`) — the main job's, or
one made with ``ros2 bag record`` on a stock install — so ``analyze_run BAG`` regenerates
the figures and ``summary`` of a run. All comparisons are by control cycle ``k`` (stamps
``t_k = k T``), against the simulator's ground truth:

* joint error: executed (true) joint angles minus the controller's reference q_d;
* force error: true and measured (JR3, ``wam/ft/contact_wrench``) normal contact forces minus
  the desired one, on the cycles of contact goals;
* constraint violation: the surfaces' gaps of the true configuration (m);
* velocity estimate: ``wam/joint_states_estimated`` minus the true joint velocities;
* real-time factor: sim time advanced per wall-clock second (receive stamps), and missed
  cycles: cycles whose torque command never arrived; and the simulator's own count from its
  last /diagnostics report (``simulator_timing``: in real time, the cycles it integrated with
  a command that did not answer them, and the sensors-to-answer latency).
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from wam_bringup.bag import read_bag
from wam_description import names
from wam_description.model import shared_model
from wam_sim.loop_timing import TIMING_REPORTS

PERIOD = 1e-3  # s
PRESSING = 1.0  # N: desired normal forces from which on the contact must hold
SIM_TIMING_STATUSES = tuple(f"sim_node: {title}" for title in TIMING_REPORTS)


def recorded_topics(contacts: int) -> list[str]:
    """The topics the main job records (relative names) for ``contacts`` contacts."""
    return [
        names.SIM_GROUND_TRUTH_JOINT_STATES_TOPIC,
        *(names.sim_contact_wrench_topic(i) for i in range(max(contacts, 1))),
        *(names.sim_contact_impulse_topic(i) for i in range(max(contacts, 1))),
        names.JOINT_STATES_TOPIC,
        names.JOINT_STATES_ESTIMATED_TOPIC,
        names.FT_CONTACT_WRENCH_TOPIC,
        names.JOINT_TORQUE_COMMAND_TOPIC,
        names.HYBRID_REFERENCE_TOPIC,
        names.ROBOT_DESCRIPTION_TOPIC,
        names.DIAGNOSTICS_TOPIC,
    ]


def _cycle(stamp: Any) -> int:
    return round((stamp.sec + 1e-9 * stamp.nanosec) / PERIOD)


def _wrench(w: Any) -> NDArray:
    return np.array([w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y, w.torque.z])


class Run:
    """The recorded signals of a run, indexed by control cycle."""

    def __init__(self, bag: Path) -> None:
        self.series: dict[str, dict[int, Any]] = defaultdict(dict)
        self.receive: dict[int, int] = {}  # cycle -> receive time (ns) of its true state
        self.description = ""
        self.sim_timing: dict[str, float] = {}  # the simulator's last timing report
        truth = names.SIM_GROUND_TRUTH_JOINT_STATES_TOPIC
        for item in read_bag(bag):
            msg = item.message
            if item.topic.endswith(names.ROBOT_DESCRIPTION_TOPIC):
                self.description = msg.data
            elif item.topic.endswith(names.DIAGNOSTICS_TOPIC):
                self._read_sim_timing(msg)
            elif hasattr(msg, "header"):
                k = _cycle(msg.header.stamp)
                self.series[item.topic][k] = msg
                if item.topic.endswith(truth):
                    self.receive[k] = item.timestamp_ns

    def _read_sim_timing(self, msg: Any) -> None:
        for status in msg.status:
            if status.name.endswith(SIM_TIMING_STATUSES):
                self.sim_timing.update({v.key: float(v.value) for v in status.values})

    def get(self, name: str) -> dict[int, Any]:
        """Messages of topic ``name`` (relative, a names constant) by cycle, in whatever
        namespace the run was recorded."""
        for topic, messages in self.series.items():
            if topic == name or topic.endswith("/" + name):
                return messages
        return {}


PER_CYCLE_TOPICS = (
    names.SIM_GROUND_TRUTH_JOINT_STATES_TOPIC,
    names.JOINT_STATES_TOPIC,
    names.JOINT_TORQUE_COMMAND_TOPIC,
    names.HYBRID_REFERENCE_TOPIC,
)


def recording_gaps(run: Run, contacts: int) -> dict[str, int]:
    """Per topic published once per cycle: cycles missing between its first and last one.

    In lockstep every cycle's messages are published, so a gap is a message the recording
    lost (zero everywhere: the bag holds every message of those topics)."""
    topics = [*PER_CYCLE_TOPICS, *(names.sim_contact_wrench_topic(i) for i in range(contacts))]
    gaps = {}
    for topic in topics:
        cycles = sorted(run.get(topic))
        gaps[topic] = (cycles[-1] - cycles[0] + 1 - len(cycles)) if cycles else -1
    return gaps


def _aligned(*maps: dict[int, Any]) -> list[int]:
    common = set(maps[0])
    for m in maps[1:]:
        common &= set(m)
    return sorted(common)


def _rms(x: NDArray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if x.size else float("nan")


def signals(run: Run, contacts: int) -> dict[str, NDArray]:
    """Arrays on the cycles where truth and reference both exist."""
    truth = run.get(names.SIM_GROUND_TRUTH_JOINT_STATES_TOPIC)
    reference = run.get(names.HYBRID_REFERENCE_TOPIC)
    estimated = run.get(names.JOINT_STATES_ESTIMATED_TOPIC)
    measured = run.get(names.FT_CONTACT_WRENCH_TOPIC)
    true_wrenches = [run.get(names.sim_contact_wrench_topic(i)) for i in range(contacts)]
    cycles = _aligned(truth, reference)
    out: dict[str, NDArray] = {
        "cycle": np.array(cycles, dtype=int),
        "q": np.array([truth[k].position for k in cycles]).reshape(-1, 4),
        "v": np.array([truth[k].velocity for k in cycles]).reshape(-1, 4),
        "q_d": np.array([reference[k].positions for k in cycles]).reshape(-1, 4),
        "active": np.array([reference[k].active for k in cycles], dtype=bool),
        "contact": np.array([reference[k].in_contact for k in cycles], dtype=bool),
        "w_d": np.array([_wrench(reference[k].wrench) for k in cycles]).reshape(-1, 6),
    }
    out["w_true"] = np.array(
        [sum((_wrench(w[k].wrench) for w in true_wrenches if k in w), np.zeros(6)) for k in cycles]
    ).reshape(-1, 6)
    out["w_measured"] = np.array(
        [_wrench(measured[k].wrench) if k in measured else np.full(6, np.nan) for k in cycles]
    ).reshape(-1, 6)
    out["v_est"] = np.array(
        [estimated[k].velocity if k in estimated else [np.nan] * 4 for k in cycles]
    ).reshape(-1, 4)
    return out


def analyse(bag: Path, out_dir: Path, contacts: int, payload: str | None = None,
            coupling_frequencies: tuple[float, float] | None = None) -> dict:  # fmt: skip
    """Figures in ``out_dir`` and the summary numbers of the bag's run; with
    ``coupling_frequencies`` (force, motion; Hz) also the §4.5 cross-coupling
    (:func:`cross_coupling_analysis`)."""
    run = Run(bag)
    s = signals(run, contacts)
    if not len(s["cycle"]):
        truth = run.get(names.SIM_GROUND_TRUTH_JOINT_STATES_TOPIC)
        return {"cycles": len(truth), "note": "no cycle has both the truth and a reference"}
    payload = payload or ("dumbbell" if contacts == 2 else "pawn")
    wam = shared_model(payload)
    contact = s["contact"] & s["active"]
    active = s["active"]
    error = s["q"] - s["q_d"]
    joint_error = error[active]
    # normal force: the desired force's direction (the desired wrench's force)
    desired_force = np.linalg.norm(s["w_d"][:, :3], axis=1)
    direction = np.divide(
        s["w_d"][:, :3], desired_force[:, None], out=np.zeros((len(desired_force), 3)),
        where=desired_force[:, None] > 0,
    )  # fmt: skip
    true_normal = np.einsum("ij,ij->i", s["w_true"][:, :3], direction)
    measured_normal = np.einsum("ij,ij->i", s["w_measured"][:, :3], direction)
    pressing = contact & (desired_force >= PRESSING)
    tip = np.array([wam.frame_position(q) for q in s["q"][contact]]).reshape(-1, 3)
    commands = run.get(names.JOINT_TORQUE_COMMAND_TOPIC)
    truth_cycles = sorted(run.get(names.SIM_GROUND_TRUTH_JOINT_STATES_TOPIC))
    wall = np.array([run.receive[k] for k in truth_cycles]) * 1e-9
    summary = {
        "recording_gaps": recording_gaps(run, contacts),
        "cycles": len(truth_cycles),
        "sim_time": len(truth_cycles) * PERIOD,
        "real_time_factor": (
            (truth_cycles[-1] - truth_cycles[0]) * PERIOD / (wall[-1] - wall[0])
            if len(wall) > 1 and wall[-1] > wall[0]
            else float("nan")
        ),
        "missed_cycles": sum(1 for k in truth_cycles if k not in commands),
        "rms_joint_error": _rms(joint_error),
        "max_joint_error": float(np.max(np.abs(joint_error))) if joint_error.size else 0.0,
        # the contact goal's alone: free-motion goals may aim below a surface (a seat, an
        # approach into contact), where the "error" is the pressing
        "rms_joint_error_in_contact": _rms(error[contact]),
        "contact_cycles": int(contact.sum()),
        "rms_force_error": _rms((true_normal - desired_force)[contact]),
        "max_force_error": float(np.max(np.abs((true_normal - desired_force)[contact])))
        if contact.any() else 0.0,
        "mean_desired_force": float(np.mean(desired_force[contact])) if contact.any() else 0.0,
        # while pressing (desired >= PRESSING): > 0 means the contact held at every cycle
        "min_true_normal_force": float(np.min(true_normal[pressing])) if pressing.any() else 0.0,
        "rms_measured_force_error": _rms((measured_normal - desired_force)[contact]),
        "rms_velocity_estimate_error": _rms(np.nan_to_num(s["v_est"] - s["v"])[active]),
        # the plane's constraint (one contact): the dual-wall task moves its tip in z
        "tip_height_spread": float(np.ptp(tip[:, 2])) if len(tip) and contacts == 1
        else float("nan"),
        "simulator_timing": run.sim_timing,
    }  # fmt: skip
    out_dir.mkdir(parents=True, exist_ok=True)
    summary["figures"] = [str(p) for p in figures(s, contact, true_normal, measured_normal,
                                                      desired_force, tip, out_dir)]  # fmt: skip
    if coupling_frequencies is not None and contacts == 2:
        summary["cross_coupling"] = cross_coupling_analysis(run, s, wam, coupling_frequencies,
                                                            out_dir)  # fmt: skip
        figure = summary["cross_coupling"].pop("figure")
        summary["figures"] += [figure] if figure else []
    return summary


def motion_window(s: dict) -> NDArray:
    """Cycles of the contact goal's motion: from the first to the last cycle whose reference
    q_d moves (the ramps before and after hold still)."""
    contact = s["contact"] & s["active"]
    moving = np.zeros(len(contact), dtype=bool)
    moving[1:] = np.any(np.abs(np.diff(s["q_d"], axis=0)) > 1e-12, axis=1)
    moving &= contact
    window = np.zeros(len(contact), dtype=bool)
    if moving.any():
        first, last = np.flatnonzero(moving)[[0, -1]]
        window[first : last + 1] = True
    return window & contact


def cross_coupling_analysis(run: Run, s: dict, wam, frequencies: tuple[float, float],
                            out_dir: Path) -> dict:  # fmt: skip
    """§4.5 cross-coupling (:mod:`wam_bringup.coupling`) over the dual-wall motion: joint,
    rod-centre height ``z`` and twist ``θ`` errors (truth − reference) and the two contact
    forces' errors (true normal force of each wall − its share of the desired wrench), each
    at the force frequency f₁_freq and the motion frequency z_freq = θ_freq.

    The walls' normals are the directions of the true contact forces (frictionless)."""
    from wam_bringup import coupling
    from wam_sim.scenarios import twist

    window = motion_window(s)
    if window.sum() < 2:
        return {"samples": int(window.sum()), "figure": None,
                "message": "no contact motion recorded: nothing to analyse"}  # fmt: skip
    t = s["cycle"][window] * PERIOD
    q, q_d = s["q"][window], s["q_d"][window]
    height = np.array([wam.frame_position(x)[2] for x in q])
    height_d = np.array([wam.frame_position(x)[2] for x in q_d])
    motion = {f"q{j + 1}": q[:, j] - q_d[:, j] for j in range(q.shape[1])}
    motion["z"] = height - height_d
    motion["θ"] = np.array([twist(x) for x in q]) - np.array([twist(x) for x in q_d])
    cycles = s["cycle"][window]
    true_forces = []
    for i in range(2):
        messages = run.get(names.sim_contact_wrench_topic(i))
        rows = [_wrench(messages[k].wrench)[:3] if k in messages else np.full(3, np.nan)
                for k in cycles]  # fmt: skip
        true_forces.append(np.array(rows).reshape(-1, 3))
    normals = np.array([np.nanmean(f, axis=0) for f in true_forces])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    desired, *_ = np.linalg.lstsq(normals.T, s["w_d"][window, :3].T, rcond=None)  # 2×N
    force = {f"f{i + 1}": np.nan_to_num(true_forces[i] @ normals[i]) - desired[i]
             for i in range(2)}  # fmt: skip
    table = coupling.cross_coupling(t, motion, force, *frequencies)
    table["figure"] = str(coupling.coupling_figure(
        t, motion, force, table, out_dir / "cross_coupling.png",
        {"motion": "rad; z in m", "force": "N"}))  # fmt: skip
    return table


def _per_joint(plt, t: NDArray, pairs: list[tuple[NDArray, str, str]], unit: str,
               title: str, path: Path) -> Path:  # fmt: skip
    """One subplot per joint, each with the (values, style, label) of ``pairs``."""
    fig, axes = plt.subplots(4, 1, figsize=(9, 9), sharex=True)
    for j, ax in enumerate(axes):
        for values, style, label in pairs:
            ax.plot(t, values[:, j], style, label=label)
        ax.set_ylabel(f"joint {j + 1} ({unit})")
        ax.grid(True)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("sim time (s)")
    fig.suptitle(title)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    return path


def figures(s: dict, contact: NDArray, true_normal: NDArray, measured_normal: NDArray,
            desired_force: NDArray, tip: NDArray, out_dir: Path) -> list[Path]:  # fmt: skip
    """Planned vs executed joints, tip path, contact force, velocity estimate (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = s["cycle"] * PERIOD
    joints = [(s["q_d"], "b", "desired (controller reference)"),
              (s["q"], "r--", "actual (simulator truth)")]  # fmt: skip
    paths = [_per_joint(plt, t, joints, "rad", "Joints: desired vs actual (cf. thesis Figs. "
                        "4.7-4.8)", out_dir / "joints.png")]  # fmt: skip

    fig, ax = plt.subplots(figsize=(9, 4))
    ax.plot(t[contact], desired_force[contact], "b", label="desired")
    ax.plot(t[contact], measured_normal[contact], "g", alpha=0.6, label="measured (JR3 node)")
    ax.plot(t[contact], true_normal[contact], "r--", label="true (simulator)")
    ax.set(xlabel="sim time (s)", ylabel="normal contact force (N)",
           title="Contact force (cf. thesis Fig. 4.9)")  # fmt: skip
    ax.grid(True)
    ax.legend(fontsize=8)
    paths.append(out_dir / "contact_force.png")
    fig.savefig(paths[-1], dpi=110, bbox_inches="tight")

    fig, ax = plt.subplots(figsize=(6, 6))
    if len(tip):
        ax.plot(tip[:, 0], tip[:, 1], "r")
        ax.plot(tip[0, 0], tip[0, 1], "ko", label="start")
    ax.set(xlabel="x (m)", ylabel="y (m)", title="Tip path on the surface (simulator truth)")
    ax.axis("equal")
    ax.grid(True)
    paths.append(out_dir / "tip_path.png")
    fig.savefig(paths[-1], dpi=110, bbox_inches="tight")

    velocities = [(s["v"], "k", "true"), (s["v_est"], "m--", "estimated")]
    paths.append(_per_joint(plt, t, velocities, "rad/s", "Joint velocity: estimate vs ground "
                            "truth", out_dir / "velocity_estimate.png"))  # fmt: skip
    plt.close("all")
    return paths


def summary_table(summary: dict) -> str:
    """The short table the main job prints."""
    a = summary.get("analysis", {})
    cal = summary.get("calibration", {})
    nan = float("nan")

    def number(key: str, scale: float = 1.0, fmt: str = ".3f") -> str:
        return format(a.get(key, nan) * scale, fmt)

    com = np.round(cal.get("mass_com", [nan] * 3), 5).tolist()
    rows = [
        ("scenario / law", f"{summary.get('scenario')} / {summary.get('law')}"),
        ("completed", str(summary.get("completed"))),
        ("RMS joint error (all goals)", number("rms_joint_error", 1e3) + " mrad"),
        ("RMS joint error in contact", number("rms_joint_error_in_contact", 1e3) + " mrad"),
        ("RMS normal-force error (true)", number("rms_force_error") + " N"),
        ("max normal-force error (true)", number("max_force_error") + " N"),
        ("RMS force error (measured)", number("rms_measured_force_error") + " N"),
        ("mean desired force", number("mean_desired_force", fmt=".2f") + " N"),
        ("tip height spread in contact (plane)", number("tip_height_spread", fmt=".2e") + " m"),
        ("RMS velocity-estimate error", number("rms_velocity_estimate_error", fmt=".4f") + " r/s"),
        ("real-time factor", number("real_time_factor", fmt=".2f")),
        ("missed cycles", f"{a.get('missed_cycles', 'n/a')} of {a.get('cycles', 'n/a')}"),
        ("stale-command steps (sim)", _stale_steps(a.get("simulator_timing", {}))),
        ("JR3 calibration", f"m = {cal.get('mass', nan):.4f} kg, m·c = {com} kg·m"),
    ]
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"  {k:<{width}}  {v}" for k, v in rows)


def _stale_steps(timing: dict[str, float]) -> str:
    """The simulator's count of cycles integrated with a command not answering them."""
    if "steps" not in timing:
        return "n/a (no simulator report recorded)"
    stale, steps = int(timing["stale_command_steps"]), int(timing["steps"])
    return (
        f"{stale} of {steps}, answer latency p50/p99 {timing.get('latency_p50_ms', np.nan):.2f}/"
        f"{timing.get('latency_p99_ms', np.nan):.2f} ms"
    )


def transition_analysis(bag: Path) -> dict:
    """Peak forces of a free-motion → contact → free-motion run (``--scenario transition``),
    from the simulator's truth of contact 0: the largest normal contact force before, during
    and after the contact goal, the impact impulses ``Λ`` (N·s, ``contact_impulse``) and
    their mean force over one period ``Λ / T`` (what the JR3 sample of that cycle shows),
    and the largest measured (JR3 node) force."""
    run = Run(bag)
    reference = run.get(names.HYBRID_REFERENCE_TOPIC)
    truth = run.get(names.sim_contact_wrench_topic(0))
    measured = run.get(names.FT_CONTACT_WRENCH_TOPIC)
    impulses = run.get(names.sim_contact_impulse_topic(0))
    goal = sorted(k for k, m in reference.items() if m.active and m.in_contact)
    first, last = (goal[0], goal[-1]) if goal else (0, -1)

    def peak(messages: dict, cycles) -> float:
        values = [np.linalg.norm(_wrench(messages[k].wrench)[:3]) for k in cycles if k in messages]
        return float(max(values, default=0.0))

    cycles = sorted(truth)
    impulse = [float(np.linalg.norm(_wrench(m.wrench)[:3])) for m in impulses.values()]
    return {
        "peak_force_before_contact_goal": peak(truth, [k for k in cycles if k < first]),
        "peak_force_in_contact_goal": peak(truth, [k for k in cycles if first <= k <= last]),
        "peak_force_after_contact_goal": peak(truth, [k for k in cycles if k > last]),
        "impacts": len(impulse),
        "max_impulse": max(impulse, default=0.0),
        "max_impulsive_mean_force": max(impulse, default=0.0) / PERIOD,
        "peak_measured_force": peak(measured, sorted(measured)),
        "first_impact_time": min(impulses, default=-1) * PERIOD,
    }


def coupling_table(table: dict) -> str:
    """The §4.5 cross-coupling table: each error's amplitude at both frequencies."""
    if "message" in table:
        return f"  cross-coupling: {table['message']}"
    head = (f"  cross-coupling   at f₁_freq {table['force_frequency']:.3g} Hz   "
            f"at z_freq {table['motion_frequency']:.3g} Hz   coupling ratio")  # fmt: skip
    rows = [head]
    if not table["separable"]:
        rows.append(f"  (window {table['window']:.2f} s < 1/|z_freq - f₁_freq|: the two "
                    "frequencies are not separated; run a longer --duration)")  # fmt: skip
    for group, unit in (("motion", "rad|m"), ("force", "N")):
        for name, row in table[group].items():
            rows.append(
                f"  {group} {name:<6}  {row['at_force_frequency']:14.3e}   "
                f"{row['at_motion_frequency']:14.3e} {unit:<5}  {row['coupling']:.3g}"
            )
    return "\n".join(rows)


def run(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(description="Figures and summary of a recorded run")
    parser.add_argument("bag", type=Path, help="rosbag2 directory (MCAP or sqlite3)")
    parser.add_argument("--contacts", type=int, default=1, help="1: plane, 2: walls, 0: free")
    parser.add_argument("--output-dir", type=Path, default=None, help="default: beside the bag")
    parser.add_argument("--coupling", type=float, nargs=2, metavar=("FORCE_HZ", "MOTION_HZ"),
                        help="§4.5 cross-coupling at these frequencies (2 contacts)")  # fmt: skip
    args = parser.parse_args(argv)
    out = args.output_dir or args.bag.parent
    out.mkdir(parents=True, exist_ok=True)
    summary = analyse(args.bag, out, args.contacts, coupling_frequencies=args.coupling)
    (out / "analysis.json").write_text(json.dumps(summary, indent=2))
    print(summary_table({"analysis": summary}))
    if "cross_coupling" in summary:
        print(coupling_table(summary["cross_coupling"]))


def main() -> None:
    from wam_description.node_support import run_script

    run_script(run)
