#include "sweep.hpp"

#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <limits>
#include <sstream>

#include <nlohmann/json.hpp>

#include "backends/registry.hpp"
#include "core/environment.hpp"
#include "core/h5.hpp"
#include "core/results_file.hpp"

namespace sb {

namespace {

std::atomic<int> g_signal{0};
extern "C" void on_signal(int sig) { g_signal.store(sig); }

using Clock = std::chrono::steady_clock;

// The driver's own host memory per node: the run's initial state and two downloaded states
// (current and previous frame), each three dvec3/double arrays, and the float copies of the final state.
constexpr size_t kDriverBytesPerNode = 3 * (2 * sizeof(dvec3) + sizeof(double)) + 6 * sizeof(float);

}  // namespace

SignalGuard::SignalGuard() {
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, &old_int_);
  sigaction(SIGTERM, &sa, &old_term_);
}

SignalGuard::~SignalGuard() {
  sigaction(SIGINT, &old_int_, nullptr);
  sigaction(SIGTERM, &old_term_, nullptr);
}

int take_signal() { return g_signal.exchange(0); }

std::string format_duration(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "?";
  long s = std::lround(seconds);
  char buf[32];
  if (s >= 3600)
    std::snprintf(buf, sizeof buf, "%ldh%02ldm", s / 3600, (s / 60) % 60);
  else if (s >= 60)
    std::snprintf(buf, sizeof buf, "%ldm%02lds", s / 60, s % 60);
  else
    std::snprintf(buf, sizeof buf, "%lds", s);
  return buf;
}

double percentile(std::vector<double> values, double q) {
  if (values.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::sort(values.begin(), values.end());
  double pos = q * (values.size() - 1);
  size_t lo = static_cast<size_t>(std::floor(pos));
  size_t hi = std::min(lo + 1, values.size() - 1);
  double frac = pos - lo;
  return values[lo] + (values[hi] - values[lo]) * frac;
}

std::vector<PlannedRun> plan_runs(const SweepPlan& plan) {
  std::vector<PlannedRun> runs;
  for (const BackendEntry* e : plan.backends)
    for (Integrator in : plan.integrators)
      for (int n : plan.grids) {
        double cost = double(n) * n * integrator_info(in).force_evaluations * plan.scenario.substeps *
                      (double(plan.scenario.frames) + plan.scenario.warmup);
        runs.push_back({e, run_label(*e, plan.options), in, n, cost});
      }
  if (runs.empty()) throw UsageError("nothing to run: no available backend was selected");
  return runs;
}

std::vector<int> shard_owners(const std::vector<PlannedRun>& runs, int count) {
  std::vector<size_t> order(runs.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return runs[a].cost > runs[b].cost; });
  std::vector<double> load(static_cast<size_t>(count), 0.0);
  std::vector<int> owner(runs.size(), 0);
  for (size_t i : order) {
    size_t least = static_cast<size_t>(std::min_element(load.begin(), load.end()) - load.begin());
    load[least] += runs[i].cost;
    owner[i] = static_cast<int>(least) + 1;
  }
  return owner;
}

std::vector<PlannedRun> shard_runs(const std::vector<PlannedRun>& runs, int k, int count) {
  std::vector<int> owner = shard_owners(runs, count);
  std::vector<PlannedRun> out;
  for (size_t i = 0; i < runs.size(); ++i)
    if (owner[i] == k) out.push_back(runs[i]);
  return out;
}

void parse_shard(const std::string& flag, const std::string& value, int& k, int& count) {
  auto slash = value.find('/');
  auto digits = [](const std::string& s) {
    return !s.empty() && s.size() <= 6 && s.find_first_not_of("0123456789") == std::string::npos;
  };
  if (slash != std::string::npos && digits(value.substr(0, slash)) && digits(value.substr(slash + 1))) {
    k = std::stoi(value.substr(0, slash));
    count = std::stoi(value.substr(slash + 1));
    if (k >= 1 && count >= 1 && k <= count) return;
  }
  usage_error(flag + ": '" + value + "' is not K/N with 1 <= K <= N (shard K of N, e.g. 1/4)");
}

std::vector<std::string> ignored_options(const BackendEntry& entry, const BackendOptions& options,
                                         const std::vector<std::string>& given) {
  std::vector<std::string> ignored;
  for (const auto& flag : given) {
    bool reads = std::count(entry.reads_options.begin(), entry.reads_options.end(), flag) > 0;
    if (flag == "--renderer" || flag == "--resolution")
      reads = options.render;
    else if (flag == "--gl-device")
      reads = reads || options.render;
    else if (flag == "--render-path")
      reads = options.render && entry.honours_render_path;
    if (!reads) ignored.push_back(flag);
  }
  return ignored;
}

