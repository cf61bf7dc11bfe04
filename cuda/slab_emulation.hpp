// cuda_multi on the CPU, for tests without a GPU: the backend's slab schedule (slabs.hpp) with its
// per-node function (slab_thread) over host buffers, the halo rows moved by a host transport.
//
// The transport writes NaN into every halo row when an exchange begins and the rows only when it
// finishes, so a node computed before the rows arrive that read one (an interior too wide) differs
// from cpu_naive's (a spring to a NaN position exerts no force; physics.hpp's spring_force); the
// halo rows start as NaN too, so the schedule must exchange them before the first pass reads them. A fault can be
// injected into one exchange (a row skipped, or the row of the previous exchange delivered again), to show that the
// comparisons with cpu_naive catch it.
#pragma once

#include <algorithm>
#include <cmath>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/model.hpp"
#include "slabs.hpp"
#include "state_layout.hpp"

namespace sb {
namespace gpu {

// One halo row of one exchange gone wrong: the `row`th (0 or 1) of the rows slab `slab` receives
// from slab `from` in the exchange numbered `exchange` (from 0, counting every pass's).
struct HaloFault {
  enum class Kind { None, SkipRow, StaleRow };
  Kind kind = Kind::None;
  long long exchange = 0;
  int slab = 0, from = 0, row = 0;
};

class HostHaloTransport final : public HaloTransport {
 public:
  HostHaloTransport(const SlabLayout& l, HaloFault fault = {}) : l_(l), fault_(fault) {}

  void begin(const SlabArrays* arrays) override {
    arrays_.assign(arrays, arrays + l_.slabs);
    const float nan = std::nanf("");
    each_copy([&](int, int, F4* dst, const F4*) { std::fill(dst, dst + halo_nodes(l_), F4{nan, nan, nan, nan}); });
  }

  void finish() override {
    std::vector<std::vector<F4>> delivered;
    each_copy([&](int s, int from, F4* dst, const F4* src) {
      const size_t c = delivered.size();
      delivered.emplace_back(src, src + halo_nodes(l_));
      for (int r = 0; r < kHaloRows; ++r) {
        const size_t at = static_cast<size_t>(r) * static_cast<size_t>(l_.n);
        const F4* row = delivered[c].data() + at;
        if (faulty(s, from, r)) {
          if (fault_.kind == HaloFault::Kind::SkipRow) continue;     // the row keeps begin's NaN
          if (c < previous_.size()) row = previous_[c].data() + at;  // StaleRow
        }
        std::copy(row, row + l_.n, dst + at);
      }
    });
    previous_ = std::move(delivered);
    ++exchanges_;
  }

 private:
  // f(s, from, dst, src) for each halo (pos, then vel) of each slab s filled by its neighbour `from`,
  // in a fixed order.
  template <class F> void each_copy(F&& f) {
    for (int s = 0; s < l_.slabs; ++s) {
      HaloMove moves[2];
      const int count = moves_into(l_, s, moves);
      for (int k = 0; k < count; ++k) {
        const HaloMove& m = moves[k];
        f(s, m.from, arrays_[s].pos + m.target, arrays_[m.from].pos + m.source);
        f(s, m.from, arrays_[s].vel + m.target, arrays_[m.from].vel + m.source);
      }
    }
  }

  bool faulty(int s, int from, int row) const {
    return fault_.kind != HaloFault::Kind::None && fault_.exchange == exchanges_ && fault_.slab == s &&
           fault_.from == from && fault_.row == row;
  }

  SlabLayout l_;
  HaloFault fault_;
  std::vector<SlabArrays> arrays_;
  std::vector<std::vector<F4>> previous_;  // what the previous exchange delivered, copy by copy
  long long exchanges_ = 0;                // exchanges finished
};

// A whole run of cuda_multi, as the backend does it, on host memory: K slabs of one process.
class HostSlabEmulator {
 public:
  explicit HostSlabEmulator(int slabs, HaloFault fault = {}) : slabs_(slabs), fault_(fault) {}

