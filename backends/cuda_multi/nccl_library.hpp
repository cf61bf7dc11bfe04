// NCCL, loaded at run time: dlopen("libnccl.so.2") and the functions cuda_multi calls, resolved
// once. Nothing links libnccl, so every springbench program starts on a host without NCCL (only
// cuda_multi's NCCL transport then refuses, with the reason), and the package does not bundle it:
// the host's own NCCL is used. nccl.h gives the types and constants at build time.
#pragma once

#include <nccl.h>

#include <string>
#include <vector>

namespace sb {
namespace gpu {

// The functions cuda_multi calls, each named as in nccl.h without the "nccl" prefix: listed once
// here, for the table below and for the loader that fills it.
#define SB_NCCL_FUNCTIONS(X) \
  X(AllGather)               \
  X(AllReduce)               \
  X(CommDestroy)             \
  X(CommInitAll)             \
  X(CommInitRank)            \
  X(GetErrorString)          \
  X(GetLastError)            \
  X(GetUniqueId)             \
  X(GetVersion)              \
  X(GroupEnd)                \
  X(GroupStart)              \
  X(Recv)                    \
  X(Send)

struct NcclApi {
#define SB_NCCL_FIELD(name) decltype(&::nccl##name) name = nullptr;
  SB_NCCL_FUNCTIONS(SB_NCCL_FIELD)
#undef SB_NCCL_FIELD
};

// One load: the first of `names` that dlopen opens and that has every function. Never throws;
// where none does, loaded() is false and why_not() says, in one line, each name tried and
// dlerror()'s text. The library stays loaded for the life of the process.
class NcclLibrary {
 public:
  explicit NcclLibrary(const std::vector<std::string>& names);
  NcclLibrary(const NcclLibrary&) = delete;
  NcclLibrary& operator=(const NcclLibrary&) = delete;

  bool loaded() const { return loaded_; }
  const std::string& why_not() const { return why_not_; }
  const std::string& path() const { return path_; }  // the name that loaded
  const NcclApi& api() const { return api_; }        // every pointer set where loaded()

 private:
  bool loaded_ = false;
  std::string why_not_, path_;
  NcclApi api_;
};

// What the process loads: the soname libnccl.so.2 (found as the dynamic loader finds libraries:
// LD_LIBRARY_PATH, the cache, the system's paths), then, where the build found NCCL's library,
// libnccl.so.2 in that folder (for an NCCL in $NCCL_HOME that the loader does not search).
std::vector<std::string> default_nccl_names();

// The process's NCCL, loaded on the first call (thread-safe) from default_nccl_names().
const NcclLibrary& nccl_library();

}  // namespace gpu
}  // namespace sb
