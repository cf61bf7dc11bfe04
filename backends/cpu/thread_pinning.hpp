// Pins cpu_omp's OpenMP threads, one CPU each, so that each thread keeps its block of rows (and
// the caches and memory pages that hold them) for the whole run.
//
// Where OpenMP itself binds threads (OMP_PROC_BIND set, not false), its binding is kept and
// described. Otherwise thread t of a team of T goes to the t-th CPU of this process's affinity
// mask, one CPU of each physical core first (by sysfs' thread_siblings_list), then their SMT
// siblings. The worker threads (1 .. T-1) are pinned for the simulator's lifetime and restored on
// destruction; the calling thread (OpenMP's thread 0, the program's main thread) is pinned only
// between pin_caller() and unpin_caller(), around each frame's passes, so that threads the driver
// or a GL driver starts later do not inherit one CPU.
#pragma once

#include <sched.h>
#include <sys/types.h>

#include <string>
#include <vector>

namespace sb {

class ThreadPinning {
 public:
  ThreadPinning() = default;
  ThreadPinning(const ThreadPinning&) = delete;
  ThreadPinning& operator=(const ThreadPinning&) = delete;
  ~ThreadPinning() { release(); }

  // Pins the workers of an OpenMP team of `threads` (called outside any parallel region).
  void pin_team(int threads);
  // Restores every worker's CPU mask (also done by the destructor).
  void release();
  void pin_caller();
  void unpin_caller();
  bool pinned_by_us() const { return pinned_; }
  // What was done, for the run attributes.
  const std::string& description() const { return description_; }

 private:
  struct Saved {
    pid_t tid = 0;
    cpu_set_t mask;
    bool valid = false;
  };
  int threads_ = 0;
  bool pinned_ = false;
  std::vector<int> cpus_;     // thread t -> cpus_[t]
  std::vector<Saved> saved_;  // per team thread
  Saved caller_;
  std::string description_;
};

// The CPUs of this process's affinity mask, one per physical core first, then the SMT siblings.
std::vector<int> cpus_in_pinning_order();
// OMP_PROC_BIND, OMP_PLACES, OMP_WAIT_POLICY and OMP_NUM_THREADS as set in the environment.
std::string openmp_environment();

}  // namespace sb
