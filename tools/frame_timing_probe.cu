// frame_timing_probe: why host work between frames changes a CUDA frame's event-timed duration.
//
// A frame shaped like springbench's CUDA frames (a small pinned upload, then PASSES passes of a
// memory-bound stencil over an N x N grid of float4 positions and velocities, replayed as one
// CUDA graph) is timed three ways while the host does different work between frames:
//   events   cudaEventRecord before cudaGraphLaunch and after it, on an idle stream (as the
//            backends do): the start event can fire before the host has handed the graph over;
//   graph    the two events recorded as nodes inside the graph (cudaEventRecordExternal);
//   gated    the stream first runs a kernel that spins until the host has enqueued the start
//            event, the graph and the stop event, then releases it: nothing the host does
//            after the release can fall inside the interval.
// Beside each, the kernels' own span (first block's start to last block's end, %globaltimer)
// and the SM clock during the first pass (clock64 ticks over %globaltimer nanoseconds).
//
// Between frames: none; sleep (the host idles as long as a 2048^2 host diagnostic takes);
// touch (the host reads and writes a buffer as large as a host diagnostic's state);
// pageable (a full download of positions and velocities into new pageable vectors, as
// springbench's CUDA download does); pinned (the same download into pinned buffers).
//
//   nvcc -O2 -arch=sm_90 -o frame_timing_probe tools/frame_timing_probe.cu
//   ./frame_timing_probe [N=2048] [FRAMES=40] [PASSES=1]
#include <cuda_runtime.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <thread>
#include <vector>

#include "cuda_check.hpp"

__device__ unsigned long long globaltimer() {
  unsigned long long t;
  asm volatile("mov.u64 %0, %%globaltimer;" : "=l"(t));
  return t;
}

struct Span {
  unsigned long long first_start, last_end;
  long long clock_ticks;
  unsigned long long clock_ns;
};

// One pass: every node reads itself and its four neighbours, writes a new position and velocity.
__global__ void pass_kernel(const float4* __restrict__ pos, const float4* __restrict__ vel,
                            float4* __restrict__ pos_out, float4* __restrict__ vel_out, int n,
                            const float* __restrict__ drag, Span* span, int first_pass) {
  unsigned long long t0 = globaltimer();
  long long c0 = clock64();
  int x = blockIdx.x * blockDim.x + threadIdx.x, y = blockIdx.y * blockDim.y + threadIdx.y;
  if (x < n && y < n) {
    int i = y * n + x;
    float4 p = pos[i], v = vel[i];
    float4 f = make_float4(0, -9.81f * drag[0], 0, 0);
    const int dx[4] = {1, -1, 0, 0}, dy[4] = {0, 0, 1, -1};
    for (int k = 0; k < 4; ++k) {
      int jx = x + dx[k], jy = y + dy[k];
      if (jx < 0 || jy < 0 || jx >= n || jy >= n) continue;
      float4 q = pos[jy * n + jx];
      float ex = q.x - p.x, ey = q.y - p.y, ez = q.z - p.z;
      float len = sqrtf(ex * ex + ey * ey + ez * ez) + 1e-6f;
      float s = 10.0f * (len - 0.01f) / len;
      f.x += s * ex;
      f.y += s * ey;
      f.z += s * ez;
    }
    const float h = 1e-4f;
    v.x += h * f.x;
    v.y += h * f.y;
    v.z += h * f.z;
    p.x += h * v.x;
    p.y += h * v.y;
    p.z += h * v.z;
    pos_out[i] = p;
    vel_out[i] = v;
  }
  __syncthreads();
  if (threadIdx.x == 0 && threadIdx.y == 0) {
    unsigned long long t1 = globaltimer();
    atomicMin(&span->first_start, t0);
    atomicMax(&span->last_end, t1);
    if (first_pass && blockIdx.x == 0 && blockIdx.y == 0) {
      span->clock_ticks = clock64() - c0;
      span->clock_ns = t1 - t0;
    }
  }
}

__global__ void gate_kernel(volatile int* flag) {
  while (*flag == 0) {}
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0 : v[v.size() / 2];
}

