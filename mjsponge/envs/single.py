"""One world of a task as a `gymnasium.Env`: the vector env with num_envs = 1, no autoreset."""

from __future__ import annotations

from typing import Optional

import gymnasium as gym
import numpy as np

from .vector import SpongeVectorEnv


class SpongeEnv(gym.Env):
  """A task in one world (see `SpongeVectorEnv` for the arguments; array_backend is numpy).

  `reset(seed=s)` restarts the world's generator: its material draw and so its whole episode
  reproduce bit for bit on the CPU. `render()` (render_mode "rgb_array") gives (height, width, 3)
  uint8 from the project's renderer.
  """

  metadata = {"render_modes": ["rgb_array"], "render_fps": 20}

  def __init__(self, task: str = "Lift-v0", render_mode: Optional[str] = None, **kwargs):
    kwargs.pop("array_backend", None)
    self.vec = SpongeVectorEnv(task, num_envs=1, array_backend="numpy", autoreset=False, render_mode=render_mode, **kwargs)
    self.render_mode = render_mode
    self.metadata = dict(self.metadata, render_fps=self.vec.metadata["render_fps"])
    self.action_space = self.vec.single_action_space
    self.observation_space = self.vec.single_observation_space
    self.task = self.vec.task
    self.sim = self.vec.sim

  def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
    super().reset(seed=seed)
    obs, _ = self.vec.reset(seed=None if seed is None else [int(seed)], options=options)
    return obs[0], {}

  def step(self, action):
    a = np.asarray(action, dtype=np.float32).reshape(1, -1)
    obs, reward, terminated, truncated, _ = self.vec.step(a)
    info = {"diverged": bool(self.vec._diverged.numpy()[0])}
    return obs[0], float(reward[0]), bool(terminated[0]), bool(truncated[0]), info

  def render(self):
    if self.render_mode is None:
      gym.logger.warn("render() without render_mode: make the env with render_mode='rgb_array'")
      return None
    return self.vec.render()[0]

  def close(self):
    self.vec.close()
