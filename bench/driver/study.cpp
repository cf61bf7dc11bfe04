// springbench study order|stability: numbers behind the paper's remark that RK4 was the most
// stable integrator and explicit Euler the least.
#include <omp.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "agree.hpp"
#include "core/cpu_simulator.hpp"
#include "core/environment.hpp"
#include "core/results_file.hpp"
#include "sweep.hpp"

namespace sb {

namespace {

// Runs the float64 CPU model over the scenario's frames (warm-up included) and returns the final
// state; `bounded` is false (and the frame set) if it blew up.
HostState run_f64(const Scenario& sc, int n, Integrator in, int threads, bool& bounded, long long& bad_frame) {
  RunSetup setup(sc, n, in);
  CpuSimulator<double> sim;
  sim.init(setup, CpuSimulator<double>::useful_threads(n, threads));
  HostState s;
  bounded = true;
  bad_frame = -1;
  const long long frames = static_cast<long long>(sc.frames) + sc.warmup;
  for (long long f = 0; f < frames; ++f) {
    sim.step_frame(f);
    sim.download(s);
    size_t bad;
    if (!state_is_bounded(s, setup.layout_centre(), setup.divergence_distance(), bad)) {
      bounded = false;
      bad_frame = f;
      break;
    }
  }
  return s;
}

// The same in float32 (cpu_omp's arithmetic), checking every frame.
bool stays_bounded_f32(const Scenario& sc, int n, Integrator in, int threads) {
  RunSetup setup(sc, n, in);
  CpuSimulator<float> sim;
  sim.init(setup, CpuSimulator<float>::useful_threads(n, threads));
  HostState s;
  const long long frames = static_cast<long long>(sc.frames) + sc.warmup;
  for (long long f = 0; f < frames; ++f) {
    sim.step_frame(f);
    sim.download(s);
    size_t bad;
    if (!state_is_bounded(s, setup.layout_centre(), setup.divergence_distance(), bad)) return false;
  }
  return true;
}

double max_position_error(const HostState& a, const HostState& b) {
  double m = 0;
  for (size_t i = 0; i < a.x.size(); ++i) {
    dvec3 d = a.x[i] - b.x[i];
    m = std::max(m, std::sqrt(dot(d, d)));
  }
  return m;
}

struct Output {
  std::string dir;
  std::ostringstream markdown;
  void write(const std::string& name, const std::string& text) const {
    if (!dir.empty()) write_whole_file(dir + "/" + name, text);
  }
};

std::string g(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.4g", v);
  return buf;
}

int order_study(const StudyPlan& plan, Output& out) {
  // Error at the end of the run against float64 RK4 with 256 substeps per frame, for h = dt/s.
  const int substeps[] = {1, 2, 4, 8, 16};
  std::ostringstream csv;
  csv << "grid,integrator,substeps,h,error,slope\n";
  out.markdown << "## Order of accuracy on the `" << plan.scenario.name << "` scenario\n\n"
               << "Largest node position error after " << plan.scenario.frames + plan.scenario.warmup
               << " frames against float64 RK4 at h = dt/256, each integrator in float64 at h = dt/s. "
                  "The observed order is log2 of the error ratio between successive halvings of h; the "
                  "drag's kinks and the colliders make the problem non-smooth, so orders below the formal "
                  "ones are what the real scenario gives.\n\n";
  for (int n : plan.grids) {
    Scenario ref_sc = plan.scenario;
    ref_sc.substeps = 256;
    bool ok;
    long long bad;
    HostState reference = run_f64(ref_sc, n, Integrator::Rk4, plan.threads, ok, bad);
    if (!ok) {
      std::fprintf(stderr, "springbench: the reference diverged at frame %lld on %d^2\n", bad, n);
      return 1;
    }
    out.markdown << "### " << n << "^2\n\n| integrator | formal order |";
    for (int s : substeps) out.markdown << " error h=dt/" << s << " |";
    out.markdown << " observed order (last halvings) |\n|---|---|";
    for (size_t i = 0; i < std::size(substeps); ++i) out.markdown << "---|";
    out.markdown << "---|\n";
    for (Integrator in : plan.integrators) {
      const IntegratorInfo& info = integrator_info(in);
      out.markdown << "| " << info.name << " | " << info.order << " |";
      std::vector<double> errors;
      std::string slopes;
      for (int s : substeps) {
        Scenario sc = plan.scenario;
        sc.substeps = s;
        HostState st = run_f64(sc, n, in, plan.threads, ok, bad);
        double e = ok ? max_position_error(st, reference) : INFINITY;
        double slope = NAN;
        if (!errors.empty() && std::isfinite(e) && std::isfinite(errors.back()) && e > 0)
          slope = std::log2(errors.back() / e);
        errors.push_back(e);
        csv << n << "," << info.name << "," << s << "," << g(sc.dt / s) << "," << (ok ? g(e) : "diverged") << ","
            << (std::isnan(slope) ? "" : g(slope)) << "\n";
        out.markdown << " " << (ok ? g(e) : "diverged at frame " + std::to_string(bad)) << " |";
        if (!std::isnan(slope)) slopes += (slopes.empty() ? "" : ", ") + g(slope);
        if (!plan.quiet)
          std::fprintf(stderr, "order %d^2 %s h=dt/%d: %s\n", n, info.name, s, ok ? g(e).c_str() : "diverged");
      }
      out.markdown << " " << slopes << " |\n";
    }
    out.markdown << "\n";
  }
  out.write("order.csv", csv.str());
  return 0;
}

int stability_study(const StudyPlan& plan, Output& out) {
  // The largest dt (one substep) at which the scenario's run stays bounded, in float32: found by
  // doubling or halving from the scenario's dt, then bisecting in log space to about 1%.
  std::ostringstream csv;
  csv << "grid,integrator,dt_max,dt_max_over_scenario_dt,frames\n";
  const Scenario& base = plan.scenario;
  out.markdown << "## Stability: largest stable time step on the `" << base.name << "` scenario\n\n"
               << "Largest dt (one substep per frame) at which a run of " << base.frames + base.warmup
               << " frames stays bounded (finite, within the divergence distance), float32 CPU arithmetic; "
                  "the scenario's own dt is "
               << g(base.dt)
               << " s. Found by doubling or halving, then bisection "
                  "in log space to within 1%. Drag keyframes are in frames, so the drag spans the same frames.\n\n"
               << "| integrator |";
  for (int n : plan.grids) out.markdown << " dt_max at " << n << "^2 | x scenario dt |";
  out.markdown << "\n|---|";
  for (size_t i = 0; i < plan.grids.size(); ++i) out.markdown << "---|---|";
  out.markdown << "\n";
  for (Integrator in : plan.integrators) {
    const IntegratorInfo& info = integrator_info(in);
    out.markdown << "| " << info.name << " |";
    for (int n : plan.grids) {
      auto stable = [&](double dt) {
        Scenario sc = base;
        sc.dt = dt;
        sc.substeps = 1;
        return stays_bounded_f32(sc, n, in, plan.threads);
      };
      double lo, hi;  // stable at lo, unstable at hi
      double dt = base.dt;
      if (stable(dt)) {
        lo = dt;
        hi = 2 * dt;
        while (stable(hi) && hi < 64 * base.dt) lo = hi, hi *= 2;
      } else {
        hi = dt;
        lo = dt / 2;
        while (!stable(lo) && lo > base.dt / 1024) hi = lo, lo /= 2;
      }
      while (hi / lo > 1.01) {
        double mid = std::sqrt(lo * hi);
        if (stable(mid))
          lo = mid;
        else
          hi = mid;
      }
      csv << n << "," << info.name << "," << g(lo) << "," << g(lo / base.dt) << "," << base.frames + base.warmup
          << "\n";
      out.markdown << " " << g(lo) << " | " << g(lo / base.dt) << " |";
      if (!plan.quiet) std::fprintf(stderr, "stability %d^2 %s: dt_max %s\n", n, info.name, g(lo).c_str());
    }
    out.markdown << "\n";
  }
  out.markdown << "\n";
  out.write("stability.csv", csv.str());
  return 0;
}

}  // namespace

int run_study(const StudyPlan& given) {
  StudyPlan plan = given;
  // Every core unless told otherwise (the CPU simulator gives the same bits at any thread count).
  if (plan.threads <= 0) plan.threads = omp_get_max_threads();
  Output out;
  out.dir = plan.out_dir;
  if (!out.dir.empty()) {
    // A table already there is never replaced, nor is anything that is not a folder written into.
    namespace fs = std::filesystem;
    std::error_code ec;
    if (fs::exists(out.dir, ec) && !fs::is_directory(out.dir, ec))
      throw UsageError("--out " + out.dir + " is not a folder (study --out names a folder for " + plan.kind +
                       ".csv and " + plan.kind + ".md)");
    for (const std::string& name : {plan.kind + ".csv", plan.kind + ".md"})
      if (fs::exists(out.dir + "/" + name, ec))
        throw UsageError("--out " + out.dir + " already holds " + name +
                         "; results already written are never "
                         "overwritten: choose another folder");
    fs::create_directories(out.dir, ec);
    if (ec) throw UsageError("--out " + out.dir + ": cannot create this folder (" + ec.message() + ")");
  }
  int status = plan.kind == "order" ? order_study(plan, out) : stability_study(plan, out);
  out.markdown << "Made by `" << plan.command_line << "` (springbench " << springbench_version() << ", commit "
               << git_commit() << ", " << cpu_model() << ").\n";
  std::fputs(out.markdown.str().c_str(), stdout);
  out.write(plan.kind + ".md", out.markdown.str());
  return status;
}

}  // namespace sb
