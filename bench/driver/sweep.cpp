#include "sweep.hpp"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <sstream>

#include "backends/registry_entries.hpp"
#include "core/environment.hpp"
#include "core/h5.hpp"
#include "core/results_file.hpp"

namespace sb {

namespace {

std::atomic<int> g_signal{0};
extern "C" void on_signal(int sig) { g_signal.store(sig); }

// SIGINT/SIGTERM end the sweep between frames: the run in progress is dropped, the file stays whole.
struct SignalGuard {
  struct sigaction old_int {}, old_term {};
  SignalGuard() {
    struct sigaction sa {};
    sa.sa_handler = on_signal;
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, &old_int);
    sigaction(SIGTERM, &sa, &old_term);
  }
  ~SignalGuard() {
    sigaction(SIGINT, &old_int, nullptr);
    sigaction(SIGTERM, &old_term, nullptr);
  }
};

using Clock = std::chrono::steady_clock;

std::string format_duration(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "?";
  long s = std::lround(seconds);
  char buf[32];
  if (s >= 3600) std::snprintf(buf, sizeof buf, "%ldh%02ldm", s / 3600, (s / 60) % 60);
  else if (s >= 60) std::snprintf(buf, sizeof buf, "%ldm%02lds", s / 60, s % 60);
  else std::snprintf(buf, sizeof buf, "%lds", s);
  return buf;
}

struct PlannedRun {
  const BackendEntry* entry;
  std::string label;  // name under /runs/
  Integrator integrator;
  int n;
  double cost;  // relative cost estimate (node-force-evaluations), for the time left
};

// The driver's own host memory per node: the run's initial state and two downloaded states
// (current and previous frame), each three dvec3/double arrays, and the float copies of the final state.
constexpr size_t kDriverBytesPerNode = 3 * (2 * sizeof(dvec3) + sizeof(double)) + 6 * sizeof(float);

}  // namespace

