"""pyrender backend: the same interface on pyrender's OffscreenRenderer (slower, independent).

- Meshes are merged to keep node counts low (per-node overhead dominates, notes/rendering.md):
  static RGB geometry in one node per (class is tree, texture) group, static id geometry in a
  single node; each transient object gets its own pair of nodes (RGB + id) so it can move.
- Labels and depth come from one pass with RenderFlags.SEG (no MSAA, unlit) in which our own
  shader (shaders/instance_id.*) draws each vertex's colour = instance id in 24-bit RGB; the
  class follows from the instance. RGB is pyrender's normal lit pass.
- Orthographic depth comes back through pyrender's perspective formula: inverted here.
- Under OSMesa, `OpenGL.contextdata.getContext` is patched to return the context's integer
  address so pyrender's shader cache hits (otherwise every draw recompiles and leaks).
"""

from __future__ import annotations

import os

import numpy as np

from simworld.render import gl

_PLAT = gl.select_platform()
from simworld.render import pyrender_gl  # noqa: E402,F401 (patches pyrender's GL platform)

import pyrender  # noqa: E402
from pyrender.constants import BufFlags, RenderFlags  # noqa: E402
from pyrender.shader_program import ShaderProgramCache  # noqa: E402

from simworld.classes import TREE  # noqa: E402
from simworld.geometry import OrthoCamera  # noqa: E402
from simworld.scene import Scene, SceneObject  # noqa: E402
from simworld.render.appearance import Appearance  # noqa: E402
from simworld.render.base import RawView, Renderer, RenderOptions  # noqa: E402

_SHADERS = os.path.join(os.path.dirname(__file__), "shaders")
_GL_FROM_CV = np.diag([1.0, -1.0, -1.0, 1.0])  # OpenCV camera axes -> OpenGL camera axes


def _id_color(iid: int) -> np.ndarray:
    return np.array([iid & 255, (iid >> 8) & 255, (iid >> 16) & 255, 255], np.float32) / 255.0


def _soup(objs: list[SceneObject], world: bool):
    """Unshared-vertex triangle soup of objects: positions (3F, 3), flat normals (3F, 3),
    texcoords (3F, 2) or None, per-vertex rgb (3F, 3), per-vertex instance id (3F,)."""
    P, N, T, C, I = [], [], [], [], []
    for o in objs:
        v = o.world_vertices() if world else o.vertices
        tri = v[o.faces]                                   # (F, 3, 3)
        n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
        P.append(tri.reshape(-1, 3))
        N.append(np.repeat(n, 3, axis=0))
        if o.texcoords is not None:
            T.append(np.asarray(o.texcoords, float)[o.faces].reshape(-1, 2))
        C.append(np.tile(np.asarray(o.rgb, float), (3 * len(o.faces), 1)))
        I.append(np.full(3 * len(o.faces), o.instance_id, np.int64))
    cat = lambda xs: np.concatenate(xs) if xs else None
    return cat(P), cat(N), (cat(T) if len(T) == len(objs) and T else None), cat(C), cat(I)


