// The Backend interface: what every backend implements and what the driver calls.
//
// Like BabelStream's Stream<T>, every call is blocking: when step() returns the frame's work is
// done, so the driver can time, download and compare between calls. A backend lives in its own
// folder under backends/ and is listed by one line in backends/registry.cpp; the programs find
// backends by name through the registry (backends/registry.hpp).
#pragma once

#include <cstddef>
#include <functional>
#include <map>
#include <memory>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "diagnostics.hpp"
#include "model.hpp"
#include "raster.hpp"

namespace sb {

// A backend cannot run (not usable here, out of memory, a driver error): what() is one line.
struct BackendError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// gl_compute's work group: `x` consecutive nodes (node indices, rows wrapping; y == 0), or a tile
// of x columns by y rows of the grid, dispatched over the grid in 2-D, so that a group's neighbour
// re-reads of the rows above and below come from its own multiprocessor's cache.
struct GlWorkgroup {
  int x = 256;
  int y = 0;
  bool tiled() const { return y > 0; }
  int invocations() const { return tiled() ? x * y : x; }
  std::string text() const { return tiled() ? std::to_string(x) + "x" + std::to_string(y) : std::to_string(x); }
};

// What the command line passes to backends. Each backend reads the options that concern it.
struct BackendOptions {
  int threads = 0;                      // CPU threads (0: OMP_NUM_THREADS or every core)
  std::string cpu_simd = "auto";        // cpu_omp's vector kernel: auto, scalar, avx2 or avx512
  bool cpu_stream_stores = false;       // cpu_omp: the output state through non-temporal stores
  std::string cpu_schedule = "guided";  // cpu_omp: rows "guided" (shrinking blocks), "dynamic" or "static"
  bool render = true;                   // draw every frame through the renderer
  std::string render_path = "interop";  // CUDA backends: "interop", "external" or "readback"
  std::string renderer = "points";      // "points" (GL_POINTS), "compute" (compute-shader rasteriser) or
                                        // "cuda" (the CUDA backends rasterise in CUDA themselves)
  bool raster_force_32bit = false;      // tests: the compute renderer's 32-bit fallback where 64-bit atomics exist
  int block_x = 0, block_y = 0;         // CUDA block shape; 0 x 0: the backend's own default
  int fuse_substeps = 0;                // cuda_fused: substeps per launch (--fuse K); 0: up to 4, as fits
  std::string gl_device = "auto";       // EGL device: auto, nvidia, llvmpipe (software), or an index
  int resolution_x = 1024, resolution_y = 1024;  // offscreen framebuffer
  GlWorkgroup gl_workgroup;                      // gl_compute's work groups (--workgroup N or WxH)
  std::string cuda_math = "exact";               // CUDA backends: "exact" (bit-identical to cpu_naive) or "fast"
  bool cuda_graph = true;                        // CUDA backends: each frame replayed as one CUDA graph
  bool cuda_pdl = false;                         // CUDA backends: programmatic dependent launch between kernels
  int slabs = 0;                                 // cuda_multi: row slabs (--slabs K); 0: one per GPU
  int slab_gpus = 0;                             // cuda_multi: the GPUs they spread over; 0: all, at most K
  std::string halo_transport = "auto";           // cuda_multi: "auto", "copy" or "nccl"
  std::string nccl_id_file;                      // cuda_multi: one process per GPU, NCCL's id in this file
};

// "" when `name` is a renderer (--renderer points|compute|cuda), else the one-line reason.
std::string renderer_name_problem(const std::string& name);

// Draws a grid. Implemented by the GL renderer (backends/gl_common); a backend either hands it
// host positions or a GL buffer of its own. Each call returns the GPU time it took in ms.
class Renderer {
 public:
  virtual ~Renderer() = default;
  // Called before each run's backend init: fits the camera to the run's layout (and may draw the
  // scenario's colliders).
  virtual void begin_run(const RunSetup& setup) = 0;
  // xyzw: 4 floats per node (w is ignored).
  virtual double draw_host_positions(const float* xyzw, int n) = 0;
  // A GL buffer object holding 4 floats per node, with `stride_bytes` between nodes.
  virtual double draw_gl_buffer(unsigned buffer, int n, int stride_bytes) = 0;
  // A GL buffer object of `bytes` in the renderer's context, for a backend that writes positions
  // into it itself (CUDA-GL interop registers it). The renderer keeps ownership; it is freed by
  // release_gl_buffer or when the renderer is destroyed.
  virtual unsigned create_gl_buffer(size_t bytes) = 0;
  // Frees a buffer of create_gl_buffer. Given a backend's own buffer that it drew from, forgets
  // what it holds about it (the backend is about to delete it).
  virtual void release_gl_buffer(unsigned buffer) = 0;
  // Writes the last frame drawn to a PNG file; throws std::runtime_error on failure.
  virtual void write_png(const std::string& path) = 0;
  // Draws `state` (a run's final state) once, untimed, as a lit triangle mesh with the scenario's
  // colliders, through the run's camera, and writes it to a PNG file (--snapshot-style mesh).
  // Returns what it drew, in one line, for the run's record; throws std::runtime_error on failure.
  virtual std::string write_mesh_png(const std::string& path, const RunSetup& setup, const HostState& state) = 0;
  // --renderer cuda: the camera and colours of this run for a backend that rasterises itself
  // (core/raster.hpp), for a grid of n x n nodes; valid from begin_run.
  virtual RasterView raster_view(int n) const = 0;
  // --renderer cuda: the backend draws each frame into `buffer`, a GL buffer of RGBA8 pixels of
  // the framebuffer's size (core/raster.hpp's layout), which the renderer copies into its
  // framebuffer before an image is read, once `ready` has made GL's next commands wait for the
  // backend's last writes. buffer 0: none (the backend is going). begin_run forgets it.
  virtual void use_image_buffer(unsigned buffer, std::function<void()> ready) = 0;
  // What the run record says about the renderer (name -> value): which one, how it draws.
  virtual std::map<std::string, std::string> run_attributes() const { return {}; }
};

struct FrameTimes {
  double sim_ms = 0;     // the frame's simulation work: every substep and pass
  double render_ms = 0;  // upload (if any) and drawing
};

struct MemoryNeed {
  size_t host_bytes = 0;
  size_t device_bytes = 0;
};

class Backend {
 public:
  virtual ~Backend() = default;

