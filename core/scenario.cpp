#include "scenario.hpp"

#include <sys/stat.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <set>
#include <sstream>

#include <nlohmann/json.hpp>

#include "embedded.hpp"

namespace sb {

using nlohmann::json;

const EmbeddedFile* find_embedded(const std::vector<EmbeddedFile>& files, const std::string& name) {
  for (const auto& f : files)
    if (name == f.name) return &f;
  return nullptr;
}

const char* orientation_name(Scenario::Orientation o) {
  return o == Scenario::Orientation::Horizontal ? "horizontal" : "vertical";
}

std::array<int, 2> NodeRef::resolve(int n) const {
  std::array<int, 2> out{};
  for (int a = 0; a < 2; ++a) {
    if (fractional) {
      out[a] = static_cast<int>(std::lround(fraction[a] * (n - 1)));
    } else {
      long long i = index[a] < 0 ? n + index[a] : index[a];
      out[a] = static_cast<int>(std::clamp<long long>(i, 0, n - 1));
    }
  }
  return out;
}

namespace {

// Reads one JSON object, knows the dotted path of every field for error messages, and rejects
// fields it does not know (a misspelt field would otherwise be silently ignored).
class FieldReader {
 public:
  FieldReader(const json& obj, std::string path, const std::string& source)
      : obj_(obj), path_(std::move(path)), source_(source) {
    if (!obj_.is_object()) fail(path_.empty() ? "the file" : path_, "must be a JSON object");
  }

  [[noreturn]] void fail(const std::string& field, const std::string& problem) const {
    throw ScenarioError("scenario " + source_ + ": " + field + ": " + problem);
  }
  std::string field_path(const std::string& key) const { return path_.empty() ? key : path_ + "." + key; }

  bool has(const std::string& key) {
    seen_.insert(key);
    return obj_.contains(key);
  }
  const json& get(const std::string& key) {
    seen_.insert(key);
    return obj_.at(key);
  }

  double number(const std::string& key, double fallback, double lo, double hi, bool lo_open = false) {
    if (!has(key)) return fallback;
    const json& v = get(key);
    if (!v.is_number()) fail(field_path(key), "must be a number (got " + v.dump() + ")");
    double d = v.get<double>();
    if (!std::isfinite(d) || d < lo || d > hi || (lo_open && d == lo)) {
      std::ostringstream range;
      range << "must be " << (lo_open ? "> " : ">= ") << lo << " and <= " << hi << " (got " << v.dump() << ")";
      fail(field_path(key), range.str());
    }
    return d;
  }
  int integer(const std::string& key, int fallback, long long lo, long long hi) {
    if (!has(key)) return fallback;
    const json& v = get(key);
    if (!v.is_number_integer()) fail(field_path(key), "must be an integer (got " + v.dump() + ")");
    long long i = v.get<long long>();
    if (i < lo || i > hi)
      fail(field_path(key),
           "must be between " + std::to_string(lo) + " and " + std::to_string(hi) + " (got " + v.dump() + ")");
    return static_cast<int>(i);
  }
  bool boolean(const std::string& key, bool fallback) {
    if (!has(key)) return fallback;
    const json& v = get(key);
    if (!v.is_boolean()) fail(field_path(key), "must be true or false (got " + v.dump() + ")");
    return v.get<bool>();
  }
  std::string string(const std::string& key, const std::string& fallback) {
    if (!has(key)) return fallback;
    const json& v = get(key);
    if (!v.is_string()) fail(field_path(key), "must be a string (got " + v.dump() + ")");
    return v.get<std::string>();
  }
  Vec3d vec3(const std::string& key, Vec3d fallback) {
    if (!has(key)) return fallback;
    return vec3_of(get(key), field_path(key));
  }
  Vec3d vec3_of(const json& v, const std::string& where) const {
    if (!v.is_array() || v.size() != 3) fail(where, "must be an array of 3 numbers (got " + v.dump() + ")");
    Vec3d out{};
    for (int i = 0; i < 3; ++i) {
      if (!v[i].is_number() || !std::isfinite(v[i].get<double>()))
        fail(where, "must be an array of 3 numbers (got " + v.dump() + ")");
      out[i] = v[i].get<double>();
    }
    return out;
  }
  std::array<double, 2> pair(const std::string& key, std::array<double, 2> fallback, double lo_open) {
    if (!has(key)) return fallback;
    const json& v = get(key);
    if (!v.is_array() || v.size() != 2 || !v[0].is_number() || !v[1].is_number())
      fail(field_path(key), "must be an array of 2 numbers (got " + v.dump() + ")");
    std::array<double, 2> out{v[0].get<double>(), v[1].get<double>()};
    for (double d : out)
      if (!std::isfinite(d) || d <= lo_open) fail(field_path(key), "must hold 2 numbers > 0 (got " + v.dump() + ")");
    return out;
  }
  // Sub-object reader (the key must be present).
  FieldReader object(const std::string& key) { return FieldReader(get(key), field_path(key), source_); }

