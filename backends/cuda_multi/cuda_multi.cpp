// cuda_multi: one cloth cut into row slabs over several GPUs, or into several slabs of one GPU, the
// halo rows that the bend springs reach exchanged before every pass (cuda/slabs.hpp). Its kernels
// are cuda/multi_kernels.cu; its transports device_slabs.hpp (copies) and nccl_transport.hpp.
//
// Which slabs, and where:
//   --slabs K        the slabs (default: one per GPU of --slab-gpus)
//   --slab-gpus G    the GPUs they spread over (default: every visible GPU, at most K); slab s runs on
//                    GPU s G / K, so that each GPU holds consecutive slabs
//   --halo-transport auto|copy|nccl
//                    auto: NCCL where each slab has a GPU of its own (K == G > 1), copies otherwise
//                    (K slabs on one GPU, or more slabs than GPUs)
//   --nccl-id-file F one process per GPU (srun): this process holds slab SLURM_PROCID of
//                    SLURM_NTASKS, and rank 0 hands NCCL's unique id to the others through F, or,
//                    with F = env, every rank's NCCL makes it from NCCL_COMM_ID (rank 0's address)
#include "cuda_multi.hpp"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <memory>
#include <stdexcept>
#include <vector>

#include "backends/cuda_common/cuda_device.hpp"
#include "core/environment.hpp"
#include "backends/cuda_common/device_memory.hpp"
#include "backends/cuda_common/frame_gate.hpp"
#include "cuda/diagnostics_kernels.hpp"
#include "cuda/kernels.hpp"
#include "cuda/slabs.hpp"
#include "cuda/state_layout.hpp"
#include "device_slabs.hpp"
#include "nccl_id_file.hpp"

#include "nccl_transport.hpp"

namespace sb {
namespace gpu {
namespace {

int visible_devices() {
  int count = 0;
  if (cudaGetDeviceCount(&count) != cudaSuccess) {
    (void)cudaGetLastError();
    return 0;
  }
  return count;
}

std::string join(const std::vector<int>& v) {
  std::string out;
  for (size_t i = 0; i < v.size(); ++i) out += (i ? "," : "") + std::to_string(v[i]);
  return out;
}

class MultiBackend final : public Backend {
 public:
  MultiBackend(const KernelSet& exact, const KernelSet& fast, std::string name)
      : exact_(exact), fast_(fast), name_(std::move(name)) {}
  ~MultiBackend() override { release(); }

  MemoryNeed memory_need(int n, Integrator integrator) const override {
    const size_t nodes = static_cast<size_t>(n) * static_cast<size_t>(n);
    // Host: the download's two float4 arrays and the positions drawn. Device, over all the GPUs:
    // the state arrays and the positions of the last diagnostics; each slab adds its 2 x 2 halo
    // rows to each array (the slabs are known at init, which checks each GPU's share).
    return {nodes * 3 * sizeof(F4), state_bytes(n, integrator) + nodes * sizeof(F4)};
  }

