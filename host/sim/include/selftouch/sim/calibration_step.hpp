// Calibration inside the simulation (issue 6 item 4): fit X_pb_fb from the contact pairs sampled
// while tracking, compare it with the simulator's ground truth, and evaluate both the nominal and
// the calibrated model on held-out contacts (pairs not used in the fit).
#pragma once

#include <string>
#include <vector>

#include "selftouch/sim/experiment.hpp"

namespace selftouch::sim {

/// Writes <out_dir>/pairs.csv (the fitted pairs) and <out_dir>/calibration_errors.csv (per held-out
/// contact: p_pb − X·p_fb before and after, mm) atomically.
CalibrationOutcome calibrateBase(const Scenario& scenario, const std::vector<PairSample>& fit,
                                 const std::vector<PairSample>& heldout, const std::string& out_dir);

/// RMS of |p_pb − X_pb_fb · p_fb| over the pairs, mm.
double contactRmsMm(const std::vector<PairSample>& pairs, const Eigen::Isometry3d& X_pb_fb);

}  // namespace selftouch::sim
