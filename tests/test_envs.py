"""mjsponge.envs: Gymnasium tasks over the worlds of one Simulation (CPU, coarse sponges).

Lift runs at 2 cm lattice spacing, 4 XPBD iterations and a control period of 2 MuJoCo steps so
that the checks take seconds; the wet tasks are slow-marked.
"""

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

import mjsponge  # noqa: E402  (registers the tasks)
from mjsponge.envs.vector import SpongeVectorEnv  # noqa: E402

FAST = dict(device="cpu", scene=dict(spacing=0.02, iterations=4), decimation=2)


@pytest.fixture(scope="module")
def lift():
  env = gym.make_vec("mjsponge/Lift-v0", num_envs=3, max_episode_steps=1000, **FAST)
  yield env
  env.close()


def _actions(n, nworld, nact, seed=7):
  rng = np.random.default_rng(seed)
  return rng.uniform(-1, 1, (n, nworld, nact)).astype(np.float32)


def _run(env, actions):
  out = []
  for a in actions:
    obs, r, te, tr, info = env.step(a)
    out.append((obs.copy(), r.copy()))
  return out


def test_make_vec_is_one_simulation_with_batched_spaces(lift):
  assert isinstance(lift, SpongeVectorEnv) and isinstance(lift, gym.vector.VectorEnv)
  assert lift.sim.nworld == lift.num_envs == 3
  assert lift.metadata["autoreset_mode"] == gym.vector.AutoresetMode.SAME_STEP
  assert lift.single_action_space.shape == (4,) and lift.action_space.shape == (3, 4)
  assert np.all(lift.action_space.low == -1) and np.all(lift.action_space.high == 1)
  assert lift.observation_space.shape == (3, lift.single_observation_space.shape[0])
  obs, info = lift.reset(seed=0)
  assert obs.dtype == np.float32 and lift.observation_space.contains(obs)
  np.testing.assert_allclose(obs[:, 9:12], [[0.0, 0.0, 0.5]] * 3, atol=2e-3)  # the TCP at home
  assert lift.metadata["render_fps"] == pytest.approx(1.0 / (2 * lift.sim.timestep))


def test_seeds_per_world_reproduce_bit_for_bit(lift):
  acts = _actions(20, 3, 4)
  acts[:, 1] = acts[:, 0]  # worlds 0 and 1: same seed, same actions
  lift.reset(seed=[5, 5, 6])
  a = _run(lift, acts)
  lift.reset(seed=[5, 9, 6])
  b = _run(lift, acts)
  for (oa, ra), (ob, rb) in zip(a, b):
    assert np.array_equal(oa[0], oa[1]) and np.array_equal(ra[0], ra[1])  # same seed in two worlds
    assert np.array_equal(oa[0], ob[0]) and np.array_equal(oa[2], ob[2])  # a re-seeded reset repeats
  # different seeds draw different materials: the sponge moves differently once touched
  assert not np.array_equal(b[-1][0][1], b[-1][0][0])
  assert lift.params[("sponge", "young")][1] != lift.params[("sponge", "young")][0]


def test_randomised_materials_lie_in_their_ranges_and_reach_the_simulation(lift):
  lift.reset(seed=11)
  for r in lift.task.ranges:
    v = lift.params[(r.body, r.key)]
    assert np.all((v >= r.lo) & (v <= r.hi)), (r.key, v)
    assert len(np.unique(v)) == 3, (r.key, v)
    np.testing.assert_array_equal(lift.sim.sponge_model.values[0][r.key], v)


def test_autoreset_resets_only_finished_worlds(lift):
  acts = _actions(12, 3, 4, seed=3)
  seeds = [1, 2, 3]

  def run(max_steps):
    lift.max_episode_steps = max_steps
    obs0, _ = lift.reset(seed=seeds)
    out, infos = [], []
    for k, a in enumerate(acts):
      if k == 3:  # world 1 starts a new episode early: it is not due when the others are
        lift.reset(options={"reset_mask": [False, True, False]})
      obs, r, te, tr, info = lift.step(a)
      out.append(obs.copy())
      infos.append((te.copy(), tr.copy(), info))
    return obs0, out, infos

  try:
    obs0, ref, _ = run(1000)
    _, got, infos = run(8)
  finally:
    lift.max_episode_steps = 1000
  for k in range(12):
    te, tr, info = infos[k]
    if k == 7:  # the 8th step truncates worlds 0 and 2 and resets them in the same step
      np.testing.assert_array_equal(tr, [True, False, True])
      np.testing.assert_array_equal(info["_episode"], [True, False, True])
      np.testing.assert_array_equal(info["episode"]["l"][[0, 2]], [8, 8])
      np.testing.assert_array_equal(info["final_obs"][[0, 2]], ref[7][[0, 2]])
      np.testing.assert_array_equal(got[7][[0, 2]], obs0[[0, 2]])  # a fresh first observation
    elif k == 10:  # world 1, reset before step 3, reaches its 8th step
      np.testing.assert_array_equal(tr, [False, True, False])
      np.testing.assert_array_equal(info["final_obs"][1], ref[10][1])
    else:
      assert "episode" not in info and not tr.any()
    if k < 10:  # world 1 goes on through the others' resets as if nothing happened
      assert np.array_equal(got[k][1], ref[k][1]), f"world 1 changed at step {k}"
    if k < 7:
      assert np.array_equal(got[k], ref[k])


