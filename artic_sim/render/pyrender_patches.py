"""The changes this project makes to pyrender's internals, each with its reason.

pyrender is written for a GPU and physically based shading; here it mostly runs on Mesa's
llvmpipe (a CPU rasteriser) in short-lived processes, where its fixed costs dominate:

    import_pyrender_without_scipy  its import, without the SciPy that trimesh loads for
                                   features never used here (half the import's time)
    shader_cache                   a light-weight Blinn-Phong program for ``RenderFlags.FLAT``
                                   (the PBR shader costs several times more per pixel)
    fast_colour_readback           the colour buffer only (the depth image is never used)
    lean_forward_pass              one program bind and camera upload per pass, opaque
                                   meshes front to back, closed meshes' back faces culled
    set_msaa_samples               multisampling other than pyrender's fixed 4x
    update_vertex_buffer           new vertices of a deforming mesh written into its buffer
                                   (pyrender would make new buffers for a new mesh)
    release_context                the GL context freed without ``eglTerminate`` (which
                                   pyrender's own ``delete`` calls, breaking every other
                                   context in the process, MuJoCo's included)

Each works on one ``pyrender.OffscreenRenderer`` (``gl``) or its ``gl._renderer``; the
pixels they give are checked against a reference image (tests/render/test_render.py).
pyrender comes from the ``pyrender2`` fork, pyrender 0.1.45's code without its PyOpenGL pin:
it changes only packaging and NumPy 2 spellings (``six``, ``np.infty``, empty UV arrays), not
the renderer, EGL platform or scene code these patch, so every patch is still needed.
"""

from __future__ import annotations

from artic_sim.render import headless  # noqa: F401  (before OpenGL: EGL by default)

import itertools  # noqa: E402
import re  # noqa: E402

import numpy as np  # noqa: E402

_ADDED = itertools.count()  # the order in which mesh nodes were added, over the process


def in_order(node):
    """``node`` (just added to a scene) marked with its place in the order of adding: the
    lean forward pass's tie-break between meshes at the same distance (pyrender keeps a
    scene's nodes in a set, whose order varies from one renderer to the next)."""
    node.artic_rank = next(_ADDED)
    return node


def import_pyrender_without_scipy():
    """Import pyrender in a process that does nothing but render (the forked video worker
    of ``artic_sim.run.video_job``), with SciPy hidden from trimesh while it loads.

    trimesh imports scipy.spatial, scipy.sparse and scipy.optimize eagerly where they are
    installed, for features (k-d trees, convex hulls, graphs) this renderer never uses:
    about half of the pyrender import's time (docs/performance.md). Hidden, trimesh keeps
    placeholders that raise if one of those features is called. The process's later
    imports of SciPy work as usual. Never call this in a process that may use trimesh or
    SciPy for anything else, nor while other threads run (``sys.modules`` is the
    process's). Rendering after it gives the same pixels (tests/run/test_video_job.py)."""
    import sys

    if "pyrender" in sys.modules:
        return sys.modules["pyrender"]
    hide = "scipy" not in sys.modules
    if hide:
        sys.modules["scipy"] = None  # "import scipy..." raises ImportError meanwhile
    try:
        import pyrender
    except ImportError:  # a pyrender or trimesh that needs SciPy after all: the plain import
        for name in [m for m in sys.modules if m.split(".")[0] in ("pyrender", "trimesh")]:
            del sys.modules[name]
        if sys.modules.get("scipy", 0) is None:
            del sys.modules["scipy"]
        import pyrender
    finally:
        if hide and sys.modules.get("scipy", 0) is None:
            del sys.modules["scipy"]
    return pyrender



_VERT = """#version 330 core
layout(location = 0) in vec3 position;
#ifdef NORMAL_LOC
layout(location = NORMAL_LOC) in vec3 normal;
#endif
layout(location = INST_M_LOC) in mat4 inst_m;
uniform mat4 M;
uniform mat4 V;
uniform mat4 P;
out vec3 view_pos;
out vec3 view_normal;
void main()
{
    mat4 MV = V * M * inst_m;
    vec4 p = MV * vec4(position, 1.0);
    gl_Position = P * p;
    view_pos = p.xyz;
#ifdef NORMAL_LOC
    view_normal = mat3(MV) * normal;  // rigid transforms only: no inverse-transpose needed
#else
    view_normal = vec3(0.0, 0.0, 1.0);
#endif
}
"""