std::string plan_run_json(const SweepPlan& plan, const PlannedRun& run, size_t index) {
  const BackendOptions& o = plan.options;
  const Scenario& sc = plan.scenario;
  auto shape = [](int w, int h) { return w > 0 && h > 0 ? std::to_string(w) + "x" + std::to_string(h) : "default"; };
  nlohmann::ordered_json j;
  j["index"] = index;
  j["label"] = run.label;
  j["backend"] = run.entry->name;
  j["integrator"] = integrator_info(run.integrator).name;
  j["n"] = run.n;
  j["cost"] = run.cost;
  j["scenario_name"] = sc.name;
  j["frames"] = sc.frames;
  j["warmup"] = sc.warmup;
  j["substeps"] = sc.substeps;
  j["diagnostics_every"] = sc.diagnostics_every;
  j["render"] = o.render;
  j["renderer"] = o.renderer;
  j["render_path"] = o.render_path;
  j["resolution"] = shape(o.resolution_x, o.resolution_y);
  j["gl_device"] = o.gl_device;
  j["threads"] = o.threads;
  j["cpu_simd"] = o.cpu_simd;
  j["cpu_stream_stores"] = o.cpu_stream_stores;
  j["cpu_schedule"] = o.cpu_schedule;
  j["block"] = shape(o.block_x, o.block_y);
  j["fuse"] = o.fuse_substeps;
  j["cuda_math"] = o.cuda_math;
  j["cuda_graph"] = o.cuda_graph;
  j["cuda_pdl"] = o.cuda_pdl;
  j["workgroup"] = o.gl_workgroup.text();
  // Only for a backend that reads them, so that the other backends' plans keep their digests.
  if (std::count(run.entry->reads_options.begin(), run.entry->reads_options.end(), "--slabs")) {
    j["slabs"] = o.slabs;
    j["slab_gpus"] = o.slab_gpus;
    j["halo_transport"] = o.halo_transport;
    j["nccl_id_file"] = o.nccl_id_file;
  }
  j["final_states"] = run.n <= plan.final_states_max;
  j["compress"] = plan.deflate_level;
  j["snapshot"] = !plan.snapshot_dir.empty();
  j["snapshot_style"] = plan.snapshot_style;
  j["scenario"] = nlohmann::ordered_json::parse(sc.json);
  // Only where there are some, so that a plan without them keeps its digest.
  if (auto ignored = ignored_options(*run.entry, o, plan.given_options); !ignored.empty())
    j["ignored_options"] = ignored;
  return j.dump();
}

std::string plan_digest(const SweepPlan& plan, const std::vector<PlannedRun>& runs) {
  // FNV-1a over every run's line: the same on every machine that plans the same runs.
  unsigned long long h = 1469598103934665603ull;
  for (size_t i = 0; i < runs.size(); ++i)
    for (char c : plan_run_json(plan, runs[i], i + 1) + "\n") {
      h ^= static_cast<unsigned char>(c);
      h *= 1099511628211ull;
    }
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", h);
  return buf;
}

