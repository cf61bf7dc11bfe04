#include "gpus.hpp"

#include <fcntl.h>
#include <sched.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <limits>
#include <map>
#include <thread>

#include <nlohmann/json.hpp>

#include "backends/registry.hpp"
#include "cli_parse.hpp"
#include "core/h5.hpp"
#include "core/results_file.hpp"
#include "merge.hpp"
#include "sweep.hpp"

extern char** environ;

namespace sb {

namespace {

using Clock = std::chrono::steady_clock;

constexpr int kMaxTestGpus = 64;

bool is_count(const std::string& s) {
  return !s.empty() && s.size() <= 6 && s.find_first_not_of("0123456789") == std::string::npos;
}

std::string trimmed(std::string s) {
  s.erase(0, s.find_first_not_of(" \t"));
  s.erase(s.find_last_not_of(" \t") + 1);
  return s;
}

// ---- Child processes.

std::string signal_name(int sig) {
  const char* abbrev = sigabbrev_np(sig);
  return "signal " + std::to_string(sig) + (abbrev ? " (SIG" + std::string(abbrev) + ")" : "");
}

// "exited with status 2", "was killed by signal 9 (SIGKILL)"
std::string wait_status_text(int status) {
  if (WIFSIGNALED(status)) return "was killed by " + signal_name(WTERMSIG(status));
  return "exited with status " + std::to_string(WEXITSTATUS(status));
}

// This process's environment with CUDA_VISIBLE_DEVICES set to `device`.
std::vector<std::string> child_environment(const std::string& device) {
  std::vector<std::string> env;
  const std::string key = "CUDA_VISIBLE_DEVICES=";
  for (char** e = environ; *e; ++e)
    if (std::strncmp(*e, key.c_str(), key.size()) != 0) env.push_back(*e);
  env.push_back(key + device);
  return env;
}

std::vector<char*> pointers(std::vector<std::string>& words) {
  std::vector<char*> out;
  for (auto& w : words) out.push_back(w.data());
  out.push_back(nullptr);
  return out;
}

struct Launch {
  std::vector<std::string> argv, env;
  int stdout_fd = -1;               // where its stdout goes (-1: this process's)
  int output_fd = -1;               // where its stdout and stderr go (-1: this process's)
  const cpu_set_t* cpus = nullptr;  // its CPU affinity (nullptr: this process's)
};

// springbench itself in a child process. Everything it needs is made before fork(): between
// fork() and execve() the child only makes system calls. It gets SIGTERM if this process dies,
// so that no shard outlives the sweep that started it.
pid_t spawn(Launch launch) {
  std::vector<char*> argv = pointers(launch.argv), env = pointers(launch.env);
  const pid_t parent = getpid();
  const pid_t pid = fork();
  if (pid < 0) throw std::runtime_error(std::string("cannot start a child process: fork: ") + std::strerror(errno));
  if (pid == 0) {
    prctl(PR_SET_PDEATHSIG, SIGTERM);
    if (getppid() != parent) _exit(128 + SIGTERM);
    sigset_t none;
    sigemptyset(&none);
    sigprocmask(SIG_SETMASK, &none, nullptr);
    if (launch.cpus) sched_setaffinity(0, sizeof(cpu_set_t), launch.cpus);
    if (launch.output_fd >= 0) {
      dup2(launch.output_fd, STDOUT_FILENO);
      dup2(launch.output_fd, STDERR_FILENO);
    }
    if (launch.stdout_fd >= 0) dup2(launch.stdout_fd, STDOUT_FILENO);
    execve("/proc/self/exe", argv.data(), env.data());
    static const char message[] = "springbench: error: cannot run /proc/self/exe in a child process\n";
    (void)!write(STDERR_FILENO, message, sizeof message - 1);
    _exit(127);
  }
  return pid;
}

// Passes a signal this process received on to the children still running.
void pass_on_signal(const std::vector<pid_t>& running, bool& interrupted) {
  const int sig = take_signal();
  if (!sig) return;
  if (!interrupted)
    std::fprintf(stderr, "springbench: %s: stopping the shards (each keeps its finished runs)\n",
                 signal_name(sig).c_str());
  interrupted = true;
  for (pid_t pid : running) kill(pid, sig);
}

// ---- The plan.

struct PlannedLine {
  std::string label, backend, integrator;
  int n = 0;
  double cost = 0;
  bool render = false;
};

struct PlanResult {
  int status = 0;  // the plan process's exit status (128 + signal), or 130 if this one was interrupted
  std::vector<PlannedLine> runs;
};

// `springbench plan` with the sweep's options, on the first GPU: it parses and checks them as
// run does (and the output file, the host memory, the snapshot folder and the renderer), and
// prints the runs as JSON lines. Its stderr (the notes, or the one-line error) is this process's.
PlanResult plan_in_child(const GpuSweep& s) {
  Launch launch;
  launch.argv = {s.program, "plan"};
  launch.argv.insert(launch.argv.end(), s.run_args.begin(), s.run_args.end());
  launch.argv.insert(launch.argv.end(), {"--out", s.out_path});
  launch.env = child_environment(s.devices.front());
  int fds[2];
  if (pipe2(fds, O_CLOEXEC) != 0) throw std::runtime_error(std::string("pipe: ") + std::strerror(errno));
  launch.stdout_fd = fds[1];
  const pid_t pid = spawn(launch);
  close(fds[1]);
  bool interrupted = false;
  std::string text;
  char buf[1 << 16];
  for (;;) {
    ssize_t got = read(fds[0], buf, sizeof buf);
    if (got > 0) {
      text.append(buf, static_cast<size_t>(got));
    } else if (got < 0 && errno == EINTR) {
      pass_on_signal({pid}, interrupted);
    } else {
      break;
    }
  }
  close(fds[0]);
  int status = 0;
  while (waitpid(pid, &status, 0) < 0 && errno == EINTR) pass_on_signal({pid}, interrupted);
  pass_on_signal({pid}, interrupted);
  PlanResult r;
  r.status = interrupted ? 130 : WIFSIGNALED(status) ? 128 + WTERMSIG(status) : WEXITSTATUS(status);
  if (r.status != 0) return r;
  size_t start = 0;
  while (start < text.size()) {
    size_t end = text.find('\n', start);
    if (end == std::string::npos) end = text.size();
    if (end > start) {
      nlohmann::json j = nlohmann::json::parse(text.substr(start, end - start));
      r.runs.push_back({j.at("label"), j.at("backend"), j.at("integrator"), j.at("n"), j.at("cost"), j.at("render")});
    }
    start = end + 1;
  }
  return r;
}

// ---- The shards.

// This process's CPUs in `parts` blocks of whole physical cores (a core's SMT siblings together),
// in CPU order; empty when there are fewer cores than parts.
std::vector<std::vector<int>> cpu_blocks(size_t parts) {
  cpu_set_t allowed;
  CPU_ZERO(&allowed);
  if (sched_getaffinity(0, sizeof allowed, &allowed) != 0) return {};
  std::map<int, std::vector<int>> cores;  // a core's first CPU (which names it) -> its CPUs here
  for (int cpu = 0; cpu < CPU_SETSIZE; ++cpu) {
    if (!CPU_ISSET(cpu, &allowed)) continue;
    std::ifstream in("/sys/devices/system/cpu/cpu" + std::to_string(cpu) + "/topology/thread_siblings_list");
    int first = cpu;
    if (!(in >> first)) first = cpu;  // "0,112" or "0-1": the list starts with the core's first CPU
    cores[first].push_back(cpu);
  }
  if (cores.size() < parts) return {};
  std::vector<std::vector<int>> blocks(parts);
  size_t i = 0;
  for (const auto& [first, cpus] : cores) {
    auto& block = blocks[i++ * parts / cores.size()];
    block.insert(block.end(), cpus.begin(), cpus.end());
  }
  for (auto& b : blocks) std::sort(b.begin(), b.end());
  return blocks;
}

// "0-13,112-125"
std::string cpu_list_text(const std::vector<int>& cpus) {
  std::string out;
  for (size_t i = 0; i < cpus.size();) {
    size_t j = i;
    while (j + 1 < cpus.size() && cpus[j + 1] == cpus[j] + 1) ++j;
    out += (out.empty() ? "" : ",") + std::to_string(cpus[i]) + (j > i ? "-" + std::to_string(cpus[j]) : "");
    i = j + 1;
  }
  return out;
}

struct Shard {
  int k = 0;                 // 1..count
  size_t gpu = 0;            // index into the sweep's devices
  std::vector<size_t> runs;  // indices into the plan, in plan order
  double cost = 0;
  std::string file, log;
  std::vector<int> cpus;  // empty: this process's
  pid_t pid = -1;
  bool running = false;
  int status = 0;  // its wait status, once ended
  // Its progress, from its stderr: runs finished, the fraction of the next one done.
  size_t done = 0;
  double fraction = 0;
  int log_fd = -1;
  std::string partial;     // a line not yet ended
  std::string last_error;  // its last "springbench: error: " line
  Clock::time_point start;
  size_t finished_runs = 0;      // in its file, once ended
  bool file_unreadable = false;  // its file is there but cannot be read: kept, as it may hold runs
  bool merged() const { return finished_runs == runs.size() && !file_unreadable; }
};

// "1 run", "6 runs"
std::string runs_text(size_t n) { return std::to_string(n) + (n == 1 ? " run" : " runs"); }

std::string shard_name(const Shard& s, size_t count) { return std::to_string(s.k) + "/" + std::to_string(count); }

// The shard's runs found in its file (0 where it made none), and whether the file is there but
// cannot be read.
void count_runs_in_file(Shard& s, const std::vector<PlannedLine>& plan) {
  s.finished_runs = 0;
  s.file_unreadable = false;
  struct stat st {};
  if (stat(s.file.c_str(), &st) != 0) return;
  try {
    h5::File f = h5::File::open_read_only(s.file);
    for (size_t i : s.runs) s.finished_runs += f.has_child(run_path(plan[i].label, plan[i].integrator, plan[i].n));
  } catch (const h5::H5Error&) {
    s.file_unreadable = true;
  }
}

// Whether the shard ended as a sweep that SIGINT or SIGTERM stops does, while this sweep was
// interrupted: its log then says nothing that this process has not said.
bool stopped_by_interrupt(const Shard& s, bool interrupted) {
  return interrupted && ((WIFEXITED(s.status) && WEXITSTATUS(s.status) == 130) ||
                         (WIFSIGNALED(s.status) && (WTERMSIG(s.status) == SIGINT || WTERMSIG(s.status) == SIGTERM)));
}

// A shard that did not finish: its file is removed when it holds no run (nothing is lost), and
// its log too when the shard only stopped because this sweep was interrupted. Returns what is
// kept, for the line that names the shard.
std::string keep_what_matters(const Shard& s, bool interrupted) {
  if (s.file_unreadable) return "its file " + s.file + " (unreadable) and its log " + s.log + " are kept";
  if (s.finished_runs > 0) return "its file " + s.file + " and its log " + s.log + " are kept";
  ::unlink(s.file.c_str());
  if (stopped_by_interrupt(s, interrupted)) {
    ::unlink(s.log.c_str());
    return "it had no finished run to keep";
  }
  return "its log " + s.log + " is kept";
}

// What the runs in the merged file say, in plan order, for the summary table.
SweepResult summaries_in(const std::string& path, const std::vector<PlannedLine>& plan) {
  SweepResult result;
  h5::File f = h5::File::open_read_only(path);
  for (const auto& p : plan) {
    const std::string where = run_path(p.label, p.integrator, p.n);
    if (!f.has_child(where)) continue;
    h5::Location g = f.open_group(where);
    auto number = [&](const char* name) { return g.has_attribute(name) ? g.double_attribute(name) : 0.0; };
    RunSummary s;
    s.backend = p.label;
    s.integrator = p.integrator;
    s.n = p.n;
    s.status = g.string_attribute("status");
    s.reason = g.string_attribute("status_reason");
    s.status_frame = g.int_attribute("status_frame");
    s.converged_frame = g.int_attribute("converged_frame");
    s.median_sim_ms = number("median_sim_ms");
    s.p10_sim_ms = number("p10_sim_ms");
    s.p90_sim_ms = number("p90_sim_ms");
    s.median_render_ms = number("median_render_ms");
    s.median_frame_ms = number("median_frame_ms");
    s.achieved_gbs = number("achieved_gbs");
    if (g.has_attribute("snapshot_error")) s.snapshot_error = g.string_attribute("snapshot_error");
    result.runs.push_back(s);
  }
  return result;
}

// The progress of every shard on stderr: each finished run as its shard reported it, and a line
// with the runs done of all, per shard, and the time left (each shard's elapsed time scaled by
// its remaining cost; the sweep's is the longest). On a terminal that line is redrawn every half
// second; elsewhere it is printed after each run and every 10 s.
class Monitor {
 public:
  Monitor(std::vector<Shard>& shards, const std::vector<PlannedLine>& plan, bool quiet)
      : shards_(shards), plan_(plan), quiet_(quiet), tty_(isatty(STDERR_FILENO)), last_status_(Clock::now()) {
    for (const auto& s : shards_) total_runs_ += s.runs.size();
  }

