"""mjsponge.envs.distributed: worlds sharded over the ranks of a torchrun job, PPO averaged over
them (rsl-rl's multi-GPU mode), on the CPU with gloo.

Two launches of demos/train.py with 2 ranks (a coarse dry Lift, 5 worlds: 3 + 2): a training run
and its resume. Each rank runs this file as its script (see `_worker`) and writes a report of
what it held and wrote; the tests read the reports.
"""

import json
import os
import pathlib
import signal
import subprocess
import sys

import numpy as np
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
LAUNCH_TIMEOUT = 240  # s, one torchrun launch (about 20 s on an idle 2-core CPU)
NUM_ENVS = 5
TRAIN = ["--task", "mjsponge/Lift-v0", "--num-envs", str(NUM_ENVS), "--device", "cpu", "--spacing", "0.02",
         "--iterations-xpbd", "4", "--max-episode-steps", "6", "--steps-per-env", "4", "--save-every", "1", "--seed", "3"]


def _flat(module) -> list:
  return [float(v) for p in module.parameters() for v in p.detach().flatten().tolist()]


def _worker(report_dir: str, argv: list):
  """One rank: runs demos/train.py's main(argv) and reports what it did (rank<k>.json)."""
  import importlib.util

  import torch

  import mjsponge.envs.rsl_rl as rr
  from mjsponge.envs import distributed

  spec = importlib.util.spec_from_file_location("train_demo", ROOT / "demos" / "train.py")
  demo = importlib.util.module_from_spec(spec)
  spec.loader.exec_module(demo)
  report = {"env_rank": int(os.environ["RANK"]), "writes": []}

  # every file the demo writes: checkpoints (torch.save), the curve JSON and the plot
  save, write_text, plot = torch.save, pathlib.Path.write_text, demo.plot
  torch.save = lambda obj, path, *a, **k: (report["writes"].append(pathlib.Path(path).name), save(obj, path, *a, **k))[1]
  pathlib.Path.write_text = lambda self, *a, **k: (report["writes"].append(self.name), write_text(self, *a, **k))[1]
  demo.plot = lambda curve, path, title: (report["writes"].append(pathlib.Path(path).name), plot(curve, path, title))[1]

  init, load = rr.DistributedRunner.__init__, rr.DistributedRunner.load

  def runner_init(self, env, *a, **k):
    init(self, env, *a, **k)
    venv = env.env
    report["initial_actor"] = _flat(self.alg.actor)  # before rank 0's parameters are broadcast
    report["params"] = {f"{b}/{key}": v.tolist() for (b, key), v in venv.params.items()}

  def runner_load(self, path, *a, **k):
    out = load(self, path, *a, **k)
    report["loaded_actor"] = {n: p.detach().flatten().tolist() for n, p in self.alg.actor.named_parameters()}
    return out

  rr.DistributedRunner.__init__, rr.DistributedRunner.load = runner_init, runner_load
  import warp as wp

  runner, env, curve = demo.main(argv)
  info = distributed.rank_info("cpu")
  report.update(
    rank=runner.gpu_global_rank, world_size=runner.gpu_world_size, local_rank=runner.gpu_local_rank,
    rank_device=info.device, runner_device=str(runner.device), env_device=str(env.device), warp_device=str(wp.get_device()),
    num_envs=env.num_envs, nworld=env.sim.nworld, shard=[env.shard.first, env.shard.count, env.shard.total],
    multi_gpu=runner.cfg["multi_gpu"], alg_multi_gpu=runner.alg.is_multi_gpu, logs_disabled=runner.logger.disable_logs,
    final_actor=_flat(runner.alg.actor), obs=runner.env.get_observations()["policy"].tolist(),
    iteration=runner.current_learning_iteration, curve=[c["iteration"] for c in curve],
  )
  pathlib.Path(report_dir, f"rank{report['env_rank']}.json").write_text(json.dumps(report))


