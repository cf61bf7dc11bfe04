// plain_kernel: what the simplest layout of one explicit-Euler pass reaches on a card, to set
// cuda_march's per-pass times beside.
//
// One thread per node of an N x N grid, float4 position and velocity in and out (w: the mass, or
// -1 for a pinned node), the twelve springs of springbench's grid (structural, shear and bend),
// each computed from both of its ends, gravity and global damping; no ground contact and no
// scripted drag, so it does less than any springbench backend. The time per pass is the median
// over repeats of CUDA-event-timed batches of passes (ping-pong buffers), beside the
// device-to-device copy bandwidth of 256 MiB buffers measured between them; the share of copy counts
// the pass's 64 bytes per node (both float4s read once and written once).
//
//   nvcc -O3 -arch=sm_90 -fmad=false -o plain_kernel_exact tools/plain_kernel.cu     (IEEE division, sqrt)
//   nvcc -O3 -arch=sm_90 --use_fast_math -o plain_kernel_fast tools/plain_kernel.cu
//   ./plain_kernel_exact [N=2048] [PASSES=100] [REPEATS=9]
#include <cuda_runtime.h>

#include <algorithm>
#include <cstdio>
#include <cmath>
#include <cstdlib>
#include <vector>

#include "cuda_check.hpp"

struct Params {
  int n;
  float ks[3], kd[3], rest[12];
  float gx, gy, gz, damping, h;
};

// Neighbour k's offset: structural (+x, -x, +y, -y), shear (diagonals), bend (two steps), as in
// core/physics.hpp. The host's table is copied into the kernel's at start-up.
constexpr int kOffsetX[12] = {1, -1, 0, 0, 1, -1, 1, -1, 2, -2, 0, 0};
constexpr int kOffsetY[12] = {0, 0, 1, -1, 1, -1, -1, 1, 0, 0, 2, -2};
__constant__ int kDx[12], kDy[12];

__global__ void plain_pass(const float4* __restrict__ x, const float4* __restrict__ v, float4* __restrict__ xo,
                           float4* __restrict__ vo, Params p) {
  const int ix = blockIdx.x * blockDim.x + threadIdx.x, iy = blockIdx.y * blockDim.y + threadIdx.y;
  if (ix >= p.n || iy >= p.n) return;
  const int i = iy * p.n + ix;
  const float4 xi = x[i], vi = v[i];
  if (xi.w < 0.f) {  // pinned: stays where it is
    xo[i] = xi;
    vo[i] = make_float4(0.f, 0.f, 0.f, xi.w);
    return;
  }
  float fx = p.gx * xi.w - vi.x * p.damping, fy = p.gy * xi.w - vi.y * p.damping, fz = p.gz * xi.w - vi.z * p.damping;
#pragma unroll
  for (int k = 0; k < 12; ++k) {
    const int jx = ix + kDx[k], jy = iy + kDy[k];
    if (jx < 0 || jy < 0 || jx >= p.n || jy >= p.n) continue;
    const float4 xj = x[jy * p.n + jx], vj = v[jy * p.n + jx];
    const float dx = xi.x - xj.x, dy = xi.y - xj.y, dz = xi.z - xj.z;
    const float len2 = dx * dx + dy * dy + dz * dz;
    if (!(len2 > 0.f)) continue;
    const float len = sqrtf(len2), inv_len = 1.f / len;
    const float ux = vi.x - vj.x, uy = vi.y - vj.y, uz = vi.z - vj.z;
    const float m = p.ks[k / 4] * (len - p.rest[k]) + p.kd[k / 4] * ((ux * dx + uy * dy + uz * dz) * inv_len);
    const float s = -(m * inv_len);
    fx += dx * s, fy += dy * s, fz += dz * s;
  }
  const float inv_m = 1.f / xi.w;
  xo[i] = make_float4(xi.x + p.h * vi.x, xi.y + p.h * vi.y, xi.z + p.h * vi.z, xi.w);
  vo[i] = make_float4(vi.x + p.h * fx * inv_m, vi.y + p.h * fy * inv_m, vi.z + p.h * fz * inv_m, xi.w);
}

// --use_fast_math flushes denormal results to zero; an exact build keeps them.
__global__ void flushes_denormals(float a, float b, int* out) { *out = (a * b) == 0.f; }

