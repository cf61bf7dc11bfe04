// A sweep: every (backend, integrator, grid size) of a plan, run in turn, each written to the
// output file as soon as it finishes.
#pragma once

#include <signal.h>

#include <memory>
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
  std::string snapshot_dir;               // "" for none
  std::string snapshot_style = "points";  // "points": the last frame as drawn; "mesh": a lit mesh of the final state
  int final_states_max = 1 << 30;         // store final states only for n <= this
  int deflate_level = 0;
  bool quiet = false;
  std::string command_line;
  // Messages about the plan (a skipped backend, rendering off), printed once the up-front checks
  // have passed, so that an error stays one line.
  std::vector<std::string> notes;
  // --shard K/N: run only the K-th (1..N) of N disjoint parts of the plan; 0/0 runs all of it.
  int shard_index = 0, shard_count = 0;
  // The backend options given on the command line (--threads, --block, ...), to say which of
  // them a backend ignores.
  std::vector<std::string> given_options;
};

// The options of `given` that `entry`'s runs ignore with these options: those it does not read
// (BackendEntry::reads_options), and the renderer's when rendering is off.
std::vector<std::string> ignored_options(const BackendEntry& entry, const BackendOptions& options,
                                         const std::vector<std::string>& given);

// One run of a plan, in the plan's order (backend, then integrator, then grid size).
struct PlannedRun {
  const BackendEntry* entry;
  std::string label;  // name under /runs/
  Integrator integrator;
  int n;
  // Estimated cost: node-substeps (warm-up frames included) x force evaluations per node and
  // substep (the passes, for every integrator but the frozen ones, which do all four in one). It
  // balances shards and estimates the time left.
  double cost;
};

// Every run of the plan, in its order. Throws UsageError if there is none.
std::vector<PlannedRun> plan_runs(const SweepPlan& plan);

// The shard (1..count) of each of `runs`. Deterministic, disjoint, and together every run once:
// the runs are taken by cost, highest first (ties in plan order), each given to the shard with the
// least cost so far (ties to the lowest k): longest-processing-time first.
std::vector<int> shard_owners(const std::vector<PlannedRun>& runs, int count);

// The runs of shard k (1..count) of `runs` (shard_owners), in plan order.
std::vector<PlannedRun> shard_runs(const std::vector<PlannedRun>& runs, int k, int count);

// "K/N" -> k, count; anything else (0/4, 5/4, x) is a UsageError.
void parse_shard(const std::string& flag, const std::string& value, int& k, int& count);

// A planned run as one JSON object on one line: its identity and every option that shapes it.
std::string plan_run_json(const SweepPlan& plan, const PlannedRun& run, size_t index);

// A digest of the whole plan's runs (every shard's), recorded with each shard so that a merge
// can tell shards of one plan from shards of another.
std::string plan_digest(const SweepPlan& plan, const std::vector<PlannedRun>& runs);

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
  std::string snapshot_error = {};  // why --snapshot's picture of an ok run could not be written ("" if it was)
};

struct SweepResult {
  std::vector<RunSummary> runs;
  bool interrupted = false;
};

// Every check run_sweep makes before it writes anything, writing nothing: host memory, the
// snapshot folder, the output file (a regular file or absent, a springbench sweep file of this
// schema, in a writable folder, none of `runs` in it already) and, with rendering on, the
// renderer, which it returns. Throws UsageError. `plan` runs it too.
std::unique_ptr<Renderer> check_sweep(const SweepPlan& plan, const std::vector<PlannedRun>& runs);

// Checks the plan (check_sweep), then runs it. Throws UsageError for problems found before the
// first run, which leave no file and no folder written or changed.
SweepResult run_sweep(const SweepPlan& plan);

// While one lives, SIGINT and SIGTERM only record the signal (take_signal), so that the work ends
// at a point of its choosing; a blocking call that they interrupt fails with EINTR.
class SignalGuard {
 public:
  SignalGuard();
  ~SignalGuard();
  SignalGuard(const SignalGuard&) = delete;
  SignalGuard& operator=(const SignalGuard&) = delete;

 private:
  struct sigaction old_int_ {
  }, old_term_{};
};
// The SIGINT or SIGTERM last received under a SignalGuard (0: none), and forgets it.
int take_signal();

// A time left for the progress lines: "42s", "3m05s", "1h02m"; "?" when not finite.
std::string format_duration(double seconds);

// The per-frame statistics every report uses: linear-interpolated percentile (numpy's default).
double percentile(std::vector<double> values, double q);

void print_summary_table(const SweepResult& result, const std::string& out_path);

}  // namespace sb
