// `selftouch demo` (interim): runs the fixed-point feature kernel over built-in synthetic contact
// frames whose true contact positions are known and prints what it computed next to the truth.
// The closed-loop demonstration replaces this once the simulator exists.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include "selftouch/app/cli.hpp"
#include "selftouch/features/kernel.hpp"
#include "selftouch/host/json.hpp"

namespace {

using selftouch::features::ContactFeatures;
using selftouch::geometry::TaxelFrame;

struct Blob {
  double x_mm;  // true centre in frame s
  double y_mm;
  double peak;  // counts at the centre (may exceed 4095: saturates)
  double sigma_mm;
};

struct Case {
  const char* name;
  std::vector<Blob> blobs;
};

/// Gaussian pressure blobs sampled at the taxel centres, plus sensor noise, quantised to 12 bits.
TaxelFrame render(const Case& c, std::mt19937& rng) {
  std::normal_distribution<double> noise(0.0, 6.0);
  TaxelFrame f{};
  for (int r = 0; r < 16; ++r) {
    for (int col = 0; col < 16; ++col) {
      const double x = selftouch::geometry::taxelCentreXUm(col) * 1e-3;
      const double y = selftouch::geometry::taxelCentreYUm(r) * 1e-3;
      double v = 15.0 + noise(rng);
      for (const Blob& b : c.blobs) {
        const double d2 = (x - b.x_mm) * (x - b.x_mm) + (y - b.y_mm) * (y - b.y_mm);
        v += b.peak * std::exp(-d2 / (2.0 * b.sigma_mm * b.sigma_mm));
      }
      f[static_cast<std::size_t>(r * 16 + col)] =
          static_cast<std::uint16_t>(std::lround(std::clamp(v, 0.0, 4095.0)));
    }
  }
  return f;
}

std::string flagText(std::uint8_t flags) {
  std::string s;
  if (flags & selftouch::features::kFlagContact) s += "contact ";
  if (flags & selftouch::features::kFlagEdge) s += "edge ";
  if (flags & selftouch::features::kFlagSaturated) s += "saturated ";
  if (flags & selftouch::features::kFlagMultiple) s += "multiple ";
  if (s.empty()) return "-";
  s.pop_back();
  return s;
}

int runDemo(int argc, char** argv) {
  selftouch::app::Args args(argc, argv, {"json", "help"}, {"threshold", "seed"});
  if (!args.error().empty() || args.flag("help")) {
    std::fprintf(args.flag("help") ? stdout : stderr,
                 "usage: selftouch demo [--threshold COUNTS] [--seed N] [--json]\n"
                 "Runs the fixed-point feature kernel (paper Eq. 1) over synthetic contact frames and\n"
                 "prints the computed contact features next to the true contact positions.\n%s%s",
                 args.error().c_str(), args.error().empty() ? "" : "\n");
    return args.flag("help") ? 0 : 2;
  }
  const int threshold = std::stoi(args.option("threshold", "40"));
  if (threshold < 0 || threshold > 65535) {
    std::fprintf(stderr, "selftouch demo: --threshold must be 0..65535\n");
    return 2;
  }
  std::mt19937 rng(static_cast<unsigned>(std::stoul(args.option("seed", "1"))));
  const std::vector<Case> cases = {
      {"centre (paper 8,8 is -2.5,-2.5)", {{-2.5, -2.5, 2000, 4.0}}},
      {"between four taxels", {{0.0, 0.0, 2000, 4.0}}},
      {"off-grid", {{7.3, -11.8, 1500, 4.5}}},
      {"off-grid, light touch", {{-16.1, 9.4, 300, 4.0}}},
      {"square corner (3,3)", {{-27.5, -27.5, 2000, 4.0}}},
      {"square corner (12,12)", {{17.5, 17.5, 2000, 4.0}}},
      {"two contacts", {{-20.0, 5.0, 2500, 4.0}, {15.0, -10.0, 1500, 4.0}}},
      {"edge contact", {{-37.5, 12.0, 2000, 4.0}}},
      {"saturated press", {{8.0, 3.0, 6000, 5.0}}},
      {"no contact", {}},
  };
  const selftouch::features::KernelConfig config{static_cast<std::uint16_t>(threshold)};
  std::printf("feature kernel (fixed point, threshold %d counts) on synthetic 16x16 frames, 5 mm pitch\n\n",
              threshold);
  std::printf("%-32s %16s %16s %8s %7s %5s %5s %4s  %s\n", "case", "true x,y [mm]", "COP x,y [mm]", "err[mm]",
              "p", "peak", "area", "reg", "flags");
  double sum_sq = 0;
  int n_single = 0;
  selftouch::host::JsonWriter json;
  json.beginObject().key("cases").beginArray();
  for (const Case& c : cases) {
    const TaxelFrame f = render(c, rng);
    const ContactFeatures k = selftouch::features::computeFeatures(f, config);
    const double x = k.cop_x_um * 1e-3;
    const double y = k.cop_y_um * 1e-3;
    char truth[32] = "-";
    char err[16] = "-";
    if (!c.blobs.empty()) {
      // For several contacts the kernel tracks the strongest one: compare with it.
      const Blob* b = &c.blobs[0];
      for (const Blob& o : c.blobs)
        if (o.peak > b->peak) b = &o;
      std::snprintf(truth, sizeof truth, "%7.2f,%7.2f", b->x_mm, b->y_mm);
      if (k.hasContact()) {
        const double e = std::hypot(x - b->x_mm, y - b->y_mm);
        std::snprintf(err, sizeof err, "%.3f", e);
        if (c.blobs.size() == 1 && !(k.flags & selftouch::features::kFlagEdge)) {
          sum_sq += e * e;
          ++n_single;
        }
      }
    }
    char cop[32] = "-";
    if (k.hasContact()) std::snprintf(cop, sizeof cop, "%7.3f,%7.3f", x, y);
    std::printf("%-32s %16s %16s %8s %7u %5u %5u %4u  %s\n", c.name, truth, cop, err, k.pressure, k.peak,
                k.area, k.region_count, flagText(k.flags).c_str());
    json.beginObject()
        .field("case", c.name)
        .field("cop_x_um", k.cop_x_um)
        .field("cop_y_um", k.cop_y_um)
        .field("pressure", static_cast<std::uint64_t>(k.pressure))
        .field("regions", static_cast<int>(k.region_count))
        .field("flags", static_cast<int>(k.flags))
        .endObject();
  }
  const double rms_mm = n_single > 0 ? std::sqrt(sum_sq / n_single) : 0.0;
  std::printf(
      "\nRMS COP error over the %d single, non-edge contacts: %.3f mm (noise 6 counts RMS; an edge\n"
      "contact is biased inwards because half of its pressure falls outside the array)\n",
      n_single, rms_mm);
  json.endArray().field("rms_cop_error_mm", rms_mm).endObject();
  if (args.flag("json")) std::printf("%s\n", json.str().c_str());
  return 0;
}

}  // namespace

SELFTOUCH_CLI_COMMAND("demo", "feature kernel on synthetic contact frames (interim demo)", runDemo);