namespace {

// ---- The plan's checks, before anything is written.

void check_host_memory(const SweepPlan& plan) {
  size_t available = host_memory_available();
  for (const BackendEntry* e : plan.backends) {
    std::unique_ptr<Backend> probe = e->create();
    for (Integrator in : plan.integrators)
      for (int n : plan.grids) {
        MemoryNeed need = probe->memory_need(n, in);
        double host = double(need.host_bytes) + double(kDriverBytesPerNode) * n * n;
        if (host > double(available))
          throw UsageError("grid " + std::to_string(n) + " with " + e->name + "/" + integrator_info(in).name +
                           " needs " + format_bytes(host) + " of host memory, " + format_bytes(double(available)) +
                           " is available");
      }
  }
}

// Where a run's snapshot goes: <label>_<integrator>_<N>.png in --snapshot DIR.
std::string snapshot_path(const SweepPlan& plan, const PlannedRun& pr) {
  return plan.snapshot_dir + "/" + pr.label + "_" + integrator_info(pr.integrator).name + "_" + std::to_string(pr.n) +
         ".png";
}

// The folder is there and writable, or can be made (its nearest existing ancestor is a writable
// folder), and no planned run's picture is there already: an earlier sweep's snapshots are never
// overwritten. Nothing is made here.
void check_snapshot_folder(const SweepPlan& plan, const std::vector<PlannedRun>& runs) {
  if (plan.snapshot_dir.empty()) return;
  namespace fs = std::filesystem;
  std::error_code ec;
  const std::string what = "--snapshot " + plan.snapshot_dir;
  fs::path existing = fs::absolute(plan.snapshot_dir, ec);
  while (!existing.empty() && !fs::exists(existing, ec) && existing != existing.parent_path())
    existing = existing.parent_path();
  if (!fs::is_directory(existing, ec)) throw UsageError(what + ": " + existing.string() + " is not a folder");
  if (access(existing.c_str(), W_OK | X_OK) != 0)
    throw UsageError(what + ": cannot " +
                     (fs::exists(plan.snapshot_dir, ec)
                          ? "write this folder"
                          : "create this folder (" + existing.string() + " is not writable)"));
  for (const PlannedRun& pr : runs) {
    const std::string png = snapshot_path(plan, pr);
    if (fs::exists(png, ec))
      throw UsageError(what + ": " + png +
                       " exists already (snapshots are never overwritten): name another folder or move it");
  }
}

// The folders of --snapshot that this sweep made, removed again (if still empty) unless kept:
// a sweep refused before its first run leaves no folder behind.
class MadeFolders {
 public:
  explicit MadeFolders(const std::string& dir) {
    if (dir.empty()) return;
    namespace fs = std::filesystem;
    std::error_code ec;
    for (fs::path p = fs::absolute(dir, ec); !p.empty() && !fs::exists(p, ec) && p != p.parent_path();
         p = p.parent_path())
      made_.push_back(p);
    fs::create_directories(dir, ec);
    if (ec) {
      discard();
      throw UsageError("--snapshot " + dir + ": cannot create this folder: " + ec.message());
    }
  }
  ~MadeFolders() { discard(); }
  void keep() { made_.clear(); }

 private:
  void discard() {
    std::error_code ec;
    for (const auto& p : made_) std::filesystem::remove(p, ec);  // innermost first; only empty folders go
    made_.clear();
  }
  std::vector<std::filesystem::path> made_;
};

// ---- The output file.

// What kind of thing a path that is not a regular file is, for a message.
std::string file_kind(mode_t mode) {
  if (S_ISDIR(mode)) return "a folder";
  if (S_ISFIFO(mode)) return "a FIFO";
  if (S_ISSOCK(mode)) return "a socket";
  if (S_ISCHR(mode) || S_ISBLK(mode)) return "a device";
  return "not a regular file";
}

// Whether the sweep may write to --out, writing nothing: a new file in a writable folder, or an
// existing springbench sweep file of this schema that holds none of the planned runs (results
// already written are never overwritten, and a file springbench did not make is not touched).
void check_output(const SweepPlan& plan, const std::vector<PlannedRun>& runs) {
  const std::string& path = plan.out_path;
  const std::string what = "--out " + path;
  auto parent = std::filesystem::path(path).parent_path();
  const std::string folder = parent.empty() ? "." : parent.string();
  struct stat st {};
  if (stat(folder.c_str(), &st) != 0 || !S_ISDIR(st.st_mode))
    throw UsageError(what + ": folder " + folder + " does not exist");
  if (stat(path.c_str(), &st) != 0) {
    if (errno != ENOENT) throw UsageError(what + ": " + std::strerror(errno));
    if (access(folder.c_str(), W_OK | X_OK) != 0)
      throw UsageError(what + ": cannot create a file in " + folder + " (" + std::strerror(errno) + ")");
    return;
  }
  // Checked before any HDF5 call: opening a FIFO would wait forever for a writer.
  if (!S_ISREG(st.st_mode))
    throw UsageError(what + " is " + file_kind(st.st_mode) +
                     "; --out names an HDF5 file (a new one, or a springbench sweep file to add runs to)");
  try {
    h5::File f = h5::File::open_read_only(path);
    if (!f.has_attribute("schema_version"))
      throw UsageError(what +
                       " is an HDF5 file but not a springbench sweep file (no schema_version attribute); "
                       "not touching it: choose another --out");
    if (long long schema = f.int_attribute("schema_version"); schema != kSchemaVersion)
      throw UsageError(what + " has schema version " + std::to_string(schema) + ", this springbench writes " +
                       std::to_string(kSchemaVersion) + "; use a new file");
    for (const auto& r : runs)
      if (f.has_child(run_path(r.label, integrator_info(r.integrator).name, r.n)))
        throw UsageError(what + " already holds /" + run_path(r.label, integrator_info(r.integrator).name, r.n) +
                         "; results already written are never overwritten: choose another --out");
  } catch (const h5::H5Error& e) {
    throw UsageError(std::string("--out: ") + e.what());
  }
}

// Opened (or created) once every check has passed; ResultsFile checks the file again (another
// sweep may have written to it since) with the file locked, before it records this sweep.
std::unique_ptr<ResultsFile> open_output(const SweepPlan& plan, const Attributes& shard) {
  try {
    Attributes prov = provenance_attributes(plan.command_line);
    prov.text["scenario_name"] = plan.scenario.name;
    for (const auto& [k, v] : shard.text) prov.text[k] = v;
    for (const auto& [k, v] : shard.integer) prov.integer[k] = v;
    return std::make_unique<ResultsFile>(plan.out_path, prov, plan.deflate_level);
  } catch (const h5::H5Error& e) {
    throw UsageError(std::string("--out: ") + e.what());
  } catch (const OutputFullError& e) {
    throw UsageError("--out " + plan.out_path + ": " + e.what());
  }
}

// Unavailable backends and the hardware the available ones run on go into this sweep's record.
void record_sweep_environment(const SweepPlan& plan, ResultsFile& out) {
  Attributes sweep_attrs;
  std::string unavailable;
  for (const auto& [e, a] : probe_every_backend(plan.options))
    if (!a.available) unavailable += (unavailable.empty() ? "" : "\n") + e->name + ": " + a.reason;
  sweep_attrs.text["unavailable_backends"] = unavailable;
  // The GPUs this sweep was held to (run --gpus gives each shard one), where something chose them.
  if (const char* visible = std::getenv("CUDA_VISIBLE_DEVICES")) sweep_attrs.text["cuda_visible_devices"] = visible;
  for (const BackendEntry* e : plan.backends)
    if (e->environment)
      for (const auto& [k, v] : e->environment(plan.options)) sweep_attrs.text[k] = v;
  try {
    out.add_sweep_attributes(sweep_attrs);
  } catch (const std::exception& e) {
    throw UsageError("--out " + plan.out_path + ": " + e.what());
  }
}

// One renderer for the whole sweep, when rendering is on.
std::unique_ptr<Renderer> make_renderer(const SweepPlan& plan) {
  if (!plan.options.render) return nullptr;
  try {
    return create_renderer(plan.options);
  } catch (const BackendError& e) {
    throw UsageError(std::string(e.what()) + " (use --render off to measure the simulation alone)");
  }
}

}  // namespace

