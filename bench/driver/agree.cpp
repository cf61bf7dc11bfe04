#include "agree.hpp"

#include <omp.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <random>
#include <sstream>

#include "backends/registry.hpp"
#include "core/cpu_simulator.hpp"
#include "core/environment.hpp"
#include "core/h5.hpp"
#include "sweep.hpp"

namespace sb {

namespace {

constexpr double kUnitRoundoff = 0x1p-24;  // float32: half an ulp of 1, relative

struct Deviation {
  double max = 0, rms = 0;
  size_t node = 0;
};

Deviation position_deviation(const HostState& a, const HostState& b) {
  Deviation d;
  double sum = 0;
  for (size_t i = 0; i < a.x.size(); ++i) {
    dvec3 e = a.x[i] - b.x[i];
    double len2 = dot(e, e);
    sum += len2;
    if (!(len2 <= d.max * d.max)) {  // also catches NaN
      d.max = std::sqrt(len2);
      d.node = i;
      if (std::isnan(len2)) {
        d.max = INFINITY;
        break;
      }
    }
  }
  d.rms = std::sqrt(sum / std::max<size_t>(1, a.x.size()));
  return d;
}

// The float32 rounding model: the float64 CPU model whose state gets, after every frame, a
// random relative perturbation of each stored coordinate of up to u * sqrt(substeps x passes)
// (u = 2^-24): what storing every node's new position and velocity in float32 does at each
// substep and pass, as a random walk; the initial state is perturbed the same way (its float32
// upload). The spread of such runs from the unperturbed one is the deviation float32 rounding
// produces, with the integrator's own error growth over the horizon in it.
class RoundingModel {
 public:
  RoundingModel(const RunSetup& setup, unsigned seed, int threads)
      : rng_(seed),
        drag_node_(setup.drag_node()),
        size_(kUnitRoundoff * std::sqrt(double(setup.substeps() * integrator_info(setup.integrator()).passes))) {
    sim_.init(setup, threads);
    perturb();
  }
  void step(long long frame) {
    sim_.step_frame(frame);
    perturb();
  }
  void download(HostState& out) const { sim_.download(out); }

