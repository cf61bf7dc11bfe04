#include "cuda_backend.hpp"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <vector>

#include "core/environment.hpp"
#include "cuda/cluster.hpp"
#include "cuda/cuda_check.hpp"
#include "cuda/diagnostics_kernels.hpp"
#include "cuda/pass_schedule.hpp"
#include "cuda/raster.hpp"
#include "cuda/state_layout.hpp"
#include "cuda_device.hpp"
#include "device_memory.hpp"
#include "external_interop.hpp"
#include "frame_gate.hpp"
#include "gl_interop.hpp"

namespace sb {
namespace gpu {
namespace {

std::string shape_text(int w, int h) { return std::to_string(w) + "x" + std::to_string(h); }

// One instantiated CUDA graph of a frame: the drag's upload and every pass of every substep.
class FrameGraph {
 public:
  FrameGraph() = default;
  ~FrameGraph() {
    if (exec_) SB_CUDA_WARN(cudaGraphExecDestroy(exec_));
  }
  FrameGraph(const FrameGraph&) = delete;
  FrameGraph& operator=(const FrameGraph&) = delete;
  bool ready() const { return exec_ != nullptr; }
  // Records what `enqueue` puts on `stream` into the graph (nothing runs).
  template <class Enqueue> void capture(cudaStream_t stream, Enqueue&& enqueue) {
    SB_CUDA_CHECK(cudaStreamBeginCapture(stream, cudaStreamCaptureModeThreadLocal));
    try {
      enqueue();
    } catch (...) {
      cudaGraph_t broken = nullptr;
      (void)cudaStreamEndCapture(stream, &broken);
      if (broken) (void)cudaGraphDestroy(broken);
      throw;
    }
    cudaGraph_t graph = nullptr;
    SB_CUDA_CHECK(cudaStreamEndCapture(stream, &graph));
    const cudaError_t instantiated = cudaGraphInstantiate(&exec_, graph, 0);
    SB_CUDA_WARN(cudaGraphDestroy(graph));
    SB_CUDA_CHECK(instantiated);
  }
  void launch(cudaStream_t stream) const { SB_CUDA_CHECK(cudaGraphLaunch(exec_, stream)); }

 private:
  cudaGraphExec_t exec_ = nullptr;
};

class CudaBackend final : public Backend {
 public:
  CudaBackend(const KernelSet& exact, const KernelSet& fast, std::string name)
      : exact_(exact), fast_(fast), name_(std::move(name)) {}

  ~CudaBackend() override {
    // The GL buffer goes back to the renderer before the device memory it was filled from.
    if (image_handed_) renderer_->use_image_buffer(0, nullptr);
    cuda_image_.reset();
    interop_.reset();
    external_.reset();
  }

  MemoryNeed memory_need(int n, Integrator integrator) const override {
    const size_t nodes = static_cast<size_t>(n) * static_cast<size_t>(n);
    // Host: the pinned read-back buffer and the download's two float4 arrays. Device: the state
    // arrays, the positions of the last diagnostics and the GL buffer that interop fills
    // (allocated by GL on the same card).
    return {nodes * 3 * sizeof(F4), state_bytes(n, integrator) + 2 * nodes * sizeof(F4)};
  }