std::unique_ptr<Renderer> check_sweep(const SweepPlan& plan, const std::vector<PlannedRun>& runs) {
  check_host_memory(plan);
  check_snapshot_folder(plan, runs);
  check_output(plan, runs);
  return make_renderer(plan);
}

namespace {

// ---- Each run.

// The progress lines on stderr: run i of n, frames per second, the time left in the run and in
// the sweep (from the runs' cost estimates).
class Progress {
 public:
  Progress(const SweepPlan& plan, const std::vector<PlannedRun>& runs)
      : quiet_(plan.quiet), tty_(isatty(STDERR_FILENO)), count_(runs.size()), sweep_start_(Clock::now()) {
    for (const auto& r : runs) total_cost_ += r.cost;
  }
  void start_run(size_t index, const PlannedRun& run, const std::string& label, long long total_frames, int warmup) {
    index_ = index;
    cost_ = run.cost;
    label_ = label;
    total_frames_ = total_frames;
    run_start_ = last_print_ = Clock::now();
    if (!quiet_)
      std::fprintf(stderr, "[run %zu/%zu] %s: starting (%lld frames, %d warm-up)\n", index_ + 1, count_, label_.c_str(),
                   total_frames_, warmup);
  }
  // After frame f: a line every half second on a terminal (redrawn in place), every 10 s elsewhere.
  void frame_done(long long f) {
    auto now = Clock::now();
    if (quiet_ || std::chrono::duration<double>(now - last_print_).count() <= (tty_ ? 0.5 : 10.0)) return;
    last_print_ = now;
    double elapsed = std::chrono::duration<double>(now - run_start_).count();
    double fps = (f + 1) / elapsed;
    double run_left = (total_frames_ - f - 1) / fps;
    double run_fraction = double(f + 1) / total_frames_;
    double sweep_elapsed = std::chrono::duration<double>(now - sweep_start_).count();
    double progress = (done_cost_ + cost_ * run_fraction) / total_cost_;
    double sweep_left = progress > 0 ? sweep_elapsed * (1 - progress) / progress : std::nan("");
    std::fprintf(stderr, "%s[run %zu/%zu] %s: frame %lld/%lld, %.1f frames/s, run left %s, sweep left ~%s%s",
                 tty_ ? "\r" : "", index_ + 1, count_, label_.c_str(), f + 1, total_frames_, fps,
                 format_duration(run_left).c_str(), format_duration(sweep_left).c_str(), tty_ ? "   " : "\n");
  }
  void end_frames() {
    if (tty_ && !quiet_) std::fprintf(stderr, "\r\033[K");
  }
  void run_written(const RunSummary& s) {
    done_cost_ += cost_;
    if (quiet_) return;
    if (s.status == "ok")
      std::fprintf(stderr, "[run %zu/%zu] %s: ok, median %.3f ms/frame sim, %.3f ms render\n", index_ + 1, count_,
                   label_.c_str(), s.median_sim_ms, s.median_render_ms);
    else
      std::fprintf(stderr, "[run %zu/%zu] %s: %s%s: %s\n", index_ + 1, count_, label_.c_str(), s.status.c_str(),
                   s.status_frame >= 0 ? (" at frame " + std::to_string(s.status_frame)).c_str() : "",
                   s.reason.c_str());
  }

