"""Plain Cyclone DDS peers for the ROS 2 tests, written with cyclonedds alone: the standard
ROS 2 types as IDL structs of their own (not covtrack's), topics ``rt/<name>``.

    python -m tests.support.ros2_peers sub DIR            every mirror topic -> DIR/<topic>.jsonl
    python -m tests.support.ros2_peers robot DIR NAME X Y STEP_S MODEL DT [silent]
    python -m tests.support.ros2_peers pose DIR TOPIC X0 Y0 DX PERIOD_S

Each writes DIR/ready once its readers and writers exist and stops when DIR/stop appears
(60 s at most).  The stand-in robot integrates each cmd_vel as the simulator's motion model
(integrator: the body velocity rotated by yaw for STEP_S; unicycle: θ += ω·DT, then
x += v·cos θ·DT, y += v·sin θ·DT) and publishes odom after each, and every 50 ms; ``silent``
publishes none.
"""

import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import array, float32, float64, int32, sequence, uint8, uint32
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration


def T(pkg, name):
    return f"{pkg}::msg::dds_::{name}_"


@dataclass
class Time(IdlStruct, typename=T("builtin_interfaces", "Time")):
    sec: int32 = 0
    nanosec: uint32 = 0


@dataclass
class Header(IdlStruct, typename=T("std_msgs", "Header")):
    stamp: Time = field(default_factory=Time)
    frame_id: str = ""


@dataclass
class Vec(IdlStruct, typename=T("geometry_msgs", "Vector3")):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0


@dataclass
class Pt(IdlStruct, typename=T("geometry_msgs", "Point")):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0


@dataclass
class Quat(IdlStruct, typename=T("geometry_msgs", "Quaternion")):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0
    w: float64 = 1.0


@dataclass
class Pose(IdlStruct, typename=T("geometry_msgs", "Pose")):
    position: Pt = field(default_factory=Pt)
    orientation: Quat = field(default_factory=Quat)


@dataclass
class PoseArray(IdlStruct, typename=T("geometry_msgs", "PoseArray")):
    header: Header = field(default_factory=Header)
    poses: sequence[Pose] = field(default_factory=list)


@dataclass
class PoseStamped(IdlStruct, typename=T("geometry_msgs", "PoseStamped")):
    header: Header = field(default_factory=Header)
    pose: Pose = field(default_factory=Pose)


@dataclass
class Twist(IdlStruct, typename=T("geometry_msgs", "Twist")):
    linear: Vec = field(default_factory=Vec)
    angular: Vec = field(default_factory=Vec)


@dataclass
class PoseCov(IdlStruct, typename=T("geometry_msgs", "PoseWithCovariance")):
    pose: Pose = field(default_factory=Pose)
    covariance: array[float64, 36] = field(default_factory=lambda: [0.0] * 36)


@dataclass
class TwistCov(IdlStruct, typename=T("geometry_msgs", "TwistWithCovariance")):
    twist: Twist = field(default_factory=Twist)
    covariance: array[float64, 36] = field(default_factory=lambda: [0.0] * 36)


@dataclass
class Odometry(IdlStruct, typename=T("nav_msgs", "Odometry")):
    header: Header = field(default_factory=Header)
    child_frame_id: str = ""
    pose: PoseCov = field(default_factory=PoseCov)
    twist: TwistCov = field(default_factory=TwistCov)


@dataclass
class Color(IdlStruct, typename=T("std_msgs", "ColorRGBA")):
    r: float32 = 0.0
    g: float32 = 0.0
    b: float32 = 0.0
    a: float32 = 0.0


@dataclass
class Dur(IdlStruct, typename=T("builtin_interfaces", "Duration")):
    sec: int32 = 0
    nanosec: uint32 = 0


@dataclass
class Image(IdlStruct, typename=T("sensor_msgs", "CompressedImage")):
    header: Header = field(default_factory=Header)
    format: str = ""
    data: sequence[uint8] = field(default_factory=list)


@dataclass
class UV(IdlStruct, typename=T("visualization_msgs", "UVCoordinate")):
    u: float32 = 0.0
    v: float32 = 0.0


@dataclass
class Mesh(IdlStruct, typename=T("visualization_msgs", "MeshFile")):
    filename: str = ""
    data: sequence[uint8] = field(default_factory=list)


@dataclass
class Marker(IdlStruct, typename=T("visualization_msgs", "Marker")):
    header: Header = field(default_factory=Header)
    ns: str = ""
    id: int32 = 0
    type: int32 = 0
    action: int32 = 0
    pose: Pose = field(default_factory=Pose)
    scale: Vec = field(default_factory=Vec)
    color: Color = field(default_factory=Color)
    lifetime: Dur = field(default_factory=Dur)
    frame_locked: bool = False
    points: sequence[Pt] = field(default_factory=list)
    colors: sequence[Color] = field(default_factory=list)
    texture_resource: str = ""
    texture: Image = field(default_factory=Image)
    uv_coordinates: sequence[UV] = field(default_factory=list)
    text: str = ""
    mesh_resource: str = ""
    mesh_file: Mesh = field(default_factory=Mesh)
    mesh_use_embedded_materials: bool = False


