/* When a step's forces are kept for a setup at the same step (pair musen/hertz-mindlin, fix
   musen/wall: can_replay). A setup (every `run`, or the first after read_restart) evaluates
   the forces again at the same positions; the contact history must not advance there, so
   these styles give the forces of the step that ended the last run instead, and a run cut
   into pieces is the same run. Those forces are needed only at a step after which a setup
   can come: the run's last step, a step whose restart file is written, and, where a run
   can end before its last step (fix halt, `timer timeout`), every step. */
#ifndef CORESHELL_MUSEN_REPLAY_H
#define CORESHELL_MUSEN_REPLAY_H

#include "lammps.h"
#include "modify.h"
#include "output.h"
#include "timer.h"
#include "update.h"

namespace musen {

class ForceKeeper {
 public:
  // whether this step's forces are to be kept (called in the step, before they are)
  bool due(LAMMPS_NS::LAMMPS *lmp)
  {
    const LAMMPS_NS::bigint step = lmp->update->ntimestep;
    if (step == lmp->update->laststep) return true;
    if (lmp->output->restart_flag && step == lmp->output->next_restart) return true;
    if (lmp->timer->has_timeout()) return true;
    // (the fixes are looked at again whenever their number changes)
    if (lmp->modify->nfix != nfix) {
      nfix = lmp->modify->nfix;
      halt = !lmp->modify->get_fix_by_style("^halt").empty();
    }
    return halt;
  }

 private:
  int nfix = -1;
  bool halt = false;
};

}    // namespace musen

#endif
