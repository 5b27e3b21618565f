/* fix ID group musen/rolling mu_r E_pp [zlo Z E_w] [zhi Z E_w] [region RID E_w]

   MUSEN's rolling resistance (ModelPPHertzMindlin, ModelPWHertzMindlin): at every contact
   a sphere gets the torque -mu_r |F_n| r omega/|omega|, against its own angular velocity,
   with F_n the elastic Hertz normal force of that contact (2/3) delta 2 E* sqrt(R* delta).
   Contacts are the touching sphere pairs (bonded or not) and the walls named by the
   keywords: planes z = Z bounding the spheres from below (zlo) or above (zhi), and the
   surface of a region (as fix wall/gran/region sees it). E_pp and E_w are the effective
   moduli E* of a sphere pair and of a sphere against that wall [Pa]. Every step, from the
   step's positions and angular velocities. See README.md. */
#ifndef CORESHELL_FIX_MUSEN_ROLLING_H
#define CORESHELL_FIX_MUSEN_ROLLING_H

#include "fix.h"

#include <string>
#include <vector>

namespace LAMMPS_NS {

class FixMusenRolling : public Fix {
 public:
  FixMusenRolling(class LAMMPS *, int, char **);
  ~FixMusenRolling() override;
  int setmask() override;
  void init() override;
  void init_list(int, class NeighList *) override;
  void setup(int) override;
  void post_force(int) override;
  double memory_usage() override;
  int pack_reverse_comm(int, int, double *) override;
  void unpack_reverse_comm(int, int *, double *) override;

 private:
  struct Plane {
    double z;
    double sign;    // +1: spheres above the plane (zlo), -1: below (zhi)
    double estar;
  };
  struct Wall {
    std::string id;
    class Region *region;
    double estar;
  };
  double friction;    // mu_r
  int cap;            // 1: a torque never more than stops the spin within one step
  double estar_pp;
  std::vector<Plane> planes;
  std::vector<Wall> regions;
  class NeighList *list;    // half list (the pair style's kind): each pair once
  int nmax_load;
  double *load;    // [nall] sum of the elastic normal forces of each sphere's contacts [N]

  // The torques of the last step, reused by the setup of a following run at the same
  // step (MUSEN's torque uses the half-step spin, which a setup no longer has).
  int nmax;
  double **last_torque;
  tagint *last_tag;
  bigint last_step;
  int last_nlocal;

  void apply(bool store);
};

}    // namespace LAMMPS_NS

#endif