  void reject_unknown() const {
    for (auto it = obj_.begin(); it != obj_.end(); ++it)
      if (!seen_.count(it.key())) fail(field_path(it.key()), "unknown field");
  }

  const std::string& source() const { return source_; }

 private:
  const json& obj_;
  std::string path_;
  const std::string& source_;
  std::set<std::string> seen_;
};

NodeRef parse_node_ref(const FieldReader& r, const json& v, const std::string& where) {
  NodeRef ref;
  ref.field = where;
  if (v.is_array() && v.size() == 2 && v[0].is_number_integer() && v[1].is_number_integer()) {
    ref.index = {v[0].get<long long>(), v[1].get<long long>()};
    return ref;
  }
  if (v.is_object() && v.size() == 1 && v.contains("uv")) {
    const json& uv = v["uv"];
    if (uv.is_array() && uv.size() == 2 && uv[0].is_number() && uv[1].is_number()) {
      double u = uv[0].get<double>(), w = uv[1].get<double>();
      if (u >= 0 && u <= 1 && w >= 0 && w <= 1) {
        ref.fractional = true;
        ref.fraction = {u, w};
        return ref;
      }
    }
  }
  r.fail(where,
         "must be [ix, iy] (integers; negative counts from the far end) or {\"uv\": [u, v]} with u, v in "
         "0..1 (got " +
             v.dump() + ")");
}

void parse_springs(FieldReader r, Scenario& s) {
  auto one = [&](const char* key, SpringConstants& out) {
    if (!r.has(key)) r.fail(r.field_path(key), "missing (needs {\"ks\": ..., \"kd\": ...})");
    FieldReader k = r.object(key);
    if (!k.has("ks")) k.fail(k.field_path("ks"), "missing");
    out.ks = k.number("ks", 0, 0, 1e12, true);
    out.kd = k.number("kd", 0, 0, 1e12);
    k.reject_unknown();
  };
  one("structural", s.structural);
  one("shear", s.shear);
  one("bend", s.bend);
  r.reject_unknown();
}

void parse_layout(FieldReader r, Scenario& s) {
  std::string o = r.string("orientation", "horizontal");
  if (o == "horizontal")
    s.orientation = Scenario::Orientation::Horizontal;
  else if (o == "vertical")
    s.orientation = Scenario::Orientation::Vertical;
  else
    r.fail(r.field_path("orientation"), "must be \"horizontal\" or \"vertical\" (got \"" + o + "\")");
  s.origin = r.vec3("origin", {0, 0, 0});
  bool has_extent = r.has("extent"), has_spacing = r.has("spacing");
  if (has_extent == has_spacing)
    r.fail(r.field_path("extent"),
           "give exactly one of extent [w, h] (fixed size) or spacing [dx, dy] (fixed spacing)");
  s.size_by_extent = has_extent;
  if (has_extent)
    s.extent = r.pair("extent", {1, 1}, 0);
  else
    s.spacing = r.pair("spacing", {1, 1}, 0);
  r.reject_unknown();
}

void parse_pinned(FieldReader r, Scenario& s) {
  std::string pattern = r.string("pattern", "top_corners");
  if (pattern == "none")
    s.pin_pattern = Scenario::PinPattern::None;
  else if (pattern == "top_corners")
    s.pin_pattern = Scenario::PinPattern::TopCorners;
  else if (pattern == "corners")
    s.pin_pattern = Scenario::PinPattern::AllCorners;
  else if (pattern == "edge")
    s.pin_pattern = Scenario::PinPattern::Edge;
  else if (pattern == "nodes")
    s.pin_pattern = Scenario::PinPattern::Nodes;
  else
    r.fail(r.field_path("pattern"), "must be one of none, top_corners, corners, edge, nodes (got \"" + pattern + "\")");
  if (s.pin_pattern == Scenario::PinPattern::Edge) {
    s.pin_edge = r.string("edge", "");
    if (s.pin_edge != "top" && s.pin_edge != "bottom" && s.pin_edge != "left" && s.pin_edge != "right")
      r.fail(r.field_path("edge"), "must be top, bottom, left or right (got \"" + s.pin_edge + "\")");
  }
  if (s.pin_pattern == Scenario::PinPattern::Nodes) {
    if (!r.has("nodes")) r.fail(r.field_path("nodes"), "missing (a list of [ix, iy] or {\"uv\": [u, v]})");
    const json& list = r.get("nodes");
    if (!list.is_array() || list.empty()) r.fail(r.field_path("nodes"), "must be a non-empty list");
    for (size_t i = 0; i < list.size(); ++i)
      s.pin_nodes.push_back(parse_node_ref(r, list[i], r.field_path("nodes") + "[" + std::to_string(i) + "]"));
  }
  r.reject_unknown();
}

void parse_drag(FieldReader r, Scenario& s) {
  s.drag_enabled = r.boolean("enabled", true);
  if (!r.has("node")) r.fail(r.field_path("node"), "missing");
  s.drag_node = parse_node_ref(r, r.get("node"), r.field_path("node"));
  if (!r.has("keyframes")) r.fail(r.field_path("keyframes"), "missing");
  const json& keys = r.get("keyframes");
  std::string where = r.field_path("keyframes");
  if (!keys.is_array() || keys.size() < 2) r.fail(where, "must be a list of at least 2 {\"frame\", \"offset\"}");
  for (size_t i = 0; i < keys.size(); ++i) {
    FieldReader k(keys[i], where + "[" + std::to_string(i) + "]", r.source());
    DragKeyframe key;
    if (!k.has("frame")) k.fail(k.field_path("frame"), "missing");
    key.frame = k.number("frame", 0, 0, 1e9);
    if (!k.has("offset")) k.fail(k.field_path("offset"), "missing");
    key.offset = k.vec3("offset", {0, 0, 0});
    k.reject_unknown();
    if (!s.drag_keyframes.empty() && key.frame <= s.drag_keyframes.back().frame)
      k.fail(k.field_path("frame"), "keyframes must be in increasing frame order");
    s.drag_keyframes.push_back(key);
  }
  r.reject_unknown();
}

json node_ref_json(const NodeRef& ref) {
  if (ref.fractional) return json{{"uv", {ref.fraction[0], ref.fraction[1]}}};
  return json::array({ref.index[0], ref.index[1]});
}

}  // namespace

std::string scenario_to_json(const Scenario& s) {
  auto springs = [](const SpringConstants& c) { return json{{"ks", c.ks}, {"kd", c.kd}}; };
  json j;
  j["name"] = s.name;
  j["description"] = s.description;
  j["grid_sizes"] = s.grid_sizes;
  j["layout"] = {{"orientation", orientation_name(s.orientation)}, {"origin", s.origin}};
  if (s.size_by_extent)
    j["layout"]["extent"] = s.extent;
  else
    j["layout"]["spacing"] = s.spacing;
  j["mass"] = s.mass;
  j["springs"] = {{"structural", springs(s.structural)}, {"shear", springs(s.shear)}, {"bend", springs(s.bend)}};
  j["damping"] = s.damping;
  j["gravity"] = s.gravity;
  j["dt"] = s.dt;
  j["substeps"] = s.substeps;
  j["frames"] = s.frames;
  j["warmup"] = s.warmup;
  static const char* patterns[] = {"none", "top_corners", "corners", "edge", "nodes"};
  j["pinned"] = {{"pattern", patterns[static_cast<int>(s.pin_pattern)]}};
  if (s.pin_pattern == Scenario::PinPattern::Edge) j["pinned"]["edge"] = s.pin_edge;
  if (s.pin_pattern == Scenario::PinPattern::Nodes) {
    json nodes = json::array();
    for (const auto& n : s.pin_nodes) nodes.push_back(node_ref_json(n));
    j["pinned"]["nodes"] = nodes;
  }
  if (!s.drag_keyframes.empty()) {
    json keys = json::array();
    for (const auto& k : s.drag_keyframes) keys.push_back({{"frame", k.frame}, {"offset", k.offset}});
    j["drag"] = {{"enabled", s.drag_enabled}, {"node", node_ref_json(s.drag_node)}, {"keyframes", keys}};
  }
  j["ground"] = {{"enabled", s.ground_enabled}, {"height", s.ground_height}};
  j["sphere"] = {{"enabled", s.sphere_enabled}, {"centre", s.sphere_centre}, {"radius", s.sphere_radius}};
  j["convergence_threshold"] = s.convergence_threshold;
  j["diagnostics_every"] = s.diagnostics_every;
  if (s.divergence_distance > 0) j["divergence_distance"] = s.divergence_distance;
  return j.dump();
}

namespace {

// Where the parser is in the document, as a field path ("springs.shear.ks", "gravity[1]"), and
// the keys each open object has had so far: nlohmann's parser keeps the last of two equal keys
// without a word, and reports a number too large for a double without naming its field.
class JsonPathTracker {
 public:
  // The field of the value the parser is at (the one it failed on).
  std::string field() const {
    std::string out;
    for (size_t i = 0; i < levels_.size(); ++i) {
      const Level& level = levels_[i];
      // The innermost array's element is the one not yet counted (the parser fails before it ends).
      if (level.is_array)
        out += "[" + std::to_string(level.index + (i + 1 == levels_.size() ? 1 : 0)) + "]";
      else if (!level.key.empty())
        out += (out.empty() ? "" : ".") + level.key;
    }
    return out.empty() ? "the file" : out;
  }
  // The parser's callback: follows the path, and throws ScenarioError on a key given twice.
  bool event(json::parse_event_t event, const json& parsed, const std::string& source) {
    using E = json::parse_event_t;
    switch (event) {
      case E::object_start:
      case E::array_start:
        next_element();
        levels_.push_back({event == E::array_start, -1, "", {}});
        break;
      case E::key: {
        Level& top = levels_.back();
        top.key = parsed.get<std::string>();
        if (!top.keys.insert(top.key).second)
          throw ScenarioError("scenario " + source + ": " + field() +
                              ": given twice (each field once; a JSON parser would keep only the last)");
        break;
      }
      case E::object_end:
      case E::array_end: levels_.pop_back(); break;
      case E::value: next_element(); break;
    }
    return true;
  }

