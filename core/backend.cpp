#include "backend.hpp"

namespace sb {

std::string renderer_name_problem(const std::string& name) {
  if (name == "points" || name == "compute" || name == "cuda") return "";
  return "--renderer: '" + name + "' is not points, compute or cuda";
}

std::string run_label(const BackendEntry& entry, const BackendOptions& options) {
  std::string label = entry.name;
  if (options.render) {
    if (entry.honours_render_path && options.render_path != "interop") label += "+" + options.render_path;
    if (options.renderer != "points") label += "+" + options.renderer;
  }
  return label + (entry.variant_suffix ? entry.variant_suffix(options) : "");
}

}  // namespace sb