  void init(const RunSetup& setup, const BackendOptions& options, Renderer* renderer) override {
    if (options.cuda_math != "exact" && options.cuda_math != "fast")
      throw BackendError("--cuda-math " + options.cuda_math + ": not exact or fast");
    kernels_ = options.cuda_math == "fast" ? &fast_ : &exact_;
    use_graph_ = options.cuda_graph;
    use_pdl_ = options.cuda_pdl;
    Availability a = probe_cuda(*kernels_);
    if (!a.available) throw BackendError(name_ + " is not available: " + a.reason);
    setup_ = &setup;
    n_ = setup.n();
    nodes_ = setup.nodes();
    integrator_ = setup.integrator();
    const std::string what =
        "grid " + std::to_string(n_) + "^2 with " + name_ + "/" + integrator_info(integrator_).name;

    // The device: the GL context's card when interop draws, else device 0.
    renderer_ = options.render ? renderer : nullptr;
    // --renderer cuda: the frame's image is drawn here, from the state, into memory shared with GL.
    const bool cuda_raster = renderer_ && options.renderer == "cuda";
    render_path_ = !renderer_ ? "none" : cuda_raster ? "cuda" : options.render_path;
    if (renderer_ && !cuda_raster && render_path_ != "interop" && render_path_ != "external" &&
        render_path_ != "readback")
      throw BackendError("--render-path " + render_path_ + ": not interop, external or readback");
    const bool shares_gl_buffer =
        renderer_ && (render_path_ == "interop" || render_path_ == "external" || render_path_ == "cuda");
    device_ = shares_gl_buffer ? gl_context_cuda_device() : 0;
    SB_CUDA_CHECK(cudaSetDevice(device_));
    device_name_ = device_name(device_);
    if (use_pdl_) {
      int major = 0;
      SB_CUDA_CHECK(cudaDeviceGetAttribute(&major, cudaDevAttrComputeCapabilityMajor, device_));
      if (major < 9)
        throw BackendError("--cuda-pdl on: programmatic dependent launch needs compute capability 9.0 or later, " +
                           device_name_ + " is " + std::to_string(major) + ".x");
    }

    // Block shape, and for cuda_fused the substeps per launch (a launch runs at most the frame's
    // substeps). Without --block, cuda_fused's tile of a deep launch (RK4's four passes per substep,
    // say) may not fit the card's shared memory at the default shape: then the largest of a few
    // smaller shapes that fits.
    int optin = 0;
    SB_CUDA_CHECK(cudaDeviceGetAttribute(&optin, cudaDevAttrMaxSharedMemoryPerBlockOptin, device_));
    fused_ = kernels_->launch_substeps != nullptr;
    resident_ = kernels_->cluster != nullptr;
    fuse_ = fused_ ? options.fuse_substeps : 1;
    if (fuse_ < 0) throw BackendError("--fuse " + std::to_string(fuse_) + ": at least 1 substep per launch");
    bw_ = options.block_x > 0 ? options.block_x : kernels_->default_block_x;
    bh_ = options.block_y > 0 ? options.block_y : kernels_->default_block_y;
    if (resident_ && fuse_ == 0)
      fuse_ = setup.substeps();  // cuda_cluster: a frame per launch
    else if (fused_)
      choose_fused_shape(options, setup.substeps(), static_cast<size_t>(optin));
    const int per_launch = std::min(fuse_, setup.substeps());
    const std::string block = "--block " + shape_text(bw_, bh_);
    if (bw_ < 1 || bh_ < 1 || bw_ * bh_ > 1024) throw BackendError(block + ": a CUDA block has 1 to 1024 threads");
    if (kernels_->required_block_x > 0 && bw_ != kernels_->required_block_x)
      throw BackendError(block + ": the " + std::string(kernels_->variant) + " kernel runs blocks " +
                         std::to_string(kernels_->required_block_x) + " threads wide (one warp per row of the block)");
    if (kernels_->block_x_multiple > 0 && bw_ % kernels_->block_x_multiple != 0)
      throw BackendError(block + ": the " + std::string(kernels_->variant) + " kernel runs blocks a multiple of " +
                         std::to_string(kernels_->block_x_multiple) + " threads wide (" +
                         std::to_string(kernels_->block_x_multiple) + " lanes per node)");
    if (resident_) {
      if ((bw_ * bh_) % 32 != 0)
        throw BackendError(block + ": the " + std::string(kernels_->variant) +
                           " kernel runs whole warps (a multiple of 32 threads per block)");
      choose_cluster(what, static_cast<size_t>(optin));
    } else if (kernels_->grid_blocks) {
      kernels_->grid_blocks(n_, bw_, bh_, blocks_x_, blocks_y_);
    } else {
      blocks_x_ = (n_ + bw_ - 1) / bw_;
      blocks_y_ = (n_ + bh_ - 1) / bh_;
    }
    if (blocks_y_ > 65535)
      throw BackendError(block + ": " + what + " needs " + std::to_string(blocks_y_) +
                         " blocks along y, CUDA allows 65535: use a taller block");

    // What the kernels of this integrator allow for this block shape.
    if (!resident_) smem_bytes_ = kernels_->shared_bytes(integrator_, bw_, bh_, per_launch);
    registers_ =
        check_pass_kernels(*kernels_, integrator_, bw_ * bh_, block, [&](PassKind, const cudaFuncAttributes& attr) {
          if (smem_bytes_ + attr.sharedSizeBytes > static_cast<size_t>(optin))
            throw BackendError(block + (fused_ ? " --fuse " + std::to_string(fuse_) : std::string()) +
                               ": the shared-memory tile needs " + format_bytes(double(smem_bytes_)) + " per block, " +
                               device_name_ + " allows at most " + format_bytes(double(optin)) +
                               ": use a smaller block" + (fused_ ? " or fewer substeps per launch" : ""));
        });
    if (smem_bytes_ > (size_t(48) << 10) || resident_) kernels_->allow_shared_bytes(smem_bytes_);

    // The card's copy bandwidth, once per process and before this run allocates anything.
    (void)copy_bandwidth(device_);

    // Refuse a grid that does not fit before allocating anything.
    const size_t frame_bytes = nodes_ * sizeof(F4);
    if (render_path_ == "cuda") raster_view_ = renderer_->raster_view(n_);
    const size_t pixels = static_cast<size_t>(raster_view_.width) * static_cast<size_t>(raster_view_.height);
    const size_t shared_bytes = render_path_ == "cuda" ? pixels * (sizeof(unsigned long long) + sizeof(std::uint32_t))
                                : shares_gl_buffer     ? frame_bytes
                                                       : 0;
    require_device_memory(state_bytes(n_, integrator_) + frame_bytes + shared_bytes, what);

    state_ = DeviceBuffer(state_bytes(n_, integrator_));
    SB_CUDA_CHECK(cudaMemset(state_.get(), 0, state_.bytes()));  // also zeroes the RK4 accumulators
    bufs_ = carve_state(state_.get<F4>(), n_, integrator_);
    {
      std::vector<F4> pos, vel;
      initial_arrays(setup, pos, vel);
      SB_CUDA_CHECK(cudaMemcpy(bufs_.pos, pos.data(), frame_bytes, cudaMemcpyHostToDevice));
      SB_CUDA_CHECK(cudaMemcpy(bufs_.vel, vel.data(), frame_bytes, cudaMemcpyHostToDevice));
    }
    stream_ = std::make_unique<Stream>();
    gate_ = std::make_unique<FrameGate>();
    start_ = std::make_unique<Event>();
    stop_ = std::make_unique<Event>();
    // Each frame's drag, one entry per substep: written on the host, copied by the frame's first
    // operation, read by its kernels.
    const size_t drag_bytes = sizeof(SubstepDrag) * static_cast<size_t>(setup.substeps());
    drag_host_ = PinnedBuffer(drag_bytes);
    drag_device_ = DeviceBuffer(drag_bytes);
    fixed_params_ = convert_params<float>(setup.base_params());
    first_pos_ = bufs_.pos;
    // Device diagnostics: the positions they measure the displacement from start as the initial ones.
    diag_before_ = DeviceBuffer(frame_bytes);
    SB_CUDA_CHECK(cudaMemcpy(diag_before_.get(), bufs_.pos, frame_bytes, cudaMemcpyDeviceToDevice));
    diag_partials_ = DeviceBuffer(sizeof(DiagnosticsPartial) * kDiagnosticsMaxBlocks);
    diag_result_ = DeviceBuffer(sizeof(DiagnosticsPartial));
    diag_host_ = PinnedBuffer(sizeof(DiagnosticsPartial));

    if (render_path_ == "cuda") {
      raster_ = DeviceBuffer(pixels * sizeof(unsigned long long));
      SB_CUDA_CHECK(cudaMemset(raster_.get(), 0xFF, raster_.bytes()));  // every pixel empty
      cuda_image_ =
          std::make_unique<ExternalInteropBuffer>(*renderer_, options, device_, pixels * sizeof(std::uint32_t));
      render_start_ = std::make_unique<Event>();
      render_stop_ = std::make_unique<Event>();
      load_cuda_raster();  // before the first render holds the stream at the gate
    } else if (renderer_ && render_path_ == "interop")
      interop_ = std::make_unique<GlInteropBuffer>(*renderer_, frame_bytes);
    else if (renderer_ && render_path_ == "external")
      external_ = std::make_unique<ExternalInteropBuffer>(*renderer_, options, device_, frame_bytes);
    else if (renderer_)
      readback_ = PinnedBuffer(frame_bytes);

    bytes_per_substep_ = double(integrator_info(integrator_).bytes_per_node) * double(nodes_);
    if (readback_.get()) handback_scratch_ = DeviceBuffer(256);
  }

