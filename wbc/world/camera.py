"""A Kinect-like depth camera: MuJoCo's offscreen renderer (EGL or OSMesa, CPU) plus a noise model.

NOTES.md section 4: the paper sees obstacles with a Kinect; the perception
stage turns its depth images into obstacle points.  This module gives such
images of the simulated world.

**Rendering.**  Depth is rendered offscreen by MuJoCo's OpenGL renderer in a
headless context: EGL (Mesa's llvmpipe on a machine without a GPU) or OSMesa,
chosen by ``MUJOCO_GL`` (``egl``/``osmesa``) or, if unset, EGL then OSMesa.
The Debian packages are installed by ``tools/system-deps.sh``.  Only geoms of
groups 0 (moving scene objects: box, hands, obstacles), 1 (the robot's moving visual
meshes and the pad) and 2 (static geometry: floor, stand, the robot's fixed
links; rendered once, since the camera is fixed) are drawn; the robot's
collision capsules (group 3) are not.  No multisampling, lighting or textures:
depth only.

**Timing.**  A frame is exposed every ``1/rate`` s (30 Hz) at the first physics
step at or after its nominal time (its timestamp is that step's time), arrives
``latency`` s later, and is rendered on first read (a frame nobody reads costs
only a copy of the state).  No frames are exposed during ``dropouts``.

**Geometry.**  Pinhole model: ``fy = (H/2) / tan(fovy/2)``, square pixels
(``fx = fy``), principal point at the image centre, ``cx = (W-1)/2``.  The pose
is that of the optical frame (x right, y down, z forward) in the world.  Depth
is distance along the optical axis (z), not along the ray.

**Noise** (defaults for a Kinect v1, 640x480 or its 320x240 mode, 57x45 deg):

- axial noise, Gaussian, ``sigma_z(z) = 0.0012 + 0.0019 (z - 0.4)^2`` m
  (Nguyen, Izadi & Lovell 2012, "Modeling Kinect sensor noise for improved 3D
  reconstruction and tracking", 3DIMPVT);
- lateral noise: a pixel next to a depth edge reads a neighbour displaced by a
  Gaussian of 0.8 px at 640 px width (same source), which frays depth edges;
- disparity quantisation to 1/8 px with the IR camera's focal length 580 px
  and the 7.5 cm projector baseline: depth steps of ``z^2 / (8 * 580 * 0.075)``,
  ~3 mm at 1 m, ~11 mm at 2 m (Khoshelham & Elberink 2012, "Accuracy and
  resolution of Kinect depth data for indoor mapping applications", Sensors
  12(2): 1437-1454: random error growing with the square of the distance);
- projector shadows: pixels the projector (7.5 cm to the side) cannot light,
  next to depth edges, give no reading -- the black bands beside objects in
  Kinect images;
- random missing pixels (1 %) and no reading outside ``range`` (0.5-4 m).

The expected standard deviation of a depth reading, quantisation included, is
:meth:`KinectNoise.sigma`; tests compare point clouds to ground truth with it.
"""

from __future__ import annotations

import atexit
import math
import os
import weakref
from collections import deque
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from wbc.errors import WbcError
from wbc.interface import CameraIntrinsics, DepthFrame

if TYPE_CHECKING:
    import mujoco

    from wbc.config.scenario import CameraConfig, DepthNoise
    from wbc.world.mjcf import Mjcf

CAMERA_NAME = "depth_camera"
#: near and far clipping planes of the renderer (m); readings beyond ``range``
#: are dropped by the noise model anyway
NEAR, FAR = 0.05, 12.0
EXTENT = 2.0


class RendererUnavailable(WbcError):
    """No headless OpenGL context could be created."""


