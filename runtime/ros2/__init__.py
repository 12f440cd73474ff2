"""ROS 2 on the wire over Eclipse Cyclone DDS (docs/ros2.md), shared by the robots and the
supervisor: the ROS 2 message types as IDL structs (``msgs``), the discovery configuration
(``config``), a participant with ROS 2's topic names and QoS (``dds``), the robot bridges
(``bridge``).

Nothing here is imported unless a ``--ros2…`` flag or a ``[ros2]`` robot asks for it; ``require``
says in one line what to install when the ``ros2`` extra is missing, before anything starts.
"""

from __future__ import annotations

import importlib.util

EXTRA = "covtrack[ros2]"
MODULES = ("cyclonedds", "mcap", "mcap_ros2")


class Ros2Unavailable(ValueError):
    """The ``ros2`` extra is not installed; the message is one line naming it."""


def require(flag: str) -> None:
    """Ros2Unavailable naming ``flag`` and the extra unless cyclonedds and the mcap libraries
    can be imported (found, not imported: a run without ROS 2 loads none of them)."""
    missing = [name for name in MODULES if importlib.util.find_spec(name) is None]
    if missing:
        raise Ros2Unavailable(f"{flag}: needs {', '.join(missing)}, not installed: "
                              f"pip install '{EXTRA}'")