  void step(long long frame) override {
    cudaStream_t s = stream_->get();
    // The previous frame is done (step is blocking), so its copy of the drags has been read.
    SubstepDrag* drags = drag_host_.get<SubstepDrag>();
    for (int sub = 0; sub < setup_->substeps(); ++sub) drags[sub] = drag_of(setup_->params<float>(frame, sub));
    // Buffers alternate between substeps; with an odd count a frame starts from either assignment,
    // so there are two graphs, one per starting assignment.
    StateBuffers after = bufs_;
    auto enqueue_frame = [&] {
      after = bufs_;
      SB_CUDA_CHECK(cudaMemcpyAsync(drag_device_.get(), drags, drag_host_.bytes(), cudaMemcpyHostToDevice, s));
      advance_frame(
          after, [&](const Pass& pass) { kernels_->launch(pass, fixed_params_, bw_, bh_, use_pdl_, s); },
          [&](const FusedArgs& f) {
            kernels_->launch_substeps(integrator_, f, fixed_params_, bw_, bh_, use_pdl_, s, cluster_);
          });
    };
    // A frame's first replay captures its graph (nothing runs) before the timed part.
    FrameGraph* graph = nullptr;
    if (use_graph_) {
      graph = &graphs_[bufs_.pos == first_pos_ ? 0 : 1];
      if (!graph->ready())
        graph->capture(s, enqueue_frame);
      else
        advance_frame(
            after, [](const Pass&) {}, [](const FusedArgs&) {});
    }
    {
      // The stream waits at the gate until the whole frame is enqueued: the events then time the
      // GPU's work alone, whatever the host did before.
      FrameGate::Hold hold(*gate_, s);
      SB_CUDA_CHECK(cudaEventRecord(start_->get(), s));
      if (graph)
        graph->launch(s);
      else
        enqueue_frame();
      SB_CUDA_CHECK(cudaEventRecord(stop_->get(), s));
    }
    times_.sim_ms = elapsed_ms(*start_, *stop_);  // waits: step() is blocking
    gate_->account();
    times_.render_ms = 0;
    bufs_ = after;
  }