def camera_axes(pos: np.ndarray, look_at: np.ndarray, up: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit ``(right, down, forward)`` axes of the optical frame (world)."""
    f = np.asarray(look_at, float) - np.asarray(pos, float)
    f /= np.linalg.norm(f)
    r = np.cross(f, np.asarray(up, float))
    if np.linalg.norm(r) < 1e-9:
        raise ValueError("the camera's up vector is parallel to its viewing direction")
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    return r, -u, f


def optical_pose(cfg: CameraConfig) -> np.ndarray:
    """4x4 pose of the optical frame in the world."""
    r, dn, f = camera_axes(np.asarray(cfg.pos), np.asarray(cfg.look_at), np.asarray(cfg.up))
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2] = r, dn, f
    T[:3, 3] = cfg.pos
    return T


def intrinsics(cfg: CameraConfig) -> CameraIntrinsics:
    fy = 0.5 * cfg.height / math.tan(math.radians(cfg.fovy_deg) / 2)
    return CameraIntrinsics(cfg.width, cfg.height, fy, fy, (cfg.width - 1) / 2,
                            (cfg.height - 1) / 2, cfg.range[0], cfg.range[1])


def add_camera(mjcf: Mjcf, cfg: CameraConfig) -> None:
    """The MuJoCo camera (looks along its -z, y up) and the offscreen buffer."""
    r, dn, _ = camera_axes(np.asarray(cfg.pos), np.asarray(cfg.look_at), np.asarray(cfg.up))
    mjcf.add(mjcf.worldbody, "camera", name=CAMERA_NAME, pos=cfg.pos, xyaxes=[*r, *(-dn)],
             fovy=cfg.fovy_deg)
    g = mjcf.visual.find("global")
    if g is None:
        g = mjcf.add(mjcf.visual, "global")
    g.set("offwidth", str(max(cfg.width, int(g.get("offwidth", 0)))))
    g.set("offheight", str(max(cfg.height, int(g.get("offheight", 0)))))
    if mjcf.visual.find("quality") is None:
        mjcf.add(mjcf.visual, "quality", offsamples=0)
    if mjcf.visual.find("map") is None:
        mjcf.add(mjcf.visual, "map", znear=NEAR / EXTENT, zfar=FAR / EXTENT)
    if mjcf.root.find("statistic") is None:
        mjcf.add(mjcf.root, "statistic", extent=EXTENT, center=[0.5, -0.3, 0.0])


# ------------------------------------------------------------------------ rendering
def gl_context(width: int, height: int) -> tuple[Any, str]:
    """A headless OpenGL context (``MUJOCO_GL``, else EGL then OSMesa) and its name."""
    want = os.environ.get("MUJOCO_GL", "").strip().lower()
    order = [want] if want in ("egl", "osmesa") else ["egl", "osmesa"]
    errors = []
    for name in order:
        try:
            if name == "egl":
                from mujoco.egl import GLContext
            else:
                from mujoco.osmesa import GLContext
            ctx = GLContext(width, height)
            ctx.make_current()
            return ctx, name
        except Exception as exc:  # noqa: BLE001 - report every backend's failure
            errors.append(f"{name}: {type(exc).__name__}: {exc}")
    raise RendererUnavailable(
        "no headless OpenGL for the depth camera (" + "; ".join(errors) + "). Install the "
        "Mesa EGL/OSMesa libraries with `sudo tools/system-deps.sh`, or disable the camera "
        "(camera.enabled: false)")


_LIVE: weakref.WeakSet = weakref.WeakSet()


@atexit.register
def _close_all() -> None:
    """Free GL contexts before the interpreter tears PyOpenGL down."""
    for r in list(_LIVE):
        try:
            r.close()
        except Exception:  # noqa: BLE001 - best effort at exit
            pass


class DepthRenderer:
    """Renders true depth (m along the optical axis; +inf where nothing is seen).

    The camera is fixed in the world, so the static geometry (geom group 2:
    floor, stand, the robot's fixed links) is rendered once; each frame renders
    the moving geometry (groups 0 and 1) and keeps the nearer of the two depths.
    """

    def __init__(self, model: mujoco.MjModel, width: int, height: int) -> None:
        import mujoco

        self.m = model
        self.width, self.height = width, height
        self.ctx, self.backend = gl_context(width, height)
        self.scene = mujoco.MjvScene(model, maxgeom=max(1000, 2 * model.ngeom))
        self.mjr = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100.value)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value, self.mjr)
        self.mjr.readDepthMap = mujoco.mjtDepthMap.mjDEPTH_ZEROFAR
        self.opt = self._option((0, 1))
        self.opt_static = self._option((2,))
        self.cam = mujoco.MjvCamera()
        self.cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self.cam.fixedcamid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, CAMERA_NAME)
        self.rect = mujoco.MjrRect(0, 0, width, height)
        self._buf = np.empty((height, width), dtype=np.float32)
        ext = model.stat.extent
        near = np.float32(model.vis.map.znear * ext)
        far = np.float32(model.vis.map.zfar * ext)
        c = -(far + near) / (far - near)
        dd = -(np.float32(2) * far * near) / (far - near)
        self._c = np.float32(np.float32(-0.5) * c - np.float32(0.5))
        self._d = np.float32(np.float32(-0.5) * dd)
        self.far = float(far)
        self._cat = int(mujoco.mjtCatBit.mjCAT_STATIC | mujoco.mjtCatBit.mjCAT_DYNAMIC)
        self._static: np.ndarray | None = None
        _LIVE.add(self)

    @staticmethod
    def _option(groups: tuple[int, ...]) -> mujoco.MjvOption:
        import mujoco

        opt = mujoco.MjvOption()
        opt.geomgroup[:] = 0
        for g in groups:
            opt.geomgroup[g] = 1
        opt.sitegroup[:] = 0
        opt.tendongroup[:] = 0
        return opt

    def _render(self, data: mujoco.MjData, opt: mujoco.MjvOption) -> np.ndarray:
        import mujoco

        self.ctx.make_current()
        mujoco.mjv_updateScene(self.m, data, opt, None, self.cam, self._cat, self.scene)
        f = self.scene.flags
        f[mujoco.mjtRndFlag.mjRND_SHADOW] = f[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
        f[mujoco.mjtRndFlag.mjRND_SKYBOX] = f[mujoco.mjtRndFlag.mjRND_FOG] = 0
        f[mujoco.mjtRndFlag.mjRND_SEGMENT] = f[mujoco.mjtRndFlag.mjRND_IDCOLOR] = 1
        mujoco.mjr_render(self.rect, self.scene, self.mjr)
        mujoco.mjr_readPixels(None, self._buf, self.rect, self.mjr)
        z = self._d / (self._buf[::-1] + self._c)
        z[z >= self.far * 0.999] = np.inf
        return z

    def render(self, data: mujoco.MjData) -> np.ndarray:
        """True depth image (float32, (H, W), m), row 0 at the top."""
        if self._static is None:
            self._static = self._render(data, self.opt_static)
        return np.minimum(self._render(data, self.opt), self._static)

    def close(self) -> None:
        if self.mjr is not None:
            self.ctx.make_current()
            self.mjr.free()
            self.mjr = None
            self.ctx.free()


# --------------------------------------------------------------------------- noise
@dataclass
class KinectNoise:
    """The noise model of the module docstring, for images ``width`` px wide."""

    cfg: DepthNoise
    width: int
    height: int
    fy: float
    z_min: float
    z_max: float

    #: depth step between neighbours that counts as an edge for the lateral noise:
    #: ``EDGE + EDGE_REL * z`` (m); a surface seen at a grazing angle is not an edge
    EDGE, EDGE_REL = 0.02, 0.03

    def __post_init__(self) -> None:
        self._normals = _NormalBank(self.width * self.height)
        self._cols = np.arange(4096, dtype=np.float32)[None, :]

    @property
    def scale(self) -> float:
        return self.width / 640.0

    def axial_sigma(self, z: np.ndarray | float) -> np.ndarray | float:
        a, b, c = self.cfg.axial
        return a + b * (np.asarray(z) - c) ** 2

    def quantum(self, z: np.ndarray | float) -> np.ndarray | float:
        """Depth step of the disparity quantisation at depth ``z`` (m)."""
        if self.cfg.disparity_step <= 0:
            return np.zeros_like(np.asarray(z, float))
        return np.asarray(z, float) ** 2 * self.cfg.disparity_step / (self.cfg.focal_ir *
                                                                       self.cfg.baseline)

    def sigma(self, z: np.ndarray | float) -> np.ndarray | float:
        """Expected standard deviation of a reading at depth ``z`` (m), quantisation
        included: ``sqrt(sigma_z^2 + q^2/12)``."""
        return np.sqrt(self.axial_sigma(z) ** 2 + self.quantum(z) ** 2 / 12.0)

    def apply(self, z: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Noisy reading of the true depth ``z`` (float32, inf = nothing): NaN where
        the sensor gives no reading.  Vectorised float32; the per-pixel noise is
        computed on the pixels that see something only."""
        H, W = z.shape
        cfg = self.cfg
        f32 = np.float32
        bits = rng.integers(0, 2 ** 32, H * W, dtype=np.uint32)
        if cfg.lateral_px > 0:
            z = self._jitter(z, bits.reshape(H, W))
        valid = np.isfinite(z)
        if cfg.shadows:
            # projector to the right of the IR camera: a pixel is dark when a nearer
            # surface to its right hides it from the projector (inf depth: 0 disparity)
            fb = f32(cfg.focal_ir * self.scale * cfg.baseline)
            proj = self._cols[:, :W] - fb / z
            right_min = np.minimum.accumulate(proj[:, ::-1], axis=1)[:, ::-1]
            valid[:, :-1] &= right_min[:, 1:] >= proj[:, :-1] - f32(0.5)
        idx = np.flatnonzero(valid)
        if cfg.dropout > 0:
            idx = idx[(bits[idx] >> 16) >= int(cfg.dropout * 65536)]
        zv = z.ravel()[idx]
        a, b, c = (f32(x) for x in cfg.axial)
        zv += self._normals.take(rng, len(zv)) * (a + b * (zv - c) ** 2)
        if cfg.disparity_step > 0:
            kb = f32(cfg.focal_ir * cfg.baseline)
            st = f32(cfg.disparity_step)
            disp = np.maximum(np.rint(kb / np.maximum(zv, f32(1e-3)) / st), f32(1.0))
            zv = kb / (disp * st)
        keep = (zv >= f32(self.z_min)) & (zv <= f32(self.z_max))
        out = np.full(H * W, np.nan, dtype=np.float32)
        out[idx[keep]] = zv[keep]
        return out.reshape(H, W)

    def _jitter(self, z: np.ndarray, bits: np.ndarray) -> np.ndarray:
        """Lateral noise: a pixel reads a neighbour (+-1 px in u and/or v) with the
        probability that a Gaussian of ``lateral_px`` (scaled) rounds to +-1.  Only
        pixels next to a depth discontinuity (``EDGE`` + ``EDGE_REL`` z) are computed:
        elsewhere a neighbour reads the same surface, within the axial noise."""
        H, W = z.shape
        s = self.cfg.lateral_px * self.scale
        p = math.erfc(0.5 / (s * math.sqrt(2.0)))          # P(|N(0, s)| > 0.5 px)
        k = int(round(p / 2 * 256))
        if k == 0:
            return z
        zf = np.minimum(z, np.float32(1e3))
        tol = np.float32(self.EDGE) + np.float32(self.EDGE_REL) * zf
        du = np.abs(zf[:, 1:] - zf[:, :-1]) > tol[:, 1:]
        dv = np.abs(zf[1:, :] - zf[:-1, :]) > tol[1:, :]
        edge = np.zeros((H, W), dtype=bool)
        edge[:, 1:] = du
        edge[:, :-1] |= du
        edge[1:, :] |= dv
        edge[:-1, :] |= dv
        i = np.flatnonzero(edge)
        if len(i) == 0:
            return z
        v, u = np.divmod(i, W)
        b = bits.ravel()[i]
        bu = (b & 0xFF).astype(np.int32)
        bv = ((b >> 8) & 0xFF).astype(np.int32)
        su = (bu >= 256 - k).astype(np.int32) - (bu < k)
        sv = (bv >= 256 - k).astype(np.int32) - (bv < k)
        out = z.copy()
        out[v, u] = z[np.clip(v + sv, 0, H - 1), np.clip(u + su, 0, W - 1)]
        return out


class _NormalBank:
    """Standard normal samples for the depth noise, drawn from a bank of
    ``frames`` images' worth that is renewed by ``1/frames`` at every frame and
    read from a random offset: each frame's noise is Gaussian, and no sample
    lives longer than ``frames`` frames (drawing ~77 k fresh normals per frame
    costs ~0.8 ms on a 2-core CI machine, a sixth of the frame budget)."""

    def __init__(self, size: int, frames: int = 8) -> None:
        self.size = size
        self.frames = frames
        self._bank: np.ndarray | None = None
        self._next = 0

    def take(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``n`` (at most ``size``) standard normals (float32)."""
        N = self.size * self.frames
        if self._bank is None:
            self._bank = rng.standard_normal(N, dtype=np.float32)
            self._next = 0
        chunk = self.size // self.frames + 1
        i = self._next
        j = min(i + chunk, N)
        self._bank[i:j] = rng.standard_normal(j - i, dtype=np.float32)
        self._next = j % N
        o = int(rng.integers(0, N))
        if o + n <= N:
            return self._bank[o:o + n]
        return np.concatenate([self._bank[o:], self._bank[:o + n - N]])


# -------------------------------------------------------------------------- camera
@dataclass
class _Exposure:
    t: float
    seq: int
    qpos: np.ndarray
    mocap_pos: np.ndarray
    mocap_quat: np.ndarray
    frame: DepthFrame | None = None


class DepthCamera:
    """The camera at run time: exposures at its rate, lazy rendering, noise."""

    def __init__(self, model: mujoco.MjModel, cfg: CameraConfig, rng: np.random.Generator
                 ) -> None:
        import mujoco

        self.m, self.cfg, self.rng = model, cfg, rng
        self.K = intrinsics(cfg)
        self.pose = optical_pose(cfg)
        self.noise = KinectNoise(cfg.noise, cfg.width, cfg.height, self.K.fy, cfg.range[0],
                                 cfg.range[1])
        self._scratch = mujoco.MjData(model)
        self._renderer: DepthRenderer | None = None
        n = max(2, int(math.ceil(cfg.latency * cfg.rate)) + 2)
        self._exposures: deque[_Exposure] = deque(maxlen=n)
        self.seq = -1
        self.render_time = 0.0          #: s spent rendering (for the bench)
        self.noise_time = 0.0           #: s spent in the noise model
        self.rendered = 0

    @property
    def renderer(self) -> DepthRenderer:
        if self._renderer is None:
            self._renderer = DepthRenderer(self.m, self.cfg.width, self.cfg.height)
        return self._renderer

    def dropped(self, t: float) -> bool:
        return any(a <= t < b for a, b in self.cfg.dropouts)

    def expose(self, t: float, data: mujoco.MjData) -> None:
        """Record an exposure of the scene at time ``t`` (s)."""
        if self.dropped(t):
            return
        self.seq += 1
        self._exposures.append(_Exposure(t, self.seq, data.qpos.copy(), data.mocap_pos.copy(),
                                         data.mocap_quat.copy()))

    def latest(self, now: float) -> DepthFrame | None:
        """The newest frame that has arrived by ``now`` (rendered on first read)."""
        for e in reversed(self._exposures):
            if e.t + self.cfg.latency <= now + 1e-9:
                if e.frame is None:
                    e.frame = self._make(e)
                return e.frame
        return None

    def true_depth(self, data: mujoco.MjData) -> np.ndarray:
        """Noise-free depth of the scene in ``data`` (m, inf where nothing)."""
        return self.renderer.render(data)

    def _make(self, e: _Exposure) -> DepthFrame:
        import time

        import mujoco

        s = self._scratch
        s.qpos[:] = e.qpos
        s.mocap_pos[:] = e.mocap_pos
        s.mocap_quat[:] = e.mocap_quat
        mujoco.mj_kinematics(self.m, s)
        mujoco.mj_comPos(self.m, s)
        mujoco.mj_camlight(self.m, s)              # the camera's pose (cam_xpos, cam_xmat)
        t0 = time.perf_counter()
        z = self.renderer.render(s)
        t1 = time.perf_counter()
        depth = self.noise.apply(z, self.rng)
        t2 = time.perf_counter()
        self.render_time += t1 - t0
        self.noise_time += t2 - t1
        self.rendered += 1
        return DepthFrame(t=e.t, seq=e.seq, depth=depth, intrinsics=self.K, pose=self.pose)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
