// springbench agree: every backend x integrator against the float64 build of the CPU model and
// against cpu_naive, frame by frame, with bounds derived from float32 rounding (docs/user-guide.md
// "Agreement").
//
// springbench study order|stability: each integrator's order of accuracy on the real scenario,
// and the largest stable time step.
#pragma once

#include <string>
#include <vector>

#include "core/backend.hpp"
#include "core/scenario.hpp"

namespace sb {

struct AgreePlan {
  Scenario scenario;
  std::vector<const BackendEntry*> backends;
  std::vector<Integrator> integrators;
  std::vector<int> grids;
  int frames = 50;      // the short horizon: every backend must stay within its bound
  int long_frames = 0;  // a longer horizon, reported (growth of the deviation), not enforced
  double margin = 10;   // the bound is margin x the deviation float32 rounding produces
  int seeds = 3;        // Monte Carlo runs of the rounding model
  BackendOptions options;
  std::string out_path;  // HDF5 file of the per-frame deviations ("" for none)
  bool quiet = false;
  std::string command_line;
};

// Prints one line per backend x integrator x grid and the first mismatches; returns the exit
// status: 0 when every backend stays within its bound over the short horizon, 1 otherwise.
int run_agree(const AgreePlan& plan);

struct StudyPlan {
  std::string kind;  // "order" or "stability"
  Scenario scenario;
  std::vector<Integrator> integrators;
  std::vector<int> grids;
  std::string out_dir;  // CSV files and a markdown summary go here ("" for stdout only)
  int threads = 0;
  bool quiet = false;
  std::string command_line;
};

int run_study(const StudyPlan& plan);

}  // namespace sb
