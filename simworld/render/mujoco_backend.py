"""MuJoCo backend: the Scene compiled once into an MjModel via MjSpec, rendered off-screen.

- Static objects: one mesh asset + geom each on the world body, vertices baked in world frame.
- Transient objects (vehicles): one mocap body each, so `move_objects` only writes mocap poses
  and runs mj_kinematics; hidden ones go to geom group 3, which the scene option does not draw.
- One camera whose pose is written straight into data.cam_xpos/xmat per render (no physics),
  fovy and projection (perspective / orthographic) into model.cam_fovy / cam_projection.
- One directional world light (the sun, headlight off); appearance changes light_*, geom_rgba,
  mat_rgba, geom_matid in place, never recompiles.
- Labels and depth come from one segmentation pass (no MSAA: offsamples = 0) that reads the
  id colours and the depth buffer together; RGB is a second pass.
- View culling (RenderOptions.cull): a geom whose bounding sphere lies wholly outside the
  view is hidden for that render (geom group 3), so a cube face or a satellite tile does not
  transform the whole town's vertices; without shadows this leaves every pixel unchanged.
"""

from __future__ import annotations

import cv2
import numpy as np

from simworld.render import gl

gl.select_platform()
import mujoco  # noqa: E402  (after the platform choice, on purpose)

from simworld.classes import TREE  # noqa: E402
from simworld.geometry import OrthoCamera  # noqa: E402
from simworld.scene import Scene, SceneObject  # noqa: E402
from simworld.render.appearance import Appearance  # noqa: E402
from simworld.render.base import RawView, Renderer, RenderOptions  # noqa: E402

_HIDDEN_GROUP = 3
_DEPTH_CLEAR = 0.0   # reverse-Z: the depth buffer clears to 0 (the far plane)
_FLIP = np.diag([1.0, -1.0, -1.0])  # OpenCV camera axes -> MuJoCo/OpenGL camera axes


def _quat(R: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, float).reshape(-1))
    return q


CHUNK_M = 48.0          # cell of the spatial split of large static meshes (metres)
CHUNK_MIN_FACES = 2000  # meshes with fewer faces stay whole


def _spatial_chunks(verts: np.ndarray, faces: np.ndarray, uv: np.ndarray | None):
    """A large static mesh (terrain, roads, developed ground) split by face centroid into
    CHUNK_M cells, so view culling can skip the cells out of view: [(verts, faces, uv)] with
    each piece's vertices re-indexed; the same triangles, in their order within a cell."""
    if len(faces) < CHUNK_MIN_FACES:
        return [(verts, faces, uv)]
    cent = verts[faces].mean(axis=1)[:, :2]
    cell = np.floor((cent - cent.min(axis=0)) / CHUNK_M).astype(np.int64)
    key = cell[:, 0] * (cell[:, 1].max() + 1) + cell[:, 1]
    out = []
    for c in np.unique(key):
        f = faces[key == c]
        used, inv = np.unique(f, return_inverse=True)
        out.append((verts[used], inv.reshape(-1, 3).astype(np.int32),
                    None if uv is None else uv[used]))
    return out


def _at_least_4_vertices(verts: np.ndarray, uv: np.ndarray | None):
    """MuJoCo refuses a mesh of fewer than 4 vertices ("at least 4 vertices required"), such
    as a lone triangle (an object, or a 48 m cell of a split mesh holding one face): pad it
    with copies of its first vertex that no face uses, so nothing drawn changes."""
    n = len(verts)
    if n >= 4 or n == 0:
        return verts, uv
    pad = lambda a: np.concatenate([np.asarray(a), np.repeat(np.asarray(a)[:1], 4 - n, 0)])
    return pad(verts), None if uv is None else pad(uv)


