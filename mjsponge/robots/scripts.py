"""Scripted manipulation: a task as a sequence of phases, each started by a controller command and
ended by a condition checked on control ticks, batched over worlds (a phase ends when every world
is done with it, or at its time limit).

    task = squeeze_over_bowl(sim)      # models/robots/squeeze.xml
    task.run()                         # or: write_video(sim, ..., control=task)
    print(task.log)                    # [(time, phase), ...]

A `ScriptedTask` is a `control(sim)` callable, so `mjsponge.render.video.write_video` and
`mjsponge render --control` can drive it. Decisions read device arrays on control ticks only.
Units SI (m, N, s).
"""

from __future__ import annotations

import dataclasses
import sys
from typing import Callable, Optional, Sequence

import numpy as np

from .control import ArmController


@dataclasses.dataclass
class Phase:
  """One step of a script.

  Attributes:
    name: what the log calls it.
    begin: called once when the phase starts, with the task (commands to the controller).
    done: called on control ticks, returns whether every world is done (None: only the times end it).
    min_time: the phase lasts at least this long (s), e.g. to let a grasp settle.
    max_time: and at most this long (s); a phase that times out is logged as such.
  """

  name: str
  begin: Callable[["ScriptedTask"], None]
  done: Optional[Callable[["ScriptedTask"], bool]] = None
  min_time: float = 0.0
  max_time: float = 1.0


class ScriptedTask:
  """Runs `phases` in order with `arm` (an ArmController) on `sim`; a control(sim) callable."""

  def __init__(self, sim, arm: ArmController, phases: Sequence[Phase], verbose: bool = False):
    self.sim, self.arm, self.phases = sim, arm, list(phases)
    self.verbose = verbose
    self.index, self.since = -1, 0.0
    self.log: list = []  # (time, phase name, "timeout" or "")
    self.marks: dict = {}  # readings the phases keep for later ones (and for the caller)
    self._next("")

  @property
  def phase(self) -> str:
    return self.phases[self.index].name if self.index < len(self.phases) else "finished"

  @property
  def finished(self) -> bool:
    return self.index >= len(self.phases)

  def _next(self, how: str):
    if self.index >= 0 and self.log:
      self.log[-1] = self.log[-1][:2] + (how,)
    self.index += 1
    self.since = self.sim.time
    if self.finished:
      self.log.append((self.sim.time, "finished", ""))
      return
    phase = self.phases[self.index]
    self.log.append((self.sim.time, phase.name, ""))
    if self.verbose:
      print(f"t = {self.sim.time:.3f} s: {phase.name}", file=sys.stderr)
    phase.begin(self)

  def __call__(self, sim=None):
    """Before every MuJoCo step: phase decisions on control ticks, then the controller's tick."""
    if not self.finished and self.arm.tick_due:
      phase, age = self.phases[self.index], self.sim.time - self.since
      if age >= phase.max_time:
        self._next("timeout" if phase.done is not None else "")
      elif age >= phase.min_time and (phase.done is None or phase.done(self)):
        self._next("")
    self.arm.tick()

  def run(self, seconds: Optional[float] = None) -> "ScriptedTask":
    """Steps until the last phase ends (or `seconds` of simulated time have passed)."""
    t_end = None if seconds is None else self.sim.time + seconds
    while not self.finished and (t_end is None or self.sim.time < t_end - 1e-9):
      self(self.sim)
      self.sim.step(1)
    return self

  def timed_out(self) -> list:
    """Names of the phases that ended at their time limit."""
    return [name for _, name, how in self.log if how == "timeout"]


# -- conditions -------------------------------------------------------------------------------


def reached(tol: float = 1e-3) -> Callable[[ScriptedTask], bool]:
  """The arm's site is within `tol` (m) of its target in every world."""
  return lambda task: bool(task.arm.state.pos_error.numpy().max() < tol)


def latched(task: ScriptedTask) -> bool:
  """The gripper has reached its squeeze force in every world (close_until)."""
  return bool(task.arm.gripper.state.latched.numpy().all())


def _move_by(delta, speed):
  def begin(task):
    task.arm.set_target(task.arm.site_pos().numpy() + np.asarray(delta, np.float32), speed=speed)

  return begin


def _mark(name, fn):
  def begin(task):
    task.marks[name] = fn(task)

  return begin


def _absorbed(task, sponge):
  return task.sim.sponges[sponge].absorbed_mass().copy()


# -- tasks on the shipped scenes ----------------------------------------------------------------


