// A scenario: everything about the experiment except the backend and the integrator. Read from a
// JSON file (bench/scenarios/*.json are built into the binary by name); see docs/user-guide.md, "Scenarios".
#pragma once

#include <array>
#include <cstddef>
#include <stdexcept>
#include <string>
#include <vector>

namespace sb {

// Thrown for a bad scenario file or value; what() is the one-line message for the user.
struct ScenarioError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

using Vec3d = std::array<double, 3>;

struct SpringConstants {
  double ks = 0;  // stiffness
  double kd = 0;  // damping along the spring (>= 0 damps)
};

// A grid node named in a way that works for every grid size: integer indices (negative ones count
// from the far end, -1 is the last) or fractions of the way across (0..1).
struct NodeRef {
  std::string field;  // where the scenario names it ("pinned.nodes[0]", "drag.node"), for error messages
  bool fractional = false;
  std::array<long long, 2> index{0, 0};
  std::array<double, 2> fraction{0, 0};
  // The node's (ix, iy) on an n x n grid.
  std::array<int, 2> resolve(int n) const;
};

struct DragKeyframe {
  double frame = 0;  // time in frames from the start of the run
  Vec3d offset{};    // displacement from the node's initial position
};

struct Scenario {
  std::string name;
  std::string description;
  std::string source;  // the file it came from, or "built-in:<name>"
  std::string json;    // the scenario as canonical JSON text, defaults filled in (stored with each run)

  std::vector<int> grid_sizes;

  enum class Orientation { Horizontal, Vertical };
  Orientation orientation = Orientation::Horizontal;  // horizontal: in the x-z plane at origin.y
  Vec3d origin{};                                     // position of node (0, 0)
  bool size_by_extent = true;                         // extent fixed (spacing = extent/(n-1)) or spacing fixed
  std::array<double, 2> extent{1, 1};
  std::array<double, 2> spacing{0, 0};

  double mass = 1;  // per node
  SpringConstants structural, shear, bend;
  double damping = 0;  // global velocity damping: force -damping * v
  Vec3d gravity{};

  double dt = 1.0 / 60.0;  // time per frame
  int substeps = 1;        // substeps per frame: h = dt / substeps
  int frames = 100;        // measured frames
  int warmup = 10;         // frames run first, timed but not counted in the statistics

  enum class PinPattern { None, TopCorners, AllCorners, Edge, Nodes };
  PinPattern pin_pattern = PinPattern::TopCorners;
  std::string pin_edge;  // "top" (iy = 0), "bottom", "left" (ix = 0), "right", for PinPattern::Edge
  std::vector<NodeRef> pin_nodes;

  bool drag_enabled = false;
  NodeRef drag_node;
  std::vector<DragKeyframe> drag_keyframes;  // sorted by frame; released after the last

  bool ground_enabled = false;
  double ground_height = 0;
  bool sphere_enabled = false;
  Vec3d sphere_centre{};
  double sphere_radius = 1;

  double convergence_threshold = 0.001;  // largest per-frame displacement, as in the paper
  int diagnostics_every = 1;             // energies and the divergence check every k frames
  double divergence_distance = 0;        // a node this far from the layout's centre has blown up (0: not
                                         // given, derived per grid: RunSetup::divergence_distance)
};

// Throws ScenarioError naming the field and the grid when a pinned or dragged node given by
// index lies outside an n x n grid: whether it fits depends on n, so this is checked for every
// grid size a command plans, before anything runs.
void check_nodes_fit(const Scenario& s, int n);

// Parses and validates; throws ScenarioError naming the field and the problem.
Scenario parse_scenario(const std::string& json_text, const std::string& source);
// The scenario as canonical JSON with every default filled in: what a run stores, so it can be rerun.
std::string scenario_to_json(const Scenario& s);
// The largest scenario file load_scenario reads: every run stores its scenario's text.
constexpr size_t kMaxScenarioBytes = 1024 * 1024;

// NAME (a built-in scenario) or a path to a JSON file (a regular file of at most
// kMaxScenarioBytes); throws ScenarioError naming the file and the problem.
Scenario load_scenario(const std::string& name_or_path);

struct BuiltinScenario {
  std::string name;
  std::string description;
};
std::vector<BuiltinScenario> builtin_scenarios();

const char* orientation_name(Scenario::Orientation o);

}  // namespace sb
