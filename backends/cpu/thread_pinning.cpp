#include "thread_pinning.hpp"

#include <pthread.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <fstream>
#include <set>

#ifdef _OPENMP
#include <omp.h>
#endif

#include "core/environment.hpp"

namespace sb {

namespace {

pid_t this_thread_id() { return static_cast<pid_t>(syscall(SYS_gettid)); }

std::string join(const std::vector<int>& v, size_t count) {
  std::string out;
  for (size_t i = 0; i < count && i < v.size(); ++i) out += (i ? "," : "") + std::to_string(v[i]);
  return out;
}

bool set_this_thread_to(int cpu) {
  cpu_set_t one;
  CPU_ZERO(&one);
  CPU_SET(cpu, &one);
  return pthread_setaffinity_np(pthread_self(), sizeof one, &one) == 0 && sched_getcpu() == cpu;
}

}  // namespace

std::vector<int> cpus_in_pinning_order() {
  cpu_set_t allowed;
  CPU_ZERO(&allowed);
  std::vector<int> primary, siblings;
  if (sched_getaffinity(0, sizeof allowed, &allowed) != 0) return primary;
  for (int cpu = 0; cpu < CPU_SETSIZE; ++cpu) {
    if (!CPU_ISSET(cpu, &allowed)) continue;
    std::ifstream in("/sys/devices/system/cpu/cpu" + std::to_string(cpu) + "/topology/thread_siblings_list");
    std::string list;
    std::vector<int> core = (in >> list) ? parse_cpu_list(list) : std::vector<int>{cpu};
    int first = core.empty() ? -1 : *std::min_element(core.begin(), core.end());
    // A core's first sibling stands for the core; the others come after every core has one thread.
    (first == cpu || first < 0 || !CPU_ISSET(first, &allowed) ? primary : siblings).push_back(cpu);
  }
  primary.insert(primary.end(), siblings.begin(), siblings.end());
  return primary;
}

std::string openmp_environment() {
  std::string out;
  for (const char* name : {"OMP_NUM_THREADS", "OMP_PROC_BIND", "OMP_PLACES", "OMP_WAIT_POLICY"}) {
    const char* v = std::getenv(name);
    out += (out.empty() ? "" : " ") + std::string(name) + "=" + (v ? v : "(unset)");
  }
  return out;
}

void ThreadPinning::pin_team(int threads) {
  release();
  threads_ = threads;
  pinned_ = false;
#ifdef _OPENMP
  if (omp_get_proc_bind() != omp_proc_bind_false) {
    std::vector<int> places(threads, -1);
#pragma omp parallel num_threads(threads)
    places[omp_get_thread_num()] = omp_get_place_num();
    description_ = "bound by OpenMP (" + openmp_environment() + "): thread t -> place " + join(places, places.size()) +
                   " of " + std::to_string(omp_get_num_places());
    return;
  }
#endif
  cpus_ = cpus_in_pinning_order();
  if (threads > static_cast<int>(cpus_.size())) {
    description_ = "not pinned: " + std::to_string(threads) + " threads on " + std::to_string(cpus_.size()) +
                   " CPUs of this process's affinity mask";
    return;
  }
  saved_.assign(threads, Saved{});
  int done = 0, team = 1;
#ifdef _OPENMP
#pragma omp parallel num_threads(threads) reduction(+ : done)
  {
    int t = omp_get_thread_num();
    if (t == 0) team = omp_get_num_threads();
    if (t > 0) {
      Saved& s = saved_[t];
      s.tid = this_thread_id();
      s.valid = pthread_getaffinity_np(pthread_self(), sizeof s.mask, &s.mask) == 0;
      if (s.valid && set_this_thread_to(cpus_[t])) done += 1;
    }
  }
#endif
  pinned_ = true;
  description_ =
      "pinned by springbench (pthread_setaffinity_np), one CPU per thread, physical cores before SMT "
      "siblings: thread t -> CPU " +
      join(cpus_, threads) +
      "; thread 0 (the calling thread) only while the "
      "work runs";
  if (team != threads || done != threads - 1)
    description_ += "; WARNING: " + std::to_string(done) + " of " + std::to_string(threads - 1) +
                    " worker threads pinned, team of " + std::to_string(team);
}

void ThreadPinning::release() {
  if (!pinned_) return;
#ifdef _OPENMP
#pragma omp parallel num_threads(threads_)
  {
    int t = omp_get_thread_num();
    // libgomp gives team member t the same pool thread for teams of one size; a thread that is not
    // the one pinned is left alone.
    if (t > 0 && t < static_cast<int>(saved_.size()) && saved_[t].valid && saved_[t].tid == this_thread_id())
      pthread_setaffinity_np(pthread_self(), sizeof saved_[t].mask, &saved_[t].mask);
  }
#endif
  pinned_ = false;
  saved_.clear();
}

void ThreadPinning::pin_caller() {
  if (!pinned_ || cpus_.empty()) return;
  caller_.valid = pthread_getaffinity_np(pthread_self(), sizeof caller_.mask, &caller_.mask) == 0;
  if (caller_.valid) set_this_thread_to(cpus_[0]);
}

void ThreadPinning::unpin_caller() {
  if (!caller_.valid) return;
  pthread_setaffinity_np(pthread_self(), sizeof caller_.mask, &caller_.mask);
  caller_.valid = false;
}

}  // namespace sb
