"""``covtrack export RUN --mcap``: a run directory as a ROS 2 bag, ``RUN/run.mcap``.

MCAP with the ``ros2`` profile: one channel per topic of the live mirror (``content.TOPICS``),
CDR messages, ``ros2msg`` schemas (each type's fields, then every type it uses after a line of
80 ``=`` and ``MSG: pkg/Type``, as ``ros2 bag`` writes them).  One message per topic and step,
the same messages the mirror publishes, built from ``steps.jsonl`` and ``metrics.csv``; log and
publish times are the step times k · ``[ros2] step_s`` (nanoseconds).
"""

from __future__ import annotations

import re
from pathlib import Path

from covtrack.common.control.lloyd import Params
from covtrack.common.scenario.schema import load
from covtrack.supervisor.ros2.content import TOPICS, step_messages

FIELDS = {
    "builtin_interfaces/Time": "int32 sec\nuint32 nanosec",
    "builtin_interfaces/Duration": "int32 sec\nuint32 nanosec",
    "std_msgs/Header": "builtin_interfaces/Time stamp\nstring frame_id",
    "std_msgs/ColorRGBA": "float32 r\nfloat32 g\nfloat32 b\nfloat32 a",
    "std_msgs/MultiArrayDimension": "string label\nuint32 size\nuint32 stride",
    "std_msgs/MultiArrayLayout": "MultiArrayDimension[] dim\nuint32 data_offset",
    "std_msgs/Float64MultiArray": "MultiArrayLayout layout\nfloat64[] data",
    "geometry_msgs/Point": "float64 x\nfloat64 y\nfloat64 z",
    "geometry_msgs/Vector3": "float64 x\nfloat64 y\nfloat64 z",
    "geometry_msgs/Quaternion": "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1",
    "geometry_msgs/Pose": "Point position\nQuaternion orientation",
    "geometry_msgs/PoseArray": "std_msgs/Header header\nPose[] poses",
    "sensor_msgs/CompressedImage": "std_msgs/Header header\nstring format\nuint8[] data",
    "visualization_msgs/UVCoordinate": "float32 u\nfloat32 v",
    "visualization_msgs/MeshFile": "string filename\nuint8[] data",
    "visualization_msgs/Marker": "\n".join((
        "std_msgs/Header header", "string ns", "int32 id", "int32 type", "int32 action",
        "geometry_msgs/Pose pose", "geometry_msgs/Vector3 scale", "std_msgs/ColorRGBA color",
        "builtin_interfaces/Duration lifetime", "bool frame_locked", "geometry_msgs/Point[] points",
        "std_msgs/ColorRGBA[] colors", "string texture_resource",
        "sensor_msgs/CompressedImage texture", "UVCoordinate[] uv_coordinates", "string text",
        "string mesh_resource", "MeshFile mesh_file", "bool mesh_use_embedded_materials")),
    "visualization_msgs/MarkerArray": "Marker[] markers",
}
TYPES = ("geometry_msgs/msg/PoseArray", "geometry_msgs/msg/PoseArray",
         "visualization_msgs/msg/MarkerArray", "std_msgs/msg/Float64MultiArray")
PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
              "int32", "uint32", "int64", "uint64", "string", "wstring"}
SEPARATOR = "=" * 80


def _uses(name: str) -> list[str]:
    """The message types the fields of ``name`` (``pkg/Type``) use, fully named."""
    pkg = name.split("/")[0]
    out = []
    for line in FIELDS[name].splitlines():
        kind = re.sub(r"\[.*\]$", "", line.split()[0])
        if kind not in PRIMITIVES:
            out.append(kind if "/" in kind else f"{pkg}/{kind}")
    return out


def msgdef(datatype: str) -> str:
    """The ``ros2msg`` schema text of ``pkg/msg/Type``: its fields, then each type it uses."""
    top = datatype.replace("/msg/", "/")
    seen, order, todo = {top}, [], list(_uses(top))
    while todo:
        name = todo.pop(0)
        if name not in seen:
            seen.add(name)
            order.append(name)
            todo += _uses(name)
    parts = [FIELDS[top]] + [f"{SEPARATOR}\nMSG: {n}\n{FIELDS[n]}" for n in order]
    return "\n".join(parts) + "\n"


def export_mcap(run_dir: Path) -> Path:
    """Write ``run_dir/run.mcap`` from the run's step records; returns its path."""
    from mcap_ros2.writer import Writer

    from covtrack.supervisor.output.rundir import read_metrics, read_steps

    sc = load(run_dir / "scenario.toml", check_layout=False)
    params = Params.from_scenario(sc)
    steps, rows = read_steps(run_dir), {r["step"]: r for r in read_metrics(run_dir)}
    path = run_dir / "run.mcap"
    with open(path, "wb") as f:
        writer = Writer(f)
        schemas = {t: writer.register_msgdef(d, msgdef(d)) for t, d in zip(TOPICS, TYPES,
                                                                           strict=True)}
        for record in steps:
            t_ns = round(record["step"] * sc.ros2.step_s * 1e9)
            for topic, message in step_messages(record, rows.get(record["step"], {}),
                                                sc.ros2.step_s, params.sensing_radius,
                                                params.area):
                writer.write_message(topic, schemas[topic], message, t_ns, t_ns)
        writer.finish()
    return path