  // cuda_cluster: the largest cluster the card schedules whose blocks hold the grid's state (its
  // blocks, one band of rows each, and their shared memory), or the reason there is none.
  void choose_cluster(const std::string& what, size_t optin) {
    const ClusterChoice c = kernels_->cluster(integrator_, n_, bw_ * bh_);
    cluster_ = c;
    if (c.blocks < 1) {
      if (c.bytes_per_block <= optin)
        throw BackendError(what + ": no cluster of the " + std::string(kernels_->variant) + " kernel with " +
                           std::to_string(bw_ * bh_) + "-thread blocks can be scheduled on " + device_name_);
      int largest = 0;  // the largest grid whose state fits a cluster of the most blocks
      while (static_cast<size_t>(cluster_block_bytes(integrator_, largest + 1, kClusterMaxBlocks)) <= optin) ++largest;
      throw BackendError(what + ": its state needs " + format_bytes(double(c.bytes_per_block)) +
                         " of shared memory per block of a " + std::to_string(kClusterMaxBlocks) + "-block cluster, " +
                         device_name_ + " allows " + format_bytes(double(optin)) + ": " + name_ +
                         " holds grids up to " + std::to_string(largest) + "^2 with this integrator");
    }
    blocks_x_ = c.blocks;
    blocks_y_ = 1;
    smem_bytes_ = c.bytes_per_block;
  }

