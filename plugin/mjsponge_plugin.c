// mjsponge native MuJoCo engine plugin.
//
// Registers two passive plugins, "mjsponge.sponge" and "mjsponge.fluid", so that
// stock MuJoCo can parse and compile MJCF scenes that use them. The physics of
// both plugins runs in MuJoCo Warp (the mjsponge Python package); the native
// physics callbacks here are intentionally no-ops. The visualize callbacks draw
// each sponge's rest shape and each fluid block's box, so that the stock viewer
// shows where they are.
//
// The attribute arrays below are the single source of truth for the config
// keys that MuJoCo accepts; tests/test_plugin.py checks that they match
// mjsponge.config.SPONGE_KEYS and mjsponge.config.FLUID_KEYS.

#include <ctype.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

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
  "solves",
  "pin",
  "suction_radius",
  "sponge_contact",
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

// ---------------------------------- visualisation ------------------------------------------------
//
// The visualize callbacks make a scene opened in stock MuJoCo (python -m mujoco.viewer, simulate)
// show where the sponges and fluid blocks are: mjv_updateScene calls them before it adds the
// model's own geoms. Each instance adds, at its body's current pose (d->xpos, d->xmat):
//   - an outline: one mjGEOM_LINEBOX (12 edges) of the rest shape's box, half extents `size`
//     (for a sponge with `shape`: the half extents of that geom's or mesh's own box, as
//     mjsponge.sponge.model._shape_inside computes them);
//   - a translucent fill: an mjGEOM_BOX of the same box, or for `shape` the shape itself (the
//     geom's primitive type and size, or the mesh), left out when the shape geom is drawn at
//     that very pose already.
// The geoms are decor (mjCAT_DECOR), belong to the plugin instance (objtype mjOBJ_PLUGIN, objid
// the instance), cast no shadow and are always drawn.

static const float sponge_edge_rgba[4] = {0.95f, 0.45f, 0.05f, 1.0f};
static const float sponge_fill_rgba[4] = {1.0f, 0.78f, 0.25f, 0.3f};
static const float fluid_edge_rgba[4] = {0.1f, 0.45f, 1.0f, 1.0f};
static const float fluid_fill_rgba[4] = {0.3f, 0.6f, 1.0f, 0.25f};

// Body carrying the plugin instance, or -1.
static int mjsponge_body(const mjModel* m, int instance) {
  for (int b = 0; b < m->nbody; b++) {
    if (m->body_plugin[b] == instance) {
      return b;
    }
  }
  return -1;
}

// Parses exactly three positive finite numbers; returns 1 on success.
static int mjsponge_parse_size(const char* text, mjtNum size[3]) {
  if (!text) {
    return 0;
  }
  const char* p = text;
  for (int i = 0; i < 3; i++) {
    char* end;
    double v = strtod(p, &end);
    if (end == p || !(v > 0) || !isfinite(v)) {
      return 0;
    }
    size[i] = v;
    p = end;
  }
  while (*p) {
    if (!isspace((unsigned char)*p)) {
      return 0;
    }
    p++;
  }
  return 1;
}

// Copies text without leading and trailing white space into out; returns its length.
static int mjsponge_trim(const char* text, char* out, int nout) {
  out[0] = '\0';
  if (!text) {
    return 0;
  }
  while (*text && isspace((unsigned char)*text)) {
    text++;
  }
  int n = (int)strlen(text);
  while (n > 0 && isspace((unsigned char)text[n - 1])) {
    n--;
  }
  if (n >= nout) {
    return 0;  // longer than any name we could look up
  }
  memcpy(out, text, n);
  out[n] = '\0';
  return n;
}

// Appends a decor geom owned by the plugin instance; returns NULL when the scene is full.
static mjvGeom* mjsponge_add_geom(mjData* d, mjvScene* scn, int instance, int type,
                                  const mjtNum size[3], const mjtNum pos[3], const mjtNum mat[9],
                                  const float rgba[4]) {
  (void)d;
  if (scn->ngeom >= scn->maxgeom) {
    return NULL;  // MuJoCo 4 has no mjWARN_VGEOMFULL warning to raise
  }
  mjvGeom* geom = scn->geoms + scn->ngeom;
  memset(geom, 0, sizeof(mjvGeom));
  mjv_initGeom(geom, type, size, pos, mat, rgba);
  geom->objtype = mjOBJ_PLUGIN;
  geom->objid = instance;
  geom->category = mjCAT_DECOR;
  geom->texid = -1;
  geom->segid = scn->ngeom;
  geom->castshadow = 0;
  scn->ngeom++;
  return geom;
}