  // Memory this backend needs for a grid, from the size alone (called before anything is
  // allocated, so that a size that cannot fit is refused up front).
  virtual MemoryNeed memory_need(int n, Integrator integrator) const = 0;
  // Allocates, uploads the initial state. Throws BackendError with the reason.
  virtual void init(const RunSetup& setup, const BackendOptions& options, Renderer* renderer) = 0;
  // Advances one frame: setup.substeps() substeps of the integrator. Blocking.
  virtual void step(long long frame) = 0;
  // Draws the current state with the renderer given to init (only called when rendering is on).
  virtual void render() = 0;
  // Copies the current state to the host, converted to double.
  virtual void download(HostState& out) = 0;
  // The current state's diagnostics (core/diagnostics.hpp), computed where the state lives and
  // without bringing it to the host, the displacement measured from the state of the previous call
  // (the initial state at the first). False when the backend has no such path: the driver then
  // downloads the state and computes them on the host.
  virtual bool device_diagnostics(StateDiagnostics& out) {
    (void)out;
    return false;
  }
  // What device_diagnostics does, in one line, for the run record ("" when it has none).
  virtual std::string device_diagnostics_description() const { return ""; }
  // The times of the last step() and render().
  virtual FrameTimes last_frame_times() const = 0;
  // Extra attributes for the run record: variant, layout, block shape, ... (name -> value). Read
  // after init and again after the frames, so an attribute may be measured over the run.
  virtual std::map<std::string, std::string> run_attributes() const { return {}; }
  // Bytes one substep moves through the backend's memory (for the achieved bandwidth); 0 if unknown.
  virtual double bytes_per_substep() const { return 0; }
};

struct Availability {
  bool available = false;
  std::string reason;  // why not, or what it runs on
};

struct BackendEntry {
  std::string name;
  std::string description;
  bool in_default_sweep = true;
  // Whether this machine can run it, and why not. Cheap, no side effects beyond probing.
  std::function<Availability(const BackendOptions&)> probe;
  std::function<std::unique_ptr<Backend>()> create;
  // name -> value pairs that describe the hardware it runs on (GPU, driver, GL renderer) for
  // the output file; called only when available.
  std::function<std::map<std::string, std::string>(const BackendOptions&)> environment;
  // It renders through either path of --render-path; runs made with `readback` are then stored
  // under the label <name>+readback so that one file holds both.
  bool honours_render_path = false;
  // What the options make of this backend's runs beyond the render path, as a suffix of the label
  // its runs are stored under ("+fast" for the CUDA backends' fast math, "" for the default), so
  // that one file can hold a backend's variants side by side.
  std::function<std::string(const BackendOptions&)> variant_suffix = nullptr;
  // It can draw with --renderer cuda (rasterise its own device state in CUDA): the CUDA backends.
  bool rasterises_in_cuda = false;
  // The backend options it reads (--threads, --block, ...), beyond the renderer's (--renderer,
  // --resolution, --gl-device with rendering on) and --render-path (honours_render_path). A sweep
  // says which given options a planned backend ignores.
  std::vector<std::string> reads_options = {};
};

// The run's name under /runs/ with these options: the backend's, then, when rendering is on,
// "+readback" or "+external" for a CUDA backend's render path other than interop and "+compute" for
// the compute renderer, then the backend's variant suffix (cuda_smem+external+compute+fast), so
// that one file holds every combination.
std::string run_label(const BackendEntry& entry, const BackendOptions& options);

}  // namespace sb