 private:
  bool quiet_, tty_;
  size_t count_, index_ = 0;
  double total_cost_ = 0, done_cost_ = 0, cost_ = 0;
  std::string label_;
  long long total_frames_ = 0;
  Clock::time_point sweep_start_, run_start_, last_print_;
};

// What a run's record says before it runs: its identity, the scenario and the settings.
RunRecord start_record(const SweepPlan& plan, const PlannedRun& pr, const Renderer* renderer) {
  const IntegratorInfo& info = integrator_info(pr.integrator);
  const Scenario& sc = plan.scenario;
  RunRecord rec;
  rec.backend = pr.entry->name;
  rec.label = pr.label;
  rec.integrator = info.name;
  rec.n = pr.n;
  Attributes& at = rec.attributes;
  at.text["scenario"] = sc.json;
  at.text["scenario_name"] = sc.name;
  at.text["integrator_description"] = info.description;
  at.text["stages"] = info.coupled_stages
                          ? (info.passes > 1 ? "coupled: one pass per stage over the whole grid" : "single stage")
                          : "frozen neighbours: an approximation, one pass";
  at.integer["approximation"] = info.approximation ? 1 : 0;
  at.integer["passes_per_substep"] = info.passes;
  at.number["dt"] = sc.dt;
  at.number["h"] = sc.dt / sc.substeps;
  at.integer["substeps"] = sc.substeps;
  at.integer["frames"] = sc.frames;
  at.integer["warmup"] = sc.warmup;
  at.integer["diagnostics_every"] = sc.diagnostics_every;
  at.text["render"] = plan.options.render ? "on" : "off";
  std::string ignored;
  for (const auto& flag : ignored_options(*pr.entry, plan.options, plan.given_options))
    ignored += (ignored.empty() ? "" : " ") + flag;
  if (!ignored.empty()) at.text["ignored_options"] = ignored;
  if (pr.entry->honours_render_path && plan.options.render) at.text["render_path"] = plan.options.render_path;
  if (renderer)
    for (const auto& [k, v] : renderer->run_attributes()) at.text[k] = v;
  at.text["started"] = utc_timestamp();
  return rec;
}

// The frames of one run: each frame's times, and every diagnostics_every frames (and the last)
// the state's energies, its displacement, the divergence check and the converged frame: computed
// by the backend where the state lives when it can (Backend::device_diagnostics), else on the host
// after a download. On return `previous` holds the last state downloaded for the host's
// diagnostics (`current` the diverged one), and `on_device` says which path ran. False if a signal
// ended the run.
bool run_frames(const SweepPlan& plan, const RunSetup& setup, Backend& backend, Progress& progress, RunRecord& rec,
                RunSummary& summary, HostState& current, HostState& previous, bool& on_device) {
  const Scenario& sc = plan.scenario;
  const long long total_frames = static_cast<long long>(sc.frames) + sc.warmup;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  long long release_frame = 0;
  bool moved = false;
  on_device = true;  // until the backend says it has no device path
  if (sc.drag_enabled && setup.drag_node() >= 0)
    release_frame = static_cast<long long>(std::ceil(sc.drag_keyframes.back().frame));
  auto no_diagnostics = [&] {
    rec.max_displacement.push_back(nan);
    rec.kinetic_energy.push_back(nan);
    rec.potential_energy.push_back(nan);
  };
  for (long long f = 0; f < total_frames; ++f) {
    if (g_signal.load()) return false;
    backend.step(f);
    if (plan.options.render) backend.render();
    FrameTimes t = backend.last_frame_times();
    rec.sim_ms.push_back(t.sim_ms);
    rec.render_ms.push_back(plan.options.render ? t.render_ms : 0.0);
    rec.frame_ms.push_back(t.sim_ms + (plan.options.render ? t.render_ms : 0.0));
    bool check = (f % sc.diagnostics_every == 0) || f == total_frames - 1;
    if (!check) {
      no_diagnostics();
      rec.diagnostics_ms.push_back(nan);
      progress.frame_done(f);
      continue;
    }
    const Clock::time_point t0 = Clock::now();
    StateDiagnostics d;
    if (on_device) on_device = backend.device_diagnostics(d);
    if (!on_device) {
      backend.download(current);
      d = host_diagnostics(setup, current, previous);
    }
    rec.diagnostics_ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
    if (d.unbounded_node >= 0) {
      if (on_device) backend.download(current);  // the node's position, for the reason
      const size_t bad = static_cast<size_t>(d.unbounded_node);
      summary.status = "diverged";
      summary.status_frame = f;
      std::ostringstream why;
      const dvec3& x = current.x[bad];
      why << "node " << bad << " (ix " << bad % setup.n() << ", iy " << bad / setup.n() << ") at (" << x.x << ", "
          << x.y << ", " << x.z << ") is non-finite or beyond " << setup.divergence_distance()
          << " of the layout's centre";
      summary.reason = why.str();
      rec.attributes.integer["status_node"] = static_cast<long long>(bad);
      no_diagnostics();
      return true;
    }
    rec.max_displacement.push_back(d.max_displacement);
    rec.kinetic_energy.push_back(d.kinetic);
    rec.potential_energy.push_back(d.potential);
    // Converged: the first frame from the drag's release on whose displacement is under the
    // threshold, once the grid has moved by more than it at least once.
    if (d.max_displacement >= sc.convergence_threshold) moved = true;
    if (summary.converged_frame < 0 && moved && f >= release_frame && d.max_displacement < sc.convergence_threshold)
      summary.converged_frame = f;
    if (!on_device) std::swap(previous, current);
    progress.frame_done(f);
  }
  return true;
}

// After the frames: an ok run's final state (up to --final-states-max) and snapshot, and the
// bytes a frame moves.
void record_final_state(const SweepPlan& plan, const PlannedRun& pr, const RunSetup& setup,
                        const HostState& final_state, Backend& backend, Renderer* renderer, RunSummary& summary,
                        RunRecord& rec) {
  if (pr.n <= plan.final_states_max && summary.status == "ok") {
    rec.final_positions.resize(final_state.nodes() * 3);
    rec.final_velocities.resize(final_state.nodes() * 3);
    for (size_t i = 0; i < final_state.nodes(); ++i) {
      rec.final_positions[3 * i + 0] = static_cast<float>(final_state.x[i].x);
      rec.final_positions[3 * i + 1] = static_cast<float>(final_state.x[i].y);
      rec.final_positions[3 * i + 2] = static_cast<float>(final_state.x[i].z);
      rec.final_velocities[3 * i + 0] = static_cast<float>(final_state.v[i].x);
      rec.final_velocities[3 * i + 1] = static_cast<float>(final_state.v[i].y);
      rec.final_velocities[3 * i + 2] = static_cast<float>(final_state.v[i].z);
    }
  }
  if (!plan.snapshot_dir.empty() && renderer && summary.status == "ok") {
    // A picture that cannot be written (a full disk) leaves no file and no snapshot attribute;
    // the run's measurements stand, and the sweep's exit status says a snapshot is missing.
    const std::string png = snapshot_path(plan, pr);
    try {
      std::string style = plan.snapshot_style == "mesh"
                              ? "mesh: " + renderer->write_mesh_png(png, setup, final_state)
                              : (renderer->write_png(png), "points: the last frame as the renderer drew it");
      rec.attributes.text["snapshot_style"] = style;
      rec.attributes.text["snapshot"] = png;
    } catch (const std::exception& e) {
      summary.snapshot_error = e.what();
      rec.attributes.text["snapshot_error"] = e.what();
    }
  }
  double bytes = backend.bytes_per_substep() * plan.scenario.substeps;
  if (bytes > 0) rec.attributes.number["bytes_per_frame"] = bytes;
}

// Sets up and runs one run; a failure once started is the run's status. False if a signal ended it.
bool execute_run(const SweepPlan& plan, const PlannedRun& pr, Renderer* renderer, Progress& progress, RunRecord& rec,
                 RunSummary& summary) {
  std::unique_ptr<Backend> backend = pr.entry->create();
  try {
    RunSetup setup(plan.scenario, pr.n, pr.integrator);
    if (renderer) renderer->begin_run(setup);
    rec.attributes.number["divergence_distance"] = setup.divergence_distance();
    backend->init(setup, plan.options, renderer);
    for (const auto& [k, v] : backend->run_attributes()) rec.attributes.text[k] = v;
    // The first check's displacement is measured from the initial state as the backend holds it
    // (float32 backends round it), as device diagnostics measure it.
    HostState current, previous;
    backend->download(previous);
    bool on_device = false;
    if (!run_frames(plan, setup, *backend, progress, rec, summary, current, previous, on_device)) return false;
    rec.attributes.text["diagnostics"] =
        on_device ? "device: " + backend->device_diagnostics_description()
                  : "host: the state downloaded at each check and its terms computed in double on the host";
    // The final state for the record and the mesh snapshot: with device diagnostics it is still on
    // the device (the last frame is always checked, so it is the last checked state).
    const bool mesh_snapshot = !plan.snapshot_dir.empty() && renderer && plan.snapshot_style == "mesh";
    if (on_device && summary.status == "ok" && (pr.n <= plan.final_states_max || mesh_snapshot))
      backend->download(previous);
    // Again after the frames: some are measured over them (cpu_omp's cpu_thread_*).
    for (const auto& [k, v] : backend->run_attributes()) rec.attributes.text[k] = v;
    // The final state: the last downloaded one (the last frame is always checked).
    record_final_state(plan, pr, setup, summary.status == "diverged" ? current : previous, *backend, renderer, summary,
                       rec);
  } catch (const std::exception& e) {
    summary.status = "failed";
    summary.reason = e.what();
  }
  return true;
}

// ---- Its record.

// The status, and for an ok run the statistics over the measured frames (warm-up dropped; never
// over a diverged run), into the record's attributes and the summary.
void record_outcome(const Scenario& sc, RunRecord& rec, RunSummary& summary) {
  Attributes& at = rec.attributes;
  at.text["status"] = summary.status;
  at.text["status_reason"] = summary.reason;
  at.integer["status_frame"] = summary.status_frame;
  at.integer["converged_frame"] = summary.converged_frame;
  at.text["finished"] = utc_timestamp();
  if (summary.status != "ok") return;
  std::vector<double> sim(rec.sim_ms.begin() + sc.warmup, rec.sim_ms.end());
  std::vector<double> ren(rec.render_ms.begin() + sc.warmup, rec.render_ms.end());
  std::vector<double> frm(rec.frame_ms.begin() + sc.warmup, rec.frame_ms.end());
  summary.median_sim_ms = percentile(sim, 0.5);
  summary.p10_sim_ms = percentile(sim, 0.1);
  summary.p90_sim_ms = percentile(sim, 0.9);
  summary.median_render_ms = percentile(ren, 0.5);
  summary.median_frame_ms = percentile(frm, 0.5);
  at.number["median_sim_ms"] = summary.median_sim_ms;
  at.number["p10_sim_ms"] = summary.p10_sim_ms;
  at.number["p90_sim_ms"] = summary.p90_sim_ms;
  at.number["median_render_ms"] = summary.median_render_ms;
  at.number["p10_render_ms"] = percentile(ren, 0.1);
  at.number["p90_render_ms"] = percentile(ren, 0.9);
  at.number["median_frame_ms"] = summary.median_frame_ms;
  at.number["p10_frame_ms"] = percentile(frm, 0.1);
  at.number["p90_frame_ms"] = percentile(frm, 0.9);
  if (at.number.count("bytes_per_frame") && summary.median_sim_ms > 0) {
    summary.achieved_gbs = at.number["bytes_per_frame"] / (summary.median_sim_ms * 1e-3) / 1e9;
    at.number["achieved_gbs"] = summary.achieved_gbs;
  }
}

}  // namespace

