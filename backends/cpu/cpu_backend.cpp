// cpu_naive, cpu_omp and cpu_f64 behind the Backend interface: cpu_naive and cpu_f64 run
// CpuSimulator (the paper's unoptimised loops; cpu_f64 over OpenMP threads in double), cpu_omp runs
// CpuOmpSimulator (vectorised, pinned threads; bit-identical to cpu_naive).
#include "cpu_backend.hpp"

#include <chrono>
#include <memory>
#include <thread>

#ifdef _OPENMP
#include <omp.h>
#endif

#include "core/backend.hpp"
#include "core/cpu_simulator.hpp"
#include "host_triad.hpp"
#include "simd_simulator.hpp"

namespace sb {
namespace {

int default_thread_count() {
#ifdef _OPENMP
  return omp_get_max_threads();  // honours OMP_NUM_THREADS
#else
  return 1;
#endif
}

// cpu_omp's options on this CPU: the vector path they ask for (and whether --cpu-simd auto chose
// it), or why they cannot run here. The probe and init both ask, so both refuse alike.
std::string omp_options_problem(const BackendOptions& o, cpu_simd::SimdPath& path, bool& is_auto) {
  std::string why_not;
  if (!cpu_simd::parse_path(o.cpu_simd, is_auto, path))
    return "--cpu-simd: '" + o.cpu_simd + "' is not " + cpu_simd::kPathChoices;
  if (!cpu_simd::path_supported(path, &why_not)) return "--cpu-simd " + o.cpu_simd + ": " + why_not;
  // The scalar path stores float by float: no vector stores to stream.
  if (o.cpu_stream_stores && path == cpu_simd::SimdPath::Scalar)
    return "--cpu-stream-stores on: the scalar path (--cpu-simd " + o.cpu_simd + ") has no vector stores to stream";
  if (o.cpu_schedule != "guided" && o.cpu_schedule != "dynamic" && o.cpu_schedule != "static")
    return "--cpu-schedule: '" + o.cpu_schedule + "' is not guided, dynamic or static";
  return "";
}

RowSchedule row_schedule(const std::string& name) {
  return name == "static" ? RowSchedule::Static : name == "dynamic" ? RowSchedule::Dynamic : RowSchedule::Guided;
}

template <class T> class CpuBackend final : public Backend {
 public:
  explicit CpuBackend(bool parallel) : parallel_(parallel) {}

  MemoryNeed memory_need(int n, Integrator integrator) const override {
    // The simulator's arrays plus the float staging buffer for rendering.
    size_t render = 4 * sizeof(float) * static_cast<size_t>(n) * n;
    return {CpuSimulator<T>::bytes_needed(n, integrator) + render, 0};
  }

  void init(const RunSetup& setup, const BackendOptions& options, Renderer* renderer) override {
    threads_ = parallel_ ? (options.threads > 0 ? options.threads : default_thread_count()) : 0;
    renderer_ = renderer;
    sim_.init(setup, threads_);
    n_ = setup.n();
    integrator_ = setup.integrator();
    bytes_per_substep_ =
        double(integrator_info(integrator_).bytes_per_node) * double(setup.nodes()) * (sizeof(T) / 4.0);
  }

  void step(long long frame) override {
    auto t0 = std::chrono::steady_clock::now();
    sim_.step_frame(frame);
    auto t1 = std::chrono::steady_clock::now();
    times_.sim_ms = std::chrono::duration<double, std::milli>(t1 - t0).count();
    times_.render_ms = 0;
  }

  void render() override {
    if (!renderer_) return;
    // Upload through the renderer from a float xyzw copy (the double build converts).
    const auto& pos = sim_.positions();
    staging_.resize(pos.size() * 4);
    for (size_t i = 0; i < pos.size(); ++i) {
      staging_[4 * i + 0] = static_cast<float>(pos[i].x);
      staging_[4 * i + 1] = static_cast<float>(pos[i].y);
      staging_[4 * i + 2] = static_cast<float>(pos[i].z);
      staging_[4 * i + 3] = static_cast<float>(pos[i].w);
    }
    times_.render_ms = renderer_->draw_host_positions(staging_.data(), n_);
  }

  void download(HostState& out) override { sim_.download(out); }
  FrameTimes last_frame_times() const override { return times_; }
  double bytes_per_substep() const override { return bytes_per_substep_; }

  std::map<std::string, std::string> run_attributes() const override {
    return {{"precision", sizeof(T) == 4 ? "float32" : "float64"},
            {"threads", std::to_string(parallel_ ? threads_ : 1)},
            {"layout", "float4 positions (xyz + mass slot) and float4 velocities, array of structures"},
            {"cpu_simd", "scalar"},
            {"cpu_simd_lanes", "1"},
            {"cpu_simd_detail", "scalar: every node through the physics core's scalar functions (no explicit SIMD)"},
            {"timer", "std::chrono::steady_clock around the frame's passes"}};
  }

 private:
  bool parallel_;
  int threads_ = 0;
  int n_ = 0;
  Renderer* renderer_ = nullptr;
  Integrator integrator_ = Integrator::ExplicitEuler;
  CpuSimulator<T> sim_;
  FrameTimes times_;
  std::vector<float> staging_;
  double bytes_per_substep_ = 0;
};

// cpu_omp: CpuOmpSimulator behind the same interface.
class CpuOmpBackend final : public Backend {
 public:
  MemoryNeed memory_need(int n, Integrator integrator) const override {
    size_t render = 4 * sizeof(float) * static_cast<size_t>(n) * n;
    return {CpuOmpSimulator::bytes_needed(n, integrator) + render, 0};
  }