// Whether model geom g is drawn (by mjv_updateScene) exactly at pose (pos, mat).
static int mjsponge_geom_drawn_at(const mjModel* m, const mjData* d, const mjvOption* opt, int g,
                                  const mjtNum pos[3], const mjtNum mat[9]) {
  int group = m->geom_group[g];
  group = group < 0 ? 0 : (group >= mjNGROUP ? mjNGROUP - 1 : group);
  if (!opt->geomgroup[group]) {
    return 0;
  }
  const float* rgba = m->geom_rgba + 4 * g;
  int matid = m->geom_matid[g];
  if (matid >= 0 && rgba[0] == 0.5f && rgba[1] == 0.5f && rgba[2] == 0.5f && rgba[3] == 1.0f) {
    rgba = m->mat_rgba + 4 * matid;
  }
  if (rgba[3] <= 0) {
    return 0;
  }
  for (int i = 0; i < 3; i++) {
    if (fabs(d->geom_xpos[3 * g + i] - pos[i]) > 1e-9) {
      return 0;
    }
  }
  for (int i = 0; i < 9; i++) {
    if (fabs(d->geom_xmat[9 * g + i] - mat[i]) > 1e-9) {
      return 0;
    }
  }
  return 1;
}

// Outline and fill of a sponge's `shape` (a geom or mesh asset name); returns 0 if unusable.
static int mjsponge_visualize_shape(const mjModel* m, mjData* d, const mjvOption* opt,
                                    mjvScene* scn, int instance, const char* name,
                                    const mjtNum* xpos, const mjtNum* xmat) {
  int g = mj_name2id(m, mjOBJ_GEOM, name);
  int mesh = mj_name2id(m, mjOBJ_MESH, name);
  if (g < 0 && mesh < 0) {
    return 0;
  }

  mjtNum half[3];
  if (g >= 0 && m->geom_type[g] != mjGEOM_MESH) {
    // A primitive geom: its type and size, centred on the sponge's body.
    const mjtNum* s = m->geom_size + 3 * g;
    int type = m->geom_type[g];
    switch (type) {
      case mjGEOM_SPHERE:
        half[0] = half[1] = half[2] = s[0];
        break;
      case mjGEOM_BOX:
      case mjGEOM_ELLIPSOID:
        half[0] = s[0];
        half[1] = s[1];
        half[2] = s[2];
        break;
      case mjGEOM_CYLINDER:
        half[0] = half[1] = s[0];
        half[2] = s[1];
        break;
      case mjGEOM_CAPSULE:
        half[0] = half[1] = s[0];
        half[2] = s[0] + s[1];
        break;
      default:
        return 0;  // mjsponge rejects other geom types as sponge shapes
    }
    mjsponge_add_geom(d, scn, instance, mjGEOM_LINEBOX, half, xpos, xmat, sponge_edge_rgba);
    if (!mjsponge_geom_drawn_at(m, d, opt, g, xpos, xmat)) {
      mjsponge_add_geom(d, scn, instance, type, s, xpos, xmat, sponge_fill_rgba);
    }
    return 1;
  }

  // A mesh: the asset's own vertices (mesh_vert is in the mesh's inertial frame; the asset
  // frame is v_asset = R(mesh_quat) v + mesh_pos), with the asset frame on the sponge's body.
  if (mesh < 0) {
    mesh = m->geom_dataid[g];
  }
  if (mesh < 0 || mesh >= m->nmesh || m->mesh_vertnum[mesh] <= 0) {
    return 0;
  }
  mjtNum rot[9];
  mju_quat2Mat(rot, m->mesh_quat + 4 * mesh);
  const mjtNum* shift = m->mesh_pos + 3 * mesh;
  half[0] = half[1] = half[2] = 0;
  const float* vert = m->mesh_vert + 3 * m->mesh_vertadr[mesh];
  for (int v = 0; v < m->mesh_vertnum[mesh]; v++) {
    mjtNum local[3] = {vert[3 * v], vert[3 * v + 1], vert[3 * v + 2]}, asset[3];
    mju_mulMatVec3(asset, rot, local);
    mju_addTo3(asset, shift);
    for (int i = 0; i < 3; i++) {
      if (fabs(asset[i]) > half[i]) {
        half[i] = fabs(asset[i]);
      }
    }
  }
  if (!(half[0] > 0 && half[1] > 0 && half[2] > 0)) {
    return 0;
  }
  mjsponge_add_geom(d, scn, instance, mjGEOM_LINEBOX, half, xpos, xmat, sponge_edge_rgba);

  // pose of the mesh's inertial frame: xpos + xmat mesh_pos, xmat R(mesh_quat)
  mjtNum pos[3], mat[9];
  mju_mulMatVec3(pos, xmat, shift);
  mju_addTo3(pos, xpos);
  mju_mulMatMat(mat, xmat, rot, 3, 3, 3);
  if (g >= 0 && mjsponge_geom_drawn_at(m, d, opt, g, pos, mat)) {
    return 1;
  }
  mjvGeom* fill = mjsponge_add_geom(d, scn, instance, mjGEOM_MESH, half, pos, mat,
                                    sponge_fill_rgba);
  if (fill) {
    fill->dataid = 2 * mesh;  // 2*id: the mesh itself, 2*id+1 its convex hull
  }
  return 1;
}

