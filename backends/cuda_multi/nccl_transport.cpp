#include "nccl_transport.hpp"

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <stdexcept>

#include "core/backend.hpp"
#include "nccl_library.hpp"

namespace sb {
namespace gpu {
namespace {

// Before any call into NCCL (which reads its environment once): NVLink multicast off, unless the
// user chose otherwise.
void keep_nvls_off() { setenv("NCCL_NVLS_ENABLE", "0", 0); }

// The process's NCCL (nccl_library.hpp), loaded with NVLink multicast already off; the environment
// is set once, before the first load, not on every call.
const NcclLibrary& loaded_nccl() {
  static const NcclLibrary& library = (keep_nvls_off(), nccl_library());
  return library;
}

// NCCL's functions; a BackendError where libnccl.so.2 could not be loaded.
const NcclApi& nccl() {
  const NcclLibrary& l = loaded_nccl();
  if (!l.loaded()) throw BackendError(nccl_problem());
  return l.api();
}

void check_nccl(ncclResult_t r, const char* what, const char* file, int line) {
  if (r == ncclSuccess) return;
  std::string call = what;  // named as in nccl.h: "nccl().Send(...)" is "ncclSend(...)"
  if (call.rfind("nccl().", 0) == 0) call = "nccl" + call.substr(7);
  std::string m = std::string("NCCL error ") + nccl().GetErrorString(r) + " in " + call + " at " +
                  source_relative(file) + ":" + std::to_string(line);
  const char* detail = nccl().GetLastError(nullptr);
  if (detail && *detail) m += ": " + std::string(detail);
  for (char& c : m)
    if (c == '\n') c = ' ';
  throw BackendError(m);
}
#define SB_NCCL_CHECK(call) check_nccl((call), #call, __FILE__, __LINE__)

// How long a rank waits for rank 0's id file.
constexpr double kIdTimeoutS = 300;

// The calls of one NCCL group, ended whatever happens: the first failure is reported after the
// group has ended, so that no group is left open.
class Group {
 public:
  Group() { SB_NCCL_CHECK(nccl().GroupStart()); }
  void add(ncclResult_t r) {
    if (first_ == ncclSuccess) first_ = r;
  }
  void end(const char* what) {
    const ncclResult_t ended = nccl().GroupEnd();
    open_ = false;
    check_nccl(first_, what, __FILE__, __LINE__);
    check_nccl(ended, what, __FILE__, __LINE__);
  }
  ~Group() {
    if (open_) (void)nccl().GroupEnd();
  }

