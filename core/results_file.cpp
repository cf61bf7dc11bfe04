#include "results_file.hpp"

#include <fcntl.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/statvfs.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <functional>

#include "h5.hpp"

namespace sb {

namespace {
void write_attributes(const h5::Location& loc, const Attributes& a) {
  for (const auto& [k, v] : a.text) loc.set_attribute(k, v);
  for (const auto& [k, v] : a.number) loc.set_attribute(k, v);
  for (const auto& [k, v] : a.integer) loc.set_attribute(k, v);
}

// What HDF5 may add to the file besides the data: object headers, group tables, the free space
// it leaves behind; measured writes add far less.
constexpr double kMetadataAllowance = 64 * 1024;

double attribute_bytes(const Attributes& a) {
  double bytes = 0;
  for (const auto& [k, v] : a.text) bytes += k.size() + v.size() + 96;
  bytes += (a.number.size() + a.integer.size()) * 128.0;
  return bytes;
}

// An upper bound on what writing `run` adds to the file (deflate may grow data by a little).
double run_bytes_bound(const RunRecord& run) {
  double per_frame =
      double(run.sim_ms.size() + run.render_ms.size() + run.frame_ms.size() + run.max_displacement.size() +
             run.kinetic_energy.size() + run.potential_energy.size() + run.diagnostics_ms.size());
  double states = double(run.final_positions.size() + run.final_velocities.size()) * sizeof(float);
  return 8.0 * per_frame + 1.01 * states + attribute_bytes(run.attributes) + kMetadataAllowance;
}

}  // namespace

void ensure_room(const std::string& path, double bytes) {
  struct stat st {};
  double size = stat(path.c_str(), &st) == 0 ? double(st.st_size) : 0.0;
  struct rlimit limit {};
  if (getrlimit(RLIMIT_FSIZE, &limit) == 0 && limit.rlim_cur != RLIM_INFINITY && size + bytes > double(limit.rlim_cur))
    throw OutputFullError("it would pass the file-size limit (ulimit -f: " + std::to_string(limit.rlim_cur) +
                          " bytes): the file holds " + std::to_string(static_cast<long long>(size)) +
                          " bytes and this write needs up to " + std::to_string(static_cast<long long>(bytes)) +
                          " more");
  std::string folder = std::filesystem::path(path).parent_path().string();
  auto free_bytes = [&] {
    struct statvfs fs {};
    return statvfs(folder.empty() ? "." : folder.c_str(), &fs) == 0 ? double(fs.f_bavail) * fs.f_frsize : -1.0;
  };
  auto no_room = [&] {
    throw OutputFullError("the disk is full: this write needs up to " + std::to_string(static_cast<long long>(bytes)) +
                          " bytes, " + std::to_string(static_cast<long long>(free_bytes())) + " are free");
  };
  int fd = ::open(path.c_str(), O_WRONLY | O_CLOEXEC);
  if (fd < 0) return;  // not there yet: creating it says whether the place is writable
  int rc = fallocate(fd, FALLOC_FL_KEEP_SIZE, static_cast<off_t>(size), static_cast<off_t>(bytes));
  int err = rc == 0 ? 0 : errno;
  ::close(fd);
  if (err == ENOSPC || err == EDQUOT) no_room();
  if (err == EOPNOTSUPP || err == ENOSYS) {  // a file system without fallocate: what it says is free
    double available = free_bytes();
    if (available >= 0 && available < bytes) no_room();
  }
}

void release_room(const std::string& path, double bytes) {
  struct stat st {};
  int fd = ::open(path.c_str(), O_WRONLY | O_CLOEXEC);
  if (fd < 0) return;
  if (fstat(fd, &st) == 0)
    (void)fallocate(fd, FALLOC_FL_PUNCH_HOLE | FALLOC_FL_KEEP_SIZE, st.st_size, static_cast<off_t>(bytes));
  ::close(fd);
}

namespace {

// Opens the file (a new one given to `initialise_new` first), makes sure of `room` bytes, runs
// `check` (which may refuse, having written nothing) and `write`, and closes the file; a write
// that throws leaves the file abandoned.
template <class Check, class Write>
void write_with_room(const std::string& path, double room, Check check, Write write,
                     const std::function<void(const h5::Location&)>& initialise_new = nullptr) {
  if (!std::filesystem::exists(path)) ensure_room(path, room);  // the file-size limit, before a file is made
  h5::File file = h5::File::open_or_create(path, initialise_new);
  ensure_room(path, room);  // now that this process holds the file: from where other writers left it
  check(file);
  try {
    write(file);
    file.flush();
  } catch (...) {
    file.abandon();
    throw;
  }
  release_room(path, room);
}

}  // namespace

void write_whole_file(const std::string& path, const std::string& bytes) {
  const std::string partial = path + ".partial-" + std::to_string(getpid());
  auto fail = [&](const std::string& step, int err) {
    ::unlink(partial.c_str());
    throw std::runtime_error("cannot write " + path + ": " + step + ": " + std::strerror(err));
  };
  int fd = ::open(partial.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (fd < 0) throw std::runtime_error("cannot write " + path + ": " + std::strerror(errno));
  for (size_t done = 0; done < bytes.size();) {
    ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      int err = n < 0 ? errno : ENOSPC;
      ::close(fd);
      fail("writing", err);
    }
    done += static_cast<size_t>(n);
  }
  if (::fsync(fd) != 0) {
    int err = errno;
    ::close(fd);
    fail("syncing", err);
  }
  if (::close(fd) != 0) fail("closing", errno);
  if (::rename(partial.c_str(), path.c_str()) != 0) fail("renaming " + partial + " onto it", errno);
}

std::string run_path(const std::string& backend, const std::string& integrator, int n) {
  return "runs/" + backend + "/" + integrator + "/" + std::to_string(n);
}

ResultsFile::ResultsFile(const std::string& path, const Attributes& provenance, int deflate_level)
    : path_(path), deflate_level_(deflate_level) {
  // A new file has its root provenance and schema_version before it appears under its name, so
  // that a file without them is never one of springbench's own: such a file is not touched.
  auto initialise_new = [&](const h5::Location& file) {
    write_attributes(file, provenance);
    file.set_attribute("schema_version", static_cast<long long>(kSchemaVersion));
  };
  auto check = [&](const h5::File& file) {
    if (!file.has_attribute("schema_version"))
      throw h5::H5Error("output " + path +
                        " is an HDF5 file but not a springbench sweep file (no schema_version "
                        "attribute); not touching it");
    if (file.int_attribute("schema_version") != kSchemaVersion)
      throw h5::H5Error("output " + path + " has schema version " +
                        std::to_string(file.int_attribute("schema_version")) + ", this springbench writes " +
                        std::to_string(kSchemaVersion) + "; use a new file");
  };
  write_with_room(
      path, kMetadataAllowance + 2 * attribute_bytes(provenance), check,
      [&](h5::File& file) {
        h5::Location sweeps = file.require_groups("sweeps");
        sweep_ = static_cast<int>(sweeps.children().size());
        write_attributes(sweeps.create_group(std::to_string(sweep_)), provenance);
      },
      initialise_new);
}

bool ResultsFile::has_run(const std::string& backend, const std::string& integrator, int n) const {
  h5::File file = h5::File::open_read_only(path_);
  return file.has_child(run_path(backend, integrator, n));
}

void ResultsFile::add_sweep_attributes(const Attributes& extra) {
  write_with_room(
      path_, kMetadataAllowance + attribute_bytes(extra), [](const h5::File&) {},
      [&](h5::File& file) { write_attributes(file.open_group("sweeps/" + std::to_string(sweep_)), extra); });
}

void ResultsFile::write_run(const RunRecord& run) {
  std::string final_path = run_path(run.label.empty() ? run.backend : run.label, run.integrator, run.n);
  auto check = [&](const h5::File& file) {
    if (file.has_child(final_path)) throw h5::H5Error("output " + path_ + " already holds /" + final_path);
  };
  write_with_room(path_, run_bytes_bound(run), check, [&](h5::File& file) {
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
      g.write_doubles("diagnostics_ms", run.diagnostics_ms);
      std::vector<hsize_t> shape = {static_cast<hsize_t>(run.n), static_cast<hsize_t>(run.n), 3};
      if (!run.final_positions.empty()) g.write_floats("final_positions", run.final_positions, shape, deflate_level_);
      if (!run.final_velocities.empty())
        g.write_floats("final_velocities", run.final_velocities, shape, deflate_level_);
    }
    file.flush();
    file.move_link(temp, final_path);
    if (file.has_child("incomplete") && file.open_group("incomplete").children().empty())
      file.remove_link("incomplete");
  });
}

}  // namespace sb