  void init(const RunSetup& setup, const BackendOptions& options, Renderer* renderer) override {
    if (options.cuda_math != "exact" && options.cuda_math != "fast")
      throw BackendError("--cuda-math " + options.cuda_math + ": not exact or fast");
    kernels_ = options.cuda_math == "fast" ? &fast_ : &exact_;
    const std::string& transport = options.halo_transport;
    if (transport != "auto" && transport != "copy" && transport != "nccl")
      throw BackendError("--halo-transport " + transport + ": not auto, copy or nccl");
    if (options.slabs < 0 || options.slab_gpus < 0) throw BackendError("--slabs and --slab-gpus are at least 1");
    setup_ = &setup;
    n_ = setup.n();
    integrator_ = setup.integrator();
    const std::string what =
        "grid " + std::to_string(n_) + "^2 with " + name_ + "/" + integrator_info(integrator_).name;

    // What needs no device first: one process per GPU, and the slabs where they are given.
    process_ = !options.nccl_id_file.empty();
    int slabs = options.slabs;
    if (process_) {
      if (transport == "copy")
        throw BackendError("--nccl-id-file: one process per GPU exchanges its halo rows through NCCL, not copies");
      if (options.slab_gpus > 1) throw BackendError("--slab-gpus: with --nccl-id-file each process holds one GPU");
      try {
        who_ = process_rank_from_environment();
      } catch (const std::runtime_error& e) {
        throw BackendError(e.what());
      }
      if (nccl_id_from_environment(options.nccl_id_file))
        if (std::string why = nccl_comm_id_problem(); !why.empty()) throw BackendError("--nccl-id-file env: " + why);
      if (slabs > 0 && slabs != who_.ranks)
        throw BackendError("--slabs " + std::to_string(slabs) + ": with --nccl-id-file there is one slab per rank (" +
                           std::to_string(who_.ranks) + " ranks)");
      slabs = who_.ranks;
    }
    if (slabs > 0)
      if (std::string why = slab_layout_problem(n_, slabs); !why.empty()) throw BackendError(what + ": " + why);
    Availability a = probe_cuda(*kernels_);
    if (!a.available) throw BackendError(name_ + " is not available: " + a.reason);

    // The slabs, their GPUs and the transport.
    const int visible = visible_devices();
    std::vector<int> held, device_of;  // the slabs this process holds, and each one's GPU
    if (process_) {
      held = {who_.rank};
      device_of = {who_.local_rank % visible};
      gpus_ = who_.ranks;
      transport_name_ = "nccl";
    } else {
      const int g = options.slab_gpus > 0 ? options.slab_gpus : slabs > 0 ? std::min(slabs, visible) : visible;
      if (g > visible)
        throw BackendError("--slab-gpus " + std::to_string(g) + ": only " + std::to_string(visible) +
                           " CUDA device(s) visible");
      if (slabs == 0) slabs = g;
      if (g > slabs)
        throw BackendError("--slab-gpus " + std::to_string(g) + ": more GPUs than the " + std::to_string(slabs) +
                           " slabs (each GPU holds at least one)");
      if (std::string why = slab_layout_problem(n_, slabs); !why.empty()) throw BackendError(what + ": " + why);
      for (int s = 0; s < slabs; ++s) {
        held.push_back(s);
        device_of.push_back(s * g / slabs);
      }
      gpus_ = g;
      transport_name_ = transport == "auto" ? (slabs == g && slabs > 1 ? "nccl" : "copy") : transport;
      if (transport_name_ == "nccl" && slabs != g)
        throw BackendError("--halo-transport nccl: NCCL runs one rank per GPU, so as many slabs as GPUs (" +
                           std::to_string(slabs) + " slabs on " + std::to_string(g) +
                           " GPUs: use --halo-transport copy)");
    }
    // NCCL is loaded at run time: where it cannot be, a run that would use it is refused (auto
    // still means NCCL for one slab per GPU; it does not turn into copies).
    if (transport_name_ == "nccl")
      if (std::string why = nccl_problem(); !why.empty())
        throw BackendError((process_              ? std::string("--nccl-id-file: ")
                            : transport == "auto" ? "--halo-transport auto (NCCL for one slab per GPU): "
                                                  : "--halo-transport nccl: ") +
                           why + (process_ ? "" : " (--halo-transport copy moves the rows without it)"));
    layout_ = slab_layout(n_, slabs);
    renderer_ = options.render ? renderer : nullptr;
    if (renderer_ && options.renderer == "cuda")
      throw BackendError("--renderer cuda: " + name_ + " draws through the renderer from host positions");

    // The block shape, checked against the kernels of this integrator.
    bw_ = options.block_x > 0 ? options.block_x : kernels_->default_block_x;
    bh_ = options.block_y > 0 ? options.block_y : kernels_->default_block_y;
    const std::string block = "--block " + std::to_string(bw_) + "x" + std::to_string(bh_);
    if (bw_ < 1 || bh_ < 1 || bw_ * bh_ > 1024) throw BackendError(block + ": a CUDA block has 1 to 1024 threads");
    use_device(device_of[0]);
    registers_ =
        check_pass_kernels(*kernels_, integrator_, bw_ * bh_, block, [](PassKind, const cudaFuncAttributes&) {});

    // Refuse what does not fit, GPU by GPU, before allocating anything.
    const size_t chunk = static_cast<size_t>(layout_.largest_rows()) * static_cast<size_t>(n_);
    std::vector<std::pair<int, size_t>> per_device;  // GPU -> bytes
    for (size_t k = 0; k < held.size(); ++k) {
      size_t bytes = slab_state_bytes(layout_, held[k], integrator_) + slab_array_nodes(layout_, held[k]) * sizeof(F4);
      if (process_) bytes += chunk * sizeof(F4) * static_cast<size_t>(layout_.slabs);  // download's gather
      auto it =
          std::find_if(per_device.begin(), per_device.end(), [&](const auto& p) { return p.first == device_of[k]; });
      if (it == per_device.end())
        per_device.push_back({device_of[k], bytes});
      else
        it->second += bytes;
    }
    for (const auto& [device, bytes] : per_device) {
      use_device(device);
      require_device_memory(bytes, what + " (its slabs on GPU " + std::to_string(device) + ")");
      devices_.push_back(device);
    }

    // Each slab's state: its rows uploaded, its halo rows zero until the first exchange.
    std::vector<F4> pos, vel;
    initial_arrays(setup, pos, vel);
    const size_t drag_bytes = sizeof(SubstepDrag) * static_cast<size_t>(setup.substeps());
    drag_host_ = PinnedBuffer(drag_bytes);
    for (size_t k = 0; k < held.size(); ++k) {
      use_device(device_of[k]);
      auto slab = std::make_unique<DeviceSlab>();
      slab->slab = held[k];
      slab->device = device_of[k];
      slab->state = DeviceBuffer(slab_state_bytes(layout_, held[k], integrator_));
      SB_CUDA_CHECK(cudaMemset(slab->state.get(), 0, slab->state.bytes()));  // also the RK4 accumulators
      HeldSlab h{held[k], carve_slab(slab->state.get<F4>(), layout_, held[k], integrator_), nullptr};
      const size_t first = static_cast<size_t>(layout_.first_row(held[k])) * n_;
      const size_t bytes = owned_nodes(layout_, held[k]) * sizeof(F4);
      SB_CUDA_CHECK(cudaMemcpy(h.bufs.pos + owned_offset(layout_), pos.data() + first, bytes, cudaMemcpyHostToDevice));
      SB_CUDA_CHECK(cudaMemcpy(h.bufs.vel + owned_offset(layout_), vel.data() + first, bytes, cudaMemcpyHostToDevice));
      slab->compute = std::make_unique<Stream>();
      slab->exchange = std::make_unique<Stream>();
      slab->ready = std::make_unique<Event>();
      slab->done = std::make_unique<Event>();
      slab->drags = DeviceBuffer(drag_bytes);
      slab->diag_before = DeviceBuffer(slab_array_nodes(layout_, held[k]) * sizeof(F4));
      slab->diag_partials = DeviceBuffer(sizeof(DiagnosticsPartial) * kDiagnosticsMaxBlocks);
      slab->diag_result = DeviceBuffer(sizeof(DiagnosticsPartial));
      slab->diag_host = PinnedBuffer(sizeof(DiagnosticsPartial));
      SB_CUDA_CHECK(
          cudaMemcpy(slab->diag_before.get(), h.bufs.pos, slab->diag_before.bytes(), cudaMemcpyDeviceToDevice));
      // The slab's streams do not wait for the default stream's memset and copies: they end here.
      SB_CUDA_CHECK(cudaDeviceSynchronize());
      slabs_.push_back(std::move(slab));
      held_.push_back(h);
    }
    use_device(slabs_[0]->device);
    gate_ = std::make_unique<FrameGate>();
    start_ = std::make_unique<Event>();
    stop_ = std::make_unique<Event>();
    if (process_) {
      gathered_ = DeviceBuffer(chunk * sizeof(F4) * static_cast<size_t>(layout_.slabs));
      gathered_partials_ = DeviceBuffer(sizeof(DiagnosticsPartial) * static_cast<size_t>(layout_.slabs));
    }

    std::vector<DeviceSlab*> raw;
    for (auto& s : slabs_) raw.push_back(s.get());
    if (transport_name_ == "nccl") {
      auto nccl = process_ ? std::make_unique<NcclHaloTransport>(layout_, raw[0], who_, options.nccl_id_file)
                           : std::make_unique<NcclHaloTransport>(layout_, raw);
      nccl_ = nccl.get();
      allreduce_ = nccl->measure_allreduce();
      transport_ = std::move(nccl);
    }
    if (!transport_) transport_ = std::make_unique<CopyHaloTransport>(layout_, raw);
    // One exchange before the first frame: the halo rows of the initial state, and the transport's
    // connections made (NCCL's between ranks) outside the timed frames.
    exchange_current_state();
    for (auto& s : slabs_) {
      use_device(s->device);
      SB_CUDA_CHECK(cudaStreamSynchronize(s->compute->get()));
    }
    fixed_params_ = convert_params<float>(setup.base_params());
    bytes_per_substep_ = double(integrator_info(integrator_).bytes_per_node) * double(setup.nodes());
  }

