"""The README's node graph and parameter tables, generated from the code so they cannot drift.

* Parameter tables: each node (or tool) module's ``PARAMETERS`` specs with the defaults of its
  package's ``config/<package>.yaml`` (the one source of both).
* Node graph: every installed ``*_node`` executable is started in a scratch namespace and its
  publishers, subscriptions, services and actions are read back from the ROS graph.

``python scripts/readme_tables.py --write`` rewrites the README sections between the
``<!-- generated:NAME -->`` and ``<!-- end:NAME -->`` markers; ``--check`` exits 1 when they
are out of date (``tests/test_readme.py`` runs the same comparison).
Run inside ``source scripts/env.sh``.
"""

from __future__ import annotations

import argparse
import importlib
import os
import re
import sys
import tempfile
import time
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
INSTALL = ROOT / "install"
_ACTION = re.compile(r"^(.*)/_action/(feedback|status|send_goal|cancel_goal|get_result)$")
_HIDDEN_TOPICS = {"/rosout", "/parameter_events"}
_HIDDEN_SERVICE_SUFFIXES = (
    "/describe_parameters",
    "/get_parameter_types",
    "/get_parameters",
    "/get_type_description",
    "/list_parameters",
    "/set_parameters",
    "/set_parameters_atomically",
)


def suite_entry_points() -> list[tuple[str, str, str]]:
    """(package, executable, module) of every installed executable of the suite, sorted."""
    found = []
    for ep in entry_points(group="console_scripts"):
        module = ep.value.split(":")[0]
        if module.startswith("wam_"):
            found.append((module.split(".")[0], ep.name, module))
    return sorted(found)


def node_entry_points() -> list[tuple[str, str, str]]:
    """The ``*_node`` executables: the nodes of the graph."""
    return [entry for entry in suite_entry_points() if entry[1].endswith("_node")]


def parameter_entry_points() -> list[tuple[str, str, str]]:
    """Executables whose module declares ``PARAMETERS`` (nodes and node-like tools)."""
    return [
        entry
        for entry in suite_entry_points()
        if hasattr(importlib.import_module(entry[2]), "PARAMETERS")
    ]


# --- parameters ---------------------------------------------------------------------------
def _format(value: Any) -> str:
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, list):
        return "[" + ", ".join(_format(v) for v in value) + "]"
    return f"{value}"


def _allowed(spec: Any) -> str:
    if spec.choices:
        return " / ".join(f"`{c}`" for c in spec.choices)
    if spec.low is None and spec.high is None:
        return ""
    low = "−∞" if spec.low is None else _format(spec.low)
    high = "∞" if spec.high is None else _format(spec.high)
    return f"[{low}, {high}]"


def parameter_tables() -> str:
    """One Markdown table per node: parameter, default, allowed values, live, description."""
    from wam_description.parameters import node_defaults

    parts = []
    for package, executable, module_name in parameter_entry_points():
        module = importlib.import_module(module_name)
        defaults = node_defaults(package, module.NODE_NAME)
        rows = [
            f"#### `{package} {executable}` (`src/{package}/config/{package}.yaml`)",
            "",
            "| parameter | default | allowed | live | description |",
            "|---|---|---|---|---|",
        ]
        for name, spec in module.PARAMETERS.items():
            live = "no (restart)" if spec.read_only else "yes"
            rows.append(
                f"| `{name}` | `{_format(defaults[name])}` | {_allowed(spec)} | {live} | "
                f"{spec.description} |"
            )
        parts.append("\n".join(rows))
    return "\n\n".join(parts) + "\n"


# --- node graph -----------------------------------------------------------------------------
def _strip(name: str, namespace: str) -> str:
    return name[len(namespace) + 1 :] if name.startswith(namespace + "/") else name


def _interfaces(node: Any, name: str, namespace: str) -> dict[str, list[str]]:
    def short(types: list[str]) -> str:
        return ", ".join(t.replace("/msg/", "/").replace("/srv/", "/") for t in types)

    actions: set[str] = set()
    topics: dict[str, list[str]] = {"publishes": [], "subscribes": []}
    for kind, query in (
        ("publishes", node.get_publisher_names_and_types_by_node),
        ("subscribes", node.get_subscriber_names_and_types_by_node),
    ):
        for topic, types in query(name, namespace):
            match = _ACTION.match(topic)
            if match:
                actions.add(_strip(match.group(1), namespace))
            elif topic not in _HIDDEN_TOPICS:
                topics[kind].append(f"`{_strip(topic, namespace)}` ({short(types)})")
    services = []
    for service, types in node.get_service_names_and_types_by_node(name, namespace):
        match = _ACTION.match(service)
        if match:
            actions.add(_strip(match.group(1), namespace))
        elif not service.endswith(_HIDDEN_SERVICE_SUFFIXES):
            services.append(f"`{_strip(service, namespace)}` ({short(types)})")
    return {
        **{k: sorted(v) for k, v in topics.items()},
        "services": sorted(services),
        "actions": sorted(f"`{a}`" for a in actions),
    }


