"""PPO (rsl-rl-lib) on an mjsponge task: a learning curve (PNG and JSON), checkpoints, and a replay
of a checkpoint to video.

  python demos/train.py --task mjsponge/Lift-v0 --num-envs 4096 --iterations 300      # a GPU run
  python demos/train.py --task mjsponge/Lift-v0 --num-envs 24 --iterations 10 --device cpu \
      --spacing 0.02 --iterations-xpbd 4 --max-episode-steps 32 --steps-per-env 32           # a CPU run
  python demos/train.py --replay runs/Lift-v0/model_9.pt --video lift.mp4
  torchrun --standalone --nproc-per-node 8 demos/train.py --task mjsponge/Squeeze-v0 --num-envs 32768   # 8 GPUs
  python demos/train.py ... --resume runs/Lift-v0/model_9.pt --iterations 20             # go on from a checkpoint

Under torchrun each rank steps its share of --num-envs (the job's total) on cuda:{LOCAL_RANK}
(gloo on the CPU with --device cpu) and rsl-rl averages the updates over the ranks; rank 0 alone
prints, plots and writes checkpoints.

The curve is the mean return of the episodes that finished in each iteration, and the mean reward
per env step. Needs mjsponge[train] (gymnasium, torch, rsl-rl-lib) and matplotlib.
"""

import argparse
import json
import os
import pathlib
import sys
import time

import numpy as np
import torch


def _env_kwargs(args) -> dict:
  scene = {}
  if args.spacing:
    scene["spacing"] = args.spacing
  if args.iterations_xpbd:
    scene["iterations"] = args.iterations_xpbd
  return dict(task=args.task, device=args.device, scene=scene, max_episode_steps=args.max_episode_steps, randomize=args.randomize)


def train(args):
  """Trains on one process or as one rank of a torchrun job (the worlds shared by the ranks, the
  updates averaged over them); rank 0 prints, plots and writes the checkpoints. Returns the
  rank's runner, vector env and the curve."""
  from mjsponge.envs import distributed
  from mjsponge.envs.rsl_rl import DistributedRunner, RslRlVecEnv, ppo_config

  info = distributed.init(args.device)
  # distinct action noise per rank; the policy itself is rank 0's (broadcast by the runner)
  torch.manual_seed(args.seed + info.rank)
  out = pathlib.Path(args.out or f"runs/{args.task.split('/')[-1]}")
  if info.main:
    out.mkdir(parents=True, exist_ok=True)
  kw = _env_kwargs(args)
  env = distributed.make_env(num_envs=args.num_envs, seed=args.seed, array_backend="torch",
                             **{k: v for k, v in kw.items() if k != "device"}, device=info.device)
  wrapped = RslRlVecEnv(env)
  cfg = ppo_config(num_steps_per_env=args.steps_per_env, save_interval=10**9)
  runner = DistributedRunner(wrapped, cfg, log_dir=None, device=wrapped.device)
  curve, first_it = [], 0
  if args.resume:
    saved = runner.load(args.resume, map_location=wrapped.device)
    curve = [c for c in (saved or {}).get("curve", []) if c["iteration"] <= runner.current_learning_iteration]
    first_it = runner.current_learning_iteration + 1
    if info.main:
      print(f"resumed from {args.resume} after iteration {first_it - 1}", file=sys.stderr)
  t0 = time.time() - (curve[-1]["seconds"] if curve else 0.0)
  where = f"{env.device}" if info.world_size == 1 else f"{info.world_size} ranks ({env.device.alias} on rank 0)"
  for it in range(first_it, args.iterations):
    start = len(wrapped.finished)
    rewards = []
    # the rollout's rewards, for the mean reward per step
    orig_step = wrapped.step

    def step(actions, _orig=orig_step):
      o, r, d, e = _orig(actions)
      rewards.append(float(r.mean()))
      return o, r, d, e

    wrapped.step = step
    runner.current_learning_iteration = it  # learn(1) runs iteration `it` (and saves it as such)
    runner.learn(1)
    wrapped.step = orig_step
    done = wrapped.finished[start:]
    # the job's episodes and its mean reward per world-step, summed over the ranks
    ret_sum, n_done, rew_sum, n_worlds = distributed.all_sum(
      [sum(r for r, _ in done), len(done), float(np.mean(rewards)) * env.num_envs, env.num_envs], wrapped.device)
    ret, step_rew = (ret_sum / n_done if n_done else float("nan")), rew_sum / n_worlds
    curve.append({"iteration": it, "mean_return": ret, "episodes": int(n_done), "mean_step_reward": step_rew,
                  "seconds": round(time.time() - t0, 1)})
    if info.main:
      print(f"iteration {it}: mean return {ret:.3f} over {int(n_done)} episodes, mean step reward {step_rew:.4f}, "
            f"{time.time() - t0:.0f} s", file=sys.stderr)
    if info.main:  # after every iteration, so that a run cut off keeps its curve
      (out / "curve.json").write_text(json.dumps({"task": args.task, "num_envs": args.num_envs, "device": str(env.device),
                                                  "device_name": env.device.name, "ranks": info.world_size,
                                                  "env": {k: v for k, v in kw.items() if k != "device"}, "curve": curve},
                                                 indent=1))
    if info.main and ((it + 1) % args.save_every == 0 or it == args.iterations - 1):
      ckpt = out / f"model_{it}.pt"
      runner.save(str(ckpt), infos={"env": kw, "cfg": cfg, "curve": curve, "num_envs": args.num_envs,
                                    "world_size": info.world_size})
  if info.main:
    png = pathlib.Path(args.curve or out / "curve.png")
    try:
      plot(curve, png, f"{args.task}, {args.num_envs} worlds on {where}")
      print(f"checkpoints and curve in {out}; curve plot {png}", file=sys.stderr)
    except ImportError:
      print(f"checkpoints and curve in {out} (no matplotlib here: `python demos/train.py --plot {out / 'curve.json'}`)",
            file=sys.stderr)
  distributed.barrier()  # the checkpoints are on disk before any rank goes on (e.g. to resume)
  return runner, env, curve


