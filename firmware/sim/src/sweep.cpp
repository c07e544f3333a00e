#include "selftouch/fwsim/sweep.hpp"

#include <cmath>

namespace selftouch::fwsim {
namespace {

double centreMm(int i) { return geometry::taxelCentreXUm(i) / 1000.0; }

struct Runner {
  FilRig& rig;
  const SweepSpec& spec;
  SweepResult& out;

  void lift(int frames) {
    for (int i = 0; i < frames; ++i) rig.stepNoContact();
  }

  // One position: frames_per_position frames; errors of the decoded and the naive COP.
  void at(double x_mm, double y_mm, ErrorStats* extra_cop, ErrorStats* extra_naive, bool trace,
          double x0_mm) {
    Probe p{x_mm, y_mm, spec.force_n, spec.tip_radius_mm};
    for (int k = 0; k < spec.frames_per_position; ++k) {
      rig.step(p);
      ++out.frames;
      const auto& host = rig.host();
      const auto& naive = rig.device().lastOutput().uncorrected;
      if (!host.features || !host.features->hasContact() || !naive.hasContact()) {
        ++out.missing_contact;
        continue;
      }
      const double ec =
          std::hypot(host.features->cop_x_um / 1000.0 - x_mm, host.features->cop_y_um / 1000.0 - y_mm);
      const double en = std::hypot(naive.cop_x_um / 1000.0 - x_mm, naive.cop_y_um / 1000.0 - y_mm);
      out.cop_mm.add(ec);
      out.naive_mm.add(en);
      if (extra_cop != nullptr) extra_cop->add(ec);
      if (extra_naive != nullptr) extra_naive->add(en);
      if (trace && k == 0) {
        out.trace_x_mm.push_back(x_mm - x0_mm);
        out.trace_cop_mm.push_back(host.features->cop_x_um / 1000.0 - x0_mm);
        out.trace_naive_mm.push_back(naive.cop_x_um / 1000.0 - x0_mm);
      }
    }
  }

  void line(double x0, double y0, double x1, double y1) {
    const double len = std::hypot(x1 - x0, y1 - y0);
    const int n = static_cast<int>(std::floor(len / spec.step_mm + 1e-9));
    for (int i = 0; i <= n; ++i) {
      const double t = n == 0 ? 0.0 : static_cast<double>(i) / n;
      at(x0 + t * (x1 - x0), y0 + t * (y1 - y0), nullptr, nullptr, false, 0.0);
    }
    lift(400);
  }
};

}  // namespace

double ErrorStats::rms() const { return n == 0 ? 0.0 : std::sqrt(sum_sq / static_cast<double>(n)); }

SweepResult runSweep(FilRig& rig, const SweepSpec& spec) {
  SweepResult out;
  Runner run{rig, spec, out};
  const std::uint64_t gaps0 = rig.host().streams[wire::streamIndex(wire::Stream::kFeature)].gaps;
  run.lift(64);  // no contact while the power-on tare (32 frames) completes

  // Fig. 2: across one taxel, paper (8,8) = 0-based (7,7), from one end to the other, y on the row.
  const int t = geometry::fromPaperIndex(8);
  const double xc = centreMm(t), yc = geometry::taxelCentreYUm(t) / 1000.0;
  const double half = geometry::kPitchUm / 2000.0;
  const int n = static_cast<int>(std::lround(2 * half / spec.step_mm));
  for (int i = 0; i <= n; ++i) {
    const double x = xc - half + 2 * half * i / n;
    run.at(x, yc, &out.taxel_cop_mm, &out.taxel_naive_mm, true, xc);
  }
  run.lift(400);

  if (spec.whole_array) {
    // Across the whole array between the centres of the outermost taxels but one (the outer ring
    // sees only one side of the spread): along x on a row centre and off it, along y, diagonally.
    const double lo = centreMm(1), hi = centreMm(14);
    run.line(lo, yc, hi, yc);
    run.line(lo, yc + 1.7, hi, yc + 1.7);
    run.line(xc + 0.8, lo, xc + 0.8, hi);
    run.line(lo, lo, hi, hi);
  }

  // Force linearity at a fixed off-centre position.
  double sx = 0, sy = 0, sxx = 0, sxy = 0, syy = 0;
  const double fx = xc + 0.9, fy = yc - 0.6;
  bool mono = true;
  double prev = -1.0;
  for (const double force : spec.linearity_forces_n) {
    Probe p{fx, fy, force, spec.tip_radius_mm};
    for (int k = 0; k < 8; ++k) rig.step(p);  // settle
    double acc = 0;
    int got = 0;
    for (int k = 0; k < spec.linearity_frames; ++k) {
      rig.step(p);
      ++out.frames;
      const auto& f = rig.host().features;
      if (f && f->hasContact()) {
        acc += f->pressure;
        ++got;
      }
    }
    const double mean = got > 0 ? acc / got : 0.0;
    out.linearity_pressure.push_back(mean);
    if (mean <= prev) mono = false;
    prev = mean;
    sx += force;
    sy += mean;
    sxx += force * force;
    sxy += force * mean;
    syy += mean * mean;
  }
  const double m = static_cast<double>(spec.linearity_forces_n.size());
  const double cov = sxy - sx * sy / m, vx = sxx - sx * sx / m, vy = syy - sy * sy / m;
  out.force_linearity_r2 = vx > 0 && vy > 0 ? cov * cov / (vx * vy) : 0.0;
  out.pressure_per_newton = vx > 0 ? cov / vx : 0.0;
  out.force_monotonic = mono;
  run.lift(400);
  out.stream_gaps = rig.host().streams[wire::streamIndex(wire::Stream::kFeature)].gaps - gaps0;
  return out;
}

}  // namespace selftouch::fwsim