  // Reads what each shard has written to its log since the last call.
  void read_logs() {
    char buf[1 << 14];
    for (auto& s : shards_) {
      if (s.log_fd < 0) continue;
      ssize_t got;
      while ((got = read(s.log_fd, buf, sizeof buf)) > 0) s.partial.append(buf, static_cast<size_t>(got));
      size_t end;
      while ((end = s.partial.find('\n')) != std::string::npos) {
        line(s, s.partial.substr(0, end));
        s.partial.erase(0, end + 1);
      }
    }
  }

  // Says on stderr what a shard's line says: a finished run, an error, a missing snapshot.
  void line(Shard& s, const std::string& text) {
    const std::string prefix = "[shard " + shard_name(s, shards_.size()) + "] ";
    size_t index = 0, count = 0;
    if (std::sscanf(text.c_str(), "[run %zu/%zu]", &index, &count) == 2 && index >= 1) {
      const size_t colon = text.find(": ", text.find("] "));
      if (colon == std::string::npos) return;
      const std::string rest = text.substr(colon + 2);
      long long frame = 0, frames = 0;
      if (rest.rfind("starting", 0) == 0) {
        s.done = index - 1;
        s.fraction = 0;
      } else if (std::sscanf(rest.c_str(), "frame %lld/%lld", &frame, &frames) == 2 && frames > 0) {
        s.fraction = double(frame) / double(frames);
      } else if (rest.rfind("ok", 0) == 0 || rest.rfind("diverged", 0) == 0 || rest.rfind("failed", 0) == 0) {
        s.done = index;
        s.fraction = 0;
        say(prefix + text);
        if (!tty_) status();
      }
      return;
    }
    if (text.rfind("springbench: error: ", 0) == 0) s.last_error = text.substr(20);
    if (text.rfind("springbench: error: ", 0) == 0 || text.find(": no snapshot: ") != std::string::npos ||
        text.rfind("springbench: interrupted", 0) == 0)
      say(prefix + text, true);
  }

