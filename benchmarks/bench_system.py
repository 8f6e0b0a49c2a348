"""System benchmark: the full node set's closed loop, per process layout, in one run.

For each layout of ``config/system.yaml`` (``single``: driver, estimator, JR3 node,
controller and simulator share one process; ``loop``: the same without the simulator;
``separate``: one process per node) it starts the main job's
node set with the controller holding the arm, and measures over a window (after the loop's
first cycle and a warm-up) from the simulator's own counters on /diagnostics (no 1 kHz probe
that would take CPU from the loop):

* lockstep: steps per wall-clock second, i.e. the real-time factor (1 kHz = 1.0);
* real time (1 kHz on the wall clock): achieved rate, missed cycles (cycles the simulator
  integrated with a command that does not answer them), latency from the simulator sending a
  cycle's sensors to receiving the command computed from them (median of the reported p50,
  worst reported p99 and max), the p99 age of the torque in use (periods from the sensors it
  was computed from to the end of the cycle it drives: 1 for the cycle's own answer; over
  the window, from the simulator's counts per age), and CPU per process (utime + stime from
  /proc);
* in both, the share of the cores' time the hypervisor took (``steal`` in /proc/stat): on
  a virtual machine, misses come in bursts while it does;
* the real-time cases hold system.yaml's CPU latency request (``wam_bringup.cpu_latency``,
  where permitted), as the main job does; the chosen layout is measured once more without
  it, and the two are compared;
* in both, from the driver's own report: the share of cycles in which it applied a command
  of the controller, and its watchdog trips. A tripped watchdog zeroes the currents and
  answers every cycle at once, so without this check a loop that lost its controller looked
  fast (until 2026-12-21 every real-time number here was of such a loop).

It prints the numbers and the ratios of the chosen layout (the first of ``--layouts``;
default: system.yaml's) to the others as measured in the same run. Targets (issue 13, 2
cores): lockstep RTF >= 1.0; real time >= 999 Hz, missed <= 0.1 %, p99 <= 1 ms and the
torque in use at most 2 cycles old at p99 with SCHED_FIFO (``chrt -f 50``), p99 <= 2 ms and
missed <= 1 % without.

Run inside ``source scripts/env.sh``: ``python benchmarks/bench_system.py [--window S]``.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from contextlib import nullcontext
from pathlib import Path

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.experimental import EventsExecutor

from wam_bringup import system
from wam_bringup.cpu_latency import bound_option, request_for
from wam_bringup.launcher import realtime_prefix, start_processes, stop_processes
from wam_bringup.system import default_layout, layouts, loop_nodes, node_set, processes
from wam_description import names
from wam_sim.loop_timing import AGE_KEYS, OLDEST_AGE, TIMING_REPORTS, age_percentile

PERIOD = 1e-3
START_TIMEOUT = 120.0  # s for the loop's first cycle (discovery across the processes)


class NotMeasuredError(RuntimeError):
    """A case whose window holds too few of the simulator's reports to measure it."""


class Reports:
    """The values of the named statuses on /diagnostics, by wall-clock receive time, newest
    last (one entry per message that carries any of them)."""

    def __init__(self, node, titles: set[str], convert=float) -> None:
        self.titles, self.convert = titles, convert
        self.reports: list[tuple[float, dict]] = []
        node.create_subscription(DiagnosticArray, names.DIAGNOSTICS_TOPIC, self.on_report, 50)

    def on_report(self, msg: DiagnosticArray) -> None:
        values = {}
        for status in msg.status:
            if status.name in self.titles:
                values.update({kv.key: self.convert(kv.value) for kv in status.values})
        if values:
            self.reports.append((time.monotonic(), values))


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def steal_seconds() -> float:
    """CPU time the hypervisor took from this machine's virtual cores (all cores, /proc/stat
    ``steal``; 0 on bare metal): a virtual core it takes stops every thread on it, real-time
    priority or not."""
    fields = Path("/proc/stat").read_text().splitlines()[0].split()
    return int(fields[8]) / os.sysconf("SC_CLK_TCK")


