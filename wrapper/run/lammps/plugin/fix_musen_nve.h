/* fix ID group musen/nve: velocity Verlet of the positions and spins of finite-size
   spheres, with fix nve/bpm/sphere's arithmetic (the same bits) but without the
   orientations (quaternions) that only LAMMPS's own BPM bonds read: the MUSEN bond
   carries its own rotation, so integrating orientations would be work for nothing
   (about 6 % of a step). See README.md. */
#ifndef CORESHELL_FIX_MUSEN_NVE_H
#define CORESHELL_FIX_MUSEN_NVE_H

#include "fix.h"

namespace LAMMPS_NS {

class FixMusenNVE : public Fix {
 public:
  FixMusenNVE(class LAMMPS *, int, char **);
  int setmask() override;
  void init() override;
  void initial_integrate(int) override;
  void final_integrate() override;
  void reset_dt() override;
  static constexpr double INERTIA = 0.4;    // solid sphere: I = 0.4 m r^2

 private:
  double dtv, dtf;
  void kick();
};

}    // namespace LAMMPS_NS

#endif
