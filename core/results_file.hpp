// The sweep file's schema (docs/file-format.md). One HDF5 file holds any number of sweeps:
//
//   /                          provenance of the sweep that created the file, schema_version
//   /sweeps/<k>                provenance of each sweep that wrote to it (k = 0, 1, ...)
//   /runs/<backend>/<integrator>/<N>   one finished run: attributes + per-frame datasets
//
// A run is written under /incomplete/ and moved to its place only once complete, with the file
// opened and closed around each run, so a sweep killed part-way leaves every finished run
// readable and nothing half-written at a run's path.
#pragma once

#include <map>
#include <stdexcept>
#include <string>
#include <vector>

namespace sb {

constexpr int kSchemaVersion = 1;

// name -> value attributes; values are strings or numbers.
struct Attributes {
  std::map<std::string, std::string> text;
  std::map<std::string, double> number;
  std::map<std::string, long long> integer;
};

struct RunRecord {
  std::string backend, integrator;
  std::string label;  // the run's name under /runs/ when it differs from the backend's (cuda_smem+readback)
  int n = 0;
  Attributes attributes;
  // Per frame, warm-up frames included (attribute "warmup" says how many lead).
  std::vector<double> sim_ms, render_ms, frame_ms;
  // Per frame; NaN where the diagnostics were not computed that frame.
  std::vector<double> max_displacement, kinetic_energy, potential_energy;
  // Per frame: the host time the diagnostics took (on the device or after a download), apart from
  // sim_ms and render_ms; NaN where they were not computed.
  std::vector<double> diagnostics_ms;
  // n x n x 3 float32; empty when the run's final state is not stored.
  std::vector<float> final_positions, final_velocities;
};

std::string run_path(const std::string& backend, const std::string& integrator, int n);

// The output has no room for a write: it would pass the file-size limit (ulimit -f) or the disk
// is full. Found before HDF5 touches the file, which then still holds every run written before.
struct OutputFullError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// Makes sure `bytes` more fit in the file at `path` (which may not exist yet): under this
// process's file-size limit, and on the disk, where they are reserved beyond the file's end
// (fallocate, keeping its size) so that no other writer takes them first. Throws OutputFullError.
void ensure_room(const std::string& path, double bytes);
// Gives back what ensure_room reserved beyond the file's end and the writes did not use.
void release_room(const std::string& path, double bytes);

// Writes a small output file (a picture, a table) whole: under a temporary name beside `path`,
// every write, the sync and the close checked, then renamed onto it, so that a failed write (a
// full disk, the file-size limit) or a killed process leaves no partial file under its name.
// Throws std::runtime_error naming the file and the failing step; the temporary file is gone.
void write_whole_file(const std::string& path, const std::string& bytes);

class ResultsFile {
 public:
  // Opens or creates the file, writes the root provenance if it is new and records this sweep
  // under /sweeps/<k>. Throws (one line) if the path cannot be written: called before any run.
  //
  // Every write first makes sure of its room (OutputFullError otherwise): HDF5 cannot take back
  // a write that fails half-way, and the file it leaves may not open again. A write that fails
  // all the same leaves the file abandoned (h5::File::abandon), as it was at its last flush.
  ResultsFile(const std::string& path, const Attributes& provenance, int deflate_level);

  const std::string& path() const { return path_; }
  int sweep_index() const { return sweep_; }
  bool has_run(const std::string& backend, const std::string& integrator, int n) const;
  // Adds attributes to this sweep's /sweeps/<k> group (measured once per sweep, e.g. copy bandwidth).
  void add_sweep_attributes(const Attributes& extra);
  void write_run(const RunRecord& run);

 private:
  std::string path_;
  int sweep_ = 0;
  int deflate_level_ = 0;
};

}  // namespace sb
