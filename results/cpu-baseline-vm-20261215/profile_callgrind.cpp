// Instructions per node update under callgrind (results/cpu-baseline-vm-20261215/README.md): the
// microbenchmark's cpu_scalar_reference, cpu_naive's simulator and cpu_omp's, 5 semi-implicit Euler
// frames of the paper scenario at N^2 (argument, default 128), one thread. cpu_omp on its AVX2 path:
// valgrind 3.19 has no AVX-512. Each loop is its own function so that --toggle-collect can count it.
#include <cstdio>
#include <cstdlib>

#include "backends/cpu/cpu_simulator.hpp"
#include "backends/cpu/simd_simulator.hpp"
#include "bench/scalar_reference.hpp"
#include "core/scenario.hpp"

__attribute__((noinline)) void run_reference(sb::ScalarReference& r, int frames) {
  for (int f = 0; f < frames; ++f) r.step_frame();
}
__attribute__((noinline)) void run_naive(sb::CpuSimulator<float>& s, int frames) {
  for (int f = 0; f < frames; ++f) s.step_frame(f);
}
__attribute__((noinline)) void run_omp(sb::CpuOmpSimulator& s, int frames) {
  for (int f = 0; f < frames; ++f) s.step_frame(f);
}

int main(int argc, char** argv) {
  const int n = argc > 1 ? std::atoi(argv[1]) : 128;
  sb::Scenario sc = sb::load_scenario("paper");
  sb::RunSetup setup(sc, n, sb::Integrator::SemiImplicitEuler);
  sb::ScalarReference reference(setup);
  sb::CpuSimulator<float> naive;
  naive.init(setup, 0);
  sb::CpuOmpSimulator omp;
  omp.init(setup, 1, sb::cpu_simd::SimdPath::Avx2, false);
  run_reference(reference, 5);
  run_naive(naive, 5);
  run_omp(omp, 5);
  std::printf("ran 5 frames of each at %d^2\n", n);
}
