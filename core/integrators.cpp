#include "integrators.hpp"

#include <stdexcept>

namespace sb {

namespace {
// float4 position + float4 velocity (or x_prev for Verlet) = 32 bytes of state per node.
constexpr int kState = 32;
}  // namespace

const std::vector<IntegratorInfo>& all_integrators() {
  static const std::vector<IntegratorInfo> table = {
      {Integrator::ExplicitEuler, "explicit_euler", "explicit Euler",
       "x' = x + h v, v' = v + h a(x, v): the position uses the old velocity", 1, 1, 1, true, false, true, 2 * kState},
      {Integrator::SemiImplicitEuler, "semi_implicit_euler", "\"implicit\" Euler",
       "v' = v + h a(x, v), x' = x + h v' (symplectic Euler; the paper's \"implicit\")", 1, 1, 1, true, false, true,
       2 * kState},
      {Integrator::Midpoint, "midpoint", "midpoint",
       "RK2 midpoint, coupled stages: pass 1 writes every node's midpoint state, pass 2 reads it", 2, 2, 2, true, false,
       true,
       // pass 1: read base, write mid; pass 2: read base + mid, write end
       2 * kState + 3 * kState},
      {Integrator::Rk4, "rk4", "RK4",
       "classical RK4, coupled stages: four passes, each stage reads every neighbour's stage state", 4, 4, 4, true,
       false, true,
       // pass 1: read base, write stage + accumulator; passes 2-3: read base, stage, accumulator and
       // write stage, accumulator; pass 4: read base, stage, accumulator, write end
       3 * kState + 2 * 5 * kState + 4 * kState},
      {Integrator::Verlet, "verlet", "Verlet",
       "position Verlet x' = 2x - x_prev + h^2 a, velocity estimated as (x - x_prev)/h; stores x_prev, no "
       "velocity",
       1, 1, 2, true, false, true, 2 * kState},
      {Integrator::MidpointFrozen, "midpoint_frozen", "",
       "APPROXIMATION: midpoint in one pass with neighbours frozen at the start-of-step state", 1, 2, 1, false, true,
       false, 2 * kState},
      {Integrator::Rk4Frozen, "rk4_frozen", "",
       "APPROXIMATION: RK4 in one pass with neighbours frozen at the start-of-step state (what the paper's "
       "Table 3 cost suggests)",
       1, 4, 1, false, true, false, 2 * kState},
  };
  return table;
}

const IntegratorInfo& integrator_info(Integrator id) {
  for (const auto& info : all_integrators())
    if (info.id == id) return info;
  throw std::logic_error("integrator_info: unknown integrator");
}

std::optional<Integrator> parse_integrator(const std::string& name) {
  for (const auto& info : all_integrators())
    if (name == info.name) return info.id;
  struct Alias {
    const char* alias;
    Integrator id;
  };
  static const Alias aliases[] = {
      {"euler", Integrator::ExplicitEuler},
      {"implicit_euler", Integrator::SemiImplicitEuler},
      {"implicit", Integrator::SemiImplicitEuler},
      {"symplectic_euler", Integrator::SemiImplicitEuler},
      {"rk2", Integrator::Midpoint},
      {"runge_kutta4", Integrator::Rk4},
  };
  for (const auto& a : aliases)
    if (name == a.alias) return a.id;
  return std::nullopt;
}

std::string integrator_names() {
  std::string out;
  for (const auto& info : all_integrators()) {
    if (!out.empty()) out += ", ";
    out += info.name;
  }
  return out;
}

}  // namespace sb