  // cuda_fused without --fuse (0) or --block: the most substeps per launch, up to kAutoFuse, and the
  // largest of a few shapes, whose tile fits the card's shared memory (a deep launch of RK4's four
  // passes per substep needs ten state planes over a halo of 8 nodes per substep). Given values
  // are kept, and a tile that does not fit is refused below with the numbers.
  void choose_fused_shape(const BackendOptions& options, int substeps, size_t optin) {
    constexpr int kAutoFuse = 4;
    const bool auto_block = options.block_x <= 0 && options.block_y <= 0;
    std::vector<int> fuses;
    if (fuse_ > 0)
      fuses.push_back(fuse_);
    else
      for (int k = std::min(kAutoFuse, substeps); k >= 1; --k) fuses.push_back(k);
    std::vector<std::pair<int, int>> shapes = {{bw_, bh_}};
    if (auto_block) shapes.insert(shapes.end(), {{16, 16}, {16, 8}, {8, 8}});
    for (int k : fuses)
      for (const auto& [w, h] : shapes)
        if (kernels_->shared_bytes(integrator_, w, h, std::min(k, substeps)) <= optin) {
          fuse_ = k;
          bw_ = w;
          bh_ = h;
          return;
        }
    if (fuse_ == 0) fuse_ = 1;  // nothing fits: the refusal below names the smallest launch
    if (auto_block) bw_ = bh_ = 8;
  }

  // The frame's work on `b` in order: each pass (per-pass kernel sets) or each launch of up to
  // --fuse substeps (cuda_fused); b is left as after the frame.
  template <class OnPass, class OnLaunch>
  void advance_frame(StateBuffers& b, OnPass&& on_pass, OnLaunch&& on_launch) const {
    const SubstepDrag* drags = drag_device_.get<SubstepDrag>();
    if (fused_)
      for_each_frame_launch(integrator_, b, setup_->substeps(), fuse_, drags, on_launch);
    else
      for_each_frame_pass(integrator_, b, setup_->substeps(), drags, on_pass);
  }