  void step(long long frame) override {
    SubstepDrag* drags = drag_host_.get<SubstepDrag>();
    for (int sub = 0; sub < setup_->substeps(); ++sub) drags[sub] = drag_of(setup_->params<float>(frame, sub));
    DeviceSlab& first = *slabs_[0];
    use_device(first.device);
    {
      // The first slab's stream waits at the gate until the whole frame is enqueued on every slab:
      // the other slabs' streams wait for its start event, so the interval holds the GPUs' work
      // alone, whatever the host did before.
      FrameGate::Hold hold(*gate_, first.compute->get());
      SB_CUDA_CHECK(cudaEventRecord(start_->get(), first.compute->get()));
      for (size_t k = 0; k < slabs_.size(); ++k) {
        DeviceSlab& s = *slabs_[k];
        use_device(s.device);
        SB_CUDA_CHECK(cudaStreamWaitEvent(s.compute->get(), start_->get(), 0));
        SB_CUDA_CHECK(
            cudaMemcpyAsync(s.drags.get(), drags, drag_host_.bytes(), cudaMemcpyHostToDevice, s.compute->get()));
        held_[k].drags = s.drags.get<SubstepDrag>();
      }
      transport_->start_frame();
      for_each_frame_slab_pass(layout_, integrator_, held_, setup_->substeps(), *transport_,
                               [&](size_t k, const Pass& pass, RowRange rows) {
                                 DeviceSlab& s = *slabs_[k];
                                 use_device(s.device);
                                 kernels_->launch_rows(pass, fixed_params_, layout_.origin_row(s.slab), rows.begin,
                                                       rows.end, bw_, bh_, s.compute->get());
                               });
      // The first slab's stream waits for the others' ends: its stop event ends the frame.
      for (size_t k = 1; k < slabs_.size(); ++k) {
        use_device(slabs_[k]->device);
        SB_CUDA_CHECK(cudaEventRecord(slabs_[k]->done->get(), slabs_[k]->compute->get()));
        use_device(first.device);
        SB_CUDA_CHECK(cudaStreamWaitEvent(first.compute->get(), slabs_[k]->done->get(), 0));
      }
      use_device(first.device);
      SB_CUDA_CHECK(cudaEventRecord(stop_->get(), first.compute->get()));
    }
    times_.sim_ms = elapsed_ms(*start_, *stop_);  // waits: step() is blocking
    gate_->account();
    times_.render_ms = 0;
    sim_ms_.push_back(times_.sim_ms);
    halo_ms_.push_back(transport_->frame_ms());
  }