def _launch(report_dir: pathlib.Path, argv: list, nproc: int = 2) -> list:
  """torchrun with nproc ranks of `_worker`; the ranks' reports, by rank."""
  report_dir.mkdir(parents=True, exist_ok=True)
  cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", f"--nproc-per-node={nproc}", __file__,
         str(report_dir), *argv]
  env = dict(os.environ, OMP_NUM_THREADS="1", PYTHONUNBUFFERED="1")
  proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                          start_new_session=True)
  try:
    log, _ = proc.communicate(timeout=LAUNCH_TIMEOUT)
  except subprocess.TimeoutExpired:
    os.killpg(proc.pid, signal.SIGKILL)  # torchrun and its ranks: the session this launch started
    log, _ = proc.communicate()
    pytest.fail(f"torchrun did not finish in {LAUNCH_TIMEOUT} s:\n{log[-4000:]}")
  assert proc.returncode == 0, log[-6000:]
  return [json.loads((report_dir / f"rank{r}.json").read_text()) for r in range(nproc)], log


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
  pytest.importorskip("torch")
  pytest.importorskip("rsl_rl")
  pytest.importorskip("gymnasium")
  base = tmp_path_factory.mktemp("dist")
  out = base / "run"
  train, train_log = _launch(base / "train", TRAIN + ["--iterations", "2", "--out", str(out)])
  listed = sorted(p.name for p in out.iterdir())
  resume, resume_log = _launch(base / "resume", TRAIN + ["--iterations", "3", "--out", str(out),
                                                         "--resume", str(out / "model_1.pt")])
  return dict(out=out, train=train, resume=resume, listed=listed, train_log=train_log, resume_log=resume_log)


# -- sharding and ranks, no job --------------------------------------------------------------


def test_shard_splits_the_worlds_into_contiguous_near_equal_parts():
  pytest.importorskip("torch")
  from mjsponge.envs.distributed import shard

  assert [shard(10, r, 3) for r in range(3)] == [(0, 4), (4, 3), (7, 3)]
  for n, w in ((7, 1), (8, 4), (9, 4), (16384, 8), (5, 5), (1000, 7)):
    parts = [shard(n, r, w) for r in range(w)]
    assert parts[0][0] == 0 and sum(c for _, c in parts) == n
    assert all(a + c == b for (a, c), (b, _) in zip(parts, parts[1:]))  # contiguous, no overlap
    assert max(c for _, c in parts) - min(c for _, c in parts) <= 1
  with pytest.raises(ValueError, match="at least one"):
    shard(3, 0, 4)
  with pytest.raises(ValueError, match="out of range"):
    shard(8, 2, 2)


def test_rank_info_reads_torchrun_variables_and_gives_each_rank_its_gpu(monkeypatch):
  pytest.importorskip("torch")
  from mjsponge.envs.distributed import rank_info

  for k in ("RANK", "WORLD_SIZE", "LOCAL_RANK"):
    monkeypatch.delenv(k, raising=False)
  assert tuple(vars(rank_info("cpu")).values()) == (0, 1, 0, "cpu")
  assert rank_info("cuda").device == "cuda:0" and rank_info("cuda:3").device == "cuda:3"  # one process: any GPU
  monkeypatch.setenv("RANK", "5")
  monkeypatch.setenv("WORLD_SIZE", "8")
  monkeypatch.setenv("LOCAL_RANK", "1")
  info = rank_info("cuda")
  assert (info.rank, info.world_size, info.local_rank, info.device, info.main) == (5, 8, 1, "cuda:1", False)
  assert rank_info("cpu").device == "cpu"
  with pytest.raises(ValueError, match="must use cuda:1"):
    rank_info("cuda:0")
  monkeypatch.setenv("RANK", "8")
  with pytest.raises(ValueError, match="out of range"):
    rank_info("cpu")
  monkeypatch.setenv("RANK", "x")
  with pytest.raises(ValueError, match="RANK"):
    rank_info("cpu")


def test_runner_refuses_a_torchrun_job_without_a_process_group(monkeypatch):
  pytest.importorskip("rsl_rl")
  from mjsponge.envs.rsl_rl import DistributedRunner, ppo_config

  monkeypatch.setenv("WORLD_SIZE", "2")
  with pytest.raises(RuntimeError, match="distributed.init"):
    DistributedRunner(None, ppo_config(), log_dir=None, device="cpu")


# -- a two-rank job on the CPU ---------------------------------------------------------------


