// Helpers shared by the tests: scenarios, running a backend for some frames, comparing states,
// running the springbench binary.
#pragma once

#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <memory>
#include <set>
#include <string>
#include <thread>

#include "backends/registry.hpp"
#include "core/backend.hpp"
#include "core/h5.hpp"
#include "core/scenario.hpp"

namespace sbtest {

inline sb::Scenario builtin(const std::string& name) { return sb::load_scenario(name); }

// A small smooth test scenario (no drag, no colliders) that tests edit as they need.
inline std::string small_scenario_json() {
  return R"({
    "name": "test", "grid_sizes": [16],
    "layout": {"orientation": "horizontal", "origin": [-1, 2, -1], "extent": [2, 2]},
    "mass": 1.0,
    "springs": {"structural": {"ks": 50, "kd": 0.5}, "shear": {"ks": 50, "kd": 0.5}, "bend": {"ks": 50, "kd": 0.5}},
    "damping": 0.01, "gravity": [0, -0.5, 0], "dt": 0.0166667, "substeps": 1, "frames": 20, "warmup": 0,
    "pinned": {"pattern": "top_corners"}
  })";
}

inline sb::BackendOptions render_off() {
  sb::BackendOptions o;
  o.render = false;
  return o;
}

// Skips the calling test, with the reason, when the registered backend `name` cannot run here
// (not built, no device, no GL context); a name missing from the registry fails the test.
#define SKIP_WITHOUT_BACKEND(name)                                                \
  do {                                                                            \
    const sb::BackendEntry* entry_ = sb::find_backend(name);                      \
    ASSERT_NE(entry_, nullptr) << (name) << " is not in the registry";            \
    sb::Availability a_ = entry_->probe(::sbtest::render_off());                  \
    if (!a_.available) GTEST_SKIP() << "no " << (name) << " here: " << a_.reason; \
  } while (0)

// Runs a registered backend from the set-up's initial state for `frames` frames; nullptr
// renderer (rendering off) unless one is given.
inline sb::HostState run_backend(const std::string& name, const sb::RunSetup& setup, long long frames,
                                 const sb::BackendOptions& options = render_off(), sb::Renderer* renderer = nullptr) {
  const sb::BackendEntry* entry = sb::find_backend(name);
  if (!entry || !entry->create) throw std::runtime_error("backend " + name + " is not built");
  std::unique_ptr<sb::Backend> b = entry->create();
  b->init(setup, options, renderer);
  for (long long f = 0; f < frames; ++f) {
    b->step(f);
    if (renderer) b->render();
  }
  sb::HostState out;
  b->download(out);
  return out;
}

struct StateDiff {
  double max_position = 0, max_velocity = 0;  // largest absolute coordinate difference
  size_t position_node = 0, velocity_node = 0;
  bool identical = true;  // every position and velocity equal, bit for bit (as floats widened to double)
};

inline StateDiff compare_states(const sb::HostState& a, const sb::HostState& b) {
  StateDiff d;
  for (size_t i = 0; i < a.x.size(); ++i) {
    const double pa[6] = {a.x[i].x, a.x[i].y, a.x[i].z, a.v[i].x, a.v[i].y, a.v[i].z};
    const double pb[6] = {b.x[i].x, b.x[i].y, b.x[i].z, b.v[i].x, b.v[i].y, b.v[i].z};
    for (int c = 0; c < 6; ++c) {
      double diff = std::fabs(pa[c] - pb[c]);
      if (!(pa[c] == pb[c])) d.identical = false;
      if (std::isnan(diff)) diff = INFINITY;
      if (c < 3 && diff > d.max_position) d.max_position = diff, d.position_node = i;
      if (c >= 3 && diff > d.max_velocity) d.max_velocity = diff, d.velocity_node = i;
    }
  }
  return d;
}

struct CommandResult {
  int status = -1;     // exit status, or 128 + signal
  std::string output;  // stdout and stderr together
};

inline CommandResult run_command(const std::string& command) {
  CommandResult r;
  std::string full = command + " 2>&1";
  FILE* pipe = popen(full.c_str(), "r");
  if (!pipe) return r;
  char buf[4096];
  size_t got;
  while ((got = fread(buf, 1, sizeof buf, pipe)) > 0) r.output.append(buf, got);
  int status = pclose(pipe);
  r.status = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  return r;
}

// Lines of a command's output (a last line without its newline counts).
inline int count_lines(const std::string& s) {
  int lines = 0;
  for (char c : s) lines += c == '\n';
  return lines + (!s.empty() && s.back() != '\n');
}

// Bad input as the driver reports it: exit 2 and one line, "springbench: error: ...", that holds
// `message`.
inline void expect_one_line_error(const CommandResult& r, const std::string& message) {
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_EQ(count_lines(r.output), 1) << r.output;
  EXPECT_EQ(r.output.rfind("springbench: error: ", 0), 0u) << r.output;
  EXPECT_NE(r.output.find(message), std::string::npos) << r.output;
}