def gantry_arm(sim, decimation: int = 5) -> ArmController:
  """The ArmController of models/robots/gantry.xml's scenes, after a reset to their "home" key."""
  sim.reset(keyframe="home")
  return ArmController(sim, site="gripper/grip_site", gripper_actuator="gripper/grip", decimation=decimation)


def grasp_and_lift(sim, grip_force: float = 2.0, preopen: float = 0.068, descend: float = 0.08, lift: float = 0.10,
                   verbose: bool = False) -> ScriptedTask:
  """models/robots/gantry_gripper.xml: open the pads to `preopen`, descend by `descend` to the
  sponge's mid-height, close until the pads squeeze with `grip_force` N, lift by `lift`.
  marks: "before_grasp" and "lifted_from" (the TCP's z and the sponge's mean z, per world)."""
  arm = gantry_arm(sim)
  arm.set_gripper(preopen)

  def heights(t):
    return t.arm.site_pos().numpy()[:, 2].copy(), t.sim.sponges["sponge"].positions()[:, :, 2].mean(1)

  return ScriptedTask(sim, arm, [
    Phase("descend", _move_by((0, 0, -descend), 1.0), reached(), max_time=0.5),
    Phase("grasp", lambda t: t.arm.close_until(grip_force, speed=0.3), latched, max_time=0.3),
    Phase("settle", lambda t: None, min_time=0.02, max_time=0.02),
    Phase("lift", lambda t: (_mark("lifted_from", heights)(t), _move_by((0, 0, lift), 0.5)(t)), reached(),
          max_time=0.6),
  ], verbose)


def squeeze_over_bowl(sim, sponge: str = "sponge", grip_force: float = 3.0, lift: float = 0.10,
                      carry: Sequence[float] = (0.15, 0.0), squeeze_force: float = 30.0, hold: float = 0.3,
                      verbose: bool = False) -> ScriptedTask:
  """models/robots/squeeze.xml: grasp the wet sponge (close until `grip_force` N), lift it by
  `lift`, carry it by `carry` (x, y) over the bowl, close the gripper until the pads squeeze with
  `squeeze_force` N (at most the actuator's 70 N), hold `hold` s. marks: "absorbed_before" (kg,
  (nworld,)) when the squeeze starts."""
  arm = gantry_arm(sim)
  return ScriptedTask(sim, arm, [
    Phase("grasp", lambda t: t.arm.close_until(grip_force, speed=0.3), latched, max_time=0.3),
    Phase("settle", lambda t: None, min_time=0.05, max_time=0.05),
    Phase("lift", _move_by((0, 0, lift), 0.5), reached(), max_time=0.4),
    Phase("carry", _move_by((carry[0], carry[1], 0), 0.5), reached(), max_time=0.8),
    Phase("squeeze", lambda t: (_mark("absorbed_before", lambda t: _absorbed(t, sponge))(t), t.arm.close_until(squeeze_force, speed=0.1)),
          min_time=hold, max_time=hold),
  ], verbose)


def wipe_puddle(sim, sponge: str = "sponge", grip_force: float = 3.0, lift: float = 0.02, press: float = 0.005,
                path: Sequence[Sequence[float]] = ((0.13, 0.0), (0.17, 0.0), (0.13, 0.0)), speed: float = 0.1,
                dwell: float = 0.2,
                verbose: bool = False) -> ScriptedTask:
  """models/robots/wipe.xml: grasp the sponge, lift it by `lift`, carry it over the puddle's first
  point of `path` (x, y offsets from the grasp point), lower the TCP for 0.3 s towards `press` (m)
  below where it grasped (pressing the sponge onto the puddle), wipe along the rest of `path` at
  `speed` (m/s), dwell `dwell` s at the end, lift again."""
  arm = gantry_arm(sim)
  phases = [
    Phase("grasp", lambda t: t.arm.close_until(grip_force, speed=0.5), latched, max_time=0.3),
    Phase("settle", lambda t: None, min_time=0.03, max_time=0.03),
    Phase("lift", _move_by((0, 0, lift), 0.5), reached(), max_time=0.3),
  ]
  start = np.zeros(2)
  for k, p in enumerate(path):
    step = np.asarray(p, float) - start
    start = np.asarray(p, float)
    phases.append(Phase(f"move{k}", _move_by((step[0], step[1], 0), 0.5 if k == 0 else speed), reached(),
                        max_time=0.2 + float(np.linalg.norm(step)) / (0.5 if k == 0 else speed)))
    if k == 0:
      # the sponge between pads and table holds the TCP short of its target: a fixed time
      phases.append(Phase("press", _move_by((0, 0, -(lift + press)), 0.2), None, min_time=0.3, max_time=0.3))
  phases.append(Phase("dwell", lambda t: None, min_time=dwell, max_time=dwell))
  phases.append(Phase("raise", _move_by((0, 0, 0.04), 0.3), reached(), max_time=0.3))
  return ScriptedTask(sim, arm, phases, verbose)


