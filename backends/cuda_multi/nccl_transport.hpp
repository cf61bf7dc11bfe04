// cuda_multi's halo rows through NCCL: one rank per slab, each slab on a GPU of its own. Within one
// process every rank is held here (ncclCommInitAll); with one process per GPU each process holds
// its rank (ncclCommInitRank, the unique id handed over by a file or made from NCCL_COMM_ID:
// nccl_id_file.hpp).
//
// NCCL is loaded at run time (nccl_library.hpp); where it cannot be, nccl_problem() says why, and
// a transport made anyway throws that reason.
//
// NVLink multicast (NVLS) stays off: NCCL_NVLS_ENABLE=0 is set in the process's environment before
// NCCL starts, unless the user has set it; nothing here asks for multicast memory.
#pragma once

#include <nccl.h>

#include <memory>
#include <string>
#include <vector>

#include "device_slabs.hpp"
#include "nccl_id_file.hpp"

namespace sb {
namespace gpu {

// NCCL's all-reduce bus bandwidth over the ranks, as nccl-tests reports it: an in-place float sum
// of `bytes` per rank, bus bandwidth = bytes / time x 2 (ranks - 1) / ranks, time the median of
// the repetitions' longest rank.
struct AllReduceBandwidth {
  bool measured = false;
  std::string why_not;
  double busbw_gbs = 0;
  size_t bytes = 0;
  int repetitions = 0;
};

class NcclHaloTransport final : public DeviceHaloTransport {
 public:
  // Every slab held here, each on its own GPU: ncclCommInitAll.
  NcclHaloTransport(const SlabLayout& l, std::vector<DeviceSlab*> slabs);
  // One slab held here, rank `who.rank` of `who.ranks`: ncclCommInitRank with the id from `id_file`,
  // or from NCCL_COMM_ID where `id_file` is "env".
  NcclHaloTransport(const SlabLayout& l, DeviceSlab* slab, const ProcessRank& who, const std::string& id_file);
  ~NcclHaloTransport() override;
  const char* name() const override { return "nccl"; }
  std::string description() const override;

  AllReduceBandwidth measure_allreduce();
  // Every rank's `bytes` from `mine` into `all` (ranks x bytes, in rank order) on each held slab's
  // compute stream; one held slab only (one process per GPU). Asynchronous.
  void all_gather(const void* mine, void* all, size_t bytes);

 private:
  void enqueue(const SlabArrays* arrays) override;
  std::vector<ncclComm_t> comms_;  // one per held slab
  std::string init_;               // how the communicators were made
};

// "" where libnccl.so.2 is loaded with every function used here, else the one-line reason
// ("NCCL is not available: cannot load libnccl.so.2: <dlerror>").
std::string nccl_problem();

// NCCL's version ("2.28.9", or "not loaded: <why>"), and NCCL_NVLS_ENABLE and NCCL_COMM_ID as this
// process has them.
std::string nccl_version_text();
std::string nccl_nvls_setting();
std::string nccl_comm_id_text();

}  // namespace gpu
}  // namespace sb