  void render() override {
    if (!renderer_) return;
    using Clock = std::chrono::steady_clock;
    const auto t0 = Clock::now();
    gather(readback_, nullptr);
    const auto t1 = Clock::now();
    const double draw_ms = renderer_->draw_host_positions(reinterpret_cast<const float*>(readback_.data()), n_);
    times_.render_ms = std::chrono::duration<double, std::milli>(t1 - t0).count() + draw_ms;
  }

  void download(HostState& out) override {
    std::vector<F4> pos, vel;
    gather(pos, &vel);
    arrays_to_host(*setup_, pos.data(), vel.data(), out);
  }

  bool device_diagnostics(StateDiagnostics& out) override {
    // The forward springs of a slab's last row reach the next slab's first rows: the halo rows
    // first.
    exchange_current_state();
    const DiagnosticsArgs whole{nullptr,
                                nullptr,
                                nullptr,
                                setup_->base_params(),
                                integrator_ == Integrator::Verlet,
                                setup_->layout_centre(),
                                setup_->divergence_distance()};
    for (size_t k = 0; k < slabs_.size(); ++k) {
      DeviceSlab& s = *slabs_[k];
      use_device(s.device);
      const DiagnosticsArgs args =
          slab_diagnostics_args(whole, layout_, s.slab, held_[k].bufs.pos, held_[k].bufs.vel, s.diag_before.get<F4>());
      launch_diagnostics(args, static_cast<long long>(owned_nodes(layout_, s.slab)),
                         s.diag_partials.get<DiagnosticsPartial>(), s.diag_result.get<DiagnosticsPartial>(),
                         s.compute->get());
      if (!process_)
        SB_CUDA_CHECK(cudaMemcpyAsync(s.diag_host.get(), s.diag_result.get(), sizeof(DiagnosticsPartial),
                                      cudaMemcpyDeviceToHost, s.compute->get()));
    }
    std::vector<DiagnosticsPartial> partials;
    if (process_) {
      partials.resize(static_cast<size_t>(layout_.slabs));
      all_gather(slabs_[0]->diag_result.get(), gathered_partials_.get(), sizeof(DiagnosticsPartial));
      SB_CUDA_CHECK(cudaMemcpyAsync(partials.data(), gathered_partials_.get(), gathered_partials_.bytes(),
                                    cudaMemcpyDeviceToHost, slabs_[0]->compute->get()));
      SB_CUDA_CHECK(cudaStreamSynchronize(slabs_[0]->compute->get()));
    } else {
      for (auto& s : slabs_) {
        use_device(s->device);
        SB_CUDA_CHECK(cudaStreamSynchronize(s->compute->get()));
        partials.push_back(*s->diag_host.get<DiagnosticsPartial>());
      }
    }
    out = to_state_diagnostics(combine_slab_partials(partials));
    return true;
  }
  std::string device_diagnostics_description() const override {
    return "a CUDA reduction over each slab's nodes on its GPU after the frame (" + diagnostics_reduction_text() +
           "), the positions' halo rows exchanged first; the slabs' partials combined in slab order on the host";
  }

