// springbench_microbench: Google Benchmark (1.7.1) timings of one frame of every selected
// backend x integrator x grid, registered at run time from the backend registry, for the
// perf-regression gate (scripts/perf_gate.py). `springbench_microbench --help` says how.
//
// A benchmark is `frame/<backend>/<integrator>/<N>` (Google Benchmark adds "/manual_time"). One
// iteration is one frame (Backend::step, blocking: setup.substeps() substeps), and its time is the
// backend's own measurement of the frame's simulation work (FrameTimes::sim_ms: CUDA events, GL
// timer queries, steady_clock on the CPU) handed to Google Benchmark with SetIterationTime, so
// real_time in the output is that time (manual time) and cpu_time is only the host's.
//
// A benchmark runs in episodes, each one the scenario's own run: a backend made and initialised
// from the initial state, its warm-up frames run untimed, then timed frames up to the scenario's
// warm-up + frames, after which a fresh episode starts (untimed). An episode lives on across
// Google Benchmark's calls of that benchmark (its iteration-count trials and each repetition).
// So every timed frame is one of the frames the sweep times too, never a frame of a grid run on
// far past its scenario (explicit Euler blows up there, and NaN arithmetic times differently).
// A state that has left the scenario's bounds at the end of an episode or a call fails the
// benchmark: a diverged run has no timings. Rendering is off: the simulation alone is timed.
//
// Repetitions and the minimum time are given with Google Benchmark's own flags (defaults are
// added here when they are not given) rather than with ->Repetitions() / ->MinTime(), which would
// put "/repeats:9" or "/min_time:..." into every name and so make runs made with other settings
// impossible to match by name.
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <map>
#include <memory>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "backends/registry.hpp"
#include "bench/driver/cli_parse.hpp"
#include "bench/scalar_reference.hpp"
#include "core/backend.hpp"
#include "core/environment.hpp"
#include "core/integrators.hpp"
#include "core/model.hpp"
#include "core/scenario.hpp"

namespace sb {
namespace {

const char* kHelp = R"(springbench_microbench: Google Benchmark timings of one frame of every selected backend x
integrator x grid size (rendering off), for scripts/perf_gate.py.

usage: springbench_microbench [options] [Google Benchmark flags]