class MujocoRenderer(Renderer):
    backend = "mujoco"

    def __init__(self, scene: Scene, options: RenderOptions | None = None):
        super().__init__(scene, options)
        self._extra: list[SceneObject] = []   # transients added after construction
        self._ctx = None
        self._gl = None
        self._build()

    # ------------------------------------------------------------------------------ build
    def _build(self) -> None:
        self._free_gl()
        o = self.options
        objs = self.scene.static_objects + self.scene.transient_objects + self._extra
        spec = mujoco.MjSpec()
        spec.compiler.degree = False
        spec.visual.global_.offwidth = o.max_width
        spec.visual.global_.offheight = o.max_height
        spec.visual.quality.offsamples = 0          # exact depth/labels at pixel centres
        spec.visual.quality.shadowsize = o.shadow_size
        spec.visual.headlight.active = 0
        spec.visual.headlight.ambient = [0, 0, 0]
        spec.visual.headlight.diffuse = [0, 0, 0]
        spec.visual.headlight.specular = [0, 0, 0]
        spec.visual.map.znear = o.znear
        spec.visual.map.zfar = o.zfar
        xmin, ymin, xmax, ymax = self.scene.bounds
        span = max(xmax - xmin, ymax - ymin, 1.0)
        spec.visual.map.shadowclip = span          # extent is 1 (below): shadow box in metres
        spec.stat.extent = 1.0
        spec.stat.center = [(xmin + xmax) / 2, (ymin + ymax) / 2, 0.0]
        tex_done = set()
        self._geom_inst, self._geom_cls = [], []
        self._transient_ids: list[int] = []
        zmax = 0.0
        for i, ob in enumerate(objs):
            mname = f"m{i}"
            if ob.transient:
                verts = ob.vertices
                zmax = max(zmax, float(ob.world_vertices()[:, 2].max()) if len(verts) else 0.0)
            else:
                verts = ob.world_vertices()
                if len(verts):
                    zmax = max(zmax, float(verts[:, 2].max()))
            if len(ob.faces) == 0:
                continue
            pieces = (_spatial_chunks(verts, ob.faces, ob.texcoords) if not ob.transient
                      else [(verts, ob.faces, ob.texcoords)])
            matname = ""
            if ob.texture is not None:
                if ob.texture not in tex_done:
                    img = np.ascontiguousarray(self.scene.textures[ob.texture][..., :3], np.uint8)
                    # MuJoCo's texture row 0 is the image bottom (GL convention): flip so that
                    # texcoord v = 0 is the image's last row, as in USD/trimesh.
                    img = np.ascontiguousarray(img[::-1])
                    tex = spec.add_texture(name=f"t_{ob.texture}",
                                           type=mujoco.mjtTexture.mjTEXTURE_2D,
                                           width=img.shape[1], height=img.shape[0], nchannel=3)
                    tex.data = img.tobytes()
                    tex_done.add(ob.texture)
                matname = f"mat{i}"
                mat = spec.add_material(name=matname)
                mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = f"t_{ob.texture}"
                mat.rgba = [1, 1, 1, 1]
                mat.specular = 0.1
                mat.shininess = 0.1
            if ob.transient:
                body = spec.worldbody.add_body(name=f"b{i}", mocap=True)
                body.pos = ob.T_world_obj[:3, 3]
                body.quat = _quat(ob.T_world_obj[:3, :3])
                parent = body
                self._transient_ids.append(ob.instance_id)
            else:
                parent = spec.worldbody
            for k, (pv, pf, puv) in enumerate(pieces):
                pv, puv = _at_least_4_vertices(pv, puv)
                mesh = spec.add_mesh(name=f"{mname}_{k}")
                mesh.uservert = np.asarray(pv, np.float64).reshape(-1).tolist()
                mesh.userface = pf.reshape(-1).tolist()
                mesh.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL
                if ob.texture is not None:
                    mesh.usertexcoord = np.asarray(puv, np.float64).reshape(-1).tolist()
                g = parent.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"{mname}_{k}",
                                    contype=0, conaffinity=0, group=0)
                g.rgba = [*ob.rgb, 1.0]
                if matname:
                    g.material = matname
                self._geom_inst.append(ob.instance_id)
                self._geom_cls.append(ob.semantic_class)
        self._zmax = zmax
        light = spec.worldbody.add_light(name="sun")
        light.type = mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
        light.dir = [0.3, 0.3, -1.0]
        light.castshadow = False
        cam = spec.worldbody.add_camera(name="cam")
        cam.fovy = 45.0
        self.model = spec.compile()
        m = self.model
        self.data = mujoco.MjData(m)
        mujoco.mj_forward(m, self.data)
        # geom id -> labels (+1 shift so that segid -1 = background maps to 0)
        self._lut_inst = np.zeros(m.ngeom + 1, np.uint16)
        self._lut_cls = np.zeros(m.ngeom + 1, np.uint8)
        mesh_geoms = np.flatnonzero(m.geom_type == mujoco.mjtGeom.mjGEOM_MESH)
        assert len(mesh_geoms) == len(self._geom_inst)
        self._mesh_geoms = mesh_geoms
        self._lut_inst[mesh_geoms + 1] = self._geom_inst
        self._lut_cls[mesh_geoms + 1] = self._geom_cls
        self._inst_to_geom = dict(zip(self._geom_inst, mesh_geoms.tolist()))
        self._inst_to_body = {iid: int(m.geom_bodyid[self._inst_to_geom[iid]])
                              for iid in self._transient_ids}
        self._mat0 = m.geom_matid.copy()
        self._tree = mesh_geoms[np.asarray(self._geom_cls) == TREE]
        self._base_rgba = m.geom_rgba.copy()
        self._base_mat_rgba = m.mat_rgba.copy()
        self._mat_key = None
        self._opt = mujoco.MjvOption()
        self._opt.geomgroup[:] = 1
        self._opt.geomgroup[_HIDDEN_GROUP] = 0
        self._vscene = mujoco.MjvScene(m, maxgeom=m.ngeom + 16)
        self._vcam = mujoco.MjvCamera()
        self._vcam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._vcam.fixedcamid = 0
        self._seg_cache = None
        self._groups = m.geom_group.copy()   # per geom: shown / hidden before view culling
        self._make_gl()

    def _make_gl(self) -> None:
        # the context class from the chosen platform itself, not mujoco's MUJOCO_GL-at-import
        # choice (mujoco may have been imported before the platform was chosen)
        if gl.chosen_platform().name == "egl":
            from mujoco.egl import GLContext
        else:
            from mujoco.osmesa import GLContext
        o = self.options
        self._gl = GLContext(o.max_width, o.max_height)
        self._gl.make_current()
        self._ctx = mujoco.MjrContext(self.model, mujoco.mjtFontScale.mjFONTSCALE_100.value)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value, self._ctx)
        self._ctx.readDepthMap = mujoco.mjtDepthMap.mjDEPTH_ZEROFAR

    def _free_gl(self) -> None:
        if self._ctx is not None:
            self._gl.make_current()
            self._ctx.free()
            self._ctx = None
        if self._gl is not None:
            self._gl.free()
            self._gl = None

    def close(self) -> None:
        self._free_gl()

    def stats(self) -> dict:
        return {"objects": len(self._geom_inst), "triangles": int(self.model.nmeshface),
                "geoms": int(self.model.ngeom)}

    # ------------------------------------------------------------------------------ transients
    def move_objects(self, transforms: dict[int, np.ndarray]) -> None:
        m, d = self.model, self.data
        for iid, T in transforms.items():
            if iid not in self._inst_to_body:
                raise KeyError(f"instance {iid} is not a transient object of this renderer")
            T = np.asarray(T, float)
            mid = m.body_mocapid[self._inst_to_body[iid]]
            d.mocap_pos[mid] = T[:3, 3]
            d.mocap_quat[mid] = _quat(T[:3, :3])
        mujoco.mj_kinematics(m, d)

    def set_transients(self, objects: list[SceneObject]) -> None:
        known = set(self._inst_to_body)
        new = [ob for ob in objects if ob.instance_id not in known]
        if new:  # grow the vehicle pool once; later captures reuse it without a rebuild
            self._extra.extend(new)
            self._build()
        show = {ob.instance_id for ob in objects}
        for iid in self._inst_to_body:
            self._groups[self._inst_to_geom[iid]] = 0 if iid in show else _HIDDEN_GROUP
        self.model.geom_group[:] = self._groups
        self._seg_cache = None
        self.move_objects({ob.instance_id: ob.T_world_obj for ob in objects})

    def _top_z(self) -> float:
        return self._zmax

    # ------------------------------------------------------------------------------ appearance
    def _apply(self, app: Appearance) -> None:
        m, d = self.model, self.data
        if app.material_key() != self._mat_key:
            m.geom_rgba[:] = self._base_rgba
            m.mat_rgba[:] = self._base_mat_rgba
            tint = app.tree_tint
            m.geom_rgba[self._tree, :3] = np.clip(self._base_rgba[self._tree, :3] * tint, 0, 1)
            tm = self._mat0[self._tree]
            tm = tm[tm >= 0]
            m.mat_rgba[tm, :3] = np.clip(self._base_mat_rgba[tm, :3] * tint, 0, 1)
            m.geom_matid[:] = self._mat0 if app.textures else -1
            self._mat_key = app.material_key()
        ldir = app.light_dir
        m.light_dir[0] = ldir
        d.light_xdir[0] = ldir           # what mjv_updateScene reads (no mj_kinematics here)
        m.light_diffuse[0] = app.sun_intensity
        m.light_ambient[0] = app.ambient
        m.light_specular[0] = 0.1
        m.light_castshadow[0] = 1 if app.shadows else 0

    # ------------------------------------------------------------------------------ rendering
    def _set_camera(self, T_world_cam: np.ndarray, fovy_or_extent: float, ortho: bool) -> None:
        m, d = self.model, self.data
        m.cam_projection[0] = (mujoco.mjtProjection.mjPROJ_ORTHOGRAPHIC if ortho
                               else mujoco.mjtProjection.mjPROJ_PERSPECTIVE)
        m.cam_fovy[0] = fovy_or_extent if ortho else np.rad2deg(fovy_or_extent)
        d.cam_xpos[0] = T_world_cam[:3, 3]
        d.cam_xmat[0] = (T_world_cam[:3, :3] @ _FLIP).reshape(-1)

    def _seg_lut(self):
        sc = self._vscene
        n = sc.ngeom
        key = (n, self.model.geom_group[self._mesh_geoms].tobytes())   # culling changes the set
        if self._seg_cache is None or self._seg_cache[0] != key:
            objid = np.array([sc.geoms[i].objid for i in range(n)], np.int64)
            segid = np.array([sc.geoms[i].segid for i in range(n)], np.int64)
            lut_i = np.zeros(n + 2, np.uint16)
            lut_c = np.zeros(n + 2, np.uint8)
            ok = (segid >= 0) & (objid >= 0)
            lut_i[segid[ok] + 1] = self._lut_inst[objid[ok] + 1]
            lut_c[segid[ok] + 1] = self._lut_cls[objid[ok] + 1]
            self._seg_cache = (key, lut_i, lut_c)
        return self._seg_cache[1], self._seg_cache[2]

    @staticmethod
    def _labels(seg: np.ndarray, lut_i: np.ndarray, lut_c: np.ndarray, wide: bool):
        """(inst (H, W) uint16, cls (H, W) uint8) of a segmentation read-back `seg` (H, W, 3)
        uint8, bottom row first: each pixel's id colour (red + green << 8 [+ blue << 16], the
        drawn geom's index + 1, 0 for none) looked up in the labels of `_seg_lut`, ids beyond
        it clamped to its last entry."""
        seg = seg[::-1]
        if len(lut_i) <= 256:
            # fewer than 255 geoms drawn (the usual view after culling): every id is the red
            # byte, so two cv2.LUT calls on it (0.26 against 1.4 ms on a 1240x376 view)
            pad = lambda lut: np.concatenate([lut, np.full(256 - len(lut), lut[-1], lut.dtype)])
            red = np.ascontiguousarray(seg[..., 0])
            return cv2.LUT(red, pad(lut_i)), cv2.LUT(red, pad(lut_c))
        segid = seg[..., 0].astype(np.int32)
        segid |= seg[..., 1].astype(np.int32) << 8
        if wide:
            segid |= seg[..., 2].astype(np.int32) << 16
        np.minimum(segid, len(lut_i) - 1, out=segid)
        return lut_i[segid], lut_c[segid]

    def _update_scene(self, width: int, height: int, app: Appearance | None):
        """Make the context current and copy the model's state (and `app`'s lights) into the
        scene; returns the viewport rectangle of a `width` x `height` render."""
        if width > self.options.max_width or height > self.options.max_height:
            raise ValueError(f"render size {width}x{height} exceeds the framebuffer "
                             f"{self.options.max_width}x{self.options.max_height}; raise "
                             "RenderOptions.max_width/max_height.")
        self._gl.make_current()
        if app is not None:
            self._apply(app)   # before mjv_updateScene, which copies the lights into the scene
        cull = self.options.cull and not (app is not None and app.shadows)
        self.model.geom_group[:] = self._groups
        if cull:
            self.model.geom_group[self._mesh_geoms[self._outside_view(width, height)]] = \
                _HIDDEN_GROUP
        mujoco.mjv_updateScene(self.model, self.data, self._opt, None, self._vcam,
                               mujoco.mjtCatBit.mjCAT_ALL.value, self._vscene)
        return mujoco.MjrRect(0, 0, width, height)

    def _lit_pass(self, rect, app: Appearance, dep: np.ndarray | None = None) -> np.ndarray:
        """The lit RGB pass: (H, W, 3) uint8, top row first; fills `dep` (H, W) float32 with
        its depth buffer (bottom row first, as GL reads it) when given."""
        self._vscene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 1 if app.shadows else 0
        mujoco.mjr_render(rect, self._vscene, self._ctx)
        rgb = np.empty((rect.height, rect.width, 3), np.uint8)
        mujoco.mjr_readPixels(rgb, dep, rect, self._ctx)
        return rgb[::-1]

    def _render(self, width: int, height: int, ortho: bool, app: Appearance | None) -> RawView:
        m, sc, ctx = self.model, self._vscene, self._ctx
        rect = self._update_scene(width, height, app)
        flags = sc.flags
        flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = 1
        flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = 1
        flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
        mujoco.mjr_render(rect, sc, ctx)
        seg = np.empty((height, width, 3), np.uint8)
        dep = np.empty((height, width), np.float32)
        mujoco.mjr_readPixels(seg, dep, rect, ctx)
        flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = 0
        flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = 0
        rgb = None if app is None else self._lit_pass(rect, app)
        inst, cls = self._labels(seg, *self._seg_lut(), wide=self._vscene.ngeom >= 65535)
        # reverse-Z depth buffer back to metres (float32 is exact enough: no cancellation here,
        # the buffer itself is float32)
        znear = np.float32(m.vis.map.znear * m.stat.extent)
        zfar = np.float32(m.vis.map.zfar * m.stat.extent)
        d32 = dep[::-1]
        if ortho:
            z = zfar - d32 * (zfar - znear)
        else:
            c = -(zfar + znear) / (zfar - znear)
            dd = -(np.float32(2) * zfar * znear) / (zfar - znear)
            c = np.float32(-0.5) * c - np.float32(0.5)
            dd = np.float32(-0.5) * dd
            with np.errstate(divide="ignore"):
                z = dd / (d32 + c)
        return RawView(rgb, z, inst, cls)

    def _outside_view(self, width: int, height: int) -> np.ndarray:
        """(G,) bool per mesh geom: its bounding sphere (geom_xpos, geom_rbound) lies wholly
        outside the current camera's view volume (a conservative test: such a geom draws no
        pixel; the far plane is not tested)."""
        m, d = self.model, self.data
        g = self._mesh_geoms
        rad = m.geom_rbound[g]
        R = d.cam_xmat[0].reshape(3, 3)            # MuJoCo camera: x right, y up, looks along -z
        p = (d.geom_xpos[g] - d.cam_xpos[0]) @ R   # (G, 3) centres in the camera frame
        aspect = width / height
        if m.cam_projection[0] == mujoco.mjtProjection.mjPROJ_ORTHOGRAPHIC:
            hy = 0.5 * m.cam_fovy[0]               # orthographic fovy: the view's height (m)
            return (np.abs(p[:, 0]) > hy * aspect + rad) | (np.abs(p[:, 1]) > hy + rad)
        ty = np.tan(0.5 * np.deg2rad(m.cam_fovy[0]))
        tx = ty * aspect
        z = -p[:, 2]                                # distance in front of the camera
        # signed distance to each side plane through the eye (outward normals)
        return ((z < -rad)
                | (np.abs(p[:, 0]) - z * tx > rad * np.sqrt(1 + tx * tx))
                | (np.abs(p[:, 1]) - z * ty > rad * np.sqrt(1 + ty * ty)))

    def _render_rgb(self, width: int, height: int, app: Appearance) -> tuple[np.ndarray, np.ndarray]:
        """The lit RGB pass alone, (rgb (H, W, 3) uint8, void (H, W) bool): void where no geometry
        was drawn (the depth buffer keeps its clear value), the pixels `_render` labels 0."""
        rect = self._update_scene(width, height, app)
        dep = np.empty((height, width), np.float32)
        rgb = self._lit_pass(rect, app, dep)
        return rgb, dep[::-1] == _DEPTH_CLEAR

    def _render_perspective(self, width, height, fovy, T_world_cam, appearance):
        self._set_camera(T_world_cam, fovy, ortho=False)
        return self._render(width, height, False, appearance)

    def _top_camera(self, cam: OrthoCamera, z_cam: float) -> None:
        T = np.eye(4)
        T[:3, :3] = np.diag([1.0, -1.0, -1.0])  # OpenCV: x east, y south, z down (north up)
        T[:3, 3] = (cam.center[0], cam.center[1], z_cam)
        self._set_camera(T, cam.extent_m, ortho=True)

    def _render_top(self, cam: OrthoCamera, z_cam: float, appearance):
        self._top_camera(cam, z_cam)
        return self._render(cam.size, cam.size, True, appearance)

    def _render_top_rgb(self, cam: OrthoCamera, z_cam: float, appearance):
        self._top_camera(cam, z_cam)
        return self._render_rgb(cam.size, cam.size, appearance)