SweepResult run_sweep(const SweepPlan& plan) {
  std::vector<PlannedRun> runs = plan_runs(plan);
  // A shard's record says which part of which plan it ran, for springbench merge --shards.
  Attributes shard;
  if (plan.shard_count > 0) {
    size_t planned = runs.size();
    shard.text["shard"] = std::to_string(plan.shard_index) + "/" + std::to_string(plan.shard_count);
    shard.integer["shard_index"] = plan.shard_index;
    shard.integer["shard_count"] = plan.shard_count;
    shard.integer["plan_runs"] = static_cast<long long>(planned);
    shard.text["plan_digest"] = plan_digest(plan, runs);
    runs = shard_runs(runs, plan.shard_index, plan.shard_count);
    shard.integer["shard_runs"] = static_cast<long long>(runs.size());
  }
  // Every check first, then the snapshot folder and the output file: a refused sweep writes nothing.
  std::unique_ptr<Renderer> renderer = check_sweep(plan, runs);
  MadeFolders snapshot_folders(plan.snapshot_dir);
  std::unique_ptr<ResultsFile> out = open_output(plan, shard);
  snapshot_folders.keep();
  record_sweep_environment(plan, *out);
  if (plan.shard_count > 0 && !plan.quiet)
    std::fprintf(stderr, "springbench: shard %d/%d: %zu of the plan's %lld runs\n", plan.shard_index, plan.shard_count,
                 runs.size(), shard.integer.at("plan_runs"));
  for (const auto& note : plan.notes) std::fprintf(stderr, "springbench: %s\n", note.c_str());

  // SIGINT/SIGTERM end the sweep between frames: the run in progress is dropped, the file stays whole.
  SignalGuard signals;
  SweepResult result;
  Progress progress(plan, runs);
  for (size_t ri = 0; ri < runs.size(); ++ri) {
    const PlannedRun& pr = runs[ri];
    const Scenario& sc = plan.scenario;
    std::string label = pr.label + " " + integrator_info(pr.integrator).name + " " + std::to_string(pr.n) + "^2";
    RunSummary summary{pr.label, integrator_info(pr.integrator).name, pr.n, "ok", "", -1};
    RunRecord rec = start_record(plan, pr, renderer.get());
    progress.start_run(ri, pr, label, static_cast<long long>(sc.frames) + sc.warmup, sc.warmup);
    bool finished = execute_run(plan, pr, renderer.get(), progress, rec, summary);
    progress.end_frames();
    if (!finished) {
      result.interrupted = true;
      std::fprintf(stderr, "springbench: interrupted during %s; that run is dropped, %zu finished runs are in %s\n",
                   label.c_str(), result.runs.size(), plan.out_path.c_str());
      break;
    }
    record_outcome(sc, rec, summary);
    try {
      out->write_run(rec);
    } catch (const std::exception& e) {
      // The file is full or failed: the sweep ends here, with the runs already in the file kept.
      throw std::runtime_error("writing " + label + " to " + plan.out_path + ": " + e.what() +
                               "; that run is lost, the " + std::to_string(result.runs.size()) +
                               " runs finished before it are in the file");
    }
    progress.run_written(summary);
    if (!summary.snapshot_error.empty())
      std::fprintf(stderr, "springbench: %s: no snapshot: %s; the run is kept without one\n", label.c_str(),
                   summary.snapshot_error.c_str());
    result.runs.push_back(summary);
  }
  return result;
}