  // A line of its own; `always`: even with --quiet.
  void say(const std::string& text, bool always = false) {
    if (quiet_ && !always) return;
    std::fprintf(stderr, "%s%s\n", tty_ && drawn_ ? "\r\033[K" : "", text.c_str());
    drawn_ = false;
  }

  // On a terminal, the status line redrawn; elsewhere, printed every 10 s.
  void tick() {
    const double since = std::chrono::duration<double>(Clock::now() - last_status_).count();
    if (since >= (tty_ ? 0.5 : 10.0)) status();
  }

  // On a terminal, the last status drawn and ended, so that what follows starts on a line of its own.
  void finish() {
    if (!tty_) return;
    status();
    if (drawn_) std::fputc('\n', stderr);
    drawn_ = false;
  }

  void status() {
    last_status_ = Clock::now();
    if (quiet_) return;
    size_t done = 0;
    std::string per_shard;
    double left = 0;
    for (const auto& s : shards_) {
      done += s.done;
      per_shard += (per_shard.empty() ? "" : ", ") + std::string("shard ") + shard_name(s, shards_.size()) + " " +
                   std::to_string(s.done) + "/" + std::to_string(s.runs.size());
      if (!s.running) continue;
      double done_cost = 0;
      for (size_t i = 0; i < s.runs.size() && i < s.done; ++i) done_cost += plan_[s.runs[i]].cost;
      if (s.done < s.runs.size()) done_cost += s.fraction * plan_[s.runs[s.done]].cost;
      const double elapsed = std::chrono::duration<double>(Clock::now() - s.start).count();
      // Unknown ("?") until every running shard has made some progress.
      left = done_cost > 0 && !std::isnan(left) ? std::max(left, elapsed * (s.cost - done_cost) / done_cost)
                                                : std::nan("");
    }
    std::fprintf(stderr, "%s[gpus] %zu/%zu runs done (%s), sweep left ~%s%s", tty_ ? "\r\033[K" : "", done, total_runs_,
                 per_shard.c_str(), format_duration(left).c_str(), tty_ ? "" : "\n");
    drawn_ = tty_;
  }

