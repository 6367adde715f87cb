"""Offscreen videos of evaluation rollouts with the Menagerie meshes, a tracking camera and a speed overlay.

Rendering needs an OpenGL backend: MUJOCO_GL=egl on a GPU machine, osmesa on a CPU-only one (Debian:
libosmesa6). The backend is chosen before MuJoCo's renderer is imported: the caller's MUJOCO_GL wins.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

FPS = 25


def choose_gl_backend() -> None:
    """Sets MUJOCO_GL (unless set) before MuJoCo is imported: egl with an NVIDIA driver, else osmesa."""
    if "MUJOCO_GL" not in os.environ:
        os.environ["MUJOCO_GL"] = "egl" if Path("/usr/local/nvidia").exists() else "osmesa"
    os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])


def _overlay(frame: np.ndarray, text: str) -> np.ndarray:
    from PIL import Image, ImageDraw

    img = Image.fromarray(frame)
    draw = ImageDraw.Draw(img)
    draw.rectangle([0, 0, 8 * len(text) + 12, 22], fill=(0, 0, 0))
    draw.text((6, 5), text, fill=(255, 255, 255))
    return np.asarray(img)


QUALITIES = ("full", "fast")


def _renderer(m, width: int, height: int, quality: str):
    import mujoco

    samples = m.vis.quality.offsamples
    if quality == "fast":
        m.vis.quality.offsamples = 0
    try:
        renderer = mujoco.Renderer(m, height, width)
    finally:
        m.vis.quality.offsamples = samples  # read when the context is made; the caller's model is unchanged
    if quality == "fast":
        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
    return renderer


def render_rollouts(
    model,
    rollouts,
    path: Path,
    width: int = 640,
    height: int = 400,
    env_index: int = 0,
    quality: str = "full",
) -> Path:
    """Writes one MP4 of env `env_index` of each rollout, one after another.

    Args: model: a `RobotModel` built with `keep_visuals=True`; rollouts: `SpeedRollout`s with `qpos`;
    quality: "full" (the model's shadows, floor reflection and 4x multisampling) or "fast" (none of
    them: software rendering measured 0.11 s a frame instead of 0.75 s at 160 x 96 on 2 cores).
    """
    import imageio.v2 as imageio
    import mujoco

    if quality not in QUALITIES:
        raise ValueError(f"video quality {quality!r} not in {QUALITIES}")
    m = model.mj_model
    # The offscreen framebuffer must hold the frame; models ship one of 640 x 480.
    m.vis.global_.offwidth = max(m.vis.global_.offwidth, width)
    m.vis.global_.offheight = max(m.vis.global_.offheight, height)
    data = mujoco.MjData(m)
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_TRACKING
    camera.trackbodyid = model.base_body_id
    camera.distance, camera.elevation, camera.azimuth = 1.6, -15.0, 120.0
    step = max(1, round(1.0 / (FPS * rollouts[0].dt_s)))
    with _renderer(m, width, height, quality) as renderer, imageio.get_writer(path, fps=FPS) as writer:
        for r in rollouts:
            for t in range(0, r.qpos.shape[1], step):
                data.qpos[:] = r.qpos[env_index, t]
                mujoco.mj_forward(m, data)
                renderer.update_scene(data, camera)
                measured = r.base_vx[env_index, t]
                text = f"command {r.command_vx:.2f} m/s   measured {measured:.2f} m/s   t {t * r.dt_s:.1f} s"
                writer.append_data(_overlay(renderer.render(), text))
    return path
