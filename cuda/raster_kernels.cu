// The CUDA rasteriser's kernels (cuda/raster.hpp). Compiled with -fmad=false, so that the
// projection rounds as core/raster.hpp's host emulation does.
#include "kernel_launch.hpp"
#include "raster.hpp"

namespace sb {
namespace gpu {
namespace {

constexpr int kRasterBlock = 256;

__global__ void raster_project_kernel(const float4* __restrict__ positions, int nodes, RasterView view,
                                      unsigned long long* __restrict__ raster) {
  const int index = blockIdx.x * blockDim.x + threadIdx.x;
  if (index >= nodes) return;
  const float4 p = positions[index];
  std::uint32_t pixel = 0;
  unsigned long long value = 0;
  // raster_offer compares the depths before it pays for the colour, which would otherwise be most
  // of this kernel's work; the atomic only for a point that may win.
  if (raster_offer(view, p.x, p.y, p.z, p.w, index, raster, &pixel, &value)) atomicMin(&raster[pixel], value);
}

__global__ void raster_resolve_kernel(unsigned long long* __restrict__ raster, std::uint32_t* __restrict__ image,
                                      int pixels, RasterView view) {
  const int pixel = blockIdx.x * blockDim.x + threadIdx.x;
  if (pixel >= pixels) return;
  image[pixel] = raster_resolved(view, raster[pixel]);
  raster[pixel] = kRasterEmpty;
}

unsigned blocks_for(long long items) { return static_cast<unsigned>((items + kRasterBlock - 1) / kRasterBlock); }

}  // namespace

void launch_cuda_raster(const void* positions, int n, const RasterView& view, unsigned long long* raster,
                        std::uint32_t* image, cudaStream_t stream) {
  const int nodes = n * n, pixels = view.width * view.height;
  SB_LAUNCH_KERNEL("raster_project_kernel", "--renderer cuda", raster_project_kernel, dim3(blocks_for(nodes)),
                   dim3(kRasterBlock), 0, stream, false, static_cast<const float4*>(positions), nodes, view, raster);
  SB_LAUNCH_KERNEL("raster_resolve_kernel", "--renderer cuda", raster_resolve_kernel, dim3(blocks_for(pixels)),
                   dim3(kRasterBlock), 0, stream, false, raster, image, pixels, view);
}

void load_cuda_raster() {
  cudaFuncAttributes a{};
  SB_CUDA_CHECK(cudaFuncGetAttributes(&a, raster_project_kernel));
  SB_CUDA_CHECK(cudaFuncGetAttributes(&a, raster_resolve_kernel));
}

}  // namespace gpu
}  // namespace sb