 private:
  std::vector<Shard>& shards_;
  const std::vector<PlannedLine>& plan_;
  bool quiet_, tty_;
  bool drawn_ = false;  // the status line is on the terminal's last line
  size_t total_runs_ = 0;
  Clock::time_point last_status_;
};

// A new folder beside `out` for the shards' files and logs: <out less .h5>.shards-<pid>[-i].
std::string make_shard_folder(const std::string& out) {
  std::string base = out;
  if (base.size() > 3 && base.compare(base.size() - 3, 3, ".h5") == 0) base.resize(base.size() - 3);
  base += ".shards-" + std::to_string(getpid());
  for (int i = 0; i < 1000; ++i) {
    std::string folder = i ? base + "-" + std::to_string(i) : base;
    if (mkdir(folder.c_str(), 0777) == 0) return folder;
    if (errno != EEXIST)
      usage_error("--gpus: cannot create the shards' folder " + folder + ": " + std::strerror(errno));
  }
  usage_error("--gpus: cannot find a free name for the shards' folder beside " + out);
}

}  // namespace

std::vector<std::string> select_gpus(const std::string& value) {
  const bool all = value == "all";
  const bool digits = !value.empty() && value.find_first_not_of("0123456789") == std::string::npos;
  // A count too long for is_count is more GPUs than any host has: refused below as too many.
  const size_t wanted = !digits ? 0 : is_count(value) ? std::stoul(value) : std::numeric_limits<size_t>::max();
  if (!all && wanted < 1) usage_error("--gpus: '" + value + "' is not a number of GPUs (1 or more) or all");
  std::vector<std::string> devices;
  std::string where;  // what made these devices visible, for the message
  if (const char* hook = std::getenv("SPRINGBENCH_TEST_GPUS"); hook && *hook) {
    const std::string g = hook;
    if (!is_count(g) || std::stoi(g) < 1 || std::stoi(g) > kMaxTestGpus)
      usage_error("SPRINGBENCH_TEST_GPUS='" + g + "' is not a number of GPUs 1.." + std::to_string(kMaxTestGpus) +
                  " (the test hook that pretends so many are visible); unset it");
    for (int k = 0; k < std::stoi(g); ++k) devices.push_back(std::to_string(k));
    where = " (SPRINGBENCH_TEST_GPUS=" + g + ")";
  } else {
    std::string why;
    const int count = cuda_device_count(why);
    if (count <= 0) usage_error("--gpus " + value + ": no GPU to run on: " + why);
    // CUDA numbers the devices it sees 0..count-1. A child is held to one by the entry of this
    // process's own CUDA_VISIBLE_DEVICES that names it (an index, a UUID, a MIG instance), if set.
    std::vector<std::string> entries;
    if (const char* visible = std::getenv("CUDA_VISIBLE_DEVICES")) {
      for (const auto& e : split_list(visible)) entries.push_back(trimmed(e));
      where = " (CUDA_VISIBLE_DEVICES=" + std::string(visible) + ")";
    }
    for (int k = 0; k < count; ++k)
      devices.push_back(k < static_cast<int>(entries.size()) ? entries[k] : std::to_string(k));
  }
  if (all) return devices;
  if (wanted > devices.size())
    usage_error("--gpus " + value + ": " + std::to_string(devices.size()) +
                (devices.size() == 1 ? " GPU is" : " GPUs are") + " visible here" + where);
  devices.resize(wanted);
  return devices;
}

int run_gpu_sweep(const GpuSweep& sweep) {
  h5::silence_hdf5_errors();
  struct stat st {};
  if (lstat(sweep.out_path.c_str(), &st) == 0)
    usage_error("--out " + sweep.out_path +
                " exists already; --gpus merges its shards into a new file, as merge does (name another --out)");
  SignalGuard signals;

  // The plan, checked as run checks it, before anything is written.
  PlanResult planned = plan_in_child(sweep);
  if (planned.status == 130 || planned.status == 128 + SIGINT || planned.status == 128 + SIGTERM) {
    std::fprintf(stderr, "springbench: interrupted while planning; nothing written\n");
    return 130;
  }
  if (planned.status == 2) return 2;  // its one-line error is on stderr
  if (planned.status != 0)
    throw std::runtime_error("planning the sweep in a child process failed (exit status " +
                             std::to_string(planned.status) + "); nothing written");
  const std::vector<PlannedLine>& plan = planned.runs;
  if (plan.empty()) throw std::runtime_error("planning the sweep in a child process gave no run; nothing written");

  // One shard per GPU, or per run where there are fewer runs; each shard's runs as run --shard
  // K/count would pick them.
  const size_t count = std::min(sweep.devices.size(), plan.size());
  std::vector<PlannedRun> costs;
  for (const auto& p : plan)
    costs.push_back({nullptr, p.label, parse_integrator(p.integrator).value_or(Integrator{}), p.n, p.cost});
  const std::vector<int> owner = shard_owners(costs, static_cast<int>(count));
  const std::string folder = make_shard_folder(sweep.out_path);
  const std::vector<std::vector<int>> cpus = cpu_blocks(count);
  std::vector<Shard> shards(count);
  for (size_t i = 0; i < count; ++i) {
    Shard& s = shards[i];
    s.k = static_cast<int>(i) + 1;
    s.gpu = i;
    const std::string stem = folder + "/shard-" + std::to_string(s.k) + "-of-" + std::to_string(count);
    s.file = stem + ".h5";
    s.log = stem + ".log";
    if (!cpus.empty()) s.cpus = cpus[i];
  }
  for (size_t r = 0; r < plan.size(); ++r) {
    Shard& s = shards[static_cast<size_t>(owner[r]) - 1];
    s.runs.push_back(r);
    s.cost += plan[r].cost;
  }

  // The shards' options: the sweep's, with the plan's backends and rendering named, so that
  // every shard plans exactly these runs (or refuses at once).
  std::vector<std::string> options = sweep.run_args;
  if (!sweep.backend_given) {
    std::string backends;
    for (const auto& p : plan)
      if (("," + backends + ",").find("," + p.backend + ",") == std::string::npos)
        backends += (backends.empty() ? "" : ",") + p.backend;
    options.insert(options.end(), {"--backend", backends});
  }
  if (!sweep.render_given && plan.front().render) options.insert(options.end(), {"--render", "on"});
  auto command_words = [&](const Shard& s, const std::string& out) {
    std::vector<std::string> words = {sweep.program, "run"};
    words.insert(words.end(), options.begin(), options.end());
    words.insert(words.end(), {"--shard", shard_name(s, count), "--out", out});
    return words;
  };

  if (!sweep.quiet) {
    std::fprintf(stderr, "springbench: --gpus: %zu runs in %zu shards, one process per GPU; their files and logs: %s\n",
                 plan.size(), count, folder.c_str());
    if (cpus.empty())
      std::fprintf(stderr, "springbench: --gpus: the CPUs are not split among the shards (fewer cores than shards)\n");
  }
  bool interrupted = false;
  // A shard that cannot be started stops the ones started before it, and leaves no file.
  auto abandon = [&](const std::string& why) {
    for (auto& s : shards) {
      if (s.running) {
        kill(s.pid, SIGTERM);
        while (waitpid(s.pid, &s.status, 0) < 0 && errno == EINTR) {}
      }
      if (s.log_fd >= 0) close(s.log_fd);
      ::unlink(s.file.c_str());
      ::unlink(s.log.c_str());
    }
    ::rmdir(folder.c_str());
    throw std::runtime_error(why + "; the shards started are stopped, nothing written");
  };
  for (auto& s : shards) {
    Launch launch;
    launch.argv = command_words(s, s.file);
    launch.env = child_environment(sweep.devices[s.gpu]);
    cpu_set_t mask;
    CPU_ZERO(&mask);
    for (int c : s.cpus) CPU_SET(c, &mask);
    if (!s.cpus.empty()) launch.cpus = &mask;
    const int out_fd = ::open(s.log.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_APPEND | O_CLOEXEC, 0666);
    if (out_fd < 0) abandon("cannot create " + s.log + ": " + std::strerror(errno));
    launch.output_fd = out_fd;
    try {
      s.pid = spawn(launch);
    } catch (const std::exception& e) {
      close(out_fd);
      abandon(e.what());
    }
    close(out_fd);
    s.log_fd = ::open(s.log.c_str(), O_RDONLY | O_CLOEXEC);
    s.running = true;
    s.start = Clock::now();
    if (!sweep.quiet)
      std::fprintf(stderr, "springbench: shard %s on GPU %zu (CUDA_VISIBLE_DEVICES=%s%s): %s, pid %d, log %s\n",
                   shard_name(s, count).c_str(), s.gpu, sweep.devices[s.gpu].c_str(),
                   s.cpus.empty() ? "" : (", CPUs " + cpu_list_text(s.cpus)).c_str(), runs_text(s.runs.size()).c_str(),
                   s.pid, s.log.c_str());
  }

  // Until every shard has ended: their progress, and any signal passed on.
  Monitor monitor(shards, plan, sweep.quiet);
  for (size_t running = count; running > 0;) {
    std::vector<pid_t> pids;
    for (const auto& s : shards)
      if (s.running) pids.push_back(s.pid);
    pass_on_signal(pids, interrupted);
    for (auto& s : shards) {
      if (!s.running || waitpid(s.pid, &s.status, WNOHANG) != s.pid) continue;
      s.running = false;
      --running;
      monitor.read_logs();
      count_runs_in_file(s, plan);
      const bool clean = WIFEXITED(s.status) && WEXITSTATUS(s.status) == 0;
      const std::string where = "shard " + shard_name(s, count) + " on GPU " + std::to_string(s.gpu);
      if (s.merged()) {
        if (clean || stopped_by_interrupt(s, interrupted))
          monitor.say("springbench: " + where + ": finished, " + runs_text(s.runs.size()));
        else
          monitor.say("springbench: " + where + ": finished its " + runs_text(s.runs.size()) + " but " +
                          wait_status_text(s.status) + " (a run failed or a snapshot is missing); its log " + s.log +
                          " is kept",
                      true);
      } else {
        monitor.say("springbench: " + where + " (CUDA_VISIBLE_DEVICES=" + sweep.devices[s.gpu] + ") " +
                        wait_status_text(s.status) + (s.last_error.empty() ? "" : " (" + s.last_error + ")") +
                        " after " + std::to_string(s.finished_runs) + " of its " + runs_text(s.runs.size()) + "; " +
                        keep_what_matters(s, interrupted),
                    true);
      }
    }
    monitor.read_logs();
    monitor.tick();
    if (running > 0) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  for (auto& s : shards)
    if (s.log_fd >= 0) close(s.log_fd);
  monitor.finish();

  // The shards that hold all their runs, merged into the output.
  std::vector<std::string> inputs;
  std::vector<int> absent;
  for (const auto& s : shards) {
    if (s.merged())
      inputs.push_back(s.file);
    else
      absent.push_back(s.k);
  }
  const bool every_shard_ok = std::all_of(
      shards.begin(), shards.end(), [](const Shard& s) { return WIFEXITED(s.status) && WEXITSTATUS(s.status) == 0; });
  const int failed_status = interrupted ? 130 : 1;
  if (inputs.empty()) {
    if (::rmdir(folder.c_str()) == 0)
      std::fprintf(stderr, "springbench: no shard finished all its runs: %s not made, nothing kept\n",
                   sweep.out_path.c_str());
    else
      std::fprintf(stderr,
                   "springbench: no shard finished all its runs: %s not made; the files named above are kept in %s\n",
                   sweep.out_path.c_str(), folder.c_str());
    return failed_status;
  }
  MergePlan merge;
  merge.out_path = sweep.out_path;
  merge.inputs = inputs;
  merge.expect_shards = static_cast<int>(count);
  merge.absent_shards = absent;
  merge.command_line = sweep.command_line;
  merge.quiet = true;
  // SIGINT and SIGTERM wait until the merge is done: the shards have ended, and a finished merge
  // keeps their runs in --out, where an interrupted one would leave them scattered in the folder.
  sigset_t hold, before;
  sigemptyset(&hold);
  sigaddset(&hold, SIGINT);
  sigaddset(&hold, SIGTERM);
  sigprocmask(SIG_BLOCK, &hold, &before);
  struct Unblock {
    const sigset_t& mask;
    ~Unblock() { sigprocmask(SIG_SETMASK, &mask, nullptr); }
  };
  try {
    Unblock unblock{before};
    run_merge(merge);
  } catch (const std::exception& e) {
    std::string files;
    for (const auto& f : inputs) files += " " + shell_quote(f);
    std::fprintf(stderr,
                 "springbench: error: merging the shards into %s: %s; every shard's file and log are kept in %s "
                 "(merge them with: %s merge%s %s%s)\n",
                 sweep.out_path.c_str(), e.what(), folder.c_str(), shell_quote(sweep.program).c_str(),
                 absent.empty() ? (" --shards " + std::to_string(count)).c_str() : "",
                 shell_quote(sweep.out_path).c_str(), files.c_str());
    return failed_status;
  }
  if (const int sig = take_signal()) {
    std::fprintf(stderr, "springbench: %s while merging the shards: the merge was finished first\n",
                 signal_name(sig).c_str());
    interrupted = true;
  }
  // Merged: their files go, and the logs of the shards that ended cleanly.
  for (const auto& s : shards) {
    if (!s.merged()) continue;
    ::unlink(s.file.c_str());
    if ((WIFEXITED(s.status) && WEXITSTATUS(s.status) == 0) || stopped_by_interrupt(s, interrupted))
      ::unlink(s.log.c_str());
  }
  const bool folder_left = ::rmdir(folder.c_str()) != 0;

  SweepResult result = summaries_in(sweep.out_path, plan);
  result.interrupted = interrupted;
  print_summary_table(result, sweep.out_path);
  std::fflush(stdout);
  for (const auto& s : shards) {
    if (s.merged()) continue;
    std::string command;
    for (const auto& w : command_words(s, sweep.out_path)) command += (command.empty() ? "" : " ") + shell_quote(w);
    std::fprintf(stderr, "springbench: shard %s is not in %s; to finish the sweep, run it into that file: %s\n",
                 shard_name(s, count).c_str(), sweep.out_path.c_str(), command.c_str());
  }
  if (folder_left) std::fprintf(stderr, "springbench: kept in %s: the files named above\n", folder.c_str());
  if (interrupted) return 130;
  return absent.empty() && every_shard_ok ? 0 : 1;
}

}  // namespace sb