  FrameTimes last_frame_times() const override { return times_; }
  double bytes_per_substep() const override { return bytes_per_substep_; }

  std::map<std::string, std::string> run_attributes() const override {
    std::vector<int> rows, devices;
    for (int s = 0; s < layout_.slabs; ++s) rows.push_back(layout_.rows_of(s));
    for (const auto& s : slabs_) devices.push_back(s->device);
    std::map<std::string, std::string> a = {
        {"precision", "float32"},
        {"cuda_variant", std::string(kernels_->variant) + ": " + kernels_->description},
        {"cuda_math", cuda_math_description(kernels_->math)},
        {"slabs", std::to_string(layout_.slabs)},
        {"slab_rows", join(rows)},
        {"halo_rows", std::to_string(kHaloRows)},
        {"gpus", std::to_string(gpus_)},
        {"processes", std::to_string(process_ ? who_.ranks : 1)},
        {"slab_devices", process_ ? "rank " + std::to_string(who_.rank) + " on GPU " + join(devices) : join(devices)},
        {"cuda_device", device_name(slabs_.empty() ? 0 : slabs_[0]->device)},
        {"halo_transport", transport_ ? transport_->name() + std::string(": ") + transport_->description() : ""},
        {"overlap",
         "per pass, each slab's interior rows (those whose springs reach no halo row) run on its compute stream "
         "while the exchange runs on its exchange stream; the 2 rows at each edge facing another slab wait for it"},
        {"block", std::to_string(bw_) + "x" + std::to_string(bh_)},
        {"registers_per_thread", std::to_string(registers_)},
        {"launches_per_pass",
         "per slab up to 3: its interior and its two edges (a slab between two others with fewer than 5 rows has "
         "no interior)"},
        {"timer", gate_ ? gate_->timer_description(
                              "CUDA events on the first slab's compute stream around the frame's work: the drags' "
                              "upload and every slab's passes and exchanges (every slab's streams wait for its "
                              "start event, it waits for their ends), ")
                        : ""},
        {"halo_exchange_timer",
         "per exchange, CUDA events on each slab's exchange stream from its waits being met to its rows having "
         "arrived, the longest over the slabs; summed over the frame's exchanges (one per pass), overlapping the "
         "interiors' kernels"},
        {"bytes_per_substep", std::to_string(static_cast<long long>(bytes_per_substep_))},
        {"bytes_model",
         "the integrator's bytes_per_node x nodes, as the other CUDA backends; halo exchanges not counted"},
    };
    // Per pass as well as per frame: every pass of a frame (each substep's, every stage's) does the
    // same work and one exchange, so a frame's time over its passes is the time of one.
    const int passes = passes_per_frame();
    a["passes_per_frame"] = std::to_string(passes);
    if (!halo_ms_.empty() && passes > 0) {
      const auto median = [](std::vector<double> v) {
        std::sort(v.begin(), v.end());
        return v[v.size() / 2];
      };
      a["halo_exchange_ms_median"] = format_fixed(median(halo_ms_), 4);
      a["halo_exchange_ms_max"] = format_fixed(*std::max_element(halo_ms_.begin(), halo_ms_.end()), 4);
      a["halo_exchange_frames"] = std::to_string(halo_ms_.size());
      a["halo_exchange_ms_per_pass_median"] = format_fixed(median(halo_ms_) / passes, 5);
      a["sim_ms_per_pass_median"] = format_fixed(median(sim_ms_) / passes, 5);
    }
    if (nccl_) {
      a["nccl_version"] = nccl_version_text();
      a["nccl_nvls_enable"] = nccl_nvls_setting();
      if (allreduce_.measured) {
        a["nccl_allreduce_busbw_gbs"] = format_fixed(allreduce_.busbw_gbs, 1);
        a["nccl_allreduce_method"] = "ncclAllReduce in place, float sum of " + std::to_string(allreduce_.bytes >> 20) +
                                     " MiB per rank, median of " + std::to_string(allreduce_.repetitions) +
                                     " repetitions (each the longest rank's, CUDA events), bus bandwidth = bytes / "
                                     "time x 2 (ranks - 1) / ranks, measured at the run's init";
      } else {
        a["nccl_allreduce_busbw_gbs"] = allreduce_.why_not;
      }
    }
    return a;
  }

