"""The mirror's messages encoded straight to CDR bytes, without building IDL objects.

cyclonedds-python serialises a sample field by field in Python: a MarkerArray of N = 100 agents
(about 5 600 points) took ~45 ms to build and write that way, several times the step of a small
run.  Here each step's four messages (the same as ``content.step_messages``, byte for byte: a
test compares the two) are written with ``struct`` and numpy.  XCDR1, little endian, final
structs: the encapsulation header ``00 01 00 00``, then each field aligned to its size from the
start of the payload; a string is its length with the NUL, its bytes and a NUL; a sequence its
count and its elements.
"""

from __future__ import annotations

import struct

import numpy as np

from covtrack.supervisor.ros2 import content as C

HEADER = b"\x00\x01\x00\x00"
_UNIT = np.asarray(C._UNIT, dtype=np.float64)


class Cdr:
    def __init__(self) -> None:
        self.buf = bytearray(HEADER)

    def align(self, n: int) -> None:
        self.buf += b"\0" * (-(len(self.buf) - 4) % n)

    def u32(self, *values: int) -> None:
        self.align(4)
        self.buf += struct.pack(f"<{len(values)}I", *values)

    def i32(self, *values: int) -> None:
        self.align(4)
        self.buf += struct.pack(f"<{len(values)}i", *values)

    def f32(self, *values: float) -> None:
        self.align(4)
        self.buf += struct.pack(f"<{len(values)}f", *values)

    def f64(self, values) -> None:
        self.align(8)
        self.buf += np.ascontiguousarray(values, dtype="<f8").tobytes()

    def string(self, text: str) -> None:
        data = text.encode() + b"\0"
        self.u32(len(data))
        self.buf += data

    def header(self, sec: int, nanosec: int) -> None:
        self.i32(sec)
        self.u32(nanosec)
        self.string(C.FRAME)


def _stamp(k: int, step_s: float) -> tuple[int, int]:
    ns = round(k * step_s * 1e9)
    return ns // 1_000_000_000, ns % 1_000_000_000


def pose_array(items: list[dict], stamp: tuple[int, int]) -> bytes:
    out = Cdr()
    out.header(*stamp)
    out.u32(len(items))
    if items:
        rows = np.zeros((len(items), 7))
        rows[:, :2] = [it["pos"] for it in items]
        yaw = np.asarray([it.get("heading") or 0.0 for it in items], dtype=np.float64)
        rows[:, 5], rows[:, 6] = np.sin(0.5 * yaw), np.cos(0.5 * yaw)
        out.f64(rows)
    return bytes(out.buf)


def _marker(out: Cdr, stamp, ns: str, i: int, kind: int, points, *, color, width: float,
            action: int = 0) -> None:
    out.header(*stamp)
    out.string(ns)
    out.i32(i, kind, action)
    out.f64((0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, width, 0.0, 0.0))  # pose, scale
    out.f32(*color)
    out.i32(0)
    out.u32(0)  # lifetime
    out.buf += b"\0"  # frame_locked
    out.u32(len(points))
    if len(points):
        xyz = np.zeros((len(points), 3))
        xyz[:, :2] = points
        out.f64(xyz)
    out.u32(0)  # colors
    out.string("")  # texture_resource
    out.i32(0)
    out.u32(0)
    out.string("")  # texture: its header
    out.string("")  # format
    out.u32(0)  # data
    out.u32(0)  # uv_coordinates
    out.string("")  # text
    out.string("")  # mesh_resource
    out.string("")  # mesh_file: filename
    out.u32(0)  # data
    out.buf += b"\0"  # mesh_use_embedded_materials


def markers(record: dict, stamp, radius: float, area) -> bytes:
    agents = record["agents"]
    cells = [a for a in agents if len(a.get("cell") or []) >= 3]
    rect = record.get("rect") or area
    out = Cdr()
    out.u32(1 + len(cells) + len(agents) + 1 + (rect is not None))
    _marker(out, stamp, "", 0, 0, (), color=(0.0, 0.0, 0.0, 0.0), width=0.0, action=3)
    for a in cells:
        cell = np.asarray(a["cell"], dtype=np.float64)
        _marker(out, stamp, "cells", a["id"], 4, np.vstack([cell, cell[:1]]), color=C.CELL,
                width=0.03)
    for a in agents:
        _marker(out, stamp, "sensing", a["id"], 4, np.asarray(a["pos"]) + radius * _UNIT,
                color=C.DISK, width=0.01)
    where = {a["id"]: a["pos"] for a in agents}
    edges = [where[e] for edge in record["mst_edges"] for e in edge]
    _marker(out, stamp, "tree", 0, 5, np.asarray(edges, dtype=np.float64).reshape(-1, 2),
            color=C.TREE, width=0.05)
    if rect is not None:
        x0, x1, y0, y1 = rect
        box = [(x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0)]
        _marker(out, stamp, "rect", 0, 4, box, color=C.RECT, width=0.04)
    return bytes(out.buf)


def step_values(k: int, step_s: float, row: dict) -> bytes:
    values = [float(k), k * step_s, *(C._number(row.get(f)) for f in C.STEP_FIELDS[2:])]
    out = Cdr()
    out.u32(1)
    out.string(",".join(C.STEP_FIELDS))
    out.u32(len(values), len(values), 0)  # size, stride; data_offset
    out.u32(len(values))
    out.f64(values)
    return bytes(out.buf)


def step_messages(record: dict, row: dict, step_s: float, radius: float,
                  area=None) -> list[tuple[str, bytes]]:
    """``content.step_messages`` as CDR bytes (what ``Marker.serialize()`` etc. give)."""
    k = record["step"]
    stamp = _stamp(k, step_s)
    return [(C.TOPICS[0], pose_array(record["agents"], stamp)),
            (C.TOPICS[1], pose_array(record["targets"], stamp)),
            (C.TOPICS[2], markers(record, stamp, radius, area)),
            (C.TOPICS[3], step_values(k, step_s, row))]