def test_a_diverged_world_terminates_and_is_reset_while_the_batch_goes_on(lift):
  acts = _actions(4, 3, 4, seed=5)
  lift.reset(seed=[1, 2, 3])
  ref = _run(lift, acts)
  lift.reset(seed=[1, 2, 3])
  got = []
  for k, a in enumerate(acts):
    if k == 2:
      view = lift.sim.sponges["sponge"]
      x = view.positions()
      x[1, 0] = np.nan  # one node of world 1 goes bad
      view.set_positions(x)
    obs, r, te, tr, info = lift.step(a)
    got.append(obs.copy())
    if k == 2:
      np.testing.assert_array_equal(te, [False, True, False])
      np.testing.assert_array_equal(info["diverged"], [False, True, False])
      assert np.isfinite(obs).all() and np.isfinite(r).all()
  for k in range(4):
    assert np.array_equal(got[k][[0, 2]], ref[k][0][[0, 2]])


def test_check_env_and_render_lift():
  from gymnasium.utils.env_checker import check_env

  env = gym.make("mjsponge/Lift-v0", render_mode="rgb_array", width=64, height=48, **FAST)
  check_env(env.unwrapped, skip_render_check=True)
  env.reset(seed=3)
  img = env.render()
  assert img.shape == (48, 64, 3) and img.dtype == np.uint8 and img.std() > 0
  env.close()


def test_torch_backend_is_zero_copy():
  torch = pytest.importorskip("torch")
  env = SpongeVectorEnv("Lift-v0", num_envs=2, array_backend="torch", **FAST)
  obs, _ = env.reset(seed=0)
  assert isinstance(obs, torch.Tensor) and obs.shape == (2, env.nobs)
  assert obs.data_ptr() == env._obs.ptr  # the env's device buffer itself
  obs2, r, te, tr, _ = env.step(torch.zeros(2, 4))
  assert obs2.data_ptr() == env._obs.ptr and r.dtype == torch.float32 and te.dtype == torch.bool


def test_two_ppo_iterations_update_the_policy():
  torch = pytest.importorskip("torch")
  pytest.importorskip("rsl_rl")
  from rsl_rl.runners import OnPolicyRunner

  from mjsponge.envs.rsl_rl import RslRlVecEnv, ppo_config

  torch.manual_seed(0)
  env = SpongeVectorEnv("Lift-v0", num_envs=2, array_backend="torch", max_episode_steps=6, **FAST)
  wrapped = RslRlVecEnv(env)
  runner = OnPolicyRunner(wrapped, ppo_config(num_steps_per_env=4), log_dir=None, device="cpu")
  before = [p.detach().clone() for p in runner.alg.actor.parameters()]
  runner.learn(2)
  after = list(runner.alg.actor.parameters())
  assert all(torch.isfinite(p).all() for p in after)
  assert any(not torch.equal(a, b) for a, b in zip(after, before))
  assert len(wrapped.finished) == 2  # each world finished its 6-step episode once in 8 steps


@pytest.mark.slow
def test_absorbed_water_depends_on_the_worlds_own_porosity():
  """The dry sponge of Wipe-v0 lowered into the puddle in two worlds, one of them more porous:
  world 0 is bit for bit the same either way, and the porous world soaks up more. The observation
  counts particles inside the sponge (since 2026-12-25): the sponge reaches the puddle after
  about 10 env steps, and after 16 the two worlds read 23.2 and 27.4 g (this test ran 8 steps
  while the observation read node saturations, which saw the puddle from above)."""
  env = SpongeVectorEnv("Wipe-v0", num_envs=2, device="cpu", randomize="off", decimation=5)
  down = np.tile(np.array([0.0, 0.0, -1.0, 1.0], np.float32), (2, 1))

  def run(porosity):
    env.sim.set_param("sponge", "porosity", porosity)
    env._materials()
    env.reset(seed=0)
    for _ in range(16):
      obs, *_ = env.step(down)
    return obs.copy(), env.water_state()["absorbed"]

  oa, ma = run([0.8, 0.8])
  ob, mb = run([0.8, 0.95])
  assert np.array_equal(oa[0], ob[0])  # world 0 kept its porosity: bit for bit the same
  assert ma[0] > 0 and mb[1] != ma[1]
  assert abs(mb[1] - mb[0]) > 0.02 * mb[0], (ma, mb)


