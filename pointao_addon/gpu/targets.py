"""Offscreen targets: named colour textures with their framebuffer, the pool a renderer keeps
them in, and reading them back as NumPy arrays."""

from __future__ import annotations

import gpu
import numpy as np


def buffer_to_array(buf, shape) -> np.ndarray:
    """A gpu.types.Buffer as an array. Multi-dimensional Buffers export wrong strides
    through the buffer protocol (bpy 4.5), so flatten the Buffer first."""
    total = int(np.prod(shape))
    buf.dimensions = total
    return np.array(buf, dtype=np.float32, copy=True).reshape(shape)


def float_buffer(arr: np.ndarray) -> gpu.types.Buffer:
    flat = np.ascontiguousarray(arr, dtype=np.float32).ravel()
    return gpu.types.Buffer("FLOAT", flat.size, flat)


class Target:
    """Named colour textures of one size with their framebuffer (and optionally a depth
    texture): ``attachments`` is ((name, texture format), ...), in the order of the fragment
    shader's outputs."""

    def __init__(self, size, attachments, depth=False):
        self.size = size
        self.attachments = tuple(attachments)
        self.names = tuple(name for name, _ in self.attachments)
        self.textures = [gpu.types.GPUTexture(size, format=f) for _, f in self.attachments]
        self.depth = gpu.types.GPUTexture(size, format="DEPTH_COMPONENT32F") if depth else None
        self.partial = False  # some attachments freed (drop): not to be drawn into again
        if self.depth is not None:
            self.fb = gpu.types.GPUFrameBuffer(depth_slot=self.depth, color_slots=tuple(self.textures))
        else:
            self.fb = gpu.types.GPUFrameBuffer(color_slots=tuple(self.textures))

    def texture(self, name: str) -> gpu.types.GPUTexture:
        return self.textures[self.names.index(name)]

    def drop(self, names) -> None:
        """Free these attachments ("depth": the depth texture); Blender detaches a freed
        texture from the framebuffer. The target is partial from then on: the pool makes it
        anew when it is asked for again."""
        for name in names:
            if name == "depth":
                self.depth = None
            else:
                self.textures[self.names.index(name)] = None
            self.partial = True

    def finish(self):
        """Wait for the GPU: a one-pixel read back cannot return before the target is drawn."""
        with self.fb.bind():
            self.fb.read_color(0, 0, 1, 1, 1, 0, "FLOAT")

    def read(self, name: str, channels: int) -> np.ndarray:
        w, h = self.size
        buf = gpu.types.Buffer("FLOAT", w * h * channels)
        with self.fb.bind():
            self.fb.read_color(0, 0, w, h, channels, self.names.index(name), "FLOAT", data=buf)
        return buffer_to_array(buf, (h, w, channels))


def attachments(layout) -> tuple:
    return tuple((name, fmt) for name, fmt, _, _ in layout)


def shader_outputs(layout) -> tuple:
    return tuple((typ, var) for _, _, typ, var in layout)


class TargetPool(dict):
    """A renderer's targets by key (``pool[key]``); ``get_target`` makes one anew when its
    size or attachments change, so a pass asks for what it needs each frame."""

    def get_target(self, key, size, attachments, depth=False) -> Target:
        t = self.get(key)
        if t is None or t.size != tuple(size) or t.attachments != tuple(attachments) or t.partial:
            t = self[key] = Target(tuple(size), attachments, depth)
        return t

    def texture(self, key: str, attachment: str) -> gpu.types.GPUTexture:
        return self[key].texture(attachment)

    def textures(self, inputs: dict) -> dict:
        """Sampler name -> texture, for a pass's inputs (sampler name -> (target, attachment))."""
        return {name: self.texture(*src) for name, src in inputs.items()}
