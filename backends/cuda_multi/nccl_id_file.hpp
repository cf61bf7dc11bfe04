// cuda_multi with one process per GPU (--nccl-id-file, e.g. one srun task per GPU): which rank this
// process is, and how rank 0 hands NCCL's unique id to the others: through a file that every rank
// can read (a shared file system across hosts, any directory on one host), or through the
// environment (--nccl-id-file env: NCCL_COMM_ID names rank 0's address, from which every rank's
// NCCL makes the same id). Needs no CUDA and no NCCL, so that it is tested everywhere.
//
// The file holds one line, "springbench-nccl-id 1 <key> <id in hex>". The key names the job (its
// Slurm job and step, or SPRINGBENCH_NCCL_KEY), so that a rank never takes the id of an earlier job
// left in the file: it waits for the line with its own key. Rank 0 writes a new file beside it and
// renames it into place, so a reader sees a whole line or none; it replaces a file of this format
// only, never another file.
#pragma once

#include <string>
#include <vector>

namespace sb {
namespace gpu {

struct ProcessRank {
  int rank = 0;
  int ranks = 1;
  int local_rank = 0;  // among the ranks of this host: which of its GPUs it takes
  std::string key;     // the job's name in the id file ("" when the environment names none)
};

// From SPRINGBENCH_NCCL_RANK, _RANKS, _LOCAL_RANK and _KEY, or else srun's SLURM_PROCID,
// SLURM_NTASKS, SLURM_LOCALID and SLURM_JOB_ID.SLURM_STEP_ID. Throws std::runtime_error (one line)
// when the rank or the number of ranks is missing or malformed.
ProcessRank process_rank_from_environment();

// Rank 0: writes `id` for `key` to `path`. Throws std::runtime_error (one line) when `path` holds
// something other than an id file, or cannot be written.
void publish_nccl_id(const std::string& path, const std::string& key, const std::vector<unsigned char>& id);

// The other ranks: waits up to timeout_s for `path` to hold the id of `key` (`bytes` long) and
// returns it. Throws std::runtime_error (one line) on a timeout or a line of this key that is
// malformed.
std::vector<unsigned char> wait_for_nccl_id(const std::string& path, const std::string& key, size_t bytes,
                                            double timeout_s);

// Rank 0, once every rank has joined: removes the id file if it still holds `key`'s line.
void remove_nccl_id(const std::string& path, const std::string& key);

// The value of --nccl-id-file that takes the id from the environment instead of a file.
constexpr const char* kNcclIdFromEnvironment = "env";
inline bool nccl_id_from_environment(const std::string& option) { return option == kNcclIdFromEnvironment; }

// "" when NCCL_COMM_ID names an address NCCL can bootstrap from (<host>:<port>, or [<ipv6>]:<port>),
// else why not (one line).
std::string nccl_comm_id_problem();

}  // namespace gpu
}  // namespace sb