def test_each_rank_holds_its_share_of_the_worlds_on_its_own_device(runs):
  for r, rep in enumerate(runs["train"]):
    assert (rep["rank"], rep["env_rank"], rep["world_size"], rep["local_rank"]) == (r, r, 2, r)
    assert rep["shard"] == [[0, 3, 5], [3, 2, 5]][r]  # the uneven split 3 + 2
    assert rep["num_envs"] == rep["nworld"] == rep["shard"][1] == len(rep["obs"])
    assert rep["rank_device"] == rep["runner_device"] == rep["env_device"] == rep["warp_device"] == "cpu"


def test_world_k_gets_the_same_seed_whatever_the_rank_count(runs):
  from mjsponge.envs.vector import SpongeVectorEnv

  # one process holding all 5 worlds, seeded as the job was (--seed 3)
  ref = SpongeVectorEnv("Lift-v0", num_envs=NUM_ENVS, device="cpu", scene=dict(spacing=0.02, iterations=4))
  ref.reset(seed=3)
  ref.reset()  # as RslRlVecEnv does: a second draw from each world's generator
  r0, r1 = runs["train"]
  for (body, key), v in ref.params.items():
    joined = r0["params"][f"{body}/{key}"] + r1["params"][f"{body}/{key}"]
    np.testing.assert_array_equal(joined, v)
    assert len(np.unique(joined)) == NUM_ENVS  # every world its own draw: the ranks' worlds are distinct
  ref.close()


def test_rsl_rl_multi_gpu_mode_is_on_and_keeps_the_ranks_policies_identical(runs):
  r0, r1 = runs["train"]
  for r, rep in enumerate((r0, r1)):
    assert rep["multi_gpu"] == {"global_rank": r, "local_rank": r, "world_size": 2}
    assert rep["alg_multi_gpu"] is True and rep["logs_disabled"] is (r == 1)
  # each rank draws its own initial policy (torch seeded seed + rank); rank 0's is broadcast
  assert r0["initial_actor"] != r1["initial_actor"]
  # the ranks learn from different worlds, yet their averaged updates give one policy
  assert not np.allclose(np.asarray(r0["obs"])[:2], np.asarray(r1["obs"])[:2])
  assert r0["final_actor"] == r1["final_actor"]
  moved = np.abs(np.subtract(r0["final_actor"], r0["initial_actor"]))
  assert moved.max() > 1e-4 * np.abs(r0["initial_actor"]).max()
  assert "iteration 1: mean return" in runs["train_log"] and "over 5 episodes" in runs["train_log"]


def test_only_rank_0_writes_the_checkpoints_curve_and_plot(runs):
  r0, r1 = runs["train"]
  # the curve after each of the two iterations (a run cut off keeps it), a checkpoint each, one plot
  assert r0["writes"] == ["curve.json", "model_0.pt", "curve.json", "model_1.pt", "curve.png"]
  assert r1["writes"] == []
  assert runs["listed"] == ["curve.json", "curve.png", "model_0.pt", "model_1.pt"]
  assert runs["train_log"].count("iteration 0: mean return") == 1  # printed once, by rank 0


def test_resume_goes_on_from_the_checkpoint_on_every_rank(runs):
  import torch

  saved = torch.load(runs["out"] / "model_1.pt", map_location="cpu", weights_only=False)
  r0, r1 = runs["resume"]
  for rep in (r0, r1):
    loaded = rep["loaded_actor"]
    assert len(loaded) >= 2
    for name, v in loaded.items():  # every parameter of the actor is the checkpoint's
      assert v == saved["actor_state_dict"][name].flatten().tolist(), name
    assert rep["iteration"] == 2 and rep["curve"] == [0, 1, 2]
  assert r0["final_actor"] == r1["final_actor"] != [x for v in r0["loaded_actor"].values() for x in v]
  assert r0["writes"] == ["curve.json", "model_2.pt", "curve.png"] and r1["writes"] == []
  assert saved["iter"] == 1
  assert torch.load(runs["out"] / "model_2.pt", map_location="cpu", weights_only=False)["iter"] == 2
  curve = json.loads((runs["out"] / "curve.json").read_text())
  assert [c["iteration"] for c in curve["curve"]] == [0, 1, 2] and curve["ranks"] == 2
  assert "resumed from" in runs["resume_log"] and "iteration 0:" not in runs["resume_log"]


if __name__ == "__main__":
  _worker(sys.argv[1], sys.argv[2:])
