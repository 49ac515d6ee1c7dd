"""The lean forward pass and in-place vertex uploads (``artic_sim.render.pyrender_patches``).

A video frame draws a score of small meshes per view, each with a handful of GL calls; on
Mesa's llvmpipe the Python side of those calls (PyOpenGL's argument conversion and its
error check after every call) costs about as much as the CPU rasteriser's work on the
meshes' triangles. So the draw loop here calls PyOpenGL's raw entry points with arguments
prepared once per primitive (its program, uniform locations, colour, vertex array and
counts) and checks for a GL error once per pass; the pixels are those of pyrender's own
loop (tests/render/test_render.py).
"""

from __future__ import annotations

import ctypes
import weakref

import numpy as np

UNIFORMS = ("M", "V", "P", "material.base_color_factor", "material.emissive_factor",
            "material.metallic_factor", "material.roughness_factor")


def _floats(values) -> ctypes.Array:
    """A ctypes float array of ``values`` (what the raw uniform calls take without
    conversion)."""
    flat = np.asarray(values, np.float32).ravel()
    return (ctypes.c_float * len(flat))(*flat)


class _Draw:
    """One primitive's draw, prepared: its program and uniform locations, its material's
    uniforms as ctypes arrays, its vertex array and counts."""

    __slots__ = ("program", "program_id", "loc", "colour", "emissive", "metallic",
                 "roughness", "vaid", "mode", "count", "indexed", "n_inst")

    def __init__(self, renderer, prim, flags, locations):
        from pyrender.constants import ProgramFlags

        self.program = renderer._get_primitive_program(prim, flags, ProgramFlags.USE_MATERIAL)
        self.program_id = int(self.program._program_id)
        self.loc = locations(self.program_id)
        mat = prim.material
        self.colour = _floats(mat.baseColorFactor)
        self.emissive = _floats(mat.emissiveFactor)
        self.metallic, self.roughness = float(mat.metallicFactor), float(mat.roughnessFactor)
        self.vaid = int(prim._vaid)
        self.mode = int(prim.mode)
        self.indexed = prim.indices is not None
        self.count = int(prim.indices.size if self.indexed else len(prim.positions))
        self.n_inst = 1 if prim.poses is None else len(prim.poses)