  void init(const RunSetup& setup, const BackendOptions& options, Renderer* renderer) override {
    threads_ = options.threads > 0 ? options.threads : default_thread_count();
    bool is_auto = true;
    cpu_simd::SimdPath path = cpu_simd::SimdPath::Scalar;
    if (std::string why = omp_options_problem(options, path, is_auto); !why.empty()) throw BackendError(why);
    renderer_ = renderer;
    n_ = setup.n();
    sim_.init(setup, threads_, path, is_auto, options.cpu_stream_stores, row_schedule(options.cpu_schedule));
  }

  void step(long long frame) override {
    auto t0 = std::chrono::steady_clock::now();
    sim_.step_frame(frame);
    auto t1 = std::chrono::steady_clock::now();
    times_.sim_ms = std::chrono::duration<double, std::milli>(t1 - t0).count();
    times_.render_ms = 0;
  }

  void render() override {
    if (!renderer_) return;
    sim_.copy_positions_xyzw(staging_);
    times_.render_ms = renderer_->draw_host_positions(staging_.data(), n_);
  }

  void download(HostState& out) override { sim_.download(out); }
  FrameTimes last_frame_times() const override { return times_; }
  double bytes_per_substep() const override { return sim_.bytes_per_substep(); }

  std::map<std::string, std::string> run_attributes() const override {
    std::map<std::string, std::string> a = sim_.attributes();
    a["precision"] = "float32";
    a["threads"] = std::to_string(threads_);
    a["timer"] = "std::chrono::steady_clock around the frame's passes";
    return a;
  }

 private:
  int threads_ = 1;
  int n_ = 0;
  Renderer* renderer_ = nullptr;
  CpuOmpSimulator sim_;
  FrameTimes times_;
  std::vector<float> staging_;
};

Availability always_available(const char* what) { return {true, what}; }
std::map<std::string, std::string> host_environment(const BackendOptions&) { return cpu_environment(); }

}  // namespace

BackendEntry cpu_naive_entry(BackendEntry e) {
  e.probe = [](const BackendOptions&) { return always_available("one CPU thread"); };
  e.create = [] { return std::unique_ptr<Backend>(new CpuBackend<float>(false)); };
  e.environment = host_environment;
  return e;
}

BackendEntry cpu_omp_entry(BackendEntry e) {
  e.probe = [](const BackendOptions& o) {
#ifdef _OPENMP
    bool is_auto = true;
    cpu_simd::SimdPath path = cpu_simd::SimdPath::Scalar;
    if (std::string why = omp_options_problem(o, path, is_auto); !why.empty()) return Availability{false, why};
    int t = o.threads > 0 ? o.threads : default_thread_count();
    return Availability{true, std::to_string(t) + " OpenMP threads, " + cpu_simd::path_name(path) + " (" +
                                  std::to_string(cpu_simd::path_lanes(path)) + " float lanes)"};
#else
    (void)o;
    return Availability{false, "built without OpenMP"};
#endif
  };
  e.create = [] { return std::unique_ptr<Backend>(new CpuOmpBackend()); };
  e.environment = host_environment;
  e.variant_suffix = [](const BackendOptions& o) {
    return std::string(o.cpu_stream_stores ? "+streaming" : "") +
           (o.cpu_schedule == "guided" ? "" : "+" + o.cpu_schedule);
  };
  e.reads_options = {"--threads", "--cpu-simd", "--cpu-stream-stores", "--cpu-schedule"};
  return e;
}

BackendEntry cpu_f64_entry(BackendEntry e) {
  e.probe = [](const BackendOptions&) { return always_available("float64 reference"); };
  e.create = [] { return std::unique_ptr<Backend>(new CpuBackend<double>(true)); };
  e.environment = host_environment;
  e.reads_options = {"--threads"};
  return e;
}

}  // namespace sb