_FRAG = """#version 330 core
struct Material {
    vec3 emissive_factor;
    vec4 base_color_factor;
    float metallic_factor;
    float roughness_factor;
};
uniform Material material;
in vec3 view_pos;
in vec3 view_normal;
out vec4 frag_color;
void main()
{
    vec3 n = normalize(view_normal);
    vec3 v = normalize(-view_pos);
    float facing = dot(n, v);
    if (facing < 0.0) { n = -n; facing = -facing; }  // two-sided (cut-away interiors)
    vec3 key = normalize(vec3(-0.35, 0.75, 0.55));   // from above, camera-left
    vec3 base = material.base_color_factor.rgb;
    float diffuse = 0.30 + 0.50 * max(dot(n, key), 0.0) + 0.35 * facing;
    float h = max(dot(n, normalize(key + v)), 0.0);
    float h8 = h * h; h8 *= h8; h8 *= h8;
    float h32 = h8 * h8; h32 *= h32;
    float spec = 0.22 * (h32 * h8);  // h^40 by multiplying: a CPU rasteriser's pow is dear
    frag_color = vec4(clamp(base * diffuse + vec3(spec), 0.0, 1.0), 1.0);
}
"""


def shader_cache():
    """A pyrender shader cache that serves one light-weight two-light Blinn-Phong program.

    pyrender's physically based shader costs several times more per pixel on Mesa's
    llvmpipe (CPU rasteriser);
    rendering with ``RenderFlags.FLAT`` asks this cache for its program, and the lights are
    fixed in view space (a key light from above and a head light), so no light uniforms.
    """
    from pyrender.shader_program import ShaderProgram, ShaderProgramCache

    class _Program(ShaderProgram):
        def _load(self, shader_filename):
            text = _VERT if shader_filename.endswith(".vert") else _FRAG

            def ifdef(mo):
                return "#if 1" if mo.group(1) in self.defines else "#if 0"

            text = re.sub(r"#ifdef\s+([A-Za-z_][A-Za-z_0-9]*)\s*$", ifdef, text, flags=re.M)
            for name, value in self.defines.items():
                text = text.replace(name, str(value))
            return text

    class _Cache(ShaderProgramCache):
        def get_program(self, vertex_shader, fragment_shader, geometry_shader=None,
                        defines=None):
            import OpenGL.contextdata

            if not str(vertex_shader).startswith("flat"):
                return super().get_program(vertex_shader, fragment_shader, geometry_shader,
                                           defines)
            defines = dict(defines or {})
            key = (OpenGL.contextdata.getContext(), tuple(sorted(defines.items())))
            if key not in self._program_cache:
                self._program_cache[key] = _Program("artic.vert", "artic.frag", None, defines)
            return self._program_cache[key]

    return _Cache()


def fast_colour_readback(renderer):
    """Replace pyrender's framebuffer read (colour and depth, depth linearised in numpy) by a
    colour-only read: the depth image is never used here."""
    from OpenGL.GL import (GL_COLOR_BUFFER_BIT, GL_DRAW_FRAMEBUFFER, GL_LINEAR,
                           GL_PACK_ALIGNMENT, GL_READ_FRAMEBUFFER, GL_RGB, GL_UNSIGNED_BYTE,
                           glBindFramebuffer, glBlitFramebuffer, glPixelStorei, glReadPixels)

    def read(scene, flags):
        w, h = renderer._main_fb_dims
        glBindFramebuffer(GL_READ_FRAMEBUFFER, renderer._main_fb_ms)
        glBindFramebuffer(GL_DRAW_FRAMEBUFFER, renderer._main_fb)
        glBlitFramebuffer(0, 0, w, h, 0, 0, w, h, GL_COLOR_BUFFER_BIT, GL_LINEAR)
        glBindFramebuffer(GL_READ_FRAMEBUFFER, renderer._main_fb)
        glPixelStorei(GL_PACK_ALIGNMENT, 1)
        buf = glReadPixels(0, 0, w, h, GL_RGB, GL_UNSIGNED_BYTE)
        color = np.frombuffer(buf, dtype=np.uint8).reshape(h, w, 3)[::-1]
        return color, None

    renderer._read_main_framebuffer = read