 private:
  struct Level {
    bool is_array;
    long long index;  // the current element of an array
    std::string key;  // the current key of an object
    std::set<std::string> keys;
  };
  void next_element() {
    if (!levels_.empty() && levels_.back().is_array) ++levels_.back().index;
  }
  std::vector<Level> levels_;
};

// The token a number-overflow message quotes ("number overflow parsing '1e999'").
std::string quoted_token(const std::string& message) {
  size_t open = message.find('\''), close = message.rfind('\'');
  return open != std::string::npos && close > open ? message.substr(open + 1, close - open - 1) : "";
}

}  // namespace

Scenario parse_scenario(const std::string& json_text, const std::string& source) {
  json root;
  JsonPathTracker where;
  try {
    root = json::parse(
        json_text, [&](int, json::parse_event_t event, json& parsed) { return where.event(event, parsed, source); });
  } catch (const json::parse_error& e) {
    // e.what() is long and multi-part; keep the byte position, which is what a user needs.
    throw ScenarioError("scenario " + source + ": not valid JSON (parse error at byte " + std::to_string(e.byte) + ")");
  } catch (const json::out_of_range& e) {
    // The one range error of parsing: a number beyond a double's range (406).
    std::string token = quoted_token(e.what());
    throw ScenarioError("scenario " + source + ": " + where.field() + ": " + (token.empty() ? "a number" : token) +
                        " is beyond the range of a double (about ±1.8e308)");
  } catch (const json::exception& e) {
    throw ScenarioError("scenario " + source + ": cannot be read as JSON (" + e.what() + ")");
  }
  Scenario s;
  s.source = source;
  FieldReader r(root, "", source);
  s.name = r.string("name", "");
  if (s.name.empty()) r.fail("name", "missing or empty");
  s.description = r.string("description", "");

  if (!r.has("grid_sizes")) r.fail("grid_sizes", "missing (a list of grid sizes N for N x N grids)");
  const json& sizes = r.get("grid_sizes");
  if (!sizes.is_array() || sizes.empty()) r.fail("grid_sizes", "must be a non-empty list of integers");
  for (const auto& v : sizes) {
    if (!v.is_number_integer() || v.get<long long>() < 4 || v.get<long long>() > 65536)
      r.fail("grid_sizes", "each size must be an integer from 4 to 65536 (got " + v.dump() + ")");
    if (std::count(s.grid_sizes.begin(), s.grid_sizes.end(), v.get<int>()))
      r.fail("grid_sizes", v.dump() + " is given twice (each size runs once)");
    s.grid_sizes.push_back(v.get<int>());
  }

  if (!r.has("layout")) r.fail("layout", "missing");
  parse_layout(r.object("layout"), s);

  s.mass = r.number("mass", 1.0, 0, 1e12, true);
  if (!r.has("springs")) r.fail("springs", "missing");
  parse_springs(r.object("springs"), s);
  s.damping = r.number("damping", 0, 0, 1e12);
  s.gravity = r.vec3("gravity", {0, 0, 0});

  s.dt = r.number("dt", 1.0 / 60.0, 0, 10, true);
  s.substeps = r.integer("substeps", 1, 1, 100000);
  s.frames = r.integer("frames", 100, 1, 100000000);
  s.warmup = r.integer("warmup", 10, 0, 100000000);

  if (r.has("pinned")) parse_pinned(r.object("pinned"), s);
  if (r.has("drag")) parse_drag(r.object("drag"), s);

  if (r.has("ground")) {
    FieldReader g = r.object("ground");
    s.ground_enabled = g.boolean("enabled", true);
    s.ground_height = g.number("height", 0, -1e12, 1e12);
    g.reject_unknown();
  }
  if (r.has("sphere")) {
    FieldReader g = r.object("sphere");
    s.sphere_enabled = g.boolean("enabled", true);
    if (s.sphere_enabled && !g.has("centre")) g.fail(g.field_path("centre"), "missing");
    s.sphere_centre = g.vec3("centre", {0, 0, 0});
    s.sphere_radius = g.number("radius", 1, 0, 1e12, true);
    g.reject_unknown();
  }
  s.convergence_threshold = r.number("convergence_threshold", 0.001, 0, 1e12);
  s.diagnostics_every = r.integer("diagnostics_every", 1, 1, 100000000);
  // Optional; when given it must be a distance (0 would call every state diverged, or, read as
  // "derive it", hide a typo).
  s.divergence_distance = r.number("divergence_distance", 0, 0, 1e300, true);
  r.reject_unknown();
  s.json = scenario_to_json(s);
  return s;
}

void check_nodes_fit(const Scenario& s, int n) {
  auto check = [&](const NodeRef& ref) {
    if (ref.fractional) return;  // fractions in 0..1 name a node of every grid
    for (long long i : ref.index)
      if (i < -n || i >= n) {
        std::ostringstream why;
        why << "scenario " << s.source << ": " << ref.field << ": [" << ref.index[0] << ", " << ref.index[1]
            << "] is outside the " << n << " x " << n << " grid (indices 0.." << n - 1 << ", or -" << n
            << "..-1 counting from the far end)";
        throw ScenarioError(why.str());
      }
  };
  if (s.pin_pattern == Scenario::PinPattern::Nodes)
    for (const auto& ref : s.pin_nodes) check(ref);
  if (s.drag_enabled && !s.drag_keyframes.empty()) check(s.drag_node);
}

std::vector<BuiltinScenario> builtin_scenarios() {
  std::vector<BuiltinScenario> out;
  for (const auto& f : embedded_scenarios()) {
    std::string name = f.name;
    if (name.size() > 5 && name.substr(name.size() - 5) == ".json") name.resize(name.size() - 5);
    Scenario s = parse_scenario(f.text, "built-in:" + name);
    out.push_back({s.name, s.description});
  }
  return out;
}

Scenario load_scenario(const std::string& name_or_path) {
  if (const EmbeddedFile* f = find_embedded(embedded_scenarios(), name_or_path + ".json"))
    return parse_scenario(f->text, "built-in:" + name_or_path);
  struct stat st {};
  if (stat(name_or_path.c_str(), &st) != 0) {
    std::string known;
    for (const auto& b : builtin_scenarios()) known += (known.empty() ? "" : ", ") + b.name;
    throw ScenarioError("scenario '" + name_or_path + "': no built-in scenario of that name (" + known +
                        ") and no file there");
  }
  // Checked before opening: a FIFO would block the read, a folder reads as nothing.
  if (S_ISDIR(st.st_mode))
    throw ScenarioError("scenario " + name_or_path + " is a folder; --scenario takes a built-in name or a JSON file");
  if (!S_ISREG(st.st_mode))
    throw ScenarioError("scenario " + name_or_path +
                        " is not a regular file; --scenario takes a built-in name or a "
                        "JSON file");
  auto too_large = [&](unsigned long long bytes) {
    return ScenarioError("scenario " + name_or_path + " is " + std::to_string(bytes) +
                         " bytes; scenario files are at most " + std::to_string(kMaxScenarioBytes) +
                         " bytes (1 MiB: each run stores its scenario)");
  };
  if (static_cast<unsigned long long>(st.st_size) > kMaxScenarioBytes) throw too_large(st.st_size);
  std::ifstream in(name_or_path, std::ios::binary);
  if (!in) throw ScenarioError("scenario " + name_or_path + ": cannot be read (permissions?)");
  // At most one byte past the limit, in case the file grew since stat.
  std::string text(kMaxScenarioBytes + 1, '\0');
  in.read(text.data(), static_cast<std::streamsize>(text.size()));
  text.resize(static_cast<size_t>(in.gcount()));
  if (in.bad()) throw ScenarioError("scenario " + name_or_path + ": cannot be read");
  if (text.size() > kMaxScenarioBytes) throw too_large(text.size());
  return parse_scenario(text, name_or_path);
}

}  // namespace sb
