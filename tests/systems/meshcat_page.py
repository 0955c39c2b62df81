"""Reading a Meshcat page back: a minimal msgpack decoder for Meshcat's
packed messages, the commands a StaticHtml page embeds (objects, animation
tracks) and where a point of W lands in the browser's picture. Shared by the
visualizer's tests and the browser's."""

import base64
import math
import re
import struct

import numpy as np

EXT = {0xC7: 1, 0xC8: 2, 0xC9: 4, 0xD4: 0, 0xD5: 0, 0xD6: 0, 0xD7: 0, 0xD8: 0}
FIXEXT = {0xD4: 1, 0xD5: 2, 0xD6: 4, 0xD7: 8, 0xD8: 16}


class Ext:
    """A msgpack extension value; Meshcat's float arrays are type 0x17
    (little-endian float32)."""

    def __init__(self, code, raw):
        self.code, self.raw = code, raw

    def floats(self):
        assert self.code == 0x17, hex(self.code)
        return list(struct.unpack(f"<{len(self.raw) // 4}f", self.raw))


def unpack(data: bytes):
    """A minimal msgpack decoder, enough for Meshcat's packed messages."""

    def read(i):
        b = data[i]
        i += 1
        if b <= 0x7F:
            return b, i
        if b >= 0xE0:
            return b - 0x100, i
        if 0x80 <= b <= 0x8F:
            return read_map(i, b & 0x0F)
        if 0x90 <= b <= 0x9F:
            return read_array(i, b & 0x0F)
        if 0xA0 <= b <= 0xBF:
            n = b & 0x1F
            return data[i : i + n].decode(), i + n
        fixed = {
            0xC0: (0, lambda s: None),
            0xC2: (0, lambda s: False),
            0xC3: (0, lambda s: True),
            0xCA: (4, lambda s: struct.unpack(">f", s)[0]),
            0xCB: (8, lambda s: struct.unpack(">d", s)[0]),
            0xCC: (1, lambda s: s[0]),
            0xCD: (2, lambda s: struct.unpack(">H", s)[0]),
            0xCE: (4, lambda s: struct.unpack(">I", s)[0]),
            0xCF: (8, lambda s: struct.unpack(">Q", s)[0]),
            0xD0: (1, lambda s: struct.unpack(">b", s)[0]),
            0xD1: (2, lambda s: struct.unpack(">h", s)[0]),
            0xD2: (4, lambda s: struct.unpack(">i", s)[0]),
            0xD3: (8, lambda s: struct.unpack(">q", s)[0]),
        }
        if b in fixed:
            n, f = fixed[b]
            return f(data[i : i + n]), i + n
        sized = {  # type byte: (length bytes, kind)
            0xC4: (1, "bin"),
            0xC5: (2, "bin"),
            0xC6: (4, "bin"),
            0xD9: (1, "str"),
            0xDA: (2, "str"),
            0xDB: (4, "str"),
            0xDC: (2, "array"),
            0xDD: (4, "array"),
            0xDE: (2, "map"),
            0xDF: (4, "map"),
        }
        if b in EXT:  # three.js typed arrays (meshcat's ext types)
            k = EXT[b]
            n = int.from_bytes(data[i : i + k], "big") if k else FIXEXT[b]
            code, raw = data[i + k], data[i + k + 1 : i + k + 1 + n]
            return Ext(code, raw), i + k + 1 + n
        if b not in sized:
            raise ValueError(f"msgpack type 0x{b:02x} not handled")
        k, kind = sized[b]
        n = int.from_bytes(data[i : i + k], "big")
        i += k
        if kind == "array":
            return read_array(i, n)
        if kind == "map":
            return read_map(i, n)
        raw = data[i : i + n]
        return (raw.decode() if kind == "str" else raw), i + n

    def read_array(i, n):
        out = []
        for _ in range(n):
            v, i = read(i)
            out.append(v)
        return out, i

    def read_map(i, n):
        out = {}
        for _ in range(n):
            k, i = read(i)
            v, i = read(i)
            out[k] = v
        return out, i

    value, end = read(0)
    assert end == len(data)
    return value


def commands(html: str) -> list[dict]:
    """Every command embedded in a Meshcat StaticHtml page, in order."""
    return [
        unpack(base64.b64decode(b64))
        for b64 in re.findall(
            r'fetch\("data:application/octet-binary;base64,([^"]*)"', html
        )
    ]


def animation_of(html: str) -> dict:
    """The set_animation command embedded in a Meshcat StaticHtml page."""
    for msg in commands(html):
        if msg.get("type") == "set_animation":
            return msg
    raise AssertionError("no set_animation command in the page")


def tracks_of(html: str) -> dict:
    """{path: {track name: track}} of the page's animation."""
    return {
        a["path"]: {t["name"]: t for t in a["clip"]["tracks"]}
        for a in animation_of(html)["animations"]
    }


def object_paths(html: str) -> set:
    """The paths of every set_object command of the page."""
    return {m["path"] for m in commands(html) if m.get("type") == "set_object"}


def value_at(track: dict, frame: float):
    """A discrete track's value at a frame: its last key at or before it
    (three.js holds the first key's value before it)."""
    keys = track["keys"]
    value = keys[0]["value"]
    for key in keys:
        if key["time"] <= frame + 1e-9:
            value = key["value"]
    return value


def project(p_W, view_from, view_to, width: int, height: int, fov_deg=75.0):
    """(u, v) px of points p_W (n × 3) in a width × height picture of
    Meshcat's camera at view_from looking at view_to, +z up (three.js's
    lookAt), with a vertical field of view of fov_deg."""
    p_W = np.atleast_2d(np.asarray(p_W, dtype=float))
    view_from = np.asarray(view_from, dtype=float)
    back = view_from - np.asarray(view_to, dtype=float)
    back /= np.linalg.norm(back)
    right = np.cross([0.0, 0.0, 1.0], back)
    right /= np.linalg.norm(right)
    up = np.cross(back, right)
    d = p_W - view_from
    depth = -(d @ back)
    f = 0.5 * height / math.tan(math.radians(fov_deg) / 2.0)
    u = 0.5 * width + f * (d @ right) / depth
    v = 0.5 * height - f * (d @ up) / depth
    return np.column_stack([u, v])


def hud_pixels(box, width: int, height: int):
    """(left, top, right, bottom) px of a visualizer.hud_boxes box."""
    left, bottom, right, top = box
    return (
        int(round(0.5 * width + left * height)),
        int(round(0.5 * height - top * height)),
        int(round(0.5 * width + right * height)),
        int(round(0.5 * height - bottom * height)),
    )