 private:
  // The passes of a frame, each with one exchange before it.
  int passes_per_frame() const {
    Pass passes[4];
    return setup_ ? substep_passes_without_drag(integrator_, StateBuffers{}, passes) * setup_->substeps() : 0;
  }

  // The current state's halo rows, exchanged as before a pass.
  void exchange_current_state() {
    std::vector<SlabArrays> state;
    for (const HeldSlab& h : held_) state.push_back(SlabArrays{h.bufs.pos, h.bufs.vel});
    transport_->begin(state.data());
    transport_->finish();
  }

  // Every rank's `bytes` from `mine` (device) into `all` (device), on the held slab's stream.
  void all_gather(const void* mine, void* all, size_t bytes) { nccl_->all_gather(mine, all, bytes); }

  // The whole grid's positions (and velocities) on the host, in grid order.
  void gather(std::vector<F4>& pos, std::vector<F4>* vel) {
    const size_t nodes = static_cast<size_t>(n_) * static_cast<size_t>(n_);
    pos.resize(nodes);
    if (vel) vel->resize(nodes);
    if (!process_) {
      for (size_t k = 0; k < slabs_.size(); ++k) {
        DeviceSlab& s = *slabs_[k];
        use_device(s.device);
        const size_t first = static_cast<size_t>(layout_.first_row(s.slab)) * n_;
        const size_t bytes = owned_nodes(layout_, s.slab) * sizeof(F4);
        SB_CUDA_CHECK(cudaMemcpyAsync(pos.data() + first, held_[k].bufs.pos + owned_offset(layout_), bytes,
                                      cudaMemcpyDeviceToHost, s.compute->get()));
        if (vel)
          SB_CUDA_CHECK(cudaMemcpyAsync(vel->data() + first, held_[k].bufs.vel + owned_offset(layout_), bytes,
                                        cudaMemcpyDeviceToHost, s.compute->get()));
      }
      for (auto& s : slabs_) {
        use_device(s->device);
        SB_CUDA_CHECK(cudaStreamSynchronize(s->compute->get()));
      }
      return;
    }
    // One process per GPU: every rank's rows (the largest slab's count from each, so that the
    // gather's parts are equal; a smaller slab sends a halo row after its own) to every rank.
    const size_t chunk = static_cast<size_t>(layout_.largest_rows()) * static_cast<size_t>(n_);
    const size_t ranks = static_cast<size_t>(layout_.slabs);
    std::vector<F4> parts(chunk * ranks);
    auto one = [&](const F4* mine, std::vector<F4>& into) {
      F4* all = gathered_.get<F4>();
      all_gather(mine + owned_offset(layout_), all, chunk * sizeof(F4));
      SB_CUDA_CHECK(cudaMemcpyAsync(parts.data(), all, parts.size() * sizeof(F4), cudaMemcpyDeviceToHost,
                                    slabs_[0]->compute->get()));
      SB_CUDA_CHECK(cudaStreamSynchronize(slabs_[0]->compute->get()));
      for (int r = 0; r < layout_.slabs; ++r)
        std::copy(parts.begin() + chunk * r, parts.begin() + chunk * r + owned_nodes(layout_, r),
                  into.begin() + static_cast<size_t>(layout_.first_row(r)) * n_);
    };
    use_device(slabs_[0]->device);
    one(held_[0].bufs.pos, pos);
    if (vel) one(held_[0].bufs.vel, *vel);
  }