static float median(std::vector<float> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

int main(int argc, char** argv) {
  const int n = argc > 1 ? std::atoi(argv[1]) : 2048, passes = argc > 2 ? std::atoi(argv[2]) : 100,
            repeats = argc > 3 ? std::atoi(argv[3]) : 9;
  if (n < 4 || passes < 1 || repeats < 1) {
    std::fprintf(stderr, "usage: plain_kernel [N>=4] [PASSES>=1] [REPEATS>=1]\n");
    return 2;
  }
  const size_t nodes = size_t(n) * n, bytes = nodes * sizeof(float4);
  const float spacing = 1.f / float(n - 1);
  Params p{};
  p.n = n;
  const float ks[3] = {1000.f, 500.f, 200.f}, kd[3] = {1.f, 0.5f, 0.2f};
  for (int s = 0; s < 3; ++s) p.ks[s] = ks[s], p.kd[s] = kd[s];
  for (int k = 0; k < 12; ++k)
    p.rest[k] = spacing * std::sqrt(float(kOffsetX[k] * kOffsetX[k] + kOffsetY[k] * kOffsetY[k]));
  CHECK(cudaMemcpyToSymbol(kDx, kOffsetX, sizeof kOffsetX));
  CHECK(cudaMemcpyToSymbol(kDy, kOffsetY, sizeof kOffsetY));
  p.gx = 0.f, p.gy = -9.81f, p.gz = 0.f, p.damping = 0.01f, p.h = 1e-4f;
  std::vector<float4> hx(nodes), hv(nodes, make_float4(0.f, 0.f, 0.f, 0.f));
  for (int iy = 0; iy < n; ++iy)
    for (int ix = 0; ix < n; ++ix) {
      const float mass = (iy == n - 1 && (ix == 0 || ix == n - 1)) ? -1.f : 1.f;
      hx[size_t(iy) * n + ix] = make_float4(ix * spacing, iy * spacing, 0.f, mass);
      hv[size_t(iy) * n + ix].w = mass;
    }
  // Two pairs of positions and velocities (ping-pong), and the copy's two 256 MiB buffers (far
  // beyond the L2 cache, as springbench measures the copy bandwidth).
  float4* base = nullptr;
  CHECK(cudaMalloc(&base, 4 * bytes));
  float4* buf[4] = {base, base + nodes, base + 2 * nodes, base + 3 * nodes};
  const size_t copy_bytes = size_t(256) << 20;
  char *copy_from = nullptr, *copy_to = nullptr;
  CHECK(cudaMalloc(&copy_from, copy_bytes));
  CHECK(cudaMalloc(&copy_to, copy_bytes));
  CHECK(cudaMemset(copy_from, 1, copy_bytes));
  CHECK(cudaMemcpy(buf[0], hx.data(), bytes, cudaMemcpyHostToDevice));
  CHECK(cudaMemcpy(buf[1], hv.data(), bytes, cudaMemcpyHostToDevice));
  cudaEvent_t start, stop;
  CHECK(cudaEventCreate(&start));
  CHECK(cudaEventCreate(&stop));
  const dim3 block(32, 8), grid((n + 31) / 32, (n + 7) / 8);
  int cur = 0;
  auto run = [&](int count) {
    for (int i = 0; i < count; ++i, cur ^= 1)
      plain_pass<<<grid, block>>>(buf[2 * cur], buf[2 * cur + 1], buf[2 * (cur ^ 1)], buf[2 * (cur ^ 1) + 1], p);
    CHECK(cudaGetLastError());
  };
  run(10);  // warm-up
  std::vector<float> pass_us, copy_gbs;
  for (int r = 0; r < repeats; ++r) {
    float ms = 0.f;
    CHECK(cudaEventRecord(start));
    run(passes);
    CHECK(cudaEventRecord(stop));
    CHECK(cudaEventSynchronize(stop));
    CHECK(cudaEventElapsedTime(&ms, start, stop));
    pass_us.push_back(ms * 1e3f / float(passes));
    CHECK(cudaEventRecord(start));
    CHECK(cudaMemcpyAsync(copy_to, copy_from, copy_bytes, cudaMemcpyDeviceToDevice));
    CHECK(cudaEventRecord(stop));
    CHECK(cudaEventSynchronize(stop));
    CHECK(cudaEventElapsedTime(&ms, start, stop));
    copy_gbs.push_back(float(2.0 * double(copy_bytes) / (double(ms) * 1e-3) / 1e9));
  }
  CHECK(cudaMemcpy(hx.data(), buf[2 * cur], bytes, cudaMemcpyDeviceToHost));
  for (const float4& q : hx)
    if (!std::isfinite(q.x) || !std::isfinite(q.y) || !std::isfinite(q.z)) {
      std::fprintf(stderr, "plain_kernel: the state went non-finite\n");
      return 1;
    }
  cudaFuncAttributes attr{};
  CHECK(cudaFuncGetAttributes(&attr, plain_pass));
  cudaDeviceProp prop{};
  CHECK(cudaGetDeviceProperties(&prop, 0));
  const float us = median(pass_us), copy = median(copy_gbs);
  const double achieved = 64.0 * double(nodes) / (double(us) * 1e-6) / 1e9;
  int* flag = nullptr;
  int ftz = 0;
  CHECK(cudaMalloc(&flag, sizeof(int)));
  flushes_denormals<<<1, 1>>>(1e-30f, 1e-10f, flag);
  CHECK(cudaMemcpy(&ftz, flag, sizeof(int), cudaMemcpyDeviceToHost));
  CHECK(cudaFree(flag));
  const char* math = ftz ? "fast" : "exact";
  std::printf("card,math,n,passes,repeats,registers,pass_us,achieved_gbs,copy_gbs,share_of_copy\n");
  std::printf("%s,%s,%d,%d,%d,%d,%.2f,%.1f,%.1f,%.3f\n", prop.name, math, n, passes, repeats, attr.numRegs, us,
              achieved, copy, achieved / copy);
  CHECK(cudaFree(base));
  CHECK(cudaFree(copy_from));
  CHECK(cudaFree(copy_to));
  return 0;
}
