#include "cuda_check.hpp"

#include <cstdio>
#include <cstring>
#include <string>

#include "core/backend.hpp"

#ifndef SB_CUDA_SOURCE_DIR
#define SB_CUDA_SOURCE_DIR ""
#endif

namespace sb {
namespace gpu {

const char* source_relative(const char* file) {
  const char* root = SB_CUDA_SOURCE_DIR;
  size_t len = std::strlen(root);
  if (len > 0 && std::strncmp(file, root, len) == 0) {
    file += len;
    while (*file == '/') ++file;
  }
  return file;
}

namespace {
std::string describe(cudaError_t error, const char* what, const char* file, int line) {
  // cudaGetErrorName/String need no driver and no device.
  std::string out = "CUDA error ";
  out += cudaGetErrorName(error);
  out += " (";
  out += cudaGetErrorString(error);
  out += ") in ";
  out += what;
  out += " at ";
  out += source_relative(file);
  out += ":" + std::to_string(line);
  return out;
}
}  // namespace

void throw_cuda_error(cudaError_t error, const char* what, const char* file, int line) {
  // Clear the runtime's last-error state (for errors that are not sticky), so that a later launch
  // check does not report this error again.
  (void)cudaGetLastError();
  throw BackendError(describe(error, what, file, line));
}

void check_launch(cudaError_t error, const char* kernel, const char* detail, const char* file, int line) {
  if (error == cudaSuccess) return;
  std::string what = std::string("launch of ") + kernel + "<<<...>>> (" + detail + ")";
  throw_cuda_error(error, what.c_str(), file, line);
}

void warn_cuda(cudaError_t error, const char* what, const char* file, int line) noexcept {
  if (error == cudaSuccess) return;
  (void)cudaGetLastError();
  std::fprintf(stderr, "springbench: warning: %s\n", describe(error, what, file, line).c_str());
}

}  // namespace gpu
}  // namespace sb