  void render() override {
    if (!renderer_) return;
    using Clock = std::chrono::steady_clock;
    const size_t bytes = nodes_ * sizeof(F4);
    cudaStream_t s = stream_->get();
    if (cuda_image_) {
      // Both kernels on the simulation's stream, timed by its events behind the gate, as step()'s
      // are: no GL work in the frame.
      {
        FrameGate::Hold hold(*gate_, s);
        SB_CUDA_CHECK(cudaEventRecord(render_start_->get(), s));
        launch_cuda_raster(bufs_.pos, n_, raster_view_, raster_.get<unsigned long long>(),
                           static_cast<std::uint32_t*>(cuda_image_->cuda_pointer()), s);
        SB_CUDA_CHECK(cudaEventRecord(render_stop_->get(), s));
      }
      times_.render_ms = elapsed_ms(*render_start_, *render_stop_);
      gate_->account();
      if (!image_handed_)
        renderer_->use_image_buffer(cuda_image_->gl_buffer(), [this] { cuda_image_->hand_to_gl(stream_->get()); });
      image_handed_ = true;
      return;
    }
    auto t0 = Clock::now();
    double draw_ms = 0;
    if (interop_) {
      interop_->write(bufs_.pos, bytes, s);  // map, copy, unmap, wait
      auto t1 = Clock::now();
      draw_ms = renderer_->draw_gl_buffer(interop_->gl_buffer(), n_, static_cast<int>(sizeof(F4)));
      times_.render_ms = std::chrono::duration<double, std::milli>(t1 - t0).count() + draw_ms;
    } else if (external_) {
      // Nothing waits on the host until the renderer's timer has the draw's end: the copy and
      // both semaphores are ordered on the GPU, so the host clock spans the whole of it.
      external_->write(bufs_.pos, bytes, s);
      renderer_->draw_gl_buffer(external_->gl_buffer(), n_, static_cast<int>(sizeof(F4)));
      external_->drawn();
      times_.render_ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
    } else {
      SB_CUDA_CHECK(cudaMemcpyAsync(readback_.get(), bufs_.pos, bytes, cudaMemcpyDeviceToHost, s));
      SB_CUDA_CHECK(cudaStreamSynchronize(s));
      auto t1 = Clock::now();
      draw_ms = renderer_->draw_host_positions(readback_.get<float>(), n_);
      // Hand the GPU back to CUDA inside the render timer: after GL's upload and draw, the first
      // CUDA work waits for the GPU to switch back to its context, many times a small grid's
      // kernels. That cost comes from rendering this way, so it belongs to render_ms, not to the
      // kernels' sim_ms.
      auto t2 = Clock::now();
      SB_CUDA_CHECK(cudaMemsetAsync(handback_scratch_.get(), 0, 16, s));
      SB_CUDA_CHECK(cudaStreamSynchronize(s));
      times_.render_ms = std::chrono::duration<double, std::milli>(t1 - t0).count() + draw_ms +
                         std::chrono::duration<double, std::milli>(Clock::now() - t2).count();
    }
  }

  void download(HostState& out) override {
    std::vector<F4> pos(nodes_), vel(nodes_);
    cudaStream_t s = stream_->get();
    SB_CUDA_CHECK(cudaMemcpyAsync(pos.data(), bufs_.pos, nodes_ * sizeof(F4), cudaMemcpyDeviceToHost, s));
    SB_CUDA_CHECK(cudaMemcpyAsync(vel.data(), bufs_.vel, nodes_ * sizeof(F4), cudaMemcpyDeviceToHost, s));
    SB_CUDA_CHECK(cudaStreamSynchronize(s));
    arrays_to_host(*setup_, pos.data(), vel.data(), out);
  }

  bool device_diagnostics(StateDiagnostics& out) override {
    cudaStream_t s = stream_->get();
    DiagnosticsArgs args{bufs_.pos,
                         bufs_.vel,
                         diag_before_.get<F4>(),
                         setup_->base_params(),
                         integrator_ == Integrator::Verlet,
                         setup_->layout_centre(),
                         setup_->divergence_distance()};
    launch_diagnostics(args, static_cast<long long>(nodes_), diag_partials_.get<DiagnosticsPartial>(),
                       diag_result_.get<DiagnosticsPartial>(), s);
    SB_CUDA_CHECK(
        cudaMemcpyAsync(diag_host_.get(), diag_result_.get(), sizeof(DiagnosticsPartial), cudaMemcpyDeviceToHost, s));
    SB_CUDA_CHECK(cudaStreamSynchronize(s));
    out = to_state_diagnostics(*diag_host_.get<DiagnosticsPartial>());
    return true;
  }
  std::string device_diagnostics_description() const override {
    return "a CUDA reduction over the device state on the backend's stream after the frame (" +
           diagnostics_reduction_text() + "); 32 bytes come back per check";
  }

  FrameTimes last_frame_times() const override { return times_; }
  double bytes_per_substep() const override { return bytes_per_substep_; }

  std::string timer_description() const {
    return gate_->timer_description(
        "CUDA events recorded on the backend's stream around the frame's work (the drag's upload "
        "and the kernels), ");
  }

