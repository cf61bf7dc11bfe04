// A sweep: every (backend, integrator, grid size) of a plan, run in turn, each written to the
// output file as soon as it finishes.
#pragma once

#include <string>
#include <vector>

#include "cli_parse.hpp"
#include "core/backend.hpp"
#include "core/scenario.hpp"

namespace sb {

struct SweepPlan {
  Scenario scenario;
  std::vector<const BackendEntry*> backends;
  std::vector<Integrator> integrators;
  std::vector<int> grids;
  BackendOptions options;
  std::string out_path;
  std::string snapshot_dir;        // "" for none
  int final_states_max = 1 << 30;  // store final states only for n <= this
  int deflate_level = 0;
  bool quiet = false;
  std::string command_line;
  // Messages about the plan (a skipped backend, rendering off), printed once the up-front checks
  // have passed, so that an error stays one line.
  std::vector<std::string> notes;
};

struct RunSummary {
  std::string backend, integrator;
  int n = 0;
  std::string status;  // ok, diverged, failed
  std::string reason;
  long long status_frame = -1;
  double median_sim_ms = 0, p10_sim_ms = 0, p90_sim_ms = 0;
  double median_render_ms = 0, median_frame_ms = 0;
  double achieved_gbs = 0;
  long long converged_frame = -1;
};

struct SweepResult {
  std::vector<RunSummary> runs;
  bool interrupted = false;
};

// Checks the plan against the output file and memory, then runs it. Throws UsageError for
// problems found before the first run (nothing is written then, except a new file's header).
SweepResult run_sweep(const SweepPlan& plan);


// The per-frame statistics every report uses: linear-interpolated percentile (numpy's default).
double percentile(std::vector<double> values, double q);

void print_summary_table(const SweepResult& result, const std::string& out_path);

}  // namespace sb