def _settled_interfaces(
    reader: Any, name: str, namespace: str, deadline: float, publishes: bool = True
) -> dict[str, list[str]]:
    """The node's interfaces once discovery has shown the same set twice, 0.5 s apart (and,
    if ``publishes``, with at least one publisher)."""
    previous = None
    while time.monotonic() < deadline:
        if (name, namespace) in reader.get_node_names_and_namespaces():
            current = _interfaces(reader, name, namespace)
            if current == previous and (current["publishes"] or not publishes):
                return current
            previous = current
        time.sleep(0.5)
    raise TimeoutError(f"node {namespace}/{name} did not show up in the ROS graph")


def graph_table(graph: dict[tuple[str, str], dict[str, list[str]]]) -> str:
    """Markdown table of the node graph (names as resolved in the root namespace)."""
    rows = [
        "| node (`ros2 run …`) | publishes | subscribes | services | actions |",
        "|---|---|---|---|---|",
    ]
    for (package, executable), kinds in sorted(graph.items()):
        cells = ["<br>".join(kinds[k]) for k in ("publishes", "subscribes", "services", "actions")]
        rows.append(f"| `{package} {executable}` | " + " | ".join(cells) + " |")
    return "\n".join(rows) + "\n"


def read_graph(timeout: float = 60.0) -> dict[tuple[str, str], dict[str, list[str]]]:
    """Start every node in a scratch namespace, read its interfaces, stop it."""
    import rclpy

    from wam_description.node_process import NodeProcess

    namespace = f"/readme_{os.getpid()}"
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    nodes = node_entry_points()
    with tempfile.TemporaryDirectory() as logs:
        processes = [
            NodeProcess(INSTALL, pkg, exe, ["--ros-args", "-r", f"__ns:={namespace}"], Path(logs))
            for pkg, exe, _ in nodes
        ]
        context = rclpy.Context()  # own context: callers may have rclpy initialised already
        rclpy.init(context=context)
        reader = rclpy.create_node(f"readme_tables_{os.getpid()}", context=context)
        try:
            graph = {}
            deadline = time.monotonic() + timeout
            for pkg, exe, module in nodes:
                node_module = importlib.import_module(module)
                kinds = _settled_interfaces(reader, node_module.NODE_NAME, namespace, deadline)
                for companion in getattr(node_module, "COMPANION_NODES", ()):
                    extra = _settled_interfaces(reader, companion, namespace, deadline, False)
                    kinds = {k: sorted(v + extra[k]) for k, v in kinds.items()}
                graph[(pkg, exe)] = kinds
            return graph
        finally:
            reader.destroy_node()
            rclpy.shutdown(context=context)
            for process in processes:
                process.stop()


# --- README sections --------------------------------------------------------------------------
def section(text: str, name: str) -> str:
    match = re.search(rf"<!-- generated:{name} -->\n(.*?)<!-- end:{name} -->", text, re.S)
    if not match:
        raise KeyError(f"README has no generated:{name} section")
    return match.group(1)


def replace_section(text: str, name: str, body: str) -> str:
    section(text, name)
    return re.sub(
        rf"(<!-- generated:{name} -->\n).*?(<!-- end:{name} -->)",
        lambda m: m.group(1) + body + m.group(2),
        text,
        flags=re.S,
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    mode = parser.add_mutually_exclusive_group(required=True)
    mode.add_argument("--write", action="store_true", help="rewrite the README sections")
    mode.add_argument("--check", action="store_true", help="exit 1 if they are out of date")
    args = parser.parse_args()
    text = README.read_text()
    new = replace_section(text, "parameters", parameter_tables())
    new = replace_section(new, "node-graph", graph_table(read_graph()))
    if args.write:
        README.write_text(new)
        return 0
    if new != text:
        print("README.md tables are out of date: run scripts/readme_tables.py --write")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