// The springbench binary: $SPRINGBENCH_BINARY when set (a bundle on another machine), else the build's.
inline std::string springbench() {
  const char* env = std::getenv("SPRINGBENCH_BINARY");
  return env && *env ? env : SPRINGBENCH_BINARY;
}
inline std::string source_dir() { return SPRINGBENCH_SOURCE_DIR; }

inline std::string read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

// Starts a shell command in the background, its stdout and stderr into `log`; returns its pid.
inline pid_t start_in_background(const std::string& command, const std::string& log) {
  CommandResult started = run_command(command + " > " + log + " 2>&1 & echo $!");
  return static_cast<pid_t>(std::stol(started.output));
}

// Waits until `text` appears in the file at `path`; false after `timeout_s`.
inline bool wait_for_text(const std::string& path, const std::string& text, double timeout_s = 120) {
  for (int i = 0; i < timeout_s * 10; ++i) {
    if (read_file(path).find(text) != std::string::npos) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  return false;
}

// Sends `signal` to the process and waits (up to 10 s) for it to end.
inline void stop_process(pid_t pid, int signal) {
  kill(pid, signal);
  for (int i = 0; i < 200 && kill(pid, 0) == 0; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(50));
}

// A child process running a shell command (exec'ed by /bin/sh, so that a single command's pid is
// the command's own), in its own process group, its stdout and stderr into a log file, with an
// optional file-size limit (RLIMIT_FSIZE, bytes). wait() never waits past its timeout: the
// group is killed then.
class Child {
 public:
  explicit Child(const std::string& command, rlim_t file_size_limit = RLIM_INFINITY) {
    char log[] = "/tmp/springbench_child_XXXXXX";
    int fd = mkstemp(log);
    if (fd < 0) throw std::runtime_error("mkstemp failed");
    log_ = log;
    pid_ = fork();
    if (pid_ == 0) {
      setpgid(0, 0);
      if (file_size_limit != RLIM_INFINITY) {
        struct rlimit limit {
          file_size_limit, file_size_limit
        };
        setrlimit(RLIMIT_FSIZE, &limit);
      }
      dup2(fd, 1);
      dup2(fd, 2);
      execl("/bin/sh", "sh", "-c", command.c_str(), static_cast<char*>(nullptr));
      _exit(127);
    }
    close(fd);
    if (pid_ < 0) throw std::runtime_error("fork failed");
    setpgid(pid_, pid_);  // as the child does: whichever runs first makes the group
  }
  Child(const Child&) = delete;
  Child& operator=(const Child&) = delete;
  ~Child() {
    if (pid_ > 0 && status_ < 0) wait(0);
    unlink(log_.c_str());
  }
  pid_t pid() const { return pid_; }
  // Whether it has ended (its status then kept).
  bool ended() {
    if (status_ >= 0) return true;
    int st = 0;
    if (waitpid(pid_, &st, WNOHANG) != pid_) return false;
    status_ = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
    return true;
  }
  // The exit status (128 + signal if a signal ended it); -1 after `timeout_s`, when its process
  // group is killed.
  int wait(double timeout_s) {
    for (int i = 0; !ended(); ++i) {
      if (i >= timeout_s * 200) {
        kill(-pid_, SIGKILL);
        kill(pid_, SIGKILL);
        int st = 0;
        waitpid(pid_, &st, 0);
        status_ = 1000;
        timed_out_ = true;
        break;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    return timed_out_ ? -1 : status_;
  }
  std::string output() const {
    std::ifstream in(log_, std::ios::binary);
    return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  }

 private:
  pid_t pid_ = -1;
  int status_ = -1;
  bool timed_out_ = false;
  std::string log_;
};

// A shell command run to its end (at most `timeout_s`; status -1 if it ran longer and was killed).
inline CommandResult run_with_timeout(const std::string& command, double timeout_s = 120,
                                      rlim_t file_size_limit = RLIM_INFINITY) {
  Child child(command, file_size_limit);
  CommandResult r;
  r.status = child.wait(timeout_s);
  r.output = child.output();
  return r;
}

// The runs of a sweep file: "runs/<label>/<integrator>/<N>".
inline std::set<std::string> run_paths(const std::string& path) {
  std::set<std::string> out;
  sb::h5::File f = sb::h5::File::open_read_only(path);
  if (!f.has_child("runs")) return out;
  sb::h5::Location runs = f.open_group("runs");
  for (const auto& l : runs.children())
    for (const auto& i : runs.open_group(l).children())
      for (const auto& n : runs.open_group(l + "/" + i).children()) out.insert("runs/" + l + "/" + i + "/" + n);
  return out;
}

// A fresh, empty folder for one test.
inline std::string temp_dir() {
  char tmpl[] = "/tmp/springbench_test_XXXXXX";
  char* d = mkdtemp(tmpl);
  if (!d) throw std::runtime_error("mkdtemp failed");
  return d;
}

}  // namespace sbtest
