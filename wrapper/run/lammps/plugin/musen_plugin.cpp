/* The coreshell MUSEN plugin: registers its styles with LAMMPS's `plugin load`. */
#include "lammpsplugin_abi.h"

#include "bond_musen_elastic.h"
#include "fix_musen_bond_state.h"
#include "fix_musen_broken.h"
#include "fix_musen_contact_state.h"
#include "fix_musen_nve.h"
#include "fix_musen_rolling.h"
#include "fix_musen_wall.h"
#include "pair_musen_hertz_mindlin.h"
#include "lammps.h"

using namespace LAMMPS_NS;

static void *pair_creator(void *lmp)
{
  return new PairMusenHertzMindlin((LAMMPS *) lmp);
}
static void *contact_state_creator(void *lmp, int argc, char **argv)
{
  return new FixMusenContactState((LAMMPS *) lmp, argc, argv);
}
static void *wall_creator(void *lmp, int argc, char **argv)
{
  return new FixMusenWall((LAMMPS *) lmp, argc, argv);
}
static void *bond_creator(void *lmp)
{
  return new BondMusenElastic((LAMMPS *) lmp);
}
static void *state_creator(void *lmp, int argc, char **argv)
{
  return new FixMusenBondState((LAMMPS *) lmp, argc, argv);
}
static void *broken_creator(void *lmp, int argc, char **argv)
{
  return new FixMusenBroken((LAMMPS *) lmp, argc, argv);
}
static void *nve_creator(void *lmp, int argc, char **argv)
{
  return new FixMusenNVE((LAMMPS *) lmp, argc, argv);
}
static void *rolling_creator(void *lmp, int argc, char **argv)
{
  return new FixMusenRolling((LAMMPS *) lmp, argc, argv);
}

extern "C" void lammpsplugin_init(void *lmp, void *handle, void *regfunc)
{
  auto reg = (coreshell_plugin_regfunc) regfunc;
  coreshell_plugin_t plugin;
  plugin.version = ((LAMMPS *) lmp)->version;
  plugin.author = "coreshell (after MUSEN's ModelSBElastic and HertzMindlin)";
  plugin.handle = handle;

  plugin.style = "pair";
  plugin.name = "musen/hertz-mindlin";
  plugin.info = "MUSEN's Hertz-Mindlin contact with its rolling resistance, its own contact history";
  plugin.creator.v1 = (coreshell_plugin_factory1 *) &pair_creator;
  (*reg)(&plugin, lmp);

  plugin.style = "bond";
  plugin.name = "musen/elastic";
  plugin.info = "MUSEN's elastic solid bond (incremental forces and moments, MUSEN's breakage)";
  plugin.creator.v1 = (coreshell_plugin_factory1 *) &bond_creator;
  (*reg)(&plugin, lmp);

  plugin.style = "fix";
  plugin.name = "MUSEN/BOND/STATE";
  plugin.info = "internal: per-bond state of bond_style musen/elastic";
  plugin.creator.v2 = (coreshell_plugin_factory2 *) &state_creator;
  (*reg)(&plugin, lmp);

  plugin.name = "MUSEN/BROKEN";
  plugin.info = "internal: broken bonds of bond_style musen/elastic as a local array";
  plugin.creator.v2 = (coreshell_plugin_factory2 *) &broken_creator;
  (*reg)(&plugin, lmp);

  plugin.name = "MUSEN/CONTACT/STATE";
  plugin.info = "internal: contact history of pair_style musen/hertz-mindlin";
  plugin.creator.v2 = (coreshell_plugin_factory2 *) &contact_state_creator;
  (*reg)(&plugin, lmp);

  plugin.name = "musen/wall";
  plugin.info = "MUSEN's particle-wall Hertz-Mindlin with rolling resistance for (moving) planes";
  plugin.creator.v2 = (coreshell_plugin_factory2 *) &wall_creator;
  (*reg)(&plugin, lmp);

  plugin.name = "musen/rolling";
  plugin.info = "MUSEN's rolling resistance: -mu_r |Fn| r omega/|omega| at every contact";
  plugin.creator.v2 = (coreshell_plugin_factory2 *) &rolling_creator;
  (*reg)(&plugin, lmp);

  plugin.name = "musen/nve";
  plugin.info = "velocity Verlet of positions and spins (nve/bpm/sphere without orientations)";
  plugin.creator.v2 = (coreshell_plugin_factory2 *) &nve_creator;
  (*reg)(&plugin, lmp);
}