def lean_forward_pass(renderer, open_nodes=()):
    """Replace pyrender's forward pass, for the light-weight shader (``RenderFlags.FLAT``)
    only, by a lean one: the program is bound and the camera uniforms set once per pass,
    uniform locations are looked up once per program, node poses are read directly (every
    node hangs from the scene root), and the opaque meshes are drawn front to back (nearest
    bounding-box centre first, ties in the order the nodes were added) so that the depth
    test rejects hidden fragments before shading; blending is off (pyrender's opaque
    ``ONE, ZERO`` blend gives the same pixels); the back faces of closed meshes are culled
    (the meshes cut open at the midsagittal plane, ``open_nodes``, stay double-sided; the
    image is the same but for isolated silhouette pixels, tests/render/test_render.py).
    Segmentation and other passes still go through pyrender. Draw calls are the same: one
    instanced draw per primitive, through PyOpenGL's raw entry points with their arguments
    prepared once per primitive (``artic_sim.render.lean_pass``)."""
    from artic_sim.render.lean_pass import LeanForwardPass

    renderer._forward_pass = LeanForwardPass(renderer, open_nodes)


def set_msaa_samples(gl, scene, flags, samples: int) -> None:
    """Re-specify pyrender's multisample colour/depth buffers with ``samples`` samples
    (0 = no anti-aliasing: about 3x faster on llvmpipe); pyrender fixes them at 4."""
    from OpenGL.GL import (GL_DEPTH_COMPONENT24, GL_RENDERBUFFER, GL_RGBA,
                           glBindRenderbuffer, glRenderbufferStorageMultisample)

    gl.render(scene, flags=flags)  # creates the framebuffers
    r = gl._renderer
    gl._platform.make_current()
    w, h = r._main_fb_dims
    glBindRenderbuffer(GL_RENDERBUFFER, r._main_cb_ms)
    glRenderbufferStorageMultisample(GL_RENDERBUFFER, samples, GL_RGBA, w, h)
    glBindRenderbuffer(GL_RENDERBUFFER, r._main_db_ms)
    glRenderbufferStorageMultisample(GL_RENDERBUFFER, samples, GL_DEPTH_COMPONENT24, w, h)
    glBindRenderbuffer(GL_RENDERBUFFER, 0)


def update_vertex_buffer(gl, prim, verts: np.ndarray, normals: np.ndarray,
                         current: bool = False) -> None:
    """Write new vertex positions and normals (V, 3) into ``prim``, in place: its numpy
    arrays and, once it is on the GPU, its interleaved vertex buffer (glBufferSubData; no
    new buffers, no scene change: a deforming mesh costs one upload a frame).
    ``current``: ``gl``'s context is current already (one make_current for many meshes)."""
    from artic_sim.render.lean_pass import VertexUpload

    global _UPLOAD
    if _UPLOAD is None:
        _UPLOAD = VertexUpload()
    if not current and prim._vaid is not None:
        gl._platform.make_current()
    _UPLOAD(prim, verts, normals)


_UPLOAD = None  # the process's VertexUpload (its staging arrays, per primitive)


def release_context(gl) -> None:
    """Free ``gl``'s GL context. On EGL the display is not terminated (pyrender's own
    ``delete`` would call ``eglTerminate``, breaking every other context in the process,
    MuJoCo's included)."""
    platform = getattr(gl, "_platform", None)
    if type(platform).__name__ != "EGLPlatform":
        gl.delete()
        return
    from OpenGL.EGL import EGL_NO_CONTEXT, EGL_NO_SURFACE, eglDestroyContext, eglMakeCurrent

    platform.make_current()
    gl._renderer.delete()
    display, context = platform._egl_display, platform._egl_context
    eglMakeCurrent(display, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT)
    eglDestroyContext(display, context)
    platform._egl_context = None
    platform._egl_display = None