@dataclass
class MarkerArray(IdlStruct, typename=T("visualization_msgs", "MarkerArray")):
    markers: sequence[Marker] = field(default_factory=list)


@dataclass
class Dim(IdlStruct, typename=T("std_msgs", "MultiArrayDimension")):
    label: str = ""
    size: uint32 = 0
    stride: uint32 = 0


@dataclass
class Layout(IdlStruct, typename=T("std_msgs", "MultiArrayLayout")):
    dim: sequence[Dim] = field(default_factory=list)
    data_offset: uint32 = 0


@dataclass
class F64Array(IdlStruct, typename=T("std_msgs", "Float64MultiArray")):
    layout: Layout = field(default_factory=Layout)
    data: sequence[float64] = field(default_factory=list)


QOS = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepAll)
dp = None


def endpoint(kind, name, cls):
    topic = Topic(dp, "rt" + name, cls)
    return (DataReader if kind == "r" else DataWriter)(dp, topic, qos=QOS)


def until_stop(folder: Path, tick):
    (folder / "ready").write_text("ready")
    end = time.monotonic() + 60
    while not (folder / "stop").exists() and time.monotonic() < end:
        tick()
        time.sleep(0.005)


def sub(folder: Path):
    types = {"/covtrack/agents": PoseArray, "/covtrack/targets": PoseArray,
             "/covtrack/markers": MarkerArray, "/covtrack/step": F64Array}
    readers = {name: endpoint("r", name, cls) for name, cls in types.items()}
    files = {n: open(folder / (n.strip("/").replace("/", "_") + ".jsonl"), "w") for n in readers}

    def tick():
        for name, r in readers.items():
            for s in r.take(100):
                if isinstance(s, types[name]):  # not the InvalidSample of a writer gone
                    files[name].write(json.dumps(as_plain(name, s)) + "\n")
                    files[name].flush()
    until_stop(folder, tick)


def as_plain(name, s):
    if name.endswith("markers"):
        return [{"ns": m.ns, "id": m.id, "type": m.type, "action": m.action,
                 "stamp": [m.header.stamp.sec, m.header.stamp.nanosec],
                 "points": [[p.x, p.y] for p in m.points]} for m in s.markers]
    if name.endswith("step"):
        return {"label": s.layout.dim[0].label, "data": s.data}
    return {"stamp": [s.header.stamp.sec, s.header.stamp.nanosec], "frame": s.header.frame_id,
            "poses": [[p.position.x, p.position.y, p.orientation.z, p.orientation.w]
                      for p in s.poses]}


def robot(folder: Path, name, x, y, step_s, model, dt, *, silent=False):
    cmd, odom = endpoint("r", f"/{name}/cmd_vel", Twist), endpoint("w", f"/{name}/odom", Odometry)
    state = {"x": float(x), "y": float(y), "th": 0.0, "v": (0.0, 0.0, 0.0), "last": 0.0}
    log = open(folder / f"{name}.jsonl", "w")

    def publish():
        s = state
        q = Quat(0.0, 0.0, math.sin(s["th"] / 2), math.cos(s["th"] / 2))
        o = Odometry(Header(Time(), "map"), "base_link", PoseCov(Pose(Pt(s["x"], s["y"]), q)),
                     TwistCov(Twist(Vec(s["v"][0], s["v"][1]), Vec(0.0, 0.0, s["v"][2]))))
        if not silent:
            odom.write(o)
        s["last"] = time.monotonic()

    def tick():
        for t in cmd.take(100):
            if not isinstance(t, Twist):
                continue
            vx, vy, wz = t.linear.x, t.linear.y, t.angular.z
            hold = float(step_s) if model == "integrator" else float(dt)
            state["th"] += wz * hold
            c, s = math.cos(state["th"]), math.sin(state["th"])
            state["x"] += (c * vx - s * vy) * hold
            state["y"] += (s * vx + c * vy) * hold
            state["v"] = (vx, vy, wz)
            log.write(json.dumps([vx, vy, wz, state["x"], state["y"]]) + "\n")
            log.flush()
            publish()
        if time.monotonic() - state["last"] > 0.05:
            publish()
    until_stop(folder, tick)


def pose(folder: Path, topic, x0, y0, dx, period):
    w = endpoint("w", topic, PoseStamped)
    log = open(folder / "poses.jsonl", "w")
    state = {"j": 0, "t": 0.0}

    def tick():
        if time.monotonic() - state["t"] >= float(period):
            j = state["j"]
            x, y = float(x0) + j * float(dx), float(y0)
            w.write(PoseStamped(Header(Time(), "map"), Pose(Pt(x, y))))
            log.write(json.dumps([j, x, y]) + "\n")
            log.flush()
            state["j"], state["t"] = j + 1, time.monotonic()
    until_stop(folder, tick)


if __name__ == "__main__":
    dp = DomainParticipant(0)
    what, folder, *rest = sys.argv[1:]
    flags = {"silent": True} if what == "robot" and rest[-1:] == ["silent"] else {}
    {"sub": sub, "robot": robot, "pose": pose}[what](Path(folder), *rest[:len(rest) - len(flags)],
                                                     **flags)
