"""Message benchmark: what one loop message costs the process, per way of sending it.

The 1 kHz loop's CPU goes mostly to moving messages (README: process layout). Measured in
one run, on ``sensor_msgs/JointState`` (four joints) and ``geometry_msgs/WrenchStamped``:

1. conversion only (no DDS): rclpy's message objects (``serialize_message`` and
   ``deserialize_message``, what a publish and a take do besides DDS) against the fixed layout
   (:mod:`wam_description.fixed_layout`: write the numbers in place, read a view);
2. delivery between two nodes of one process on one EventsExecutor (the node container's
   case), CPU per message (publish, take, callback): message objects against fixed-layout
   bytes (raw subscription), each with rmw_fastrtps' default asynchronous publication and
   with the synchronous one the suite's processes use (``node_support.PUBLICATION_MODE``; the
   mode is read when rclpy starts, so each case runs in a process of its own); and
   fixed-layout bytes delivered in-process (:mod:`wam_description.intra_process`, what the
   node container does), synchronous publication, no other reader.

It prints each cost and its ratio to rclpy's default of the same run.

Run inside ``source scripts/env.sh``: ``python benchmarks/bench_messages.py [--messages N]``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
import timeit

import rclpy
from rclpy.experimental import EventsExecutor
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState

from wam_description import intra_process, loop_messages, names
from wam_description.fixed_layout import subscribe
from wam_description.node_support import LOOP_PUBLISHED, PUBLICATION_MODE, loop_received

CONVERSIONS = 20000
WAYS = ("objects", "fixed", "intra_process")
LABELS = {
    "objects": "message objects",
    "fixed": "fixed layout",
    "intra_process": "fixed layout in-process",
}


def conversion_costs() -> None:
    print("1. conversion per message (publish side + take side), no DDS:")
    for name, layout in (
        ("JointState", loop_messages.joint_states_full()),
        ("WrenchStamped", loop_messages.wrench(names.BASE_FRAME)),
    ):
        msg, writer = deserialize_message(layout.template, layout.msg_type), layout.writer()

        def objects(msg=msg, layout=layout) -> None:
            deserialize_message(serialize_message(msg), layout.msg_type)

        def fixed(writer=writer, layout=layout) -> None:
            layout.read(writer.serialized())

        cost = {
            f.__name__: min(timeit.repeat(f, number=CONVERSIONS, repeat=3)) / CONVERSIONS
            for f in (objects, fixed)
        }
        print(
            f"   {name:14s} message objects {1e6 * cost['objects']:6.1f} µs, fixed layout "
            f"{1e6 * cost['fixed']:5.1f} µs (ratio {cost['fixed'] / cost['objects']:.2f})"
        )


def delivery_cost(way: str, messages: int, namespace: str) -> float:
    """CPU seconds per message from a publish to the end of its subscriber's callback."""
    rclpy.init()
    if way == "intra_process":
        intra_process.enable()
    executor = EventsExecutor()
    sender = rclpy.create_node("sender", namespace=namespace)
    receiver = rclpy.create_node("receiver", namespace=namespace)
    for node in (sender, receiver):
        executor.add_node(node)
    got = [0]

    def count(_msg) -> None:
        got[0] += 1

    layout = loop_messages.joint_states_full()
    publisher = intra_process.publisher(
        sender, JointState, names.JOINT_STATES_TOPIC, LOOP_PUBLISHED
    )
    if way == "objects":
        receiver.create_subscription(JointState, names.JOINT_STATES_TOPIC, count, loop_received())
        message = deserialize_message(layout.template, JointState)
    else:
        subscribe(receiver, layout, names.JOINT_STATES_TOPIC, count, loop_received())
        message = layout.template
    intra_process.connect()
    try:
        end = time.monotonic() + 10.0
        while publisher.get_subscription_count() == 0:  # discovery
            executor.spin_once(timeout_sec=0.01)
            assert time.monotonic() < end, "the subscriber never matched"
        start = time.process_time()
        for k in range(messages):
            publisher.publish(message)
            while got[0] <= k:
                executor.spin_once(timeout_sec=0.1)
        return (time.process_time() - start) / messages
    finally:
        executor.shutdown(timeout_sec=1.0)
        sender.destroy_node()
        receiver.destroy_node()
        rclpy.try_shutdown()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--messages", type=int, default=3000)
    parser.add_argument("--way", choices=WAYS, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.way:  # one case of part 2, in this process
        print(delivery_cost(args.way, args.messages, f"/bench_messages_{os.getpid()}"))
        return
    conversion_costs()
    print("2. delivery between two nodes of one process, CPU per message:")
    costs = {}
    cases = [(m, w) for m in ("ASYNCHRONOUS", PUBLICATION_MODE[1]) for w in WAYS[:2]]
    for mode, way in [*cases, (PUBLICATION_MODE[1], "intra_process")]:
        env = {**os.environ, PUBLICATION_MODE[0]: mode}
        out = subprocess.run(
            [sys.executable, __file__, "--way", way, "--messages", str(args.messages)],
            env=env, check=True, capture_output=True, text=True,
        ).stdout  # fmt: skip
        costs[mode, way] = float(out.split()[-1])
    base = costs["ASYNCHRONOUS", "objects"]
    for (mode, way), cost in costs.items():
        label = f"{LABELS[way]}, {mode.lower()}"
        print(f"   {label:40s} {1e6 * cost:6.1f} µs (ratio {cost / base:.2f})")


if __name__ == "__main__":
    main()
