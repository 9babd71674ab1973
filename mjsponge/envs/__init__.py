"""Gymnasium tasks on mjsponge scenes (needs gymnasium: pip install mjsponge[envs]).

    import gymnasium as gym, mjsponge
    env = gym.make("mjsponge/Lift-v0")                       # one world, a gymnasium.Env
    envs = gym.make_vec("mjsponge/Squeeze-v0", num_envs=4096)  # one Simulation, nworld = 4096

Tasks: Lift-v0, Squeeze-v0, Wipe-v0, Wring-v0 (docs/envs.md lists their observations, actions,
rewards, sizes and randomisation ranges). `import mjsponge` registers them when gymnasium is
importable.
"""

from .tasks import TASKS, Range, Task

NAMESPACE = "mjsponge"


def register():
  """Registers mjsponge/<task> for every task (idempotent)."""
  import gymnasium as gym  # pylint: disable=import-outside-toplevel

  for name, task in TASKS.items():
    env_id = f"{NAMESPACE}/{name}"
    if env_id in gym.registry:
      continue
    gym.register(
      id=env_id,
      entry_point="mjsponge.envs.single:SpongeEnv",
      vector_entry_point="mjsponge.envs.vector:SpongeVectorEnv",
      kwargs={"task": name},
      disable_env_checker=False,
    )


__all__ = ["NAMESPACE", "TASKS", "Range", "Task", "register"]