def measure(
    layout: str, timing: str, window: float, warmup: float, realtime: tuple[str, ...] = ()
) -> dict:
    values = {"timing_mode": timing}
    launches = [
        p for p in processes(node_set(values, main_job=True), layout)
        if any(n.executable in loop_nodes() for n in p.nodes)
    ]  # fmt: skip
    namespace = f"/bench_{os.getpid()}_{layout}_{timing}_{len(realtime)}"
    with tempfile.TemporaryDirectory() as logs:
        started = start_processes(
            launches, namespace, Path(logs), 120.0, say=lambda _: None, realtime=realtime
        )
        node = rclpy.create_node("bench_probe", namespace=namespace)
        # the simulator's timing and command latency; the driver's own counters: whether the
        # controller's commands reached the arm (a tripped watchdog answers every cycle with
        # zero currents at once, which would pass for a fast loop)
        reports = Reports(node, {f"{namespace}/sim_node: {title}" for title in TIMING_REPORTS})
        driver = Reports(node, {f"{namespace}/stg_driver_node: driver"}, str)
        executor = EventsExecutor()
        executor.add_node(node)
        try:
            started_at = time.monotonic()
            while not any(v["steps"] > 0 for _, v in reports.reports):  # the loop runs
                if time.monotonic() - started_at > START_TIMEOUT:
                    raise RuntimeError(f"{layout} {timing}: the loop did not start")
                spin(executor, 0.2)
            spin(executor, warmup)
            cpu0 = {p.name: cpu_seconds(p.pid) for p in started}
            steal0, t0 = steal_seconds(), time.monotonic()
            spin(executor, window + 1.5)  # the first report after t0 opens the window
            elapsed = time.monotonic() - t0
            cpu = {p.name: (cpu_seconds(p.pid) - cpu0[p.name]) / elapsed for p in started}
            steal = (steal_seconds() - steal0) / (elapsed * os.cpu_count())
        finally:
            executor.shutdown(timeout_sec=1.0)
            node.destroy_node()
            stop_processes(started)
    in_window = [(t, v) for t, v in reports.reports if t >= t0]
    if len(in_window) < 2:  # its 1 Hz diagnostics starved: the loop took the process's time
        raise NotMeasuredError(
            f"{len(in_window)} simulator report(s) in the {window:.0f} s window (CPU "
            + ", ".join(f"{k} {100.0 * v:.0f}%" for k, v in cpu.items())
            + f"; host steal {100.0 * steal:.2f} % of the cores' time)"
        )
    (t_first, first), (t_last, last) = in_window[0], in_window[-1]
    steps = last["steps"] - first["steps"]
    missed = last["stale_command_steps"] - first["stale_command_steps"]
    lat = np.array([[v["latency_p50_ms"], v["latency_p99_ms"], v["latency_max_ms"]]
                    for _, v in in_window[1:]])  # fmt: skip
    ages = [last[k] - first[k] for k in AGE_KEYS]
    driven = [(t, v) for t, v in driver.reports if t >= t0]
    commanded, trips = float("nan"), None  # unknown: the driver's reports starved
    if len(driven) >= 2:
        (d_first, applied_first), (d_last, applied_last) = driven[0], driven[-1]
        applied = int(applied_last["commands_applied"]) - int(applied_first["commands_applied"])
        # as rates: the two nodes' reports span different parts of the window
        applied_rate, step_rate = applied / (d_last - d_first), steps / (t_last - t_first)
        commanded = 100.0 * applied_rate / max(step_rate, 1e-9)
        trips = int(applied_last["watchdog_trips"])
    return {
        "commanded_percent": commanded,
        "watchdog_trips": trips,
        "rate": steps / (t_last - t_first),
        "real_time_factor": steps * PERIOD / (t_last - t_first),
        "missed_percent": 100.0 * missed / max(steps, 1),
        "age_p99": age_percentile(ages, 99.0),
        "latency_ms": [float(np.nanmedian(lat[:, 0])), float(np.nanmax(lat[:, 1])),
                       float(np.nanmax(lat[:, 2]))],
        "cpu_percent": {k: 100.0 * v for k, v in cpu.items()},
        "steal_percent": 100.0 * steal,
    }  # fmt: skip


def spin(executor, seconds: float) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.01)


def report(name: str, r: dict) -> None:
    p50, p99, worst = r["latency_ms"]
    cpu = ", ".join(f"{k} {v:.0f}%" for k, v in r["cpu_percent"].items())
    print(
        f"{name:>28}: {r['rate']:7.0f} cycles/s (RTF {r['real_time_factor']:.2f}), "
        f"missed {r['missed_percent']:.2f} %, sensors->command p50/p99/max "
        f"{p50:.2f}/{p99:.2f}/{worst:.2f} ms, torque age p99 {age_text(r['age_p99'])}; "
        f"controller's commands applied in "
        f"{r['commanded_percent']:.1f} % of the cycles, watchdog trips "
        f"{'unknown (no driver report)' if r['watchdog_trips'] is None else r['watchdog_trips']}; "
        f"CPU {cpu}; host steal {r['steal_percent']:.2f} % of the cores' time"
    )


def age_text(age: int | None) -> str:
    if age is None:
        return "unknown"
    return f"{'>= ' if age >= OLDEST_AGE else ''}{age} cycles"


