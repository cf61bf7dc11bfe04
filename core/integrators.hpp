// The integrators every backend runs, by name, with what a user needs to know about each.
#pragma once

#include <optional>
#include <string>
#include <vector>

namespace sb {

enum class Integrator {
  ExplicitEuler,
  SemiImplicitEuler,
  Midpoint,
  Rk4,
  Verlet,
  MidpointFrozen,  // single-pass approximation, neighbours held at the start-of-step state
  Rk4Frozen,       // likewise
};

struct IntegratorInfo {
  Integrator id;
  const char* name;         // as on the command line and in HDF5 paths
  const char* paper_name;   // the paper's Table 3 column, or "" for our extra variants
  const char* description;  // one line: the formula and, for stages, coupled or frozen
  int passes;               // passes over the grid per substep (kernel launches, draw calls)
  int force_evaluations;    // per node per substep
  int order;                // formal order of accuracy on a smooth, undamped problem
  bool coupled_stages;      // every stage reads every neighbour's stage state
  bool approximation;       // not the named method of the whole grid (the frozen variants)
  bool in_default_sweep;    // the five integrators of the paper
  // Bytes one substep must move per node through device memory with the float4 layout of
  // positions and velocities (every input read once, every output written once): the number the
  // achieved bandwidth is counted from.
  int bytes_per_node;
};

const std::vector<IntegratorInfo>& all_integrators();
const IntegratorInfo& integrator_info(Integrator id);
// Accepts the name or an alias (euler, implicit, rk2, ...); nullopt for an unknown name.
std::optional<Integrator> parse_integrator(const std::string& name);
std::string integrator_names();  // "explicit_euler, semi_implicit_euler, ..." for messages

}  // namespace sb
