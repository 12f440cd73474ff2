"""The ROS 2 name rules that covtrack's robot names and topics must follow.

ROS 2's topic and namespace names ("Topic and Service name mapping to DDS", design.ros2.org):
a name is tokens separated by ``/``; a token holds only ``[A-Za-z0-9_]``, does not start with
a digit, and has no ``__``; a name has no ``//`` and does not end with ``/``.  A relative name
is taken under the root namespace ``/``.  The ``~`` (private) and ``{}`` (substitution) forms
are resolved by a ROS 2 node, never on the wire: covtrack refuses them.  The DDS topic of ROS 2
topic ``/a/b`` is ``rt/a/b``.
"""

from __future__ import annotations

import re

_TOKEN = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def name_problem(name: str) -> str | None:
    """The rule ``name`` (a topic or namespace, absolute or relative) breaks; None if none."""
    if not name:
        return "a ROS 2 name must not be empty"
    if "~" in name or "{" in name or "}" in name:
        return "'~' and '{}' are resolved by a ROS 2 node; give the resolved name"
    if name != "/" and name.endswith("/"):
        return "a ROS 2 name must not end with '/'"
    if "//" in name:
        return "a ROS 2 name must not contain '//'"
    for token in name.strip("/").split("/"):
        if not re.fullmatch(r"[A-Za-z0-9_]+", token):
            return f"token {token!r}: only letters, digits and '_' are allowed"
        if not _TOKEN.fullmatch(token):
            return f"token {token!r}: a token must not start with a digit"
        if "__" in token:
            return f"token {token!r}: a token must not contain '__'"
    return None


def absolute(name: str, what: str) -> str:
    """``name`` as an absolute ROS 2 name (``/`` prefixed); ValueError naming ``what`` (the
    flag or key) and the rule broken if ROS 2 would reject it."""
    problem = name_problem(name)
    if problem is not None or name == "/":
        raise ValueError(f"{what}: {name!r} is not a valid ROS 2 name: "
                         f"{problem or 'the root namespace is not a name'}")
    return name if name.startswith("/") else "/" + name


def robot_topics(robot: str, what: str) -> tuple[str, str]:
    """``(/<robot>/cmd_vel, /<robot>/odom)`` for the robot namespace ``robot``."""
    base = absolute(robot, what)
    return f"{base}/cmd_vel", f"{base}/odom"
