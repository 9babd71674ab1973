// mjsponge native MuJoCo engine plugin.
//
// Registers two passive plugins, "mjsponge.sponge" and "mjsponge.fluid", so that
// stock MuJoCo can parse and compile MJCF scenes that use them. The physics of
// both plugins runs in MuJoCo Warp (the mjsponge Python package); the native
// callbacks here are intentionally no-ops.
//
// The attribute arrays below are the single source of truth for the config
// keys that MuJoCo accepts; tests/test_plugin.py checks that they match
// mjsponge.config.SPONGE_KEYS and mjsponge.config.FLUID_KEYS.

#include <mujoco/mujoco.h>

static const char* const sponge_attributes[] = {
  "size",
  "shape",
  "spacing",
  "young",
  "poisson",
  "density",
  "porosity",
  "permeability",
  "suction",
  "saturation",
  "friction",
  "damping",
  "iterations",
  "pin",
  "suction_radius",
};

static const char* const fluid_attributes[] = {
  "size",
  "spacing",
  "density",
  "viscosity",
  "surface_tension",
  "artificial_viscosity",
  "smoothing",
  "sound_speed",
  "cfl",
  "domain",
  "xsph",
};

#define MJSPONGE_COUNT(a) ((int)(sizeof(a) / sizeof((a)[0])))

// ---------------------------------- no-op callbacks ----------------------------------------------

static int mjsponge_nstate(const mjModel* m, int instance) {
  (void)m;
  (void)instance;
  return 0;
}

static int mjsponge_init(const mjModel* m, mjData* d, int instance) {
  (void)m;
  (void)d;
  (void)instance;
  return 0;
}

static void mjsponge_reset(const mjModel* m, mjtNum* plugin_state, void* plugin_data,
                           int instance) {
  (void)m;
  (void)plugin_state;
  (void)plugin_data;
  (void)instance;
}

static void mjsponge_compute(const mjModel* m, mjData* d, int instance, int capability_bit) {
  (void)m;
  (void)d;
  (void)instance;
  (void)capability_bit;
}

// ---------------------------------- registration -------------------------------------------------

static void mjsponge_register(const char* name, const char* const* attributes, int nattribute) {
  // Skip if a plugin of this name is already registered (e.g. a second copy of this library
  // loaded from another path): re-registering a non-identical plugin is an mju_error.
  if (mjp_getPlugin(name, NULL)) {
    return;
  }

  mjpPlugin plugin;
  mjp_defaultPlugin(&plugin);
  plugin.name = name;
  plugin.nattribute = nattribute;
  plugin.attributes = attributes;
  plugin.capabilityflags = mjPLUGIN_PASSIVE;
  plugin.nstate = mjsponge_nstate;
  plugin.init = mjsponge_init;
  plugin.reset = mjsponge_reset;
  plugin.compute = mjsponge_compute;
  mjp_registerPlugin(&plugin);
}

mjPLUGIN_LIB_INIT(mjsponge) {
  static int registered = 0;
  if (registered) {
    return;
  }
  registered = 1;
  mjsponge_register("mjsponge.sponge", sponge_attributes, MJSPONGE_COUNT(sponge_attributes));
  mjsponge_register("mjsponge.fluid", fluid_attributes, MJSPONGE_COUNT(fluid_attributes));
}
