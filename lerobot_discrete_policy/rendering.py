"""Fixed-camera rendering shared by the plugin's envs: fast software OpenGL, one context per env."""

from __future__ import annotations

import numpy as np


class CameraRig:
    """Draws named cameras of a MuJoCo model with one `mujoco.Renderer` — its own EGL context, made current before
    every render, so many envs in one process (or in async workers) each draw their own scene — with MSAA, shadows
    and reflections off, several times faster with software OpenGL. `flipped` cameras are flipped on both axes (as
    LeRobot's MetaWorld env flips `corner2`)."""

    def __init__(self, model, data, cameras: tuple[str, ...], height: int, width: int, flipped: tuple[str, ...] = ()):
        import mujoco

        self.data, self.cameras, self.flipped = data, tuple(cameras), tuple(flipped)
        model.vis.quality.offsamples = 0
        self._renderer = mujoco.Renderer(model, height, width)
        self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
        self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0

    def render(self) -> dict[str, np.ndarray]:
        """{camera: (height, width, 3) uint8} of the current state."""
        frames = {}
        for cam in self.cameras:
            self._renderer._gl_context.make_current()
            self._renderer.update_scene(self.data, camera=cam)
            img = self._renderer.render()
            frames[cam] = np.ascontiguousarray(np.flip(img, (0, 1)) if cam in self.flipped else img.copy())
        return frames

    def close(self) -> None:
        self._renderer.close()