void print_summary_table(const SweepResult& result, const std::string& out_path) {
  std::printf("%-11s %-20s %6s  %-8s %12s %21s %10s %10s %8s %9s\n", "backend", "integrator", "N", "status", "sim ms",
              "sim p10-p90", "render ms", "frame ms", "GB/s", "converged");
  for (const auto& r : result.runs) {
    if (r.status == "ok") {
      char spread[64], gbs[32], conv[32];
      std::snprintf(spread, sizeof spread, "%.3f-%.3f", r.p10_sim_ms, r.p90_sim_ms);
      std::snprintf(gbs, sizeof gbs, r.achieved_gbs > 0 ? "%.1f" : "-", r.achieved_gbs);
      std::snprintf(conv, sizeof conv, r.converged_frame >= 0 ? "%lld" : "no", r.converged_frame);
      std::printf("%-11s %-20s %6d  %-8s %12.3f %21s %10.3f %10.3f %8s %9s\n", r.backend.c_str(), r.integrator.c_str(),
                  r.n, "ok", r.median_sim_ms, spread, r.median_render_ms, r.median_frame_ms, gbs, conv);
    } else {
      std::string where = r.status_frame >= 0 ? " at frame " + std::to_string(r.status_frame) : "";
      std::printf("%-11s %-20s %6d  %-8s%s: %s\n", r.backend.c_str(), r.integrator.c_str(), r.n, r.status.c_str(),
                  where.c_str(), r.reason.c_str());
    }
  }
  size_t no_snapshot = 0;
  for (const auto& r : result.runs) no_snapshot += !r.snapshot_error.empty();
  std::string missing = no_snapshot ? "; " + std::to_string(no_snapshot) + " snapshot" + (no_snapshot == 1 ? "" : "s") +
                                          " could not be written"
                                    : "";
  std::printf("%zu runs written to %s%s%s\n", result.runs.size(), out_path.c_str(),
              result.interrupted ? " (sweep interrupted)" : "", missing.c_str());
}

}  // namespace sb
