// springbench run --gpus: the shards of a sweep's plan at the same time, one process per GPU,
// merged into one file.
#pragma once

#include <string>
#include <vector>

namespace sb {

// --gpus N|all: the CUDA_VISIBLE_DEVICES value that holds a process to each GPU to use, in order:
// the first N (or all) of the CUDA devices this process sees, each named as this process's own
// CUDA_VISIBLE_DEVICES names it where that is set, else by its index. SPRINGBENCH_TEST_GPUS=G, a
// test hook, pretends that G devices are visible (0..G-1) without asking CUDA. Throws UsageError
// for a value that is not a count or "all", for more GPUs than are visible, and where none is.
std::vector<std::string> select_gpus(const std::string& value);

struct GpuSweep {
  std::vector<std::string> devices;   // select_gpus: one shard per GPU (fewer when the plan has fewer runs)
  std::string program;                // argv[0], for the commands it runs and prints
  std::vector<std::string> run_args;  // run's options as given, less --gpus and --out
  bool backend_given = false;         // --backend in run_args (else the plan's backends are named to the shards)
  bool render_given = false;          // --render in run_args
  std::string out_path;               // a new file
  bool quiet = false;
  std::string command_line;
};

// Plans the sweep in a child process (springbench plan, which refuses what run would refuse),
// then runs shard K of S as `springbench run --shard K/S` in a child held to GPU K by
// CUDA_VISIBLE_DEVICES and to its own block of CPU cores, all at once, with their progress on
// stderr. The shards' files and logs are in a new folder beside out_path. The shards that hold
// all their runs are merged into out_path (springbench merge --shards S), and their files
// removed; a shard that failed, was killed or was interrupted is named, and its file and log are
// kept, with the command that runs it into out_path. SIGINT and SIGTERM are passed on to the
// shards. Returns the exit status: 0, 1 (a shard or a run failed, or the merge), 2 (a usage error,
// before anything is written) or 130 (interrupted).
int run_gpu_sweep(const GpuSweep& sweep);

}  // namespace sb