  std::map<std::string, std::string> run_attributes() const override {
    std::map<std::string, std::string> a = {
        {"precision", "float32"},
        {"cuda_variant", std::string(kernels_->variant) + ": " + kernels_->description},
        {"launches_per_frame", std::to_string(fused_ ? (setup_->substeps() + fuse_ - 1) / fuse_
                                                     : setup_->substeps() * integrator_info(integrator_).passes)},
        {"block", shape_text(bw_, bh_)},
        {"grid_blocks", shape_text(blocks_x_, blocks_y_)},
        {"threads_per_block", std::to_string(bw_ * bh_)},
        {"registers_per_thread", std::to_string(registers_)},
        {"layout",
         "float4 positions (xyz + mass slot) and float4 velocities (Verlet: x_prev), array of structures, "
         "one device allocation, each array 256-byte aligned"},
        {"timer", timer_description()},
        {"cuda_math", cuda_math_description(kernels_->math)},
        {"cuda_graph", use_graph_ ? "on: each frame (the drag's upload and every pass of every substep) captured once "
                                    "as a CUDA graph and replayed"
                                  : "off: each frame's passes launched one by one"},
        {"cuda_pdl", use_pdl_ ? "on: programmatic dependent launch, each kernel launched while the one before runs "
                                "and waiting (griddepcontrol.wait) for it to finish before its first read"
                              : "off: each kernel launched after the one before has finished"},
        {"cuda_device", device_name_},
        {"bytes_per_substep", std::to_string(static_cast<long long>(bytes_per_substep_))},
        {"bytes_model",
         "the integrator's bytes_per_node (every pass input read once and every output written once, float4 "
         "layout) x nodes; neighbour reads served by caches or shared memory are not counted"},
    };
    if (render_path_ != "none") a["render_path"] = render_path_;
    if (smem_bytes_ > 0) a["shared_memory_per_block_bytes"] = std::to_string(smem_bytes_);
    if (kernels_->layout) a["kernel_layout"] = kernels_->layout(n_);
    if (fused_) a["fuse_substeps"] = std::to_string(fuse_);
    if (resident_) {
      a["cluster_blocks"] = std::to_string(blocks_x_);
      a["rows_per_block"] = std::to_string(cluster_layout(n_, blocks_x_).rows);
    }
    if (render_path_ == "cuda")
      a["render_timer"] =
          "CUDA events recorded on the backend's stream around the rasteriser's two kernels, behind the frame gate";
    else if (render_path_ == "interop")
      a["render_timer"] =
          "host clock around cudaGraphicsMapResources + device-to-device copy + unmap, plus the renderer's GL time "
          "of the draw";
    else if (render_path_ == "external")
      a["render_timer"] =
          "host clock from enqueuing the semaphore wait, device-to-device copy and signal on the CUDA stream to the "
          "renderer's draw having finished (its GL timer's result read back) and GL's signal flushed";
    else if (render_path_ == "readback")
      a["render_timer"] =
          "host clock around the device-to-host copy (pinned), plus the renderer's GL time of the upload and draw, "
          "plus the host clock around a 16-byte cudaMemsetAsync and stream synchronisation after the draw (the "
          "GPU's switch back to the CUDA context, which the next frame's kernels would otherwise wait for)";
    if (const CopyBandwidth* bw = copy_bandwidth_if_measured(device_)) {
      char buf[32];
      std::snprintf(buf, sizeof buf, "%.1f", bw->best_gbs);
      a["cuda_copy_bandwidth_gbs"] = buf;
    }
    return a;
  }

