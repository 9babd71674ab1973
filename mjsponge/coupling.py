"""Handing the reaction of fluid and sponge back to MuJoCo bodies.

The reaction impulses (N s) summed over a step's substeps are applied as
the average force over the step through `xfrc_applied`, on top of the
user's own values, which are restored after `step2`.
"""

import warp as wp


@wp.kernel
def apply_coupling(
  inv_dt: float,
  impulse_in: wp.array2d(dtype=wp.spatial_vector),
  xfrc_user_out: wp.array2d(dtype=wp.spatial_vector),
  xfrc_applied_out: wp.array2d(dtype=wp.spatial_vector),
):
  worldid, bodyid = wp.tid()
  user = xfrc_applied_out[worldid, bodyid]
  xfrc_user_out[worldid, bodyid] = user
  xfrc_applied_out[worldid, bodyid] = user + impulse_in[worldid, bodyid] * inv_dt


@wp.kernel
def restore_user_xfrc(
  xfrc_user_in: wp.array2d(dtype=wp.spatial_vector),
  xfrc_applied_out: wp.array2d(dtype=wp.spatial_vector),
):
  worldid, bodyid = wp.tid()
  xfrc_applied_out[worldid, bodyid] = xfrc_user_in[worldid, bodyid]