  // Each GPU's resources released with that GPU current: the transport first (it waits on the
  // slabs' streams), then the slabs.
  void release() noexcept {
    transport_.reset();
    for (auto& s : slabs_) {
      if (cudaSetDevice(s->device) != cudaSuccess) (void)cudaGetLastError();
      s.reset();
    }
    if (!devices_.empty() && cudaSetDevice(devices_[0]) != cudaSuccess) (void)cudaGetLastError();
    start_.reset();
    stop_.reset();
    gathered_.reset();
    gathered_partials_.reset();
  }

  const KernelSet& exact_;
  const KernelSet& fast_;
  const KernelSet* kernels_ = &exact_;
  std::string name_;
  const RunSetup* setup_ = nullptr;
  int n_ = 0;
  Integrator integrator_ = Integrator::ExplicitEuler;
  SlabLayout layout_;
  bool process_ = false;  // one process per GPU (--nccl-id-file)
  ProcessRank who_;
  int gpus_ = 1;
  std::vector<int> devices_;  // the GPUs this process uses
  std::string transport_name_;
  int bw_ = 32, bh_ = 8, registers_ = 0;
  Renderer* renderer_ = nullptr;
  FrameTimes times_;
  double bytes_per_substep_ = 0;
  ModelParams<float> fixed_params_{};
  PinnedBuffer drag_host_;
  std::vector<std::unique_ptr<DeviceSlab>> slabs_;
  std::vector<HeldSlab> held_;  // slabs_[k]'s state buffers, swapped as the frames go
  std::unique_ptr<FrameGate> gate_;
  std::unique_ptr<Event> start_, stop_;
  DeviceBuffer gathered_, gathered_partials_;  // one process per GPU: the gathers of download and diagnostics
  std::vector<F4> readback_;
  std::vector<double> sim_ms_, halo_ms_;  // each frame's time, and its halo exchanges' time
  std::unique_ptr<DeviceHaloTransport> transport_;
  NcclHaloTransport* nccl_ = nullptr;  // transport_, where it is NCCL's
  AllReduceBandwidth allreduce_;
};

}  // namespace
}  // namespace gpu

BackendEntry cuda_multi_entry(BackendEntry e) {
  const gpu::KernelSet* k = &gpu::multi_kernels<gpu::CudaMath::Exact>();
  const gpu::KernelSet* f = &gpu::multi_kernels<gpu::CudaMath::Fast>();
  // Asked for NCCL (--halo-transport nccl, --nccl-id-file), unavailable without libnccl.so.2. auto is
  // refused at init, where the slabs and GPUs say whether it means NCCL.
  e.probe = [k](const BackendOptions& o) {
    Availability a = gpu::probe_cuda(*k);
    if (a.available && (o.halo_transport == "nccl" || !o.nccl_id_file.empty()))
      if (std::string why = gpu::nccl_problem(); !why.empty())
        return Availability{false, (o.nccl_id_file.empty() ? "--halo-transport nccl: " : "--nccl-id-file: ") + why};
    return a;
  };
  e.create = [k, f, name = e.name] { return std::unique_ptr<Backend>(new gpu::MultiBackend(*k, *f, name)); };
  e.reads_options = {"--block", "--cuda-math", "--slabs", "--slab-gpus", "--halo-transport", "--nccl-id-file"};
  e.variant_suffix = [](const BackendOptions& o) {
    std::string suffix;
    if (o.slabs > 0) suffix += "+slabs" + std::to_string(o.slabs);
    if (o.slab_gpus > 0) suffix += "+gpus" + std::to_string(o.slab_gpus);
    if (o.halo_transport != "auto") suffix += "+" + o.halo_transport;
    if (!o.nccl_id_file.empty()) suffix += "+ranks";
    if (o.cuda_math == "fast") suffix += "+fast";
    return suffix;
  };
  e.environment = [k](const BackendOptions&) {
    if (!gpu::probe_cuda(*k).available) return std::map<std::string, std::string>{};
    std::map<std::string, std::string> env = gpu::cuda_environment(0);
    env["cuda_device_count"] = std::to_string(gpu::visible_devices());
    env["nccl_version"] = gpu::nccl_version_text();
    return env;
  };
  return e;
}

}  // namespace sb
