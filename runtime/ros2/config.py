"""Where DDS discovery reaches: the Cyclone DDS configuration covtrack gives its participants.

``localhost`` (the default, as ROS 2's ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``): the
loopback interface only, multicast off, and unicast discovery of the participants on this host
(``Peers`` 127.0.0.1 with automatic participant indices: each process takes the next free index,
and discovery probes the ports of indices 0 to ``MAX_PARTICIPANTS`` - 1 on 127.0.0.1).  No packet
leaves the machine.  ``subnet``: Cyclone DDS's own defaults (multicast discovery on the first
usable interface), as a ROS 2 node without configuration.  A ``CYCLONEDDS_URI`` the user set
wins over both: covtrack then leaves the configuration alone.

The domain is ``ROS_DOMAIN_ID`` (0 by default), as ROS 2's.
"""

from __future__ import annotations

import os

RANGES = ("localhost", "subnet")
MAX_PARTICIPANTS = 120  # DDSI's port mapping has room for indices 0..119 per domain
ENV = "CYCLONEDDS_URI"


def localhost_xml() -> str:
    """The loopback-only, multicast-free configuration (inline XML, as CYCLONEDDS_URI takes)."""
    return ('<CycloneDDS xmlns="https://cdds.io/config"><Domain Id="any">'
            '<General><Interfaces><NetworkInterface address="127.0.0.1" multicast="false"/>'
            '</Interfaces><AllowMulticast>false</AllowMulticast></General>'
            '<Discovery><ParticipantIndex>auto</ParticipantIndex>'
            f'<MaxAutoParticipantIndex>{MAX_PARTICIPANTS - 1}</MaxAutoParticipantIndex>'
            '<Peers><Peer Address="127.0.0.1"/></Peers></Discovery>'
            '</Domain></CycloneDDS>')


def configure(reach: str, environ=os.environ) -> str | None:
    """Set ``CYCLONEDDS_URI`` for ``reach`` before this process creates a participant; returns
    what was set (None: the user's own, or Cyclone's defaults for ``subnet``)."""
    if reach not in RANGES:
        raise ValueError(f"--ros2-range: must be localhost or subnet, got {reach!r}")
    if environ.get(ENV) or reach == "subnet":
        return None
    environ[ENV] = localhost_xml()
    return environ[ENV]


def domain_id(environ=os.environ) -> int:
    """``ROS_DOMAIN_ID`` (0 when unset); ValueError naming it when it is not in [0, 232]."""
    text = environ.get("ROS_DOMAIN_ID", "").strip() or "0"
    try:
        value = int(text)
    except ValueError:
        value = -1
    if not 0 <= value <= 232:
        raise ValueError(f"ROS_DOMAIN_ID: must be an integer in [0, 232], got {text!r}")
    return value