 private:
  const KernelSet& exact_;
  const KernelSet& fast_;
  const KernelSet* kernels_ = &exact_;  // the one --cuda-math chose
  std::string name_;
  const RunSetup* setup_ = nullptr;
  int n_ = 0;
  size_t nodes_ = 0;
  Integrator integrator_ = Integrator::ExplicitEuler;
  int bw_ = 8, bh_ = 8, blocks_x_ = 0, blocks_y_ = 0;
  bool fused_ = false;           // cuda_fused and cuda_cluster: launches of up to fuse_ substeps
  bool resident_ = false;        // cuda_cluster: the grid in one cluster of blocks_x_ blocks
  ClusterChoice cluster_{0, 0};  // cuda_cluster: the cluster its launches use
  int fuse_ = 1;
  int device_ = 0;
  std::string device_name_;
  size_t smem_bytes_ = 0;
  int registers_ = 0;
  Renderer* renderer_ = nullptr;
  std::string render_path_ = "none";
  FrameTimes times_;
  double bytes_per_substep_ = 0;
  // Declared in release order's reverse: the interop buffer first, then pinned, events, stream, state.
  DeviceBuffer state_;
  ModelParams<float> fixed_params_{};  // the run's parameters; each substep's drag comes from drag_device_
  PinnedBuffer drag_host_;
  DeviceBuffer drag_device_;
  bool use_graph_ = true;
  bool use_pdl_ = false;
  const F4* first_pos_ = nullptr;  // bufs_.pos at the start: which of the two graphs a frame replays
  FrameGraph graphs_[2];
  DeviceBuffer handback_scratch_;                           // readback: the tiny CUDA operation that ends render()
  DeviceBuffer diag_before_, diag_partials_, diag_result_;  // device diagnostics (cuda/diagnostics.hpp)
  PinnedBuffer diag_host_;
  StateBuffers bufs_;
  std::unique_ptr<Stream> stream_;
  std::unique_ptr<FrameGate> gate_;
  std::unique_ptr<Event> start_, stop_;
  PinnedBuffer readback_;
  std::unique_ptr<GlInteropBuffer> interop_;
  std::unique_ptr<ExternalInteropBuffer> external_;
  // --renderer cuda: the camera, the per-pixel nearest points, the image GL shares, their timer.
  RasterView raster_view_{};
  DeviceBuffer raster_;
  std::unique_ptr<ExternalInteropBuffer> cuda_image_;
  bool image_handed_ = false;  // the renderer holds cuda_image_'s buffer
  std::unique_ptr<Event> render_start_, render_stop_;
};

}  // namespace

BackendEntry make_cuda_entry(BackendEntry e, const KernelSet& exact, const KernelSet& fast) {
  e.honours_render_path = true;  // runs of external and readback are stored as <name>+external, <name>+readback
  e.rasterises_in_cuda = true;
  const KernelSet* k = &exact;
  const KernelSet* f = &fast;
  e.probe = [k](const BackendOptions& options) {
    Availability a = probe_cuda(*k);
    // --render-path external is refused up front where this machine cannot share memory that way.
    // So is --renderer cuda, whose image is shared with GL that way.
    if (a.available && options.render && (options.render_path == "external" || options.renderer == "cuda"))
      if (std::string why = external_path_problem(options); !why.empty())
        return Availability{false,
                            options.renderer == "cuda" ? "--renderer cuda shares its image with GL as " + why : why};
    return a;
  };
  e.create = [k, f, name = e.name] { return std::unique_ptr<Backend>(new CudaBackend(*k, *f, name)); };
  const bool fused = exact.launch_substeps != nullptr;
  e.reads_options = {"--block", "--cuda-math", "--cuda-graph", "--cuda-pdl"};
  if (fused) e.reads_options.push_back("--fuse");
  e.variant_suffix = [fused](const BackendOptions& o) {
    const BackendOptions defaults;
    std::string suffix;
    if (fused && o.fuse_substeps != defaults.fuse_substeps) suffix += "+k" + std::to_string(o.fuse_substeps);
    if (o.cuda_math == "fast") suffix += "+fast";
    if (!o.cuda_graph) suffix += "+nograph";
    if (o.cuda_pdl) suffix += "+pdl";
    return suffix;
  };
  e.environment = [k](const BackendOptions&) {
    if (!probe_cuda(*k).available) return std::map<std::string, std::string>{};
    return cuda_environment(0);
  };
  return e;
}

}  // namespace gpu
}  // namespace sb