def plot(curve, path, title):
  import matplotlib

  matplotlib.use("Agg")
  import matplotlib.pyplot as plt

  it = [c["iteration"] for c in curve]
  fig, ax = plt.subplots(1, 2, figsize=(9, 3.5))
  ax[0].plot(it, [c["mean_return"] for c in curve], "o-")
  ax[0].set_xlabel("PPO iteration")
  ax[0].set_ylabel("mean episode return")
  ax[1].plot(it, [c["mean_step_reward"] for c in curve], "o-")
  ax[1].set_xlabel("PPO iteration")
  ax[1].set_ylabel("mean reward per env step")
  fig.suptitle(title)
  fig.tight_layout()
  os.makedirs(pathlib.Path(path).parent, exist_ok=True)
  fig.savefig(path, dpi=100)


def replay(args):
  import mediapy
  from rsl_rl.runners import OnPolicyRunner

  from mjsponge.envs.rsl_rl import RslRlVecEnv
  from mjsponge.envs.vector import SpongeVectorEnv
  from mjsponge.render.video import ensure_ffmpeg

  saved = torch.load(args.replay, map_location="cpu", weights_only=False)
  kw, cfg = saved["infos"]["env"], saved["infos"]["cfg"]
  kw["device"] = args.device or kw.get("device")
  env = SpongeVectorEnv(num_envs=1, array_backend="torch", render_mode="rgb_array", width=args.width, height=args.height, **kw)
  env.reset(seed=args.seed)
  wrapped = RslRlVecEnv(env)
  runner = OnPolicyRunner(wrapped, cfg, log_dir=None, device=wrapped.device)
  runner.load(args.replay)
  policy = runner.get_inference_policy(device=wrapped.device)
  obs = wrapped.get_observations()
  frames, ret = [env.render()[0]], 0.0
  for _ in range(env.max_episode_steps):
    with torch.inference_mode():
      obs, r, d, _ = wrapped.step(policy(obs))
    ret += float(r[0])
    frames.append(env.render()[0])
    if bool(d[0]):
      break
  ensure_ffmpeg()
  mediapy.write_video(args.video, frames, fps=env.metadata["render_fps"])
  print(f"return {ret:.3f} over {len(frames) - 1} steps; video {args.video}", file=sys.stderr)


def main(argv=None):
  p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
  p.add_argument("--task", default="mjsponge/Lift-v0")
  p.add_argument("--num-envs", type=int, default=64)
  p.add_argument("--iterations", type=int, default=100, help="PPO iterations")
  p.add_argument("--steps-per-env", type=int, default=24, help="rollout length per iteration")
  p.add_argument("--max-episode-steps", type=int, default=None)
  p.add_argument("--spacing", type=float, default=None, help="sponge lattice spacing, m (the scene's default if unset)")
  p.add_argument("--iterations-xpbd", type=int, default=None, help="the sponge's XPBD iterations")
  p.add_argument("--randomize", default="reset", choices=["reset", "init", "off"])
  p.add_argument("--device", default=None)
  p.add_argument("--seed", type=int, default=0)
  p.add_argument("--out", default=None, help="folder for checkpoints and the curve (default runs/<task>)")
  p.add_argument("--curve", default=None, help="learning curve PNG (default <out>/curve.png)")
  p.add_argument("--save-every", type=int, default=10)
  p.add_argument("--resume", default=None, help="a checkpoint to go on from (its iteration + 1 up to --iterations)")
  p.add_argument("--replay", default=None, help="a checkpoint to replay instead of training")
  p.add_argument("--video", default="replay.mp4")
  p.add_argument("--width", type=int, default=320)
  p.add_argument("--height", type=int, default=240)
  p.add_argument("--plot", default=None, metavar="CURVE_JSON", help="plot a saved curve.json (PNG beside it) and exit")
  args = p.parse_args(argv)
  if args.plot:
    saved = json.loads(pathlib.Path(args.plot).read_text())
    png = pathlib.Path(args.plot).with_suffix(".png")
    plot(saved["curve"], png, f"{saved['task']}, {saved['num_envs']} worlds on {saved.get('device_name', saved['device'])}")
    print(png)
    return None
  if args.replay:
    replay(args)
    return None
  try:
    return train(args)
  finally:
    from mjsponge.envs import distributed

    distributed.close()


if __name__ == "__main__":
  main()