double percentile(std::vector<double> values, double q) {
  if (values.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::sort(values.begin(), values.end());
  double pos = q * (values.size() - 1);
  size_t lo = static_cast<size_t>(std::floor(pos));
  size_t hi = std::min(lo + 1, values.size() - 1);
  double frac = pos - lo;
  return values[lo] + (values[hi] - values[lo]) * frac;
}

SweepResult run_sweep(const SweepPlan& plan) {
  // ---- Checks before anything runs.
  std::vector<PlannedRun> runs;
  for (const BackendEntry* e : plan.backends)
    for (Integrator in : plan.integrators)
      for (int n : plan.grids) {
        double cost = double(n) * n * integrator_info(in).force_evaluations * plan.scenario.substeps *
                      (plan.scenario.frames + plan.scenario.warmup);
        runs.push_back({e, run_label(*e, plan.options), in, n, cost});
      }
  if (runs.empty()) throw UsageError("nothing to run: no available backend was selected");

  size_t available = host_memory_available();
  for (const BackendEntry* e : plan.backends) {
    std::unique_ptr<Backend> probe = e->create();
    for (Integrator in : plan.integrators)
      for (int n : plan.grids) {
        MemoryNeed need = probe->memory_need(n, in);
        double host = double(need.host_bytes) + double(kDriverBytesPerNode) * n * n;
        if (host > double(available))
          throw UsageError("grid " + std::to_string(n) + " with " + e->name + "/" + integrator_info(in).name +
                           " needs " + format_bytes(host) + " of host memory, " + format_bytes(double(available)) +
                           " is available");
      }
  }
  if (!plan.snapshot_dir.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(plan.snapshot_dir, ec);
    if (ec || access(plan.snapshot_dir.c_str(), W_OK) != 0)
      throw UsageError("--snapshot " + plan.snapshot_dir + ": cannot create or write this folder");
  }

  // The output file: created (or opened) now, so that an unwritable path fails before any run,
  // and checked for runs that are already there: earlier results are never overwritten.
  std::unique_ptr<ResultsFile> out;
  {
    std::error_code ec;
    auto parent = std::filesystem::path(plan.out_path).parent_path();
    if (!parent.empty() && !std::filesystem::is_directory(parent, ec))
      throw UsageError("--out " + plan.out_path + ": folder " + parent.string() + " does not exist");
    bool existed = std::filesystem::exists(plan.out_path, ec);
    if (existed) {
      try {
        h5::File f = h5::File::open_read_only(plan.out_path);
        for (const auto& r : runs)
          if (f.has_child(run_path(r.label, integrator_info(r.integrator).name, r.n)))
            throw UsageError("--out " + plan.out_path + " already holds /" +
                             run_path(r.label, integrator_info(r.integrator).name, r.n) +
                             "; results already written are never overwritten: choose another --out");
      } catch (const h5::H5Error& e) {
        throw UsageError(std::string("--out: ") + e.what());
      }
    }
    try {
      Attributes prov = provenance_attributes(plan.command_line);
      prov.text["scenario_name"] = plan.scenario.name;
      out = std::make_unique<ResultsFile>(plan.out_path, prov, plan.deflate_level);
    } catch (const h5::H5Error& e) {
      throw UsageError(std::string("--out: ") + e.what());
    } catch (const OutputFullError& e) {
      throw UsageError("--out " + plan.out_path + ": " + e.what());
    }
  }

  // Unavailable backends and the hardware the available ones run on go into this sweep's record.
  {
    Attributes sweep_attrs;
    std::string unavailable;
    for (const auto& [e, a] : probe_every_backend(plan.options))
      if (!a.available) unavailable += (unavailable.empty() ? "" : "\n") + e->name + ": " + a.reason;
    sweep_attrs.text["unavailable_backends"] = unavailable;
    for (const BackendEntry* e : plan.backends)
      if (e->environment)
        for (const auto& [k, v] : e->environment(plan.options)) sweep_attrs.text[k] = v;
    try {
      out->add_sweep_attributes(sweep_attrs);
    } catch (const std::exception& e) {
      throw UsageError("--out " + plan.out_path + ": " + e.what());
    }
  }

  // One renderer for the whole sweep, when rendering is on.
  std::unique_ptr<Renderer> renderer;
  if (plan.options.render) {
    try {
      renderer = create_renderer(plan.options);
    } catch (const BackendError& e) {
      throw UsageError(std::string(e.what()) + " (use --render off to measure the simulation alone)");
    }
  }

  for (const auto& note : plan.notes) std::fprintf(stderr, "springbench: %s\n", note.c_str());

  // ---- The runs.
  SignalGuard signals;
  SweepResult result;
  double total_cost = 0, done_cost = 0;
  for (const auto& r : runs) total_cost += r.cost;
  auto sweep_start = Clock::now();
  const bool tty = isatty(STDERR_FILENO);

  for (size_t ri = 0; ri < runs.size(); ++ri) {
    const PlannedRun& pr = runs[ri];
    const IntegratorInfo& info = integrator_info(pr.integrator);
    const Scenario& sc = plan.scenario;
    RunSummary summary{pr.label, info.name, pr.n, "ok", "", -1};
    RunRecord rec;
    rec.backend = pr.entry->name;
    rec.label = pr.label;
    rec.integrator = info.name;
    rec.n = pr.n;
    Attributes& at = rec.attributes;
    at.text["scenario"] = sc.json;
    at.text["scenario_name"] = sc.name;
    at.text["integrator_description"] = info.description;
    at.text["stages"] = info.coupled_stages ? (info.passes > 1 ? "coupled: one pass per stage over the whole grid"
                                                               : "single stage")
                                            : "frozen neighbours: an approximation, one pass";
    at.integer["approximation"] = info.approximation ? 1 : 0;
    at.integer["passes_per_substep"] = info.passes;
    at.number["dt"] = sc.dt;
    at.number["h"] = sc.dt / sc.substeps;
    at.integer["substeps"] = sc.substeps;
    at.integer["frames"] = sc.frames;
    at.integer["warmup"] = sc.warmup;
    at.integer["diagnostics_every"] = sc.diagnostics_every;
    at.text["render"] = plan.options.render ? "on" : "off";
    if (pr.entry->honours_render_path && plan.options.render) at.text["render_path"] = plan.options.render_path;
    if (renderer)
      for (const auto& [k, v] : renderer->run_attributes()) at.text[k] = v;
    at.text["started"] = utc_timestamp();

    const long long total_frames = static_cast<long long>(sc.frames) + sc.warmup;
    std::string label = pr.label + " " + info.name + " " + std::to_string(pr.n) + "^2";
    if (!plan.quiet)
      std::fprintf(stderr, "[run %zu/%zu] %s: starting (%lld frames, %d warm-up)\n", ri + 1, runs.size(),
                   label.c_str(), total_frames, sc.warmup);

    std::unique_ptr<Backend> backend = pr.entry->create();
    HostState current, previous;
    bool interrupted = false;
    try {
      RunSetup setup(sc, pr.n, pr.integrator);
      if (renderer) renderer->begin_run(setup);
      at.number["divergence_distance"] = setup.divergence_distance();
      backend->init(setup, plan.options, renderer.get());
      for (const auto& [k, v] : backend->run_attributes()) at.text[k] = v;
      previous = setup.initial_state();
      const double nan = std::numeric_limits<double>::quiet_NaN();
      auto run_start = Clock::now();
      auto last_print = run_start;
      long long release_frame = 0;
      bool moved = false;
      if (sc.drag_enabled && setup.drag_node() >= 0)
        release_frame = static_cast<long long>(std::ceil(sc.drag_keyframes.back().frame));
      for (long long f = 0; f < total_frames; ++f) {
        if (g_signal.load()) {
          interrupted = true;
          break;
        }
        backend->step(f);
        if (plan.options.render) backend->render();
        FrameTimes t = backend->last_frame_times();
        rec.sim_ms.push_back(t.sim_ms);
        rec.render_ms.push_back(plan.options.render ? t.render_ms : 0.0);
        rec.frame_ms.push_back(t.sim_ms + (plan.options.render ? t.render_ms : 0.0));
        bool check = (f % sc.diagnostics_every == 0) || f == total_frames - 1;
        if (check) {
          backend->download(current);
          size_t bad = 0;
          if (!state_is_bounded(current, setup.layout_centre(), setup.divergence_distance(), bad)) {
            summary.status = "diverged";
            summary.status_frame = f;
            std::ostringstream why;
            const dvec3& x = current.x[bad];
            why << "node " << bad << " (ix " << bad % pr.n << ", iy " << bad / pr.n << ") at (" << x.x << ", " << x.y
                << ", " << x.z << ") is non-finite or beyond " << setup.divergence_distance()
                << " of the layout's centre";
            summary.reason = why.str();
            at.integer["status_node"] = static_cast<long long>(bad);
            rec.max_displacement.push_back(nan);
            rec.kinetic_energy.push_back(nan);
            rec.potential_energy.push_back(nan);
            break;
          }
          MaxDeviation md = max_displacement(current, previous);
          Energies e = compute_energies(setup.base_params(), current);
          rec.max_displacement.push_back(md.value);
          rec.kinetic_energy.push_back(e.kinetic);
          rec.potential_energy.push_back(e.potential);
          // Converged: the first frame from the drag's release on whose displacement is under the
          // threshold, once the grid has moved by more than it at least once.
          if (md.value >= sc.convergence_threshold) moved = true;
          if (summary.converged_frame < 0 && moved && f >= release_frame && md.value < sc.convergence_threshold)
            summary.converged_frame = f;
          std::swap(previous, current);
        } else {
          rec.max_displacement.push_back(nan);
          rec.kinetic_energy.push_back(nan);
          rec.potential_energy.push_back(nan);
        }
        auto now = Clock::now();
        if (!plan.quiet && std::chrono::duration<double>(now - last_print).count() > (tty ? 0.5 : 10.0)) {
          last_print = now;
          double elapsed = std::chrono::duration<double>(now - run_start).count();
          double fps = (f + 1) / elapsed;
          double run_left = (total_frames - f - 1) / fps;
          double run_fraction = double(f + 1) / total_frames;
          double sweep_elapsed = std::chrono::duration<double>(now - sweep_start).count();
          double progress = (done_cost + pr.cost * run_fraction) / total_cost;
          double sweep_left = progress > 0 ? sweep_elapsed * (1 - progress) / progress : nan;
          std::fprintf(stderr, "%s[run %zu/%zu] %s: frame %lld/%lld, %.1f frames/s, run left %s, sweep left ~%s%s",
                       tty ? "\r" : "", ri + 1, runs.size(), label.c_str(), f + 1, total_frames, fps,
                       format_duration(run_left).c_str(), format_duration(sweep_left).c_str(), tty ? "   " : "\n");
        }
      }
      if (!interrupted) {
        // The final state: the last downloaded one (the last frame is always checked).
        const HostState& final_state = summary.status == "diverged" ? current : previous;
        if (pr.n <= plan.final_states_max && summary.status == "ok") {
          rec.final_positions.resize(final_state.nodes() * 3);
          rec.final_velocities.resize(final_state.nodes() * 3);
          for (size_t i = 0; i < final_state.nodes(); ++i) {
            rec.final_positions[3 * i + 0] = static_cast<float>(final_state.x[i].x);
            rec.final_positions[3 * i + 1] = static_cast<float>(final_state.x[i].y);
            rec.final_positions[3 * i + 2] = static_cast<float>(final_state.x[i].z);
            rec.final_velocities[3 * i + 0] = static_cast<float>(final_state.v[i].x);
            rec.final_velocities[3 * i + 1] = static_cast<float>(final_state.v[i].y);
            rec.final_velocities[3 * i + 2] = static_cast<float>(final_state.v[i].z);
          }
        }
        if (!plan.snapshot_dir.empty() && renderer && summary.status == "ok") {
          std::string png = plan.snapshot_dir + "/" + pr.label + "_" + info.name + "_" + std::to_string(pr.n) + ".png";
          renderer->write_png(png);
          at.text["snapshot"] = png;
        }
        double bytes = backend->bytes_per_substep() * sc.substeps;
        if (bytes > 0) at.number["bytes_per_frame"] = bytes;
      }
    } catch (const std::exception& e) {
      summary.status = "failed";
      summary.reason = e.what();
    }
    if (tty && !plan.quiet) std::fprintf(stderr, "\r\033[K");
    if (interrupted) {
      result.interrupted = true;
      std::fprintf(stderr, "springbench: interrupted during %s; that run is dropped, %zu finished runs are in %s\n",
                   label.c_str(), result.runs.size(), plan.out_path.c_str());
      break;
    }

    // Statistics over the measured frames only (warm-up dropped), never over a diverged run.
    at.text["status"] = summary.status;
    at.text["status_reason"] = summary.reason;
    at.integer["status_frame"] = summary.status_frame;
    at.integer["converged_frame"] = summary.converged_frame;
    at.text["finished"] = utc_timestamp();
    if (summary.status == "ok") {
      std::vector<double> sim(rec.sim_ms.begin() + sc.warmup, rec.sim_ms.end());
      std::vector<double> ren(rec.render_ms.begin() + sc.warmup, rec.render_ms.end());
      std::vector<double> frm(rec.frame_ms.begin() + sc.warmup, rec.frame_ms.end());
      summary.median_sim_ms = percentile(sim, 0.5);
      summary.p10_sim_ms = percentile(sim, 0.1);
      summary.p90_sim_ms = percentile(sim, 0.9);
      summary.median_render_ms = percentile(ren, 0.5);
      summary.median_frame_ms = percentile(frm, 0.5);
      at.number["median_sim_ms"] = summary.median_sim_ms;
      at.number["p10_sim_ms"] = summary.p10_sim_ms;
      at.number["p90_sim_ms"] = summary.p90_sim_ms;
      at.number["median_render_ms"] = summary.median_render_ms;
      at.number["p10_render_ms"] = percentile(ren, 0.1);
      at.number["p90_render_ms"] = percentile(ren, 0.9);
      at.number["median_frame_ms"] = summary.median_frame_ms;
      at.number["p10_frame_ms"] = percentile(frm, 0.1);
      at.number["p90_frame_ms"] = percentile(frm, 0.9);
      if (at.number.count("bytes_per_frame") && summary.median_sim_ms > 0) {
        summary.achieved_gbs = at.number["bytes_per_frame"] / (summary.median_sim_ms * 1e-3) / 1e9;
        at.number["achieved_gbs"] = summary.achieved_gbs;
      }
    }
    try {
      out->write_run(rec);
    } catch (const std::exception& e) {
      // The file is full or failed: the sweep ends here, with the runs already in the file kept.
      throw std::runtime_error("writing " + label + " to " + plan.out_path + ": " + e.what() + "; that run is lost, the " +
                               std::to_string(result.runs.size()) + " runs finished before it are in the file");
    }
    if (!plan.quiet) {
      if (summary.status == "ok")
        std::fprintf(stderr, "[run %zu/%zu] %s: ok, median %.3f ms/frame sim, %.3f ms render\n", ri + 1, runs.size(),
                     label.c_str(), summary.median_sim_ms, summary.median_render_ms);
      else
        std::fprintf(stderr, "[run %zu/%zu] %s: %s%s: %s\n", ri + 1, runs.size(), label.c_str(), summary.status.c_str(),
                     summary.status_frame >= 0 ? (" at frame " + std::to_string(summary.status_frame)).c_str() : "",
                     summary.reason.c_str());
    }
    result.runs.push_back(summary);
    done_cost += pr.cost;
  }
  return result;
}

void print_summary_table(const SweepResult& result, const std::string& out_path) {
  std::printf("%-11s %-20s %6s  %-8s %12s %21s %10s %10s %8s %9s\n", "backend", "integrator", "N", "status",
              "sim ms", "sim p10-p90", "render ms", "frame ms", "GB/s", "converged");
  for (const auto& r : result.runs) {
    if (r.status == "ok") {
      char spread[64], gbs[32], conv[32];
      std::snprintf(spread, sizeof spread, "%.3f-%.3f", r.p10_sim_ms, r.p90_sim_ms);
      std::snprintf(gbs, sizeof gbs, r.achieved_gbs > 0 ? "%.1f" : "-", r.achieved_gbs);
      std::snprintf(conv, sizeof conv, r.converged_frame >= 0 ? "%lld" : "no", r.converged_frame);
      std::printf("%-11s %-20s %6d  %-8s %12.3f %21s %10.3f %10.3f %8s %9s\n", r.backend.c_str(), r.integrator.c_str(),
                  r.n, "ok", r.median_sim_ms, spread, r.median_render_ms, r.median_frame_ms, gbs, conv);
    } else {
      std::string where = r.status_frame >= 0 ? " at frame " + std::to_string(r.status_frame) : "";
      std::printf("%-11s %-20s %6d  %-8s%s: %s\n", r.backend.c_str(), r.integrator.c_str(), r.n, r.status.c_str(),
                  where.c_str(), r.reason.c_str());
    }
  }
  std::printf("%zu runs written to %s%s\n", result.runs.size(), out_path.c_str(),
              result.interrupted ? " (sweep interrupted)" : "");
}

}  // namespace sb