  void init(const RunSetup& setup) {
    setup_ = &setup;
    if (std::string why = slab_layout_problem(setup.n(), slabs_); !why.empty()) throw std::invalid_argument(why);
    layout_ = slab_layout(setup.n(), slabs_);
    transport_ = std::make_unique<HostHaloTransport>(layout_, fault_);
    std::vector<F4> pos, vel;
    initial_arrays(setup, pos, vel);
    const float nan = std::nanf("");
    memory_.assign(static_cast<size_t>(slabs_), {});
    before_.assign(static_cast<size_t>(slabs_), {});
    held_.clear();
    for (int s = 0; s < slabs_; ++s) {
      // NaN wherever the upload does not write, the halo rows included (as HostEmulator does).
      memory_[s].assign(slab_state_bytes(layout_, s, setup.integrator()) / sizeof(F4), F4{nan, nan, nan, nan});
      HeldSlab h{s, carve_slab(memory_[s].data(), layout_, s, setup.integrator()), nullptr};
      const size_t first = static_cast<size_t>(layout_.first_row(s)) * layout_.n, count = owned_nodes(layout_, s);
      std::copy(pos.begin() + first, pos.begin() + first + count, h.bufs.pos + owned_offset(layout_));
      std::copy(vel.begin() + first, vel.begin() + first + count, h.bufs.vel + owned_offset(layout_));
      if (h.bufs.acc_x) {
        std::fill(h.bufs.acc_x, h.bufs.acc_x + slab_array_nodes(layout_, s), F4{0, 0, 0, 0});
        std::fill(h.bufs.acc_v, h.bufs.acc_v + slab_array_nodes(layout_, s), F4{0, 0, 0, 0});
      }
      before_[s].assign(h.bufs.pos, h.bufs.pos + slab_array_nodes(layout_, s));
      held_.push_back(h);
    }
  }

  void step_frame(long long frame) {
    const int substeps = setup_->substeps();
    std::vector<SubstepDrag> drags(static_cast<size_t>(substeps));
    for (int sub = 0; sub < substeps; ++sub) drags[sub] = drag_of(setup_->params<float>(frame, sub));
    for (HeldSlab& h : held_) h.drags = drags.data();
    const ModelParams<float> fixed = convert_params<float>(setup_->base_params());
    for_each_frame_slab_pass(layout_, setup_->integrator(), held_, substeps, *transport_,
                             [&](size_t k, const Pass& pass, RowRange rows) {
                               const int origin = layout_.origin_row(held_[k].slab);
                               const ModelParams<float> p = with_drag(fixed, pass.args.drag);
                               dispatch_pass_kind(pass.kind, [&](auto kind) {
                                 for (int iy = rows.begin; iy < rows.end; ++iy)
                                   for (int ix = 0; ix < p.n; ++ix)
                                     slab_thread<decltype(kind)::value>(ix, iy, rows.end, origin, p, pass.args);
                               });
                             });
  }

  void download(HostState& out) const {
    const size_t nodes = setup_->nodes();
    std::vector<F4> pos(nodes), vel(nodes);
    for (const HeldSlab& h : held_) {
      const size_t first = static_cast<size_t>(layout_.first_row(h.slab)) * layout_.n;
      const size_t count = owned_nodes(layout_, h.slab);
      std::copy(h.bufs.pos + owned_offset(layout_), h.bufs.pos + owned_offset(layout_) + count, pos.begin() + first);
      std::copy(h.bufs.vel + owned_offset(layout_), h.bufs.vel + owned_offset(layout_) + count, vel.begin() + first);
    }
    arrays_to_host(*setup_, pos.data(), vel.data(), out);
  }

  // As the backend's device diagnostics: the positions' halo rows exchanged, each slab's reduction
  // over its own nodes (the kernels' order), the slabs' partials combined in slab order.
  StateDiagnostics diagnostics() {
    std::vector<SlabArrays> state;
    for (const HeldSlab& h : held_) state.push_back(SlabArrays{h.bufs.pos, h.bufs.vel});
    transport_->begin(state.data());
    transport_->finish();
    const DiagnosticsArgs whole{nullptr,
                                nullptr,
                                nullptr,
                                setup_->base_params(),
                                setup_->integrator() == Integrator::Verlet,
                                setup_->layout_centre(),
                                setup_->divergence_distance()};
    std::vector<DiagnosticsPartial> partials;
    for (const HeldSlab& h : held_) {
      const DiagnosticsArgs a =
          slab_diagnostics_args(whole, layout_, h.slab, h.bufs.pos, h.bufs.vel, before_[h.slab].data());
      partials.push_back(diagnose_on_host(a, static_cast<long long>(owned_nodes(layout_, h.slab))));
    }
    return to_state_diagnostics(combine_slab_partials(partials));
  }

  const SlabLayout& layout() const { return layout_; }

 private:
  int slabs_;
  HaloFault fault_;
  const RunSetup* setup_ = nullptr;
  SlabLayout layout_;
  std::unique_ptr<HostHaloTransport> transport_;
  std::vector<std::vector<F4>> memory_, before_;
  std::vector<HeldSlab> held_;
};

}  // namespace gpu
}  // namespace sb
