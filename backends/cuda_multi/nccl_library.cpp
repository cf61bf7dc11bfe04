#include "nccl_library.hpp"

#include <dlfcn.h>

namespace sb {
namespace gpu {
namespace {

std::string dl_error() {
  const char* e = dlerror();
  std::string m = e ? e : "unknown error";
  for (char& c : m)
    if (c == '\n') c = ' ';
  return m;
}

// Each function from `handle`, or "" on success, else what is missing.
template <typename F> std::string resolve(void* handle, const char* symbol, F& out) {
  (void)dlerror();
  void* p = dlsym(handle, symbol);
  if (!p) return std::string("it has no ") + symbol + " (" + dl_error() + ")";
  out = reinterpret_cast<F>(p);
  return "";
}

std::string resolve_all(void* h, NcclApi& a) {
  std::string why;
  auto one = [&](const char* symbol, auto& out) {
    if (why.empty()) why = resolve(h, symbol, out);
  };
#define SB_NCCL_RESOLVE(name) one("nccl" #name, a.name);
  SB_NCCL_FUNCTIONS(SB_NCCL_RESOLVE)
#undef SB_NCCL_RESOLVE
  return why;
}

}  // namespace

NcclLibrary::NcclLibrary(const std::vector<std::string>& names) {
  for (const std::string& name : names) {
    if (!why_not_.empty()) why_not_ += "; ";
    void* h = dlopen(name.c_str(), RTLD_NOW | RTLD_LOCAL);
    if (!h) {
      why_not_ += "cannot load " + name + ": " + dl_error();
      continue;
    }
    NcclApi api;
    if (std::string missing = resolve_all(h, api); !missing.empty()) {
      why_not_ += "cannot use " + name + ": " + missing;
      dlclose(h);
      continue;
    }
    api_ = api;  // the handle is kept: NCCL stays loaded until the process exits
    path_ = name;
    loaded_ = true;
    why_not_.clear();
    return;
  }
  if (why_not_.empty()) why_not_ = "no library name to load NCCL from";
}

std::vector<std::string> default_nccl_names() {
  std::vector<std::string> names = {"libnccl.so.2"};
#ifdef SPRINGBENCH_NCCL_BUILD_DIR
  names.push_back(SPRINGBENCH_NCCL_BUILD_DIR "/libnccl.so.2");
#endif
  return names;
}

const NcclLibrary& nccl_library() {
  static const NcclLibrary library(default_nccl_names());  // initialised once, thread-safe
  return library;
}

}  // namespace gpu
}  // namespace sb
