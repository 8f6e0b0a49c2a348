"""The shared node pattern's 1 kHz-path logging: LoopLogger and LogThrottle."""

from __future__ import annotations

import time

from rclpy.logging import LoggingSeverity

from wam_description.node_support import LogThrottle, LoopLogger


def test_loop_logger_writes_rcutils_lines_with_the_nodes_name_and_level(ros_node, capfd):
    """A LoopLogger line is the line rclpy's logger writes (severity, node name, message),
    costs well under the ~1 ms of rclpy's call, and honours the logger's level."""
    log = LoopLogger(ros_node)
    log.warning("valve 3 late")
    log.error("watchdog tripped")
    start = time.perf_counter()
    for _ in range(100):
        log.info("a hundred lines")
    per_call = (time.perf_counter() - start) / 100
    err = capfd.readouterr().err
    name = ros_node.get_logger().name
    assert "[WARN]" in err and f"[{name}]: valve 3 late" in err
    assert "[ERROR]" in err and f"[{name}]: watchdog tripped" in err
    assert err.count("a hundred lines") == 100
    assert per_call < 5e-4, f"{per_call * 1e3:.2f} ms a call"
    ros_node.get_logger().set_level(LoggingSeverity.ERROR)
    log.warning("below the level")
    log.error("at the level")
    err = capfd.readouterr().err
    assert "below the level" not in err and "at the level" in err


def test_log_throttle_lets_one_through_per_period():
    throttle = LogThrottle(0.2)
    assert throttle() and not throttle() and not throttle()
    time.sleep(0.25)
    assert throttle() and not throttle()