@pytest.mark.slow
@pytest.mark.parametrize("task", ["Squeeze-v0", "Wipe-v0", "Wring-v0"])
def test_check_env_wet(task):
  from gymnasium.utils.env_checker import check_env

  env = gym.make(f"mjsponge/{task}", device="cpu", decimation=2)
  check_env(env.unwrapped, skip_render_check=True)
  env.close()


@pytest.fixture(scope="module")
def wrung():
  """Both hands pull apart and turn against each other (to their quarter-turn limits) for 40
  env steps of Wring-v0, once for the tests below."""
  env = SpongeVectorEnv("Wring-v0", num_envs=1, device="cpu", randomize="off", autoreset=False)
  env.reset(seed=0)
  before = env.water_state()["absorbed"][0]
  view = env.sim.sponges["sponge"]
  counted_before = view.absorbed_mass()[0]
  twist = np.array([[-1.0, 1.0, 1.0, -1.0]], np.float32)
  finite = True
  for _ in range(40):
    obs, r, te, tr, info = env.step(twist)
    finite = finite and not te[0] and bool(np.isfinite(obs).all())
  out = dict(finite=finite, diverged=bool(env.sim.diverged()[0]), q=obs[0, :4], before=before, counted_before=counted_before,
             after=env.water_state()["absorbed"][0], counted=view.absorbed_mass()[0], ratio=view.volume()[0] / view.rest_volume)
  env.close()
  return out


@pytest.mark.slow
def test_wring_twisting_stays_finite_and_wrings_water_out(wrung):
  """The pinned saturated sponge stays finite and whole, and its pores lose water (counted as
  particles inside its surface, and as the observation reads it)."""
  w = wrung
  assert w["finite"] and not w["diverged"]
  np.testing.assert_allclose(w["q"][[1, 3]], [np.pi / 2, -np.pi / 2], rtol=0.03)  # both hands a quarter turn round
  assert abs(w["before"] - w["counted_before"]) < 0.05 * w["counted_before"], (w["before"], w["counted_before"])
  assert w["counted"] < 0.9 * w["counted_before"], (w["counted_before"], w["counted"])
  assert w["after"] < 0.9 * w["before"], (w["before"], w["after"])
  assert 0.8 < w["ratio"] < 1.5, w["ratio"]  # stretched 27%, twisted, not blown apart or crushed


@pytest.mark.slow
def test_wrung_sponge_absorbed_observation_matches_the_particles_inside(wrung):
  """The observation counts the particles in the sponge's deformed tets (`WaterInTets`): after
  the wring it must read what lies inside the surface (winding number) within 3%: one particle
  (1 g) of the 63 g left. It read 27% high while it came from the node saturations (drops hanging at
  the faces lay in the nodes' kernels)."""
  w = wrung
  print(f"absorbed: observation {w['after'] * 1e3:.1f} g, inside the surface {w['counted'] * 1e3:.1f} g")
  assert abs(w["after"] - w["counted"]) < 0.03 * w["counted"], (w["after"], w["counted"])


@pytest.mark.slow
def test_squeezing_moves_water_into_the_bowl():
  """The gripper closes fully (width action -1) on the pinned saturated sponge for 40 env steps:
  the world stays finite and the bowl gains water that the sponge lost. The fingers close within
  about 15 steps and the water they press out falls 7 cm to the bowl (~0.12 s); a lattice trimmed
  to 84% of the box (before 2026-12-18) held the same water over-full and dripped from the first
  step, which filled the bowl within 25."""
  env = SpongeVectorEnv("Squeeze-v0", num_envs=1, device="cpu", randomize="off", autoreset=False)
  env.reset(seed=0)
  start = env.water_state()
  counted = env.sim.sponges["sponge"].absorbed_mass()[0]
  close = np.array([[0.0, 0.0, 0.0, -1.0]], np.float32)
  for _ in range(40):
    obs, r, te, tr, info = env.step(close)
    assert not te[0] and np.isfinite(obs).all()
  assert not env.sim.diverged()[0]
  end = env.water_state()
  assert end["absorbed"][0] < start["absorbed"][0]
  assert end["bowl"][0] - start["bowl"][0] > 0.05 * start["absorbed"][0], (start, end)
  # the observation's absorbed water (particles in the sponge's tets, on the device) against the
  # particles counted inside the surface by winding number, at rest and squeezed: the same
  # particles but for one on a face now and then
  assert abs(start["absorbed"][0] - counted) < 0.02 * counted, (start["absorbed"][0], counted)
  squeezed = env.sim.sponges["sponge"].absorbed_mass()[0]
  assert abs(end["absorbed"][0] - squeezed) < 0.02 * squeezed, (end["absorbed"][0], squeezed)
  env.close()
