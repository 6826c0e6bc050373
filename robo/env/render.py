"""Offscreen rendering: one `mujoco.Renderer` per camera, created once and reused every frame.

Software OpenGL (llvmpipe through EGL) is the only renderer on CPU machines, so the task models
keep the visual settings cheap (see `FAST_VISUAL`): no shadows, no multisampling, an offscreen
buffer the size of the images, no skybox, textures or reflections, one light.
"""

from __future__ import annotations

import mujoco
import numpy as np

# MJCF <visual> block of the task models. Each item is a measured cost in software rendering
# (benchmarks/sim_render.py): the shadow map pass and 4x multisampling dominate; then the
# tessellation of capsules and cylinders (28 slices x 16 stacks by default: thousands of
# triangles per geom, invisible at 96 px); then the offscreen buffer size. Planes are drawn as
# a grid with the spacing of their third size, so task models give planes one large cell.
FAST_VISUAL = """
  <visual>
    <global offwidth="{size}" offheight="{size}"/>
    <quality shadowsize="0" offsamples="0" numslices="8" numstacks="2" numquads="1"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.35 0.35 0.35" specular="0 0 0"/>
  </visual>
"""

# MuJoCo's defaults, written out, for the side-by-side benchmark.
DEFAULT_VISUAL = """
  <visual>
    <global offwidth="640" offheight="480"/>
    <quality shadowsize="4096" offsamples="4" numslices="28" numstacks="16" numquads="4"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.35 0.35 0.35" specular="0 0 0"/>
  </visual>
"""


def visual_block(size: int, fast: bool = True) -> str:
    """The <visual> element for a model rendered at `size`x`size` pixels."""
    return FAST_VISUAL.format(size=max(int(size), 1)) if fast else DEFAULT_VISUAL


class CameraRenderer:
    """Renders the named cameras of a model into uint8 HxWx3 arrays, reusing one Renderer each."""

    def __init__(self, model: mujoco.MjModel, cameras: list[str], height: int, width: int):
        self.cameras = list(cameras)
        self._ids = {}
        for cam in self.cameras:
            cid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, cam)
            if cid < 0:
                names = [model.camera(i).name for i in range(model.ncam)]
                raise ValueError(f"camera '{cam}' not in the model (has: {', '.join(names)})")
            self._ids[cam] = cid
        self._renderers = {cam: mujoco.Renderer(model, height, width) for cam in self.cameras}

    def render(self, data: mujoco.MjData) -> dict[str, np.ndarray]:
        """One uint8 HxWx3 image per camera of the current state."""
        out = {}
        for cam, renderer in self._renderers.items():
            renderer.update_scene(data, camera=self._ids[cam])
            out[cam] = renderer.render()  # a fresh array each call
        return out

    def close(self) -> None:
        for renderer in self._renderers.values():
            renderer.close()
        self._renderers = {}

    def __del__(self):  # GL contexts are scarce; free them with the env
        try:
            self.close()
        except Exception:  # noqa: BLE001 - __del__ may run at interpreter exit, with nothing left to report to
            pass
