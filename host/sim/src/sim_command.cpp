// `selftouch sim --scenario NAME|FILE [--out DIR] [--json] [--set key=value]... [--runs a,b]`
//
// Runs the closed-loop simulation of a scenario (scenarios/NAME.ini) in lockstep simulated time,
// writes one CSV per run into DIR, prints a table and, with --json, as its LAST line one JSON object:
//   {"scenario":…, "realtime_factor":…, "runs": {NAME: {"cop_rms_mm":…, "cop_max_mm":…,
//    "force_rms_N":…, …}, …}, "calibration": {…}}
#include <cstdio>
#include <filesystem>
#include <string>

#include "selftouch/app/cli.hpp"
#include "selftouch/host/json.hpp"
#include "selftouch/sim/experiment.hpp"

namespace {

int runSim(int argc, char** argv) {
  using namespace selftouch;
  app::Args args(argc, argv, {"json", "help", "quiet"}, {"scenario", "out", "set", "runs"});
  if (!args.error().empty() || args.flag("help")) {
    std::fprintf(
        args.flag("help") ? stdout : stderr,
        "usage: selftouch sim --scenario NAME|FILE [--out DIR] [--json] [--set section.key=value]... "
        "[--runs a,b]\n%s",
        args.error().empty() ? "" : ("error: " + args.error() + "\n").c_str());
    return args.flag("help") ? 0 : 2;
  }
  sim::ExperimentOptions opt;
  opt.scenario = args.option("scenario", "paper");
  opt.out_dir = args.option("out", "out/sim-" + std::filesystem::path(opt.scenario).stem().string());
  opt.overrides = args.options("set");
  opt.only_runs = args.option("runs", "");
  opt.log = !args.flag("quiet");
  const sim::ExperimentResult result = sim::runExperiment(opt);
  std::printf("%s", sim::formatSummary(result).c_str());
  if (args.flag("json")) std::printf("%s\n", sim::toJson(result).c_str());
  return result.ok ? 0 : 1;
}

}  // namespace

SELFTOUCH_CLI_COMMAND("sim", "closed-loop self-touch simulation of a scenario (CSV, metrics, --json)",
                      runSim);
