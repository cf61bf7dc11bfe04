// springbench merge: several sweep files (the shards of a Slurm array, sweeps from several
// machines) into one new file that the report reads as it reads one sweep.
#pragma once

#include <string>
#include <vector>

namespace sb {

struct MergePlan {
  std::string out_path;             // must not exist
  std::vector<std::string> inputs;  // read only
  int expect_shards = 0;            // --shards N: the inputs are the N shards of one plan
  std::vector<int> absent_shards;   // with expect_shards: shards known to be left out (run --gpus's failed ones)
  std::string command_line;
  bool quiet = false;
};

// Checks every input (readable, no run in two of them unless identical, with --shards every
// shard there and complete) before it writes anything, then writes OUT under a temporary name in
// OUT's folder and links it into place. Throws UsageError (exit 2) for a problem with the inputs
// or OUT, std::runtime_error (exit 1) when writing fails; OUT then does not exist.
int run_merge(const MergePlan& plan);

}  // namespace sb