static void mjsponge_visualize(const mjModel* m, mjData* d, const mjvOption* opt, mjvScene* scn,
                               int instance, int is_sponge) {
  if (!m || !d || !scn || !scn->geoms) {
    return;
  }
  int b = mjsponge_body(m, instance);
  if (b < 0) {
    return;
  }
  const mjtNum* xpos = d->xpos + 3 * b;
  const mjtNum* xmat = d->xmat + 9 * b;

  if (is_sponge) {
    char name[512];
    if (mjsponge_trim(mj_getPluginConfig(m, instance, "shape"), name, sizeof(name))) {
      mjsponge_visualize_shape(m, d, opt, scn, instance, name, xpos, xmat);
      return;  // mjsponge takes the shape over the size when both are given
    }
  }
  mjtNum size[3];
  if (!mjsponge_parse_size(mj_getPluginConfig(m, instance, "size"), size)) {
    return;
  }
  mjsponge_add_geom(d, scn, instance, mjGEOM_LINEBOX, size, xpos, xmat,
                    is_sponge ? sponge_edge_rgba : fluid_edge_rgba);
  mjsponge_add_geom(d, scn, instance, mjGEOM_BOX, size, xpos, xmat,
                    is_sponge ? sponge_fill_rgba : fluid_fill_rgba);
}

static void mjsponge_visualize_sponge(const mjModel* m, mjData* d, const mjvOption* opt,
                                      mjvScene* scn, int instance) {
  mjsponge_visualize(m, d, opt, scn, instance, 1);
}

static void mjsponge_visualize_fluid(const mjModel* m, mjData* d, const mjvOption* opt,
                                     mjvScene* scn, int instance) {
  mjsponge_visualize(m, d, opt, scn, instance, 0);
}

// ---------------------------------- registration -------------------------------------------------

static void mjsponge_register(const char* name, const char* const* attributes, int nattribute,
                              void (*visualize)(const mjModel*, mjData*, const mjvOption*,
                                                mjvScene*, int)) {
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
  plugin.visualize = visualize;
  mjp_registerPlugin(&plugin);
}

mjPLUGIN_LIB_INIT(mjsponge) {
  static int registered = 0;
  if (registered) {
    return;
  }
  registered = 1;
  mjsponge_register("mjsponge.sponge", sponge_attributes, MJSPONGE_COUNT(sponge_attributes),
                    mjsponge_visualize_sponge);
  mjsponge_register("mjsponge.fluid", fluid_attributes, MJSPONGE_COUNT(fluid_attributes),
                    mjsponge_visualize_fluid);
}
