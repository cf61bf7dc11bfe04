#include "results_file.hpp"

#include <unistd.h>

#include <chrono>

#include "h5.hpp"

namespace sb {

namespace {
void write_attributes(const h5::Location& loc, const Attributes& a) {
  for (const auto& [k, v] : a.text) loc.set_attribute(k, v);
  for (const auto& [k, v] : a.number) loc.set_attribute(k, v);
  for (const auto& [k, v] : a.integer) loc.set_attribute(k, v);
}
}  // namespace

std::string run_path(const std::string& backend, const std::string& integrator, int n) {
  return "runs/" + backend + "/" + integrator + "/" + std::to_string(n);
}

ResultsFile::ResultsFile(const std::string& path, const Attributes& provenance, int deflate_level)
    : path_(path), deflate_level_(deflate_level) {
  h5::File file = h5::File::open_or_create(path);
  if (!file.has_attribute("schema_version")) {
    write_attributes(file, provenance);
    file.set_attribute("schema_version", static_cast<long long>(kSchemaVersion));
  } else if (file.int_attribute("schema_version") != kSchemaVersion) {
    throw h5::H5Error("output " + path + " has schema version " + std::to_string(file.int_attribute("schema_version")) +
                      ", this springbench writes " + std::to_string(kSchemaVersion) + "; use a new file");
  }
  h5::Location sweeps = file.require_groups("sweeps");
  sweep_ = static_cast<int>(sweeps.children().size());
  h5::Location mine = sweeps.create_group(std::to_string(sweep_));
  write_attributes(mine, provenance);
  file.flush();
}

bool ResultsFile::has_run(const std::string& backend, const std::string& integrator, int n) const {
  h5::File file = h5::File::open_read_only(path_);
  return file.has_child(run_path(backend, integrator, n));
}

void ResultsFile::add_sweep_attributes(const Attributes& extra) {
  h5::File file = h5::File::open_or_create(path_);
  write_attributes(file.open_group("sweeps/" + std::to_string(sweep_)), extra);
  file.flush();
}

void ResultsFile::write_run(const RunRecord& run) {
  h5::File file = h5::File::open_or_create(path_);
  std::string final_path = run_path(run.label.empty() ? run.backend : run.label, run.integrator, run.n);
  if (file.has_child(final_path)) throw h5::H5Error("output " + path_ + " already holds /" + final_path);
  // Written under a unique temporary name, then moved into place in one link operation.
  std::string temp = "incomplete/" + std::to_string(getpid()) + "_" +
                     std::to_string(std::chrono::steady_clock::now().time_since_epoch().count());
  {
    h5::Location g = file.require_groups(temp);
    write_attributes(g, run.attributes);
    g.set_attribute("backend", run.backend);
    g.set_attribute("integrator", run.integrator);
    g.set_attribute("n", static_cast<long long>(run.n));
    g.set_attribute("sweep", static_cast<long long>(sweep_));
    g.write_doubles("sim_ms", run.sim_ms);
    g.write_doubles("render_ms", run.render_ms);
    g.write_doubles("frame_ms", run.frame_ms);
    g.write_doubles("max_displacement", run.max_displacement);
    g.write_doubles("kinetic_energy", run.kinetic_energy);
    g.write_doubles("potential_energy", run.potential_energy);
    std::vector<hsize_t> shape = {static_cast<hsize_t>(run.n), static_cast<hsize_t>(run.n), 3};
    if (!run.final_positions.empty()) g.write_floats("final_positions", run.final_positions, shape, deflate_level_);
    if (!run.final_velocities.empty()) g.write_floats("final_velocities", run.final_velocities, shape, deflate_level_);
  }
  file.flush();
  file.move_link(temp, final_path);
  if (file.children().size() && file.has_child("incomplete") && file.open_group("incomplete").children().empty())
    file.remove_link("incomplete");
  file.flush();
}

}  // namespace sb
