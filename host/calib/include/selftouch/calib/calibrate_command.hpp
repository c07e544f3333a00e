// `selftouch calibrate` — the command body, callable from tests (the registration lives in
// host/calib/src/calibrate_cli.cpp, compiled into the selftouch binary).
//
//   selftouch calibrate PAIRS.csv [--json] [--nominal "16 numbers"] [--robust huber|cauchy|none]
//                       [--folds K] [--folds-by interleaved|contiguous] [--tuning C]
//                       [--outlier-threshold K]
//   selftouch calibrate --synthesize OUT.csv [--pairs N] [--noise-mm S] [--outliers F] [--seed S]
//                       [--layout volume|plane|line] [--jitter-mm J] [--finger-noise-mm S]
//                       [--nominal-error-mm E] [--nominal-error-deg E] [--json]
//
// Exit codes: 0 success, 1 bad input (message names file, line and column), 2 usage error.
// With --json the last line of `out` is one JSON object (also on a bad-input error: {"error":…}).
#pragma once

#include <ostream>

namespace selftouch::calib {

int runCalibrateCommand(int argc, char** argv, std::ostream& out, std::ostream& err);

}  // namespace selftouch::calib