 private:
  ncclResult_t first_ = ncclSuccess;
  bool open_ = true;
};

}  // namespace

std::string nccl_problem() {
  const NcclLibrary& l = loaded_nccl();
  return l.loaded() ? "" : "NCCL is not available: " + l.why_not();
}

std::string nccl_version_text() {
  if (!loaded_nccl().loaded()) return "not loaded: " + loaded_nccl().why_not();
  int v = 0;
  if (nccl().GetVersion(&v) != ncclSuccess) return "unknown";
  return std::to_string(v / 10000) + "." + std::to_string(v / 100 % 100) + "." + std::to_string(v % 100);
}

std::string nccl_comm_id_text() {
  const char* v = std::getenv("NCCL_COMM_ID");
  return v ? v : "unset";
}

std::string nccl_nvls_setting() {
  const char* v = std::getenv("NCCL_NVLS_ENABLE");
  return v ? v : "unset";
}

NcclHaloTransport::NcclHaloTransport(const SlabLayout& l, std::vector<DeviceSlab*> slabs)
    : DeviceHaloTransport(l, std::move(slabs)) {
  keep_nvls_off();
  std::vector<int> devices;
  for (const DeviceSlab* s : slabs_) devices.push_back(s->device);
  comms_.assign(slabs_.size(), nullptr);
  SB_NCCL_CHECK(nccl().CommInitAll(comms_.data(), static_cast<int>(devices.size()), devices.data()));
  init_ = "ncclCommInitAll: " + std::to_string(devices.size()) + " ranks, one per GPU, in one process";
}

NcclHaloTransport::NcclHaloTransport(const SlabLayout& l, DeviceSlab* slab, const ProcessRank& who,
                                     const std::string& id_file)
    : DeviceHaloTransport(l, {slab}) {
  keep_nvls_off();
  ncclUniqueId id;
  const bool from_env = nccl_id_from_environment(id_file);
  try {
    if (from_env) {
      // NCCL makes the id from NCCL_COMM_ID on every rank, and rank 0's ncclCommInitRank listens
      // at that address: no file, nothing handed over.
      SB_NCCL_CHECK(nccl().GetUniqueId(&id));
    } else if (who.rank == 0) {
      SB_NCCL_CHECK(nccl().GetUniqueId(&id));
      const unsigned char* bytes = reinterpret_cast<const unsigned char*>(&id);
      publish_nccl_id(id_file, who.key, std::vector<unsigned char>(bytes, bytes + sizeof id));
    } else {
      const std::vector<unsigned char> bytes = wait_for_nccl_id(id_file, who.key, sizeof id, kIdTimeoutS);
      std::memcpy(&id, bytes.data(), sizeof id);
    }
  } catch (const std::runtime_error& e) {
    if (dynamic_cast<const BackendError*>(&e)) throw;
    throw BackendError(e.what());
  }
  use_device(slab->device);
  comms_.assign(1, nullptr);
  SB_NCCL_CHECK(nccl().CommInitRank(&comms_[0], who.ranks, id, who.rank));
  // Every rank has joined (the call is collective): nobody reads the file any more.
  if (who.rank == 0 && !from_env) remove_nccl_id(id_file, who.key);
  init_ = "ncclCommInitRank: rank " + std::to_string(who.rank) + " of " + std::to_string(who.ranks) +
          ", one process per GPU, the unique id " +
          (from_env ? "from NCCL_COMM_ID=" + nccl_comm_id_text() : "through " + id_file);
}

NcclHaloTransport::~NcclHaloTransport() {
  for (size_t k = 0; k < comms_.size(); ++k) {
    if (!comms_[k]) continue;
    if (cudaSetDevice(slabs_[k]->device) != cudaSuccess) (void)cudaGetLastError();
    if (nccl().CommDestroy(comms_[k]) != ncclSuccess)
      std::fprintf(stderr, "springbench: warning: ncclCommDestroy failed: %s\n", nccl().GetLastError(comms_[k]));
  }
}

std::string NcclHaloTransport::description() const {
  return "NCCL " + nccl_version_text() + " (" + init_ +
         "): ncclSend/ncclRecv of each boundary's 2 rows of positions and velocities, one group per pass on each "
         "slab's exchange stream";
}

void NcclHaloTransport::enqueue(const SlabArrays* arrays) {
  const size_t floats = halo_nodes(l_) * 4;
  Group group;
  for (size_t k = 0; k < slabs_.size(); ++k) {
    const int s = slabs_[k]->slab;
    cudaStream_t stream = slabs_[k]->exchange->get();
    HaloMove moves[2];
    const int count = moves_into(l_, s, moves);
    // With each neighbour: its rows into this slab's halo, then this slab's rows to it, positions
    // before velocities on both sides, so that the sends and receives of a pair of ranks match.
    for (int i = 0; i < count; ++i) {
      const int peer = moves[i].from;
      const size_t halo = moves[i].target, sent = halo_move(l_, s, peer).source;
      group.add(nccl().Recv(arrays[k].pos + halo, floats, ncclFloat, peer, comms_[k], stream));
      group.add(nccl().Recv(arrays[k].vel + halo, floats, ncclFloat, peer, comms_[k], stream));
      group.add(nccl().Send(arrays[k].pos + sent, floats, ncclFloat, peer, comms_[k], stream));
      group.add(nccl().Send(arrays[k].vel + sent, floats, ncclFloat, peer, comms_[k], stream));
    }
  }
  group.end("ncclSend/ncclRecv of the halo rows");
}

void NcclHaloTransport::all_gather(const void* mine, void* all, size_t bytes) {
  if (slabs_.size() != 1) throw BackendError("NcclHaloTransport::all_gather: one held slab only");
  use_device(slabs_[0]->device);
  SB_NCCL_CHECK(nccl().AllGather(mine, all, bytes, ncclUint8, comms_[0], slabs_[0]->compute->get()));
}

AllReduceBandwidth NcclHaloTransport::measure_allreduce() {
  AllReduceBandwidth r;
  if (l_.slabs < 2) {
    r.why_not = "not measured: one rank";
    return r;
  }
  // The same size on every rank (a collective of different sizes would not match): 64 MiB, beyond
  // the GPUs' caches and large enough for NCCL's bandwidth-bound algorithms.
  r.bytes = size_t(64) << 20;
  const size_t floats = r.bytes / sizeof(float);
  const int warmup = 3, reps = 20;
  std::vector<DeviceBuffer> buffers;
  std::vector<std::unique_ptr<Event>> starts, stops;
  try {
    for (DeviceSlab* s : slabs_) {
      use_device(s->device);
      buffers.emplace_back(r.bytes);
      SB_CUDA_CHECK(cudaMemset(buffers.back().get(), 0, r.bytes));
      starts.push_back(std::make_unique<Event>());
      stops.push_back(std::make_unique<Event>());
    }
    auto all_reduce = [&] {
      Group group;
      for (size_t k = 0; k < slabs_.size(); ++k)
        group.add(nccl().AllReduce(buffers[k].get(), buffers[k].get(), floats, ncclFloat, ncclSum, comms_[k],
                                   slabs_[k]->exchange->get()));
      group.end("ncclAllReduce");
    };
    for (int i = 0; i < warmup; ++i) all_reduce();
    std::vector<double> ms;
    for (int i = 0; i < reps; ++i) {
      for (size_t k = 0; k < slabs_.size(); ++k) {
        use_device(slabs_[k]->device);
        SB_CUDA_CHECK(cudaEventRecord(starts[k]->get(), slabs_[k]->exchange->get()));
      }
      all_reduce();
      double longest = 0;
      for (size_t k = 0; k < slabs_.size(); ++k) {
        use_device(slabs_[k]->device);
        SB_CUDA_CHECK(cudaEventRecord(stops[k]->get(), slabs_[k]->exchange->get()));
        longest = std::max(longest, elapsed_ms(*starts[k], *stops[k]));
      }
      ms.push_back(longest);
    }
    std::sort(ms.begin(), ms.end());
    const double t = ms[ms.size() / 2] * 1e-3;
    const double ranks = l_.slabs;
    if (t > 0) {
      r.measured = true;
      r.busbw_gbs = double(r.bytes) / t * 2 * (ranks - 1) / ranks / 1e9;
      r.repetitions = reps;
    } else {
      r.why_not = "not measured: the all-reduces took no measurable time";
    }
  } catch (const BackendError& e) {
    r.measured = false;
    r.why_not = std::string("not measured: ") + e.what();
  }
  // Each GPU's buffer and events released with that GPU current.
  for (size_t k = 0; k < slabs_.size(); ++k) {
    if (cudaSetDevice(slabs_[k]->device) != cudaSuccess) (void)cudaGetLastError();
    if (k < buffers.size()) buffers[k].reset();
    if (k < starts.size()) starts[k].reset();
    if (k < stops.size()) stops[k].reset();
  }
  return r;
}

}  // namespace gpu
}  // namespace sb
