// Registers `selftouch calibrate` (compiled into the selftouch binary, not into a static library,
// so that the registrar is never dropped by the linker).
#include <iostream>

#include "selftouch/app/cli.hpp"
#include "selftouch/calib/calibrate_command.hpp"

namespace {
int runCalibrate(int argc, char** argv) {
  return selftouch::calib::runCalibrateCommand(argc, argv, std::cout, std::cerr);
}
}  // namespace

SELFTOUCH_CLI_COMMAND("calibrate",
                      "fit the base transform X_pb_fb from contact pairs (CSV); --synthesize test data",
                      runCalibrate);