int main(int argc, char** argv) {
  const int n = argc > 1 ? std::atoi(argv[1]) : 2048;
  const int frames = argc > 2 ? std::atoi(argv[2]) : 40;
  const int passes = argc > 3 ? std::atoi(argv[3]) : 1;
  const size_t nodes = size_t(n) * n, bytes = nodes * sizeof(float4);
  cudaDeviceProp prop;
  CHECK(cudaGetDeviceProperties(&prop, 0));
  std::printf("frame_timing_probe: %s, N=%d, %d frames, %d passes per frame\n", prop.name, n, frames, passes);

  float4 *pos[2], *vel[2];
  for (int b = 0; b < 2; ++b) {
    CHECK(cudaMalloc(&pos[b], bytes));
    CHECK(cudaMalloc(&vel[b], bytes));
    CHECK(cudaMemset(pos[b], 0, bytes));
    CHECK(cudaMemset(vel[b], 0, bytes));
  }
  float *drag_host, *drag_dev;
  CHECK(cudaMallocHost(&drag_host, 64));
  CHECK(cudaMalloc(&drag_dev, 64));
  Span* span;  // device memory, read back after each frame and reset before the next
  CHECK(cudaMalloc(&span, sizeof(Span)));
  Span got{};
  auto reset_span = [&] {
    CHECK(cudaMemset(&span->first_start, 0xFF, sizeof(unsigned long long)));
    CHECK(cudaMemset(&span->last_end, 0, sizeof(unsigned long long)));
  };
  reset_span();
  int* flag;
  CHECK(cudaHostAlloc(&flag, sizeof(int), cudaHostAllocMapped));
  int* flag_dev;
  CHECK(cudaHostGetDevicePointer(&flag_dev, flag, 0));
  float4 *pinned_pos, *pinned_vel;
  CHECK(cudaMallocHost(&pinned_pos, bytes));
  CHECK(cudaMallocHost(&pinned_vel, bytes));
  std::vector<double> scratch(nodes * 9, 1.0);  // a host diagnostic's HostState: 3 dvec3-sized arrays

  cudaStream_t s;
  CHECK(cudaStreamCreateWithFlags(&s, cudaStreamNonBlocking));
  cudaEvent_t start, stop;
  CHECK(cudaEventCreate(&start));
  CHECK(cudaEventCreate(&stop));
  dim3 block(8, 8), grid((n + 7) / 8, (n + 7) / 8);

  auto enqueue_work = [&](int parity) {
    CHECK(cudaMemcpyAsync(drag_dev, drag_host, 64, cudaMemcpyHostToDevice, s));
    for (int p = 0; p < passes; ++p) {
      int a = (parity + p) & 1;
      pass_kernel<<<grid, block, 0, s>>>(pos[a], vel[a], pos[a ^ 1], vel[a ^ 1], n, drag_dev, span, p == 0);
      CHECK(cudaGetLastError());
    }
  };
  // graphs[timer_in_graph][parity]
  cudaGraphExec_t graphs[2][2];
  for (int in_graph = 0; in_graph < 2; ++in_graph)
    for (int parity = 0; parity < 2; ++parity) {
      cudaGraph_t g;
      CHECK(cudaStreamBeginCapture(s, cudaStreamCaptureModeThreadLocal));
      if (in_graph) CHECK(cudaEventRecordWithFlags(start, s, cudaEventRecordExternal));
      enqueue_work(parity);
      if (in_graph) CHECK(cudaEventRecordWithFlags(stop, s, cudaEventRecordExternal));
      CHECK(cudaStreamEndCapture(s, &g));
      CHECK(cudaGraphInstantiate(&graphs[in_graph][parity], g, 0));
      CHECK(cudaGraphDestroy(g));
    }

  const char* timers[] = {"events", "graph", "gated"};
  const char* betweens[] = {"none", "sleep", "touch", "pageable", "pinned"};
  std::printf("\n%-9s %-7s %10s %10s %10s %8s\n", "between", "timer", "event_ms", "span_ms", "event-span", "sm_mhz");
  for (const char* between : betweens)
    for (int timer = 0; timer < 3; ++timer) {
      std::vector<double> ev, sp, mhz;
      int parity = 0;
      for (int f = 0; f < frames + 5; ++f) {
        // Host work between frames.
        if (!std::strcmp(between, "sleep")) std::this_thread::sleep_for(std::chrono::milliseconds(40));
        if (!std::strcmp(between, "touch"))
          for (size_t i = 0; i < scratch.size(); i += 8) scratch[i] = scratch[i] * 0.5 + 1.0;
        if (!std::strcmp(between, "pageable")) {
          std::vector<float4> hp(nodes), hv(nodes);
          CHECK(cudaMemcpyAsync(hp.data(), pos[parity], bytes, cudaMemcpyDeviceToHost, s));
          CHECK(cudaMemcpyAsync(hv.data(), vel[parity], bytes, cudaMemcpyDeviceToHost, s));
          CHECK(cudaStreamSynchronize(s));
          for (size_t i = 0; i < nodes; i += 64) scratch[i % scratch.size()] += hp[i].x + hv[i].y;
        }
        if (!std::strcmp(between, "pinned")) {
          CHECK(cudaMemcpyAsync(pinned_pos, pos[parity], bytes, cudaMemcpyDeviceToHost, s));
          CHECK(cudaMemcpyAsync(pinned_vel, vel[parity], bytes, cudaMemcpyDeviceToHost, s));
          CHECK(cudaStreamSynchronize(s));
        }
        drag_host[0] = 1.0f;
        if (timer == 0) {
          CHECK(cudaEventRecord(start, s));
          CHECK(cudaGraphLaunch(graphs[0][parity], s));
          CHECK(cudaEventRecord(stop, s));
        } else if (timer == 1) {
          CHECK(cudaGraphLaunch(graphs[1][parity], s));
        } else {
          *(volatile int*)flag = 0;
          gate_kernel<<<1, 1, 0, s>>>(flag_dev);
          CHECK(cudaGetLastError());
          CHECK(cudaEventRecord(start, s));
          CHECK(cudaGraphLaunch(graphs[0][parity], s));
          CHECK(cudaEventRecord(stop, s));
          *(volatile int*)flag = 1;
        }
        CHECK(cudaEventSynchronize(stop));
        CHECK(cudaStreamSynchronize(s));
        float ms = 0;
        CHECK(cudaEventElapsedTime(&ms, start, stop));
        CHECK(cudaMemcpy(&got, span, sizeof(Span), cudaMemcpyDeviceToHost));
        reset_span();
        if (passes & 1) parity ^= 1;
        if (f < 5) continue;
        ev.push_back(ms);
        sp.push_back((got.last_end - got.first_start) * 1e-6);
        mhz.push_back(got.clock_ns ? got.clock_ticks * 1e3 / got.clock_ns : 0);
      }
      double e = median(ev), p = median(sp);
      std::printf("%-9s %-7s %10.4f %10.4f %10.4f %8.0f\n", between, timers[timer], e, p, e - p, median(mhz));
      std::fflush(stdout);
    }
  return 0;
}