  --short                CPU-only short mode for CI: --backends cpu_naive,cpu_omp --grids 32,64
                         --warmup 3 and a minimum time of 0.03 s per repetition
  --backends LIST        backend names, "gpu" (every available backend of the default sweep
                         except cpu_*: the default), or "all" (every available backend of the
                         default sweep, and cpu_scalar_reference); an unavailable backend is
                         skipped with a note on stderr. cpu_scalar_reference is not a backend: a
                         plain scalar gather loop of the same semi-implicit Euler step (float4
                         state, no SIMD, no constraints), timed for semi_implicit_euler only, so
                         that cpu_omp can be set against it (the ratio is printed at the end)
  --integrators LIST     integrator names or "all" (default: the paper's five)
  --grids LIST           grid sizes N of N x N grids (default 64,128,256,512,1024,2048)
  --scenario NAME|FILE   built-in scenario or JSON file (default: paper)
  --substeps S           substeps per frame (default: the scenario's)
  --warmup W             frames of each episode run untimed (default 10); an episode is the
                         scenario's warm-up + frames, then the backend starts again from the
                         initial state, so no timed frame lies past the scenario's run
  --threads T            OpenMP threads for cpu_omp (default: OMP_NUM_THREADS or every core)
  --cpu-simd P           cpu_omp's vector kernel: auto (default), scalar, avx2 or avx512
  --cpu-stream-stores on|off   --cpu-schedule guided|dynamic|static   as for springbench run
  --block WxH            CUDA block shape (default 8x8)
  --cuda-math exact|fast --cuda-graph on|off --cuda-pdl on|off --fuse K   as for springbench run
  --gl-device D          EGL device: auto, nvidia, llvmpipe, or an index
  --workgroup N|WxH      gl_compute work group: N consecutive nodes (default 256), or a tile of W
                         columns by H rows of the grid, dispatched in 2-D
  --help                 this text
  --version              the version and the commit it was built from ("-dirty": uncommitted changes)

Google Benchmark flags pass through; these defaults are added when not given:
  --benchmark_repetitions=9 (the gate needs 9 or more)   --benchmark_min_time=0.05 (0.03 with --short)
Useful ones: --benchmark_out=FILE.json --benchmark_out_format=json --benchmark_filter=REGEX
             --benchmark_list_tests=true

cpu_omp against plain scalar code, one thread, 512^2, in one run:
  springbench_microbench --backends cpu_omp,cpu_scalar_reference --integrators semi_implicit_euler
      --grids 512 --threads 1 --benchmark_enable_random_interleaving=true

Each benchmark is frame/<backend>/<integrator>/<N>/manual_time; its real_time is the mean over
the repetition's frames of the backend's own frame time (CUDA events, GL timer queries, or
steady_clock on the CPU). Counters: node_updates_per_s (nodes x substeps per second),
bytes_per_frame and bytes_per_s (from the backend's bytes per substep; the achieved bandwidth),
episodes (fresh starts from the initial state) and, on an NVIDIA GPU, sm_clock_mhz (the SM clock
just after the repetition, from nvidia-smi). A grid that diverges fails its benchmark. Every
registered backend is probed first, as springbench run does (the CUDA context that leaves holds
the GPU's clock up for the GL backends too).

Exit status: 0 when every benchmark ran, 1 when one failed or none could be registered, 2 for a
bad option (one line on stderr).
)";

struct Config {
  bool short_mode = false;
  std::string backends;  // "" = the mode's default
  std::string integrators;
  std::string grids;
  std::string scenario = "paper";
  int substeps = 0;  // 0: the scenario's
  int warmup = -1;   // -1: the mode's default
  BackendOptions options;
  std::vector<std::string> passthrough;  // argv[0] and the Google Benchmark flags
};

// Our options first (--flag value or --flag=value); everything that starts with --benchmark_ or
// is Google Benchmark's --v goes to Google Benchmark.
Config parse_command_line(int argc, char** argv, bool& help, bool& version) {
  Config c;
  c.options.render = false;
  c.passthrough.push_back(argv[0]);
  const std::set<std::string> valued = {
      "--backends",     "--integrators", "--grids",      "--scenario",  "--substeps", "--warmup",
      "--threads",      "--block",       "--gl-device",  "--workgroup", "--cpu-simd", "--cpu-stream-stores",
      "--cpu-schedule", "--cuda-math",   "--cuda-graph", "--cuda-pdl",  "--fuse"};
  for (int i = 1; i < argc; ++i) {
    std::string a = argv[i];
    if (a.rfind("--benchmark_", 0) == 0 || a.rfind("--v=", 0) == 0) {
      c.passthrough.push_back(a);
      continue;
    }
    if (a == "--help" || a == "-h") {
      help = true;
      continue;
    }
    if (a == "--version") {
      version = true;
      continue;
    }
    if (a == "--short") {
      c.short_mode = true;
      continue;
    }
    std::string flag = a, value;
    auto eq = a.find('=');
    if (eq != std::string::npos) {
      flag = a.substr(0, eq);
      value = a.substr(eq + 1);
    }
    if (!valued.count(flag)) throw UsageError("unknown option '" + a + "' (see springbench_microbench --help)");
    if (eq == std::string::npos) {
      if (i + 1 >= argc) throw UsageError(flag + " needs a value");
      value = argv[++i];
    }
    if (flag == "--backends")
      c.backends = value;
    else if (flag == "--integrators")
      c.integrators = value;
    else if (flag == "--grids")
      c.grids = value;
    else if (flag == "--scenario")
      c.scenario = value;
    else if (flag == "--substeps")
      c.substeps = static_cast<int>(parse_int(flag, value, 1, 100000));
    else if (flag == "--warmup")
      c.warmup = static_cast<int>(parse_int(flag, value, 0, 1000000));
    else if (flag == "--threads")
      c.options.threads = static_cast<int>(parse_int(flag, value, 1, 4096));
    else if (flag == "--cpu-simd")
      c.options.cpu_simd = parse_cpu_simd(flag, value);
    else if (flag == "--cpu-stream-stores")
      c.options.cpu_stream_stores = parse_on_off(flag, value);
    else if (flag == "--cpu-schedule")
      c.options.cpu_schedule = parse_cpu_schedule(flag, value);
    else if (flag == "--block") {
      parse_shape(flag, value, c.options.block_x, c.options.block_y, 1, 1024);
      if (c.options.block_x * c.options.block_y > 1024)
        throw UsageError("--block: " + value + " has more than 1024 threads");
    } else if (flag == "--gl-device")
      c.options.gl_device = value;
    else if (flag == "--workgroup")
      c.options.gl_workgroup = parse_workgroup(flag, value);
    else if (flag == "--fuse")
      c.options.fuse_substeps = static_cast<int>(parse_int(flag, value, 1, 64));
    else if (flag == "--cuda-math") {
      if (value != "exact" && value != "fast") throw UsageError("--cuda-math: '" + value + "' is not exact or fast");
      c.options.cuda_math = value;
    } else if (flag == "--cuda-graph")
      c.options.cuda_graph = parse_on_off(flag, value);
    else if (flag == "--cuda-pdl")
      c.options.cuda_pdl = parse_on_off(flag, value);
  }
  return c;
}

bool has_flag(const std::vector<std::string>& args, const std::string& name) {
  for (const auto& a : args)
    if (a.rfind(name + "=", 0) == 0 || a == name) return true;
  return false;
}

// ---- cpu_scalar_reference: bench/scalar_reference.hpp behind the Backend interface, so that it
// runs in the same episodes and is timed the same way as the CPU backends. Not in the registry.

constexpr const char* kScalarReference = "cpu_scalar_reference";

class ScalarReferenceBench final : public Backend {
 public:
  MemoryNeed memory_need(int n, Integrator) const override {
    return {4 * sizeof(ScalarReference::Float4) * static_cast<size_t>(n) * n, 0};
  }
  void init(const RunSetup& setup, const BackendOptions&, Renderer*) override {
    if (setup.integrator() != Integrator::SemiImplicitEuler)
      throw BackendError(std::string(kScalarReference) + " runs semi_implicit_euler only");
    sim_ = std::make_unique<ScalarReference>(setup);
    nodes_ = double(setup.nodes());
  }
  void step(long long) override {
    auto t0 = std::chrono::steady_clock::now();
    sim_->step_frame();
    auto t1 = std::chrono::steady_clock::now();
    times_.sim_ms = std::chrono::duration<double, std::milli>(t1 - t0).count();
  }
  void render() override {}
  void download(HostState& out) override { sim_->download(out); }
  FrameTimes last_frame_times() const override { return times_; }
  double bytes_per_substep() const override { return ScalarReference::kBytesPerNode * nodes_; }
  std::map<std::string, std::string> run_attributes() const override {
    return {{"threads", "1"}, {"cpu_simd", "scalar"}, {"precision", "float32"}};
  }

 private:
  std::unique_ptr<ScalarReference> sim_;
  FrameTimes times_;
  double nodes_ = 0;
};

const BackendEntry& scalar_reference_entry() {
  static const BackendEntry entry = [] {
    BackendEntry e;
    e.name = kScalarReference;
    e.description = "a plain scalar gather loop of the semi-implicit Euler step (not a backend)";
    e.in_default_sweep = false;
    e.probe = [](const BackendOptions&) { return Availability{true, "plain scalar code, one thread"}; };
    e.create = [] { return std::unique_ptr<Backend>(new ScalarReferenceBench()); };
    return e;
  }();
  return entry;
}

// The display reporter Google Benchmark would make (it honours --benchmark_format), keeping each
// benchmark's median (or only) real time for the ratio printed at the end.
class MedianKeepingReporter final : public benchmark::BenchmarkReporter {
 public:
  MedianKeepingReporter() : inner_(benchmark::CreateDefaultDisplayReporter()) {}
  bool ReportContext(const Context& context) override { return inner_->ReportContext(context); }
  void ReportRuns(const std::vector<Run>& runs) override {
    for (const Run& r : runs) {
      if (r.error_occurred) continue;
      const std::string name = r.run_name.function_name;
      if (r.run_type == Run::RT_Aggregate && r.aggregate_name == "median")
        medians_[name] = r.GetAdjustedRealTime();
      else if (r.run_type == Run::RT_Iteration && r.repetitions <= 1)
        medians_[name] = r.GetAdjustedRealTime();
    }
    inner_->ReportRuns(runs);
  }
  void Finalize() override { inner_->Finalize(); }
  const std::map<std::string, double>& medians() const { return medians_; }

 private:
  std::unique_ptr<benchmark::BenchmarkReporter> inner_;
  std::map<std::string, double> medians_;  // frame/<backend>/<integrator>/<N> -> ms per frame
};

// cpu_omp's speed over cpu_scalar_reference's wherever both ran at one grid size.
void print_reference_ratios(const std::map<std::string, double>& medians, const std::string& omp_label) {
  const std::string prefix = std::string("frame/") + kScalarReference + "/semi_implicit_euler/";
  for (const auto& [name, ref_ms] : medians) {
    if (name.rfind(prefix, 0) != 0) continue;
    const std::string n = name.substr(prefix.size());
    auto omp = medians.find("frame/cpu_omp/semi_implicit_euler/" + n);
    if (omp == medians.end() || !(omp->second > 0)) continue;
    std::fprintf(stderr,
                 "springbench_microbench: cpu_omp over %s, semi_implicit_euler %s^2: %.2fx the node updates per "
                 "second (median ms per frame: %s %.4g, cpu_omp %.4g; cpu_omp %s)\n",
                 kScalarReference, n.c_str(), ref_ms / omp->second, kScalarReference, ref_ms, omp->second,
                 omp_label.c_str());
  }
}

// ---- The benchmarks.

struct Case {
  const BackendEntry* entry;
  Integrator integrator;
  int n;
  std::string name;
};

// The backend of the benchmark that runs now, kept alive across Google Benchmark's calls of that
// benchmark; replaced (the old one freed first) when another benchmark starts.
struct Live {
  std::string name;
  std::unique_ptr<RunSetup> setup;
  std::unique_ptr<Backend> backend;
  long long frame = 0;     // the next frame of the current episode
  long long episodes = 0;  // episodes started for this benchmark
  std::string label;
  void reset() {
    backend.reset();
    setup.reset();
    name.clear();
    frame = 0;
    episodes = 0;
    label.clear();
  }
};

Live g_live;
Scenario g_scenario;
BackendOptions g_options;
int g_warmup = 10;
long long g_horizon = 110;  // the scenario's warm-up + frames: where every integrator is known to stay finite
std::map<std::string, std::string> g_failed;  // benchmark -> why
bool g_sample_sm_clock = false;               // nvidia-smi is here: each GPU benchmark records the SM clock

std::string attributes_label(const std::map<std::string, std::string>& attrs) {
  std::string out;
  for (const auto& [k, v] : attrs) {
    if (v.size() > 24) continue;  // long descriptions (layout, timer, GL strings) stay out of the label
    out += (out.empty() ? "" : " ") + k + "=" + v;
  }
  return out;
}

void fail(benchmark::State& state, const Case& c, const std::string& why) {
  std::fprintf(stderr, "springbench_microbench: %s: %s\n", c.name.c_str(), why.c_str());
  g_failed[c.name] = why;
  g_live.reset();
  state.SkipWithError(why.c_str());
}

// Empty unless the backend's state has left the scenario's bounds: then where and when.
std::string divergence(Backend& b) {
  HostState s;
  b.download(s);
  size_t bad = 0;
  if (state_is_bounded(s, g_live.setup->layout_centre(), g_live.setup->divergence_distance(), bad)) return "";
  return "diverged by frame " + std::to_string(g_live.frame) + " of an episode (node " + std::to_string(bad) +
         "): its frames are not timings of the scenario";
}

// An episode: a fresh backend from the scenario's initial state, its warm-up frames run untimed,
// then timed frames up to the scenario's horizon. Frames never go past the horizon, so every
// timed frame is a frame of the scenario's own run (an explicit-Euler grid run on for thousands
// of frames blows up, and NaN arithmetic has timings of its own).
void start_episode(const Case& c) {
  g_live.backend.reset();  // the old one's memory first
  g_live.backend = c.entry->create();
  g_live.backend->init(*g_live.setup, g_options, nullptr);
  if (g_live.label.empty()) g_live.label = attributes_label(g_live.backend->run_attributes());
  for (g_live.frame = 0; g_live.frame < g_warmup; ++g_live.frame) g_live.backend->step(g_live.frame);
  ++g_live.episodes;
}

void run_frames(benchmark::State& state, const Case& c) {
  if (auto f = g_failed.find(c.name); f != g_failed.end()) {  // failed in an earlier call: not retried
    state.SkipWithError(f->second.c_str());
    return;
  }
  if (g_live.name != c.name) {
    g_live.reset();
    try {
      g_live.setup = std::make_unique<RunSetup>(g_scenario, c.n, c.integrator);
      start_episode(c);
      g_live.name = c.name;
    } catch (const std::exception& e) {
      fail(state, c, std::string("init: ") + e.what());
      return;
    }
  }
  try {
    for (auto _ : state) {
      if (g_live.frame >= g_horizon) {  // untimed: manual time counts only what SetIterationTime is given
        if (std::string why = divergence(*g_live.backend); !why.empty()) return fail(state, c, why);
        start_episode(c);
      }
      g_live.backend->step(g_live.frame++);
      double ms = g_live.backend->last_frame_times().sim_ms;
      if (!(ms > 0) || !std::isfinite(ms)) {
        fail(state, c, "the backend reported a frame time of " + std::to_string(ms) + " ms");
        return;
      }
      state.SetIterationTime(ms * 1e-3);
    }
    // Not timed: a run that has blown up has no timings.
    if (std::string why = divergence(*g_live.backend); !why.empty()) return fail(state, c, why);
  } catch (const std::exception& e) {
    fail(state, c, std::string("step: ") + e.what());
    return;
  }
  Backend& b = *g_live.backend;
  const double iters = static_cast<double>(state.iterations());
  const double substeps = g_live.setup->substeps();
  const double nodes = static_cast<double>(g_live.setup->nodes());
  state.counters["node_updates_per_s"] = benchmark::Counter(nodes * substeps * iters, benchmark::Counter::kIsRate);
  double bytes_per_frame = b.bytes_per_substep() * substeps;
  if (bytes_per_frame > 0) {
    state.counters["bytes_per_frame"] =
        benchmark::Counter(bytes_per_frame, benchmark::Counter::kDefaults, benchmark::Counter::kIs1024);
    state.counters["bytes_per_s"] = benchmark::Counter(bytes_per_frame * iters, benchmark::Counter::kIsRate);
  }
  state.counters["episodes"] = benchmark::Counter(static_cast<double>(g_live.episodes));
  // The SM clock just after the timed frames (the driver takes seconds to change it), so that a
  // baseline made at another clock shows; not for CPU backends.
  if (g_sample_sm_clock && c.entry->name.rfind("cpu_", 0) != 0)
    state.counters["sm_clock_mhz"] = benchmark::Counter(std::atof(nvidia_smi_query("clocks.sm").c_str()));
  state.SetLabel(g_live.label);
}

int run(int argc, char** argv) {
  bool help = false, version = false;
  Config cfg = parse_command_line(argc, argv, help, version);
  if (help) {
    std::fputs(kHelp, stdout);
    return 0;
  }
  if (version) {  // make_gpu_baseline.sh reads the commit before spending GPU time
    std::fputs(version_line("springbench_microbench").c_str(), stdout);
    return 0;
  }

  // The mode's defaults.
  if (cfg.backends.empty()) cfg.backends = cfg.short_mode ? "cpu_naive,cpu_omp" : "gpu";
  if (cfg.grids.empty()) cfg.grids = cfg.short_mode ? "32,64" : "64,128,256,512,1024,2048";
  if (cfg.warmup < 0) cfg.warmup = cfg.short_mode ? 3 : 10;
  if (!has_flag(cfg.passthrough, "--benchmark_repetitions")) cfg.passthrough.push_back("--benchmark_repetitions=9");
  if (!has_flag(cfg.passthrough, "--benchmark_min_time"))
    cfg.passthrough.push_back(cfg.short_mode ? "--benchmark_min_time=0.03" : "--benchmark_min_time=0.05");

  try {
    g_scenario = load_scenario(cfg.scenario);
  } catch (const ScenarioError& e) {
    throw UsageError(std::string("--scenario: ") + e.what());
  }
  if (cfg.substeps > 0) g_scenario.substeps = cfg.substeps;
  g_scenario.json = scenario_to_json(g_scenario);
  g_options = cfg.options;
  g_warmup = cfg.warmup;
  g_horizon = static_cast<long long>(g_scenario.warmup) + g_scenario.frames;
  if (g_warmup >= g_horizon)
    throw UsageError("--warmup " + std::to_string(g_warmup) + " leaves no timed frame in the scenario's " +
                     std::to_string(g_horizon) + "-frame run");

  std::vector<int> grids;
  for (const auto& g : split_list(cfg.grids)) grids.push_back(static_cast<int>(parse_int("--grids", g, 4, 32768)));
  if (grids.empty()) throw UsageError("--grids: no sizes given");
  for (int n : grids) {
    try {
      check_nodes_fit(g_scenario, n);
    } catch (const ScenarioError& e) {
      throw UsageError(e.what());
    }
  }

  std::vector<Integrator> integrators;
  if (cfg.integrators.empty()) {
    for (const auto& i : all_integrators())
      if (i.in_default_sweep) integrators.push_back(i.id);
  } else {
    for (const auto& name : split_list(cfg.integrators)) {
      if (name == "all") {
        for (const auto& i : all_integrators()) integrators.push_back(i.id);
        continue;
      }
      auto id = parse_integrator(name);
      if (!id)
        throw UsageError("--integrators: unknown integrator '" + name + "' (known: " + integrator_names() +
                         ", or all)");
      integrators.push_back(*id);
    }
    if (integrators.empty()) throw UsageError("--integrators: none given");
  }

  // Backends: by name (checked against the registry), or every available one of the default sweep.
  std::vector<const BackendEntry*> selected;
  std::string known;
  for (const auto& e : backend_registry()) known += (known.empty() ? "" : ", ") + e.name;
  if (cfg.backends == "gpu" || cfg.backends == "all") {
    for (const auto& e : backend_registry())
      if (e.in_default_sweep && (cfg.backends == "all" || e.name.rfind("cpu_", 0) != 0)) selected.push_back(&e);
    if (cfg.backends == "all") selected.push_back(&scalar_reference_entry());
  } else {
    for (const auto& name : split_list(cfg.backends)) {
      const BackendEntry* e = name == kScalarReference ? &scalar_reference_entry() : find_backend(name);
      if (!e)
        throw UsageError("--backends: unknown backend '" + name + "' (known: " + known + ", " + kScalarReference +
                         ", or gpu, all)");
      selected.push_back(e);
    }
    if (selected.empty()) throw UsageError("--backends: none given");
  }

  // Google Benchmark's flags (it removes those it knows from argv; anything left is an error).
  std::vector<char*> gb_argv;
  for (auto& a : cfg.passthrough) gb_argv.push_back(a.data());
  gb_argv.push_back(nullptr);
  int gb_argc = static_cast<int>(cfg.passthrough.size());
  // Google Benchmark prints its own complaint about a bad flag value: caught here, so that a bad
  // option is one line.
  std::string gb_said;
  {
    std::fflush(stderr);
    FILE* capture = std::tmpfile();
    int saved = dup(STDERR_FILENO);
    if (capture && saved >= 0) dup2(fileno(capture), STDERR_FILENO);
    benchmark::Initialize(&gb_argc, gb_argv.data());
    std::fflush(stderr);
    if (capture && saved >= 0) {
      dup2(saved, STDERR_FILENO);
      std::rewind(capture);
      char buf[512];
      while (std::fgets(buf, sizeof buf, capture)) gb_said += buf;
    }
    if (saved >= 0) close(saved);
    if (capture) std::fclose(capture);
    while (!gb_said.empty() && gb_said.back() == '\n') gb_said.pop_back();
  }
  if (gb_argc > 1) {
    if (gb_said.find('\n') == std::string::npos && !gb_said.empty())
      throw UsageError(std::string(gb_argv[1]) + ": " + gb_said);
    throw UsageError(std::string("unknown Google Benchmark flag '") + gb_argv[1] + "'");
  }
  if (!gb_said.empty()) std::fprintf(stderr, "%s\n", gb_said.c_str());

  benchmark::AddCustomContext("springbench_version", springbench_version());
  benchmark::AddCustomContext("springbench_commit", git_commit());
  benchmark::AddCustomContext("springbench_compiler", compiler_description());
  benchmark::AddCustomContext("cpu_model", cpu_model());
  {
    std::string gpu = nvidia_smi_query("name,driver_version,memory.total");
    benchmark::AddCustomContext("gpu", gpu.empty() ? "none found (no nvidia-smi)" : gpu);
  }
  benchmark::AddCustomContext("scenario", g_scenario.name);
  benchmark::AddCustomContext("scenario_json", g_scenario.json);
  benchmark::AddCustomContext("warmup_frames", std::to_string(g_warmup));
  benchmark::AddCustomContext("episode_frames", std::to_string(g_horizon));
  {
    std::string cl;
    for (int i = 0; i < argc; ++i) cl += (i ? " " : "") + std::string(argv[i]);
    benchmark::AddCustomContext("command_line", cl);
  }

  // Every registered backend, selected or not, as `springbench run` does: both then time at one
  // GPU clock (probe_every_backend says why).
  std::map<std::string, Availability> availability;
  for (const auto& [e, a] : probe_every_backend(g_options)) availability[e->name] = a;
  availability[kScalarReference] = scalar_reference_entry().probe(g_options);
  g_sample_sm_clock = !nvidia_smi_query("clocks.sm").empty();

  size_t registered = 0;
  std::string unavailable;
  const size_t host_available = host_memory_available();
  for (const BackendEntry* e : selected) {
    const Availability& a = availability[e->name];
    if (!a.available || !e->create) {
      std::fprintf(stderr, "springbench_microbench: skipping %s: %s\n", e->name.c_str(), a.reason.c_str());
      unavailable += (unavailable.empty() ? "" : "; ") + e->name + ": " + a.reason;
      continue;
    }
    benchmark::AddCustomContext("backend." + e->name, a.reason);
    if (e->environment)
      for (const auto& [k, v] : e->environment(g_options)) benchmark::AddCustomContext(e->name + "." + k, v);
    std::unique_ptr<Backend> probe = e->create();
    const bool reference = e == &scalar_reference_entry();
    if (reference &&
        std::find(integrators.begin(), integrators.end(), Integrator::SemiImplicitEuler) == integrators.end())
      std::fprintf(stderr, "springbench_microbench: skipping %s: it runs semi_implicit_euler only\n", kScalarReference);
    for (Integrator in : integrators)
      for (int n : grids) {
        if (reference && in != Integrator::SemiImplicitEuler) continue;
        Case c{e, in, n,
               "frame/" + run_label(*e, g_options) + "/" + integrator_info(in).name + "/" + std::to_string(n)};
        MemoryNeed need = probe->memory_need(n, in);
        if (double(need.host_bytes) > double(host_available)) {
          std::fprintf(stderr, "springbench_microbench: skipping %s: needs %s of host memory, %s is available\n",
                       c.name.c_str(), format_bytes(double(need.host_bytes)).c_str(),
                       format_bytes(double(host_available)).c_str());
          continue;
        }
        benchmark::RegisterBenchmark(c.name.c_str(), [c](benchmark::State& state) { run_frames(state, c); })
            ->UseManualTime()
            ->Unit(benchmark::kMillisecond);
        ++registered;
      }
  }
  benchmark::AddCustomContext("unavailable_backends", unavailable.empty() ? "none" : unavailable);
  if (registered == 0) {
    std::fprintf(
        stderr,
        "springbench_microbench: error: no benchmark to run: none of the selected backends is available here%s\n",
        cfg.short_mode ? "" : " (--short runs the CPU backends)");
    return 1;
  }

  MedianKeepingReporter reporter;
  benchmark::RunSpecifiedBenchmarks(&reporter);
  g_live.reset();  // free the last backend before the libraries' own teardown at exit
  benchmark::Shutdown();
  print_reference_ratios(reporter.medians(), availability["cpu_omp"].reason);
  if (!g_failed.empty()) {
    std::fprintf(stderr, "springbench_microbench: %zu benchmark(s) failed:", g_failed.size());
    for (const auto& [n, why] : g_failed) std::fprintf(stderr, " %s", n.c_str());
    std::fprintf(stderr, "\n");
    return 1;
  }
  return 0;
}

}  // namespace
}  // namespace sb

int main(int argc, char** argv) {
  try {
    return sb::run(argc, argv);
  } catch (const sb::UsageError& e) {
    std::fprintf(stderr, "springbench_microbench: error: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "springbench_microbench: error: %s\n", e.what());
    return 1;
  }
}