class PyrenderRenderer(Renderer):
    backend = "pyrender"

    def __init__(self, scene: Scene, options: RenderOptions | None = None):
        super().__init__(scene, options)
        self._r = None
        self._patched = None
        self._pscene = pyrender.Scene(bg_color=[0, 0, 0, 0], ambient_light=[0.3, 0.3, 0.3])
        self._textures = {}
        self._rgb_nodes: list = []       # static RGB nodes: (node, is_tree, textured, flat twin)
        self._id_nodes: list = []
        self._transient: dict[int, tuple] = {}   # iid -> (rgb node, id node)
        self._shown: set[int] = set()             # transient ids currently shown
        self._lut_cls = np.zeros(1 << 16, np.uint8)
        self._zmax = 0.0
        self._zmin = 0.0
        self._materials = {}
        self._add_static(scene.static_objects)
        for ob in scene.transient_objects:
            self._add_transient(ob)
        self._sun = pyrender.Node(light=pyrender.DirectionalLight(color=np.ones(3), intensity=3.0),
                                  matrix=np.eye(4))
        self._pscene.add_node(self._sun)
        self._cam_node = None
        self._tree_tint = np.ones(3)

    # ------------------------------------------------------------------------------ build
    def _material(self, key, texture: str | None):
        m = pyrender.MetallicRoughnessMaterial(
            baseColorFactor=[1.0, 1.0, 1.0, 1.0], metallicFactor=0.0, roughnessFactor=1.0,
            baseColorTexture=(self._texture(texture) if texture else None), doubleSided=True)
        self._materials[key] = m
        return m

    def _texture(self, name):
        if name not in self._textures:
            img = np.ascontiguousarray(self.scene.textures[name][..., :3], np.uint8)
            # pyrender flips rows on upload itself, so v = 0 is the image's last row (USD/GL)
            self._textures[name] = pyrender.Texture(source=img, source_channels="RGB")
        return self._textures[name]

    def _mesh(self, objs, world, material, with_tex, id_pass):
        P, N, T, C, I = _soup(objs, world)
        if id_pass:
            col = np.stack([_id_color(int(i)) for i in np.unique(I)])
            idx = np.searchsorted(np.unique(I), I)
            prim = pyrender.Primitive(positions=P, color_0=col[idx], mode=4,
                                      material=material)
        else:
            prim = pyrender.Primitive(positions=P, normals=N, color_0=np.c_[C, np.ones(len(C))],
                                      texcoord_0=T if with_tex else None, mode=4,
                                      material=material)
        return pyrender.Mesh([prim])

    def _note_labels(self, objs):
        for o in objs:
            if o.instance_id >= len(self._lut_cls):
                raise ValueError(f"instance id {o.instance_id} does not fit uint16")
            self._lut_cls[o.instance_id] = o.semantic_class
            wv = o.world_vertices()
            if len(wv):
                self._zmax = max(self._zmax, float(wv[:, 2].max()))
                self._zmin = min(self._zmin, float(wv[:, 2].min()))

    def _add_static(self, objs):
        objs = [o for o in objs if len(o.faces)]
        self._note_labels(objs)
        groups: dict[tuple, list] = {}
        for o in objs:
            groups.setdefault((o.semantic_class == TREE, o.texture), []).append(o)
        for (is_tree, tex), members in groups.items():
            mat = self._material(("static", is_tree, tex), tex)
            node = self._pscene.add(self._mesh(members, True, mat, tex is not None, False))
            twin = None
            if tex is not None:  # flat-colour twin shown when textures are off
                fmat = self._material(("static-flat", is_tree, tex), None)
                twin = self._pscene.add(self._mesh(members, True, fmat, False, False))
                twin.mesh.is_visible = False
            self._rgb_nodes.append((node, is_tree, tex is not None, twin))
        if objs:
            idmat = self._material(("id",), None)
            self._id_nodes.append(self._pscene.add(self._mesh(objs, True, idmat, False, True)))

    def _add_transient(self, ob: SceneObject):
        if len(ob.faces) == 0:
            return
        self._note_labels([ob])
        tex = ob.texture
        mat = self._material(("tr", ob.instance_id), tex)   # own material: never season-tinted
        rgb = self._pscene.add(self._mesh([ob], False, mat, tex is not None, False),
                               pose=ob.T_world_obj)
        idmat = self._materials.get(("id",)) or self._material(("id",), None)
        idn = self._pscene.add(self._mesh([ob], False, idmat, False, True), pose=ob.T_world_obj)
        idn.mesh.is_visible = False
        self._transient[ob.instance_id] = (rgb, idn)
        self._shown.add(ob.instance_id)

    def _renderer(self, w, h):
        """The one OffscreenRenderer (meshes live in one GL context), sized for this render."""
        if self._r is None:
            o = self.options
            # OSMesa has no framebuffer objects here: pyrender would tear the whole context
            # down on every size change. Allocate its buffer once at the maximum size and
            # only rebind it with the requested size (OSMesaMakeCurrent allows a smaller one).
            size = (o.max_width, o.max_height) if _PLAT.name == "osmesa" else (w, h)
            self._r = pyrender.OffscreenRenderer(*size)
            self._patch(self._r._renderer)
        if self._r._renderer is not self._patched:   # recreated by pyrender: patch again
            self._patch(self._r._renderer)
        if w > self.options.max_width or h > self.options.max_height:
            raise ValueError(f"render size {w}x{h} exceeds RenderOptions.max_width/max_height.")
        self._r.viewport_width, self._r.viewport_height = w, h
        if _PLAT.name == "osmesa":
            self._r._platform.viewport_width, self._r._platform.viewport_height = w, h
        return self._r

    def _patch(self, inner):
        """Route RenderFlags.SEG draws through our instance-id shader (vertex colour = id)."""
        cache = ShaderProgramCache(shader_dir=_SHADERS)
        orig = inner._get_primitive_program

        def program(primitive, flags, program_flags):
            if not flags & RenderFlags.SEG:
                return orig(primitive, flags, program_flags)
            defines = {}
            idx = 1
            for bit, name in ((BufFlags.NORMAL, "NORMAL_LOC"), (BufFlags.TANGENT, "TANGENT_LOC"),
                              (BufFlags.TEXCOORD_0, "TEXCOORD_0_LOC"),
                              (BufFlags.TEXCOORD_1, "TEXCOORD_1_LOC"),
                              (BufFlags.COLOR_0, "COLOR_0_LOC"), (BufFlags.JOINTS_0, "JOINTS_0_LOC"),
                              (BufFlags.WEIGHTS_0, "WEIGHTS_0_LOC")):
                if primitive.buf_flags & bit:   # same attribute locations as pyrender's own
                    defines[name] = idx
                    idx += 1
            defines["INST_M_LOC"] = idx
            prog = cache.get_program("instance_id.vert", "instance_id.frag", defines=defines)
            if not prog._in_context():
                prog._add_to_context()
            return prog

        inner._get_primitive_program = program
        self._cache = cache
        self._patched = inner

    def close(self) -> None:
        if self._r is not None:
            self._r.delete()
            self._r = None

    def stats(self) -> dict:
        return {"objects": len(self.scene.objects), "triangles": self.scene.triangle_count(),
                "nodes": len(self._pscene.mesh_nodes)}

    # ------------------------------------------------------------------------------ transients
    def move_objects(self, transforms: dict[int, np.ndarray]) -> None:
        for iid, T in transforms.items():
            if iid not in self._transient:
                raise KeyError(f"instance {iid} is not a transient object of this renderer")
            for n in self._transient[iid]:
                self._pscene.set_pose(n, np.asarray(T, float))

    def set_transients(self, objects: list[SceneObject]) -> None:
        for ob in objects:
            if ob.instance_id not in self._transient:
                self._add_transient(ob)   # pyrender adds nodes at run time: no rebuild
        self._shown = {ob.instance_id for ob in objects}
        self.move_objects({ob.instance_id: ob.T_world_obj for ob in objects})

    def _top_z(self) -> float:
        return self._zmax

    # ------------------------------------------------------------------------------ rendering
    def _visible(self, id_pass: bool, app: Appearance | None):
        """Show the node set of one pass: id nodes for the label pass, RGB nodes otherwise."""
        for node, is_tree, textured, twin in self._rgb_nodes:
            on = not id_pass
            if textured:
                use_tex = app is None or app.textures
                node.mesh.is_visible = on and use_tex
                twin.mesh.is_visible = on and not use_tex
            else:
                node.mesh.is_visible = on
        for n in self._id_nodes:
            n.mesh.is_visible = id_pass
        for iid, (rgb, idn) in self._transient.items():
            shown = iid in self._shown
            rgb.mesh.is_visible = shown and not id_pass
            idn.mesh.is_visible = shown and id_pass

    def _apply(self, app: Appearance):
        tint = app.tree_tint
        for (kind, *rest), mat in self._materials.items():
            if kind in ("static", "static-flat"):
                is_tree = rest[0]
                mat.baseColorFactor = np.r_[np.clip(tint, 0, 3) if is_tree else np.ones(3), 1.0]
        self._pscene.ambient_light = np.full(3, app.ambient)
        d = app.light_dir                          # direction light travels; node -z = d
        z = -d / np.linalg.norm(d)
        x = np.cross([0.0, 0.0, 1.0], z)
        x = x / np.linalg.norm(x) if np.linalg.norm(x) > 1e-9 else np.array([1.0, 0, 0])
        y = np.cross(z, x)
        T = np.eye(4)
        T[:3, :3] = np.c_[x, y, z]
        self._pscene.set_pose(self._sun, T)
        self._sun.light.intensity = 3.0 * app.sun_intensity

    def _set_camera(self, camera, T_world_cam_gl):
        if self._cam_node is not None:
            self._pscene.remove_node(self._cam_node)
        self._cam_node = self._pscene.add(camera, pose=T_world_cam_gl)

    def _passes(self, w, h, app):
        """Label pass (instance ids + depth, no MSAA), then the lit RGB pass if app is given."""
        r = self._renderer(w, h)
        self._visible(True, app)
        seg_map = {n: 0 for n in self._id_nodes}
        seg_map.update({idn: 0 for _, idn in self._transient.values()})
        col, dep = r.render(self._pscene, RenderFlags.SEG, seg_node_map=seg_map)
        c = col[..., :3].astype(np.int64)
        inst = (c[..., 0] | (c[..., 1] << 8) | (c[..., 2] << 16))
        inst = np.where(inst < len(self._lut_cls), inst, 0).astype(np.uint16)
        cls = self._lut_cls[inst]
        rgb = None
        if app is not None:
            self._visible(False, app)
            self._apply(app)
            flags = RenderFlags.SHADOWS_DIRECTIONAL if app.shadows else RenderFlags.NONE
            rgb, _ = r.render(self._pscene, flags)
            rgb = np.ascontiguousarray(rgb[..., :3])
        return rgb, dep.astype(np.float64), inst, cls

    def _render_perspective(self, width, height, fovy, T_world_cam, appearance):
        o = self.options
        cam = pyrender.PerspectiveCamera(yfov=fovy, aspectRatio=width / height,
                                         znear=max(o.znear, 0.1), zfar=o.zfar)
        self._set_camera(cam, T_world_cam @ _GL_FROM_CV)
        rgb, z, inst, cls = self._passes(width, height, appearance)
        return RawView(rgb, z, inst, cls)

    def _top_camera(self, cam: OrthoCamera, z_cam: float) -> tuple[float, float]:
        """Place the orthographic camera; returns its (near, far) planes."""
        n, f = 1.0, z_cam - self._zmin + 10.0
        half = cam.extent_m / 2.0
        c = pyrender.OrthographicCamera(xmag=half, ymag=half, znear=n, zfar=f)
        T = np.eye(4)
        T[:3, 3] = (cam.center[0], cam.center[1], z_cam)   # GL camera: looks down -z, y north
        self._set_camera(c, T)
        return n, f

    def _render_top_rgb(self, cam: OrthoCamera, z_cam: float, appearance):
        # both passes: the RGB pass's coverage differs from the label pass's at a few edge
        # pixels here, and void (sky colour) must be the label pass's for the same bytes
        raw = self._render_top(cam, z_cam, appearance)
        return raw.rgb, raw.inst == 0

    def _render_top(self, cam: OrthoCamera, z_cam: float, appearance):
        n, f = self._top_camera(cam, z_cam)
        rgb, D, inst, cls = self._passes(cam.size, cam.size, appearance)
        # pyrender applied the perspective formula D = 2nf / (f + n - z_ndc (f - n)); undo it
        with np.errstate(divide="ignore"):
            z = np.where(D > 0, f + n - n * f / D, 0.0)
        return RawView(rgb, z, inst, cls)