def print_targets(results: dict, layout: str) -> None:
    """The targets of issue 13 against ``layout``'s measurements (those that were run)."""
    lockstep = results.get((layout, "lockstep", False))
    if lockstep is not None:
        print(f"targets ({layout}): lockstep RTF {lockstep['real_time_factor']:.2f} (>= 1.0)")
    for rt, (missed, p99_target) in ((True, (0.1, 1.0)), (False, (1.0, 2.0))):
        r = results.get((layout, "real_time", rt))
        if r is None:
            hint = " (no permission? README: real-time priority)" if rt else ""
            what = "with SCHED_FIFO" if rt else "at normal priority"
            print(f"  real time {what}: not measured{hint}")
            continue
        p99 = r["latency_ms"][1]
        closed = {0: "", None: " NOT VERIFIED: no driver report in the window"}.get(
            r["watchdog_trips"], " NOT A CLOSED LOOP: the watchdog tripped"
        )
        age = f", torque age p99 {age_text(r['age_p99'])} (<= 2)" if rt else ""
        print(
            f"  real time{' with SCHED_FIFO' if rt else ', normal priority'}: {r['rate']:.0f} Hz "
            f"(>= 999), missed {r['missed_percent']:.2f} % (<= {missed}), p99 {p99:.2f} ms "
            f"(<= {p99_target}){age}{closed}"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--window", type=float, default=10.0, help="measured seconds per case")
    parser.add_argument("--warmup", type=float, default=3.0)
    parser.add_argument("--realtime-priority", type=int, default=50,
                        help="SCHED_FIFO priority of the real-time case with priority")  # fmt: skip
    parser.add_argument("--layouts", nargs="+", default=list(dict.fromkeys(
                        [default_layout(), *sorted(layouts())])),
                        help="layouts of config/system.yaml (default: the chosen one, then "
                        "the others); the targets are checked on the first")  # fmt: skip
    parser.add_argument("--timings", nargs="+", default=["lockstep", "real_time"],
                        choices=["lockstep", "real_time"])  # fmt: skip
    parser.add_argument("--cpu-latency-us", type=bound_option, default=system.cpu_latency_us(),
                        help="PM QoS CPU latency bound held in the real-time cases (-1: none; "
                        "default: system.yaml); the chosen layout is also measured without "
                        "it")  # fmt: skip
    args = parser.parse_args()
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    print(f"load average before: {os.getloadavg()}")
    realtime = realtime_prefix(args.realtime_priority)
    latency = request_for(args.cpu_latency_us)
    held = latency is not None and latency.acquire().held  # (warns once if not permitted)
    if latency is not None:
        latency.release()
        print(f"CPU latency request in the real-time cases: "
              f"{f'{args.cpu_latency_us} us' if held else 'none'}")  # fmt: skip
    # (layout, timing, SCHED_FIFO prefix, measured without the request for the comparison)
    cases = [(layout, timing, (), False) for layout in args.layouts
             for timing in args.timings]  # fmt: skip
    if realtime and "real_time" in args.timings:
        cases += [(layout, "real_time", realtime, False) for layout in args.layouts]
    if held and "real_time" in args.timings:  # the chosen layout without it, for the ratio
        cases.append((args.layouts[0], "real_time", (), True))
    rclpy.init()
    results, without = {}, None
    try:
        for layout, timing, prefix, bare in cases:
            name = f"{layout} {timing}{' SCHED_FIFO' if prefix else ''}"
            name += " (no CPU latency request)" if bare else ""
            try:
                with latency if held and timing == "real_time" and not bare else nullcontext():
                    r = measure(layout, timing, args.window, args.warmup, prefix)
            except NotMeasuredError as err:
                print(f"{name}: not measured: {err}")
                continue
            report(name, r)
            if bare:
                without = r
            else:
                results[layout, timing, bool(prefix)] = r
    finally:
        rclpy.shutdown()
    with_request = results.get((args.layouts[0], "real_time", False))
    if without is not None and with_request is not None:
        print(
            f"real time ({args.layouts[0]}, normal priority), with/without the CPU latency "
            f"request: missed {with_request['missed_percent']:.2f} / "
            f"{without['missed_percent']:.2f} %, p99 {with_request['latency_ms'][1]:.2f} / "
            f"{without['latency_ms'][1]:.2f} ms, host steal {with_request['steal_percent']:.2f}"
            f" / {without['steal_percent']:.2f} %"
        )
    chosen = args.layouts[0]
    for timing, rt in (("lockstep", False), ("real_time", False), ("real_time", True)):
        for other in args.layouts[1:]:
            a, b = results.get((chosen, timing, rt)), results.get((other, timing, rt))
            if a is None or b is None:
                continue
            print(
                f"{timing}{' SCHED_FIFO' if rt else ''}: {chosen}/{other} rate ratio "
                f"{a['rate'] / b['rate']:.2f}, "
                f"p99 latency ratio {a['latency_ms'][1] / b['latency_ms'][1]:.2f}"
            )
    print_targets(results, args.layouts[0])
    print(f"load average after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