class LeanForwardPass:
    """The forward pass of ``pyrender_patches.lean_forward_pass``, called as pyrender calls
    its own (see there for what it does)."""

    def __init__(self, renderer, open_nodes):
        self.renderer = renderer
        self.stock = renderer._forward_pass
        # meshes open at the midsagittal cut show their inside: drawn double-sided; every
        # other mesh is closed and wound outwards, so its back faces are never visible
        self.open_nodes = set(open_nodes)
        self.cull_back_faces = True  # False: every mesh double-sided (tests compare)
        self.locations: dict = {}  # program id -> {uniform name: location}
        self.order: dict = {}  # node -> (order of adding: the tie-break, local box centre)
        self.draws = weakref.WeakKeyDictionary()  # primitive -> {flags: _Draw}
        self._pose = (ctypes.c_float * 16)()  # the model matrix of the draw being made
        self._pose_np = np.frombuffer(self._pose, np.float32).reshape(4, 4)

    def __call__(self, scene, flags, seg_node_map=None):
        from OpenGL.GL import (GL_BLEND, GL_COLOR_BUFFER_BIT, GL_CULL_FACE,
                               GL_DEPTH_BUFFER_BIT, GL_FILL, GL_FRONT_AND_BACK,
                               GL_MULTISAMPLE, GL_PROGRAM_POINT_SIZE, glClear, glClearColor,
                               glDisable, glEnable, glFlush, glGetError, glPolygonMode)
        from OpenGL.raw.GL.VERSION.GL_1_0 import glDisable as raw_disable
        from OpenGL.raw.GL.VERSION.GL_1_0 import glEnable as raw_enable
        from OpenGL.raw.GL.VERSION.GL_2_0 import glUseProgram
        from pyrender.constants import RenderFlags

        if not flags & RenderFlags.FLAT or flags & (RenderFlags.SEG | RenderFlags.DEPTH_ONLY):
            return self.stock(scene, flags, seg_node_map=seg_node_map)
        r = self.renderer
        r._configure_forward_pass_viewport(flags)
        glClearColor(*scene.bg_color)
        glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT)
        glEnable(GL_MULTISAMPLE)
        glDisable(GL_BLEND)
        glDisable(GL_CULL_FACE)
        glDisable(GL_PROGRAM_POINT_SIZE)
        glPolygonMode(GL_FRONT_AND_BACK, GL_FILL)
        V, P = r._get_camera_matrices(scene)
        camera = (_floats(V), _floats(P))
        culling, bound = False, None
        for node, pose in self.front_to_back(scene, np.linalg.inv(V)[:3, 3]):
            cull = self.cull_back_faces and node not in self.open_nodes
            if cull != culling:
                (raw_enable if cull else raw_disable)(GL_CULL_FACE)
                culling = cull
            for prim in node.mesh.primitives:
                bound = self.draw(self.prepared(prim, flags), pose, camera, bound)
        glUseProgram(0)
        glDisable(GL_CULL_FACE)
        error = glGetError()  # the raw calls above do not check: once per pass here
        if error:
            from OpenGL.error import GLError

            raise GLError(error, "lean forward pass")
        glFlush()
        return r._read_main_framebuffer(scene, flags)

    def front_to_back(self, scene, camera_m: np.ndarray) -> list:
        """[(node, pose)] of the visible mesh nodes, nearest bounding-box centre first."""
        items = []
        for node in scene.mesh_nodes:
            mesh = node.mesh
            if not mesh.is_visible:
                continue
            if node not in self.order:  # the order of adding and box centre (node frame)
                pts = np.vstack([np.asarray(pr.positions) for pr in mesh.primitives])
                rank = getattr(node, "artic_rank", float(len(self.order)) + 1e15)
                self.order[node] = (rank, 0.5 * (pts.min(axis=0) + pts.max(axis=0)))
            index, local_centre = self.order[node]
            pose = node.matrix
            centre = pose[:3, :3] @ local_centre + pose[:3, 3]
            d = centre - camera_m
            items.append((float(d @ d), index, node, pose))
        items.sort(key=lambda it: it[:2])
        return [(node, pose) for _, _, node, pose in items]

    def prepared(self, prim, flags) -> _Draw:
        """``prim``'s :class:`_Draw` for ``flags`` (made on its first draw)."""
        per_flags = self.draws.get(prim)
        if per_flags is None:
            per_flags = self.draws[prim] = {}
        draw = per_flags.get(flags)
        if draw is None or draw.vaid != prim._vaid:
            draw = per_flags[flags] = _Draw(self.renderer, prim, flags, self.uniform_locations)
        return draw

    def draw(self, d: _Draw, pose: np.ndarray, camera: tuple, bound):
        """One instanced draw at ``pose``; returns the program bound now (the camera
        uniforms, ``camera`` = (V, P), are set when it changes)."""
        from OpenGL.raw.GL.VERSION.GL_2_0 import (glUniform1f, glUniform3fv, glUniform4fv,
                                                  glUniformMatrix4fv, glUseProgram)
        from OpenGL.raw.GL.VERSION.GL_3_0 import glBindVertexArray
        from OpenGL.raw.GL.VERSION.GL_3_1 import (glDrawArraysInstanced,
                                                  glDrawElementsInstanced)

        loc = d.loc
        if d.program is not bound:
            glUseProgram(d.program_id)
            glUniformMatrix4fv(loc["V"], 1, 1, camera[0])  # 1: GL_TRUE, row-major
            glUniformMatrix4fv(loc["P"], 1, 1, camera[1])
        self._pose_np[:] = pose
        glUniformMatrix4fv(loc["M"], 1, 1, self._pose)
        glUniform4fv(loc["material.base_color_factor"], 1, d.colour)
        if loc["material.emissive_factor"] >= 0:  # unused by the light-weight shader
            glUniform3fv(loc["material.emissive_factor"], 1, d.emissive)
        if loc["material.metallic_factor"] >= 0:
            glUniform1f(loc["material.metallic_factor"], d.metallic)
        if loc["material.roughness_factor"] >= 0:
            glUniform1f(loc["material.roughness_factor"], d.roughness)
        glBindVertexArray(d.vaid)
        if d.indexed:
            glDrawElementsInstanced(d.mode, d.count, 0x1405, None, d.n_inst)  # GL_UNSIGNED_INT
        else:  # flat-shaded meshes are unindexed triangle lists
            glDrawArraysInstanced(d.mode, 0, d.count, d.n_inst)
        glBindVertexArray(0)
        return d.program

    def uniform_locations(self, program_id: int) -> dict:
        if program_id not in self.locations:
            from OpenGL.GL import glGetUniformLocation

            self.locations[program_id] = {n: int(glGetUniformLocation(program_id, n))
                                          for n in UNIFORMS}
        return self.locations[program_id]


class VertexUpload:
    """New vertex positions and normals (V, 3) of deforming meshes written into their
    primitives in place: the numpy arrays and, once on the GPU, the interleaved vertex
    buffer (one raw glBufferSubData from an interleaved array kept per primitive)."""

    def __init__(self):
        self.staging = weakref.WeakKeyDictionary()  # primitive -> (V, 6) float32

    def __call__(self, prim, verts: np.ndarray, normals: np.ndarray) -> None:
        prim.positions[:] = verts
        prim.normals[:] = normals
        if prim._vaid is None:  # not uploaded yet: the first render uploads these arrays
            return
        from OpenGL.raw.GL.VERSION.GL_1_5 import glBindBuffer, glBufferSubData

        buf = self.staging.get(prim)
        if buf is None or len(buf) != len(verts):
            buf = self.staging[prim] = np.empty((len(verts), 6), np.float32)
        buf[:, :3] = prim.positions
        buf[:, 3:] = prim.normals
        glBindBuffer(0x8892, int(prim._buffers[0]))  # GL_ARRAY_BUFFER
        glBufferSubData(0x8892, 0, buf.nbytes, ctypes.c_void_p(buf.ctypes.data))
        glBindBuffer(0x8892, 0)