 private:
  void perturb() {
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    auto& pos = sim_.mutable_positions();
    auto& vel = sim_.mutable_velocities();
    for (size_t i = 0; i < pos.size(); ++i) {
      if (pos[i].w < 0 || static_cast<int>(i) == drag_node_) continue;  // prescribed: stored exactly
      for (double* c : {&pos[i].x, &pos[i].y, &pos[i].z, &vel[i].x, &vel[i].y, &vel[i].z}) *c += *c * size_ * u(rng_);
    }
  }
  CpuSimulator<double> sim_;
  std::mt19937_64 rng_;
  int drag_node_;
  double size_;
};

struct Track {
  std::string backend;
  std::unique_ptr<Backend> instance;
  std::string failure;
  std::vector<double> max_ref, rms_ref, node_ref, max_naive, rms_naive;
  long long first_crossing = -1;
  std::string crossing_detail;
  double worst_ratio = 0;  // largest deviation / bound over the short horizon
  long long worst_frame = 0;
};

std::string node_name(size_t node, int n) {
  return std::to_string(node) + " (ix " + std::to_string(node % n) + ", iy " + std::to_string(node / n) + ")";
}

std::string fmt(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g", v);
  return buf;
}

}  // namespace

int run_agree(const AgreePlan& plan) {
  // The output file is created now and then opened and closed around each grid x integrator,
  // so a check stopped part-way leaves every finished comparison readable.
  const bool write_out = !plan.out_path.empty();
  if (write_out) {
    if (std::filesystem::exists(plan.out_path))
      throw UsageError("--out " + plan.out_path + " exists; agree writes a new file and never overwrites one");
    std::unique_ptr<h5::File> out;
    try {
      out = std::make_unique<h5::File>(h5::File::open_or_create(plan.out_path));
    } catch (const h5::H5Error& e) {
      throw UsageError(std::string("--out: ") + e.what());
    }
    Attributes prov = provenance_attributes(plan.command_line);
    for (const auto& [k, v] : prov.text) out->set_attribute(k, v);
    for (const auto& [k, v] : prov.integer) out->set_attribute(k, v);
    out->set_attribute("scenario", plan.scenario.json);
    out->set_attribute("margin", plan.margin);
    out->set_attribute("seeds", static_cast<long long>(plan.seeds));
    out->set_attribute("frames", static_cast<long long>(plan.frames));
    out->set_attribute("long_frames", static_cast<long long>(plan.long_frames));
    out->set_attribute("unit_roundoff", kUnitRoundoff);
    out->set_attribute("bound_model",
                       "margin x the largest deviation over seeds of float64 runs perturbed after every frame "
                       "by u*sqrt(substeps*passes) relative per coordinate (u = 2^-24), floored at margin x u x "
                       "the largest coordinate; deviations and bounds are relative to the grid's extent");
    out->flush();
  }
  // The float64 models run on every core (the CPU simulator gives the same bits at any thread count).
  const int threads = plan.options.threads > 0 ? plan.options.threads : omp_get_max_threads();
  int failures = 0;
  for (int n : plan.grids)
    for (Integrator in : plan.integrators) {
      const IntegratorInfo& info = integrator_info(in);
      RunSetup setup(plan.scenario, n, in);
      const int total = std::max(plan.frames, plan.long_frames);
      const double extent = setup.extent();

      const int model_threads = CpuSimulator<double>::useful_threads(n, threads);
      CpuSimulator<double> reference;
      reference.init(setup, model_threads);
      std::vector<RoundingModel> models;
      for (int s = 0; s < plan.seeds; ++s) models.emplace_back(setup, 1000u * n + 17u * s + 1u, model_threads);
      std::unique_ptr<Backend> naive = find_backend("cpu_naive")->create();
      naive->init(setup, plan.options, nullptr);

      std::vector<Track> tracks;
      for (const BackendEntry* e : plan.backends) {
        Track t;
        t.backend = run_label(*e, plan.options);
        try {
          t.instance = e->create();
          t.instance->init(setup, plan.options, nullptr);
        } catch (const std::exception& ex) {
          t.failure = ex.what();
          t.instance.reset();
        }
        tracks.push_back(std::move(t));
      }

      std::vector<double> bound;
      HostState ref_state, model_state, naive_state, state;
      long long reference_diverged = -1;
      std::string reference_detail;
      for (long long f = 0; f < total; ++f) {
        reference.step_frame(f);
        reference.download(ref_state);
        size_t bad = 0;
        if (!state_is_bounded(ref_state, setup.layout_centre(), setup.divergence_distance(), bad)) {
          reference_diverged = f;
          const dvec3& x = ref_state.x[bad];
          std::ostringstream d;
          d << "node " << node_name(bad, n) << " at (" << x.x << ", " << x.y << ", " << x.z
            << ") is non-finite or beyond " << setup.divergence_distance() << " of the layout's centre";
          reference_detail = d.str();
          break;
        }
        double spread = 0, scale = 0;
        for (auto& m : models) {
          m.step(f);
          m.download(model_state);
          spread = std::max(spread, position_deviation(model_state, ref_state).max);
        }
        for (const auto& x : ref_state.x) scale = std::max({scale, std::fabs(x.x), std::fabs(x.y), std::fabs(x.z)});
        double b = plan.margin * std::max(spread, kUnitRoundoff * scale) / extent;
        bound.push_back(b);
        naive->step(f);
        naive->download(naive_state);
        for (auto& t : tracks) {
          if (!t.instance) continue;
          try {
            t.instance->step(f);
            t.instance->download(state);
          } catch (const std::exception& ex) {
            t.failure = std::string("at frame ") + std::to_string(f) + ": " + ex.what();
            t.instance.reset();
            continue;
          }
          Deviation dr = position_deviation(state, ref_state);
          Deviation dn = position_deviation(state, naive_state);
          t.max_ref.push_back(dr.max / extent);
          t.rms_ref.push_back(dr.rms / extent);
          t.node_ref.push_back(double(dr.node));
          t.max_naive.push_back(dn.max / extent);
          t.rms_naive.push_back(dn.rms / extent);
          if (f >= plan.frames) continue;
          double ratio = (dr.max / extent) / b;
          if (!(ratio <= t.worst_ratio)) t.worst_ratio = ratio, t.worst_frame = f;
          if (t.first_crossing < 0 && !(dr.max / extent <= b)) {
            t.first_crossing = f;
            const dvec3& xb = state.x[dr.node];
            const dvec3& xr = ref_state.x[dr.node];
            std::ostringstream d;
            d << "frame " << f << ", node " << node_name(dr.node, n) << ": deviation " << fmt(dr.max / extent)
              << " of extent > bound " << fmt(b) << "; " << t.backend << " (" << xb.x << ", " << xb.y << ", " << xb.z
              << ") vs float64 (" << xr.x << ", " << xr.y << ", " << xr.z << ")";
            t.crossing_detail = d.str();
          }
        }
      }

      std::string label = std::string(info.name) + " " + std::to_string(n) + "^2";
      std::unique_ptr<h5::File> out;
      if (write_out) out = std::make_unique<h5::File>(h5::File::open_or_create(plan.out_path));
      // A reference that diverges within the checked horizon leaves nothing to check the backends
      // against over it: the comparison fails (the scenario, the time step or the grid is unstable
      // for this integrator). Beyond the horizon it only shortens the long-horizon report.
      const bool reference_failed = reference_diverged >= 0 && reference_diverged < plan.frames;
      if (reference_failed) {
        ++failures;
        std::printf(
            "FAIL %-11s %s: the float64 reference diverged at frame %lld of the %d checked (%s): no "
            "reference to check against; choose a stable scenario, time step or integrator\n",
            "reference", label.c_str(), reference_diverged, plan.frames, reference_detail.c_str());
      } else if (reference_diverged >= 0) {
        std::printf(
            "%s: the float64 reference diverged at frame %lld, after the %d checked; the long horizon is "
            "reported up to there\n",
            label.c_str(), reference_diverged, plan.frames);
      }
      for (auto& t : tracks) {
        std::string status;
        if (reference_failed) {
          status = "not checked: the float64 reference diverged at frame " + std::to_string(reference_diverged);
        } else if (!t.failure.empty()) {
          status = "failed: " + t.failure;
          ++failures;
          std::printf("FAIL %-11s %s: %s\n", t.backend.c_str(), label.c_str(), status.c_str());
        } else if (t.first_crossing >= 0) {
          status = "outside bound";
          ++failures;
          std::printf("FAIL %-11s %s: %s\n", t.backend.c_str(), label.c_str(), t.crossing_detail.c_str());
        } else {
          status = "ok";
          // The reference held over the checked frames, so every one of them was compared.
          size_t k = static_cast<size_t>(plan.frames) - 1;
          std::printf(
              "ok   %-11s %s: at frame %zu deviation %s of extent (bound %s, worst %.2f of bound at frame "
              "%lld), vs cpu_naive %s\n",
              t.backend.c_str(), label.c_str(), k, fmt(t.max_ref[k]).c_str(), fmt(bound[k]).c_str(), t.worst_ratio,
              t.worst_frame, fmt(t.max_naive[k]).c_str());
        }
        if (plan.long_frames > plan.frames && !reference_failed && !t.max_ref.empty() && t.failure.empty()) {
          std::string growth;
          for (long long f = plan.frames - 1; f < static_cast<long long>(t.max_ref.size());
               f += std::max(1, (plan.long_frames - plan.frames) / 4))
            growth +=
                " " + std::to_string(f) + ": " + fmt(t.max_ref[f]) + " (" + fmt(t.max_ref[f] / bound[f]) + " of bound)";
          std::printf("     %-11s %s: long horizon, deviation of extent at frame%s\n", t.backend.c_str(), label.c_str(),
                      growth.c_str());
        }
        if (out) {
          h5::Location g = out->require_groups("agree/" + t.backend + "/" + info.name + "/" + std::to_string(n));
          g.set_attribute("status", status);
          g.set_attribute("first_crossing_frame", t.first_crossing);
          g.set_attribute("crossing", t.crossing_detail);
          g.set_attribute("worst_ratio", t.worst_ratio);
          g.set_attribute("extent", extent);
          g.set_attribute("reference_diverged_frame", reference_diverged);
          g.write_doubles("max_deviation", t.max_ref);
          g.write_doubles("rms_deviation", t.rms_ref);
          g.write_doubles("max_deviation_node", t.node_ref);
          g.write_doubles("max_deviation_vs_cpu_naive", t.max_naive);
          g.write_doubles("rms_deviation_vs_cpu_naive", t.rms_naive);
          g.write_doubles("bound", bound);
        }
      }
      if (out) out->flush();
      std::fflush(stdout);
    }
  std::printf("%s\n", failures ? "agreement: FAILED" : "agreement: every backend within its bound");
  return failures ? 1 : 0;
}

}  // namespace sb