# -- wringing (models/robots/wring_rig.xml) -----------------------------------------------------


def _kabsch(rest: np.ndarray, cur: np.ndarray) -> np.ndarray:
  """Rotation R (3, 3) of the least-squares rigid fit cur ~ R rest (both centred here)."""
  a, b = rest - rest.mean(0), cur - cur.mean(0)
  u, _, vt = np.linalg.svd(b.T @ a)
  d = np.sign(np.linalg.det(u @ vt))
  return u @ np.diag([1.0, 1.0, d]) @ vt


def end_twist(sim, sponge: str = "sponge", axis: int = 0, share: float = 0.2) -> np.ndarray:
  """Twist (rad, (nworld,)) of a long sponge about rest axis `axis`: the rotation about that axis
  between rigid fits of the nodes in each end's `share` of its rest length (the west/low end's
  angle minus the east/high end's), in (-pi, pi]. Measures the sponge, not the grippers' joints."""
  view = sim.sponges[sponge]
  rest, x = view.rest_positions()[0], view.positions()
  lo, hi = rest[:, axis].min(), rest[:, axis].max()
  ends = (rest[:, axis] <= lo + share * (hi - lo), rest[:, axis] >= hi - share * (hi - lo))
  j, k = [(axis + 1) % 3, (axis + 2) % 3]
  out = np.zeros(sim.nworld)
  for w in range(sim.nworld):
    ang = []
    for end in ends:
      r = _kabsch(rest[end], x[w][end])
      ang.append(np.arctan2(r[k, j], r[j, j]))  # where the end's j axis went, in the (j, k) plane
    out[w] = np.angle(np.exp(1j * (ang[0] - ang[1])))
  return out


class WringScript:
  """control(sim) for models/robots/wring_rig.xml, from its load state (grippers open around the
  sponge's ends, the rest up): close both grippers to `grip` (m, 7 mm into each 15 mm side) over the
  first `close` s, lower the rest, then turn the west gripper to +angle and the east one to -angle
  (each by `angle` rad, so the relative twist is 2 angle) over `turn` s while pulling each out by
  `pull` m, then hold. `measure()` unwraps the sponge's own twist (`end_twist`) over the run.
  (The scene's "home" key holds the grasped state, but jumping there pushes the closed pads 4 mm
  into the sponge within one step.)"""

  def __init__(self, sim, angle: float = 0.7 * np.pi, turn: float = 0.7, close: float = 0.15, lower: float = 0.1,
               grip: float = 0.016, pull: float = 0.005):
    self.sim, self.angle, self.turn, self.close, self.lower, self.grip, self.pull = sim, angle, turn, close, lower, grip, pull
    m = sim.mj_model
    self._ids = {n: m.actuator(n).id for n in ("west_pull", "west_twist", "east_pull", "east_twist", "rest",
                                               "west/grip", "east/grip")}
    self._ctrl = sim.data.ctrl.numpy().copy()
    self._open = self._ctrl[:, self._ids["west/grip"]].copy()
    self.t0 = sim.time
    self.twist = np.zeros(sim.nworld)  # unwrapped measured twist, rad
    self._last = end_twist(sim)

  @property
  def finished(self) -> bool:
    return self.sim.time - self.t0 >= self.close + self.lower + self.turn

  def __call__(self, sim=None):
    t = self.sim.time - self.t0
    c, i = self._ctrl, self._ids
    g = min(t / self.close, 1.0)
    c[:, i["west/grip"]] = c[:, i["east/grip"]] = (1 - g) * self._open + g * self.grip
    if t >= self.close:
      c[:, i["rest"]] = -0.05
    s = min(max(t - self.close - self.lower, 0.0) / self.turn, 1.0)
    c[:, i["west_twist"]], c[:, i["east_twist"]] = s * self.angle, -s * self.angle
    c[:, i["west_pull"]], c[:, i["east_pull"]] = -s * self.pull, s * self.pull
    self.sim.data.ctrl.assign(c)

  def measure(self) -> np.ndarray:
    """Updates and returns the unwrapped measured twist (call often: under pi per call)."""
    now = end_twist(self.sim)
    self.twist += np.angle(np.exp(1j * (now - self._last)))
    self._last = now
    return self.twist
