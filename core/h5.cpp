#include "h5.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <thread>

namespace sb::h5 {

namespace {
hid_t check(hid_t id, const std::string& what) {
  if (id < 0) throw H5Error("HDF5: " + what + " failed");
  return id;
}
void check_status(herr_t status, const std::string& what) {
  if (status < 0) throw H5Error("HDF5: " + what + " failed");
}
}  // namespace

void silence_hdf5_errors() {
  static bool done = false;
  if (!done) {
    H5dont_atexit();
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
    done = true;
  }
}

namespace {

using Clock = std::chrono::steady_clock;
// How long an open waits for another process's lock: the longest a run's write takes, with room.
constexpr auto kLockWait = std::chrono::seconds(300);

// Whether another process holds a lock on `path` that an HDF5 open for writing (exclusive) or
// reading (shared) would conflict with. The probe's own lock goes with its descriptor.
bool locked_by_another(const std::string& path, bool for_writing) {
  int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return false;
  bool locked = flock(fd, (for_writing ? LOCK_EX : LOCK_SH) | LOCK_NB) != 0 && errno == EWOULDBLOCK;
  ::close(fd);
  return locked;
}

void pause_before_retry() { std::this_thread::sleep_for(std::chrono::milliseconds(10 + std::rand() % 20)); }

// Says once, after a second of waiting (two sweeps taking turns wait far less), that an open is
// waiting for another process's lock, on what and for how long at most.
class LockWaitNotice {
 public:
  LockWaitNotice(const std::string& path, bool for_writing) : path_(path), for_writing_(for_writing) {}
  void waiting() {
    if (said_) return;
    if (!started_) {
      started_ = true;
      since_ = Clock::now();
      return;
    }
    if (Clock::now() - since_ < std::chrono::seconds(1)) return;
    said_ = true;
    std::fprintf(stderr,
                 "springbench: waiting for %s: another process has it open (%s); waiting until it is closed, "
                 "at most %lld s\n",
                 path_.c_str(), for_writing_ ? "a reader or another writer" : "a writer",
                 static_cast<long long>(kLockWait.count()));
  }

 private:
  std::string path_;
  bool for_writing_;
  bool started_ = false, said_ = false;
  Clock::time_point since_;
};

}  // namespace

Handle::Handle(hid_t id, Closer closer, const std::string& what) : id_(check(id, what)), closer_(closer) {}

Handle& Handle::operator=(Handle&& o) noexcept {
  if (this != &o) {
    reset();
    id_ = o.id_;
    closer_ = o.closer_;
    o.id_ = -1;
  }
  return *this;
}

void Handle::reset() {
  if (id_ >= 0 && closer_) closer_(id_);
  id_ = -1;
}

bool Location::has_child(const std::string& path) const {
  // H5Lexists must be asked level by level: a missing middle level is an error, not "false".
  std::string prefix;
  size_t start = 0;
  while (start <= path.size()) {
    size_t slash = path.find('/', start);
    std::string part = path.substr(start, slash == std::string::npos ? std::string::npos : slash - start);
    prefix += (prefix.empty() ? "" : "/") + part;
    if (H5Lexists(id(), prefix.c_str(), H5P_DEFAULT) <= 0) return false;
    if (slash == std::string::npos) break;
    start = slash + 1;
  }
  return true;
}

Location Location::open_group(const std::string& path) const {
  return Location(Handle(H5Gopen2(id(), path.c_str(), H5P_DEFAULT), H5Gclose, "opening group " + path));
}

Location Location::create_group(const std::string& name) const {
  return Location(Handle(H5Gcreate2(id(), name.c_str(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose,
                         "creating group " + name));
}

Location Location::require_groups(const std::string& path) const {
  Handle lcpl(H5Pcreate(H5P_LINK_CREATE), H5Pclose, "link property list");
  check_status(H5Pset_create_intermediate_group(lcpl.id(), 1), "intermediate groups");
  if (has_child(path)) return open_group(path);
  return Location(
      Handle(H5Gcreate2(id(), path.c_str(), lcpl.id(), H5P_DEFAULT, H5P_DEFAULT), H5Gclose, "creating group " + path));
}

std::vector<std::string> Location::children() const {
  std::vector<std::string> names;
  auto collect = [](hid_t, const char* name, const H5L_info_t*, void* data) -> herr_t {
    static_cast<std::vector<std::string>*>(data)->push_back(name);
    return 0;
  };
  check_status(H5Literate(id(), H5_INDEX_NAME, H5_ITER_INC, nullptr, collect, &names), "listing a group");
  return names;
}

void Location::move_link(const std::string& from, const std::string& to) const {
  Handle lcpl(H5Pcreate(H5P_LINK_CREATE), H5Pclose, "link property list");
  check_status(H5Pset_create_intermediate_group(lcpl.id(), 1), "intermediate groups");
  check_status(H5Lmove(id(), from.c_str(), id(), to.c_str(), lcpl.id(), H5P_DEFAULT), "moving " + from + " to " + to);
}

void Location::remove_link(const std::string& path) const {
  check_status(H5Ldelete(id(), path.c_str(), H5P_DEFAULT), "deleting " + path);
}

bool Location::has_attribute(const std::string& name) const { return H5Aexists(id(), name.c_str()) > 0; }

namespace {
void replace_attribute(hid_t loc, const std::string& name) {
  if (H5Aexists(loc, name.c_str()) > 0) check_status(H5Adelete(loc, name.c_str()), "deleting attribute " + name);
}
void write_scalar_attribute(hid_t loc, const std::string& name, hid_t type, const void* value) {
  replace_attribute(loc, name);
  Handle space(H5Screate(H5S_SCALAR), H5Sclose, "dataspace");
  Handle attr(H5Acreate2(loc, name.c_str(), type, space.id(), H5P_DEFAULT, H5P_DEFAULT), H5Aclose,
              "creating attribute " + name);
  check_status(H5Awrite(attr.id(), type, value), "writing attribute " + name);
}
}  // namespace

void Location::set_attribute(const std::string& name, const std::string& value) const {
  // Variable-length UTF-8 strings: what h5py reads as str and h5dump prints in full.
  Handle type(H5Tcopy(H5T_C_S1), H5Tclose, "string type");
  check_status(H5Tset_size(type.id(), H5T_VARIABLE), "string size");
  check_status(H5Tset_cset(type.id(), H5T_CSET_UTF8), "string charset");
  const char* data = value.c_str();
  write_scalar_attribute(id(), name, type.id(), &data);
}

void Location::set_attribute(const std::string& name, double value) const {
  write_scalar_attribute(id(), name, H5T_NATIVE_DOUBLE, &value);
}

void Location::set_attribute(const std::string& name, long long value) const {
  write_scalar_attribute(id(), name, H5T_NATIVE_LLONG, &value);
}

std::string Location::string_attribute(const std::string& name) const {
  Handle attr(H5Aopen(id(), name.c_str(), H5P_DEFAULT), H5Aclose, "opening attribute " + name);
  Handle type(H5Aget_type(attr.id()), H5Tclose, "attribute type");
  if (H5Tget_class(type.id()) != H5T_STRING) throw H5Error("HDF5: attribute " + name + " is not a string");
  if (H5Tis_variable_str(type.id()) > 0) {
    // The file's own type as the memory type: HDF5 does not convert between character sets.
    Handle mem(H5Tcopy(type.id()), H5Tclose, "string type");
    char* data = nullptr;
    check_status(H5Aread(attr.id(), mem.id(), &data), "reading attribute " + name);
    std::string out = data ? data : "";
    Handle space(H5Aget_space(attr.id()), H5Sclose, "dataspace");
    H5Dvlen_reclaim(mem.id(), space.id(), H5P_DEFAULT, &data);
    return out;
  }
  size_t size = H5Tget_size(type.id());
  std::string out(size, '\0');
  check_status(H5Aread(attr.id(), type.id(), out.data()), "reading attribute " + name);
  out.resize(std::strlen(out.c_str()));
  return out;
}

double Location::double_attribute(const std::string& name) const {
  Handle attr(H5Aopen(id(), name.c_str(), H5P_DEFAULT), H5Aclose, "opening attribute " + name);
  double v = 0;
  check_status(H5Aread(attr.id(), H5T_NATIVE_DOUBLE, &v), "reading attribute " + name);
  return v;
}

long long Location::int_attribute(const std::string& name) const {
  Handle attr(H5Aopen(id(), name.c_str(), H5P_DEFAULT), H5Aclose, "opening attribute " + name);
  long long v = 0;
  check_status(H5Aread(attr.id(), H5T_NATIVE_LLONG, &v), "reading attribute " + name);
  return v;
}

std::vector<std::string> Location::attribute_names() const {
  std::vector<std::string> names;
  auto collect = [](hid_t, const char* name, const H5A_info_t*, void* data) -> herr_t {
    static_cast<std::vector<std::string>*>(data)->push_back(name);
    return 0;
  };
  check_status(H5Aiterate2(id(), H5_INDEX_NAME, H5_ITER_INC, nullptr, collect, &names), "listing attributes");
  return names;
}

void Location::write_doubles(const std::string& name, const std::vector<double>& values) const {
  hsize_t dims[1] = {values.size()};
  Handle space(H5Screate_simple(1, dims, nullptr), H5Sclose, "dataspace");
  Handle set(H5Dcreate2(id(), name.c_str(), H5T_IEEE_F64LE, space.id(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
             H5Dclose, "creating dataset " + name);
  if (!values.empty())
    check_status(H5Dwrite(set.id(), H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, values.data()),
                 "writing dataset " + name);
}

std::vector<double> Location::read_doubles(const std::string& name) const {
  Handle set(H5Dopen2(id(), name.c_str(), H5P_DEFAULT), H5Dclose, "opening dataset " + name);
  Handle space(H5Dget_space(set.id()), H5Sclose, "dataspace");
  hssize_t count = H5Sget_simple_extent_npoints(space.id());
  std::vector<double> out(static_cast<size_t>(std::max<hssize_t>(count, 0)));
  if (!out.empty())
    check_status(H5Dread(set.id(), H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data()),
                 "reading dataset " + name);
  return out;
}

void Location::write_floats(const std::string& name, const std::vector<float>& values,
                            const std::vector<hsize_t>& shape, int deflate_level) const {
  Handle space(H5Screate_simple(static_cast<int>(shape.size()), shape.data(), nullptr), H5Sclose, "dataspace");
  Handle dcpl(H5Pcreate(H5P_DATASET_CREATE), H5Pclose, "dataset property list");
  if (deflate_level > 0 && !values.empty()) {
    // Chunks of whole rows, about 1 MiB each.
    std::vector<hsize_t> chunk = shape;
    size_t row = 1;
    for (size_t i = 1; i < shape.size(); ++i) row *= shape[i];
    chunk[0] = std::max<hsize_t>(1, std::min<hsize_t>(shape[0], (1u << 18) / std::max<size_t>(row, 1)));
    check_status(H5Pset_chunk(dcpl.id(), static_cast<int>(chunk.size()), chunk.data()), "chunking");
    check_status(H5Pset_shuffle(dcpl.id()), "shuffle filter");
    check_status(H5Pset_deflate(dcpl.id(), static_cast<unsigned>(deflate_level)), "deflate filter");
  }
  Handle set(H5Dcreate2(id(), name.c_str(), H5T_IEEE_F32LE, space.id(), H5P_DEFAULT, dcpl.id(), H5P_DEFAULT), H5Dclose,
             "creating dataset " + name);
  if (!values.empty())
    check_status(H5Dwrite(set.id(), H5T_NATIVE_FLOAT, H5S_ALL, H5S_ALL, H5P_DEFAULT, values.data()),
                 "writing dataset " + name);
}

std::vector<float> Location::read_floats(const std::string& name, std::vector<hsize_t>* shape) const {
  Handle set(H5Dopen2(id(), name.c_str(), H5P_DEFAULT), H5Dclose, "opening dataset " + name);
  Handle space(H5Dget_space(set.id()), H5Sclose, "dataspace");
  int rank = H5Sget_simple_extent_ndims(space.id());
  std::vector<hsize_t> dims(static_cast<size_t>(std::max(rank, 0)));
  if (rank > 0) H5Sget_simple_extent_dims(space.id(), dims.data(), nullptr);
  if (shape) *shape = dims;
  hssize_t count = H5Sget_simple_extent_npoints(space.id());
  std::vector<float> out(static_cast<size_t>(std::max<hssize_t>(count, 0)));
  if (!out.empty())
    check_status(H5Dread(set.id(), H5T_NATIVE_FLOAT, H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data()),
                 "reading dataset " + name);
  return out;
}

File File::open_or_create(const std::string& path, const std::function<void(const Location&)>& initialise_new) {
  silence_hdf5_errors();
  const auto deadline = Clock::now() + kLockWait;
  LockWaitNotice notice(path, true);
  for (;;) {
    const bool waited_long = Clock::now() > deadline;
    struct stat st {};
    if (stat(path.c_str(), &st) == 0) {
      if (!S_ISREG(st.st_mode)) throw H5Error("output " + path + " is not a regular file; not touching it");
      if (locked_by_another(path, true) && !waited_long) {
        notice.waiting();
        pause_before_retry();
        continue;
      }
      if (H5Fis_hdf5(path.c_str()) <= 0)
        throw H5Error("output " + path + " exists and is not an HDF5 file; not touching it");
      errno = 0;
      hid_t id = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
      if (id >= 0) return File(Handle(id, H5Fclose, "opening " + path), path);
      // Another process got there first (HDF5's flock failed: EWOULDBLOCK), and may be gone already.
      if ((errno == EWOULDBLOCK || locked_by_another(path, true)) && !waited_long) {
        notice.waiting();
        pause_before_retry();
        continue;
      }
      throw H5Error("cannot open " + path + " for writing (permissions, or another process has kept it open for " +
                    std::to_string(kLockWait.count()) + " s)");
    }
    // A new file appears whole, so that no reader or other writer meets one without its header:
    // made under a temporary name and linked into place, which fails if another process got
    // there first (H5F_ACC_EXCL and link() never replace a file that appeared in the meantime).
    auto slash = path.rfind('/');
    std::string temp =
        path.substr(0, slash + 1) + "." + path.substr(slash + 1) + ".creating-" + std::to_string(getpid());
    hid_t id = H5Fcreate(temp.c_str(), H5F_ACC_EXCL, H5P_DEFAULT, H5P_DEFAULT);
    if (id < 0) throw H5Error("cannot create " + path + " (does the folder exist and is it writable?)");
    if (initialise_new) {
      try {
        initialise_new(Location(Handle(id, nullptr, "creating " + path)));  // not owned: closed below
      } catch (...) {
        H5Fclose(id);
        ::unlink(temp.c_str());
        throw;
      }
    }
    if (H5Fclose(id) < 0) {
      ::unlink(temp.c_str());
      throw H5Error("cannot create " + path + ": HDF5 could not write its header");
    }
    int linked = ::link(temp.c_str(), path.c_str()), err = errno;
    ::unlink(temp.c_str());
    if (linked != 0 && err == EEXIST) continue;  // another process created it first: open that one
    if (linked != 0 && err != EPERM && err != EOPNOTSUPP)
      throw H5Error("cannot create " + path + ": " + std::strerror(err));
    if (linked != 0) {  // a file system without hard links: created in place
      id = H5Fcreate(path.c_str(), H5F_ACC_EXCL, H5P_DEFAULT, H5P_DEFAULT);
      if (id >= 0) {
        File file(Handle(id, H5Fclose, "opening " + path), path);
        if (initialise_new) initialise_new(file);
        return file;
      }
      if (stat(path.c_str(), &st) == 0 && !waited_long) continue;
      throw H5Error("cannot create " + path + " (does the folder exist and is it writable?)");
    }
  }
}

File File::open_read_only(const std::string& path) {
  silence_hdf5_errors();
  const auto deadline = Clock::now() + kLockWait;
  struct stat st {};
  // Checked before any open: a FIFO would wait forever for a writer.
  if (stat(path.c_str(), &st) == 0 && !S_ISREG(st.st_mode)) throw H5Error(path + " is not a regular file");
  LockWaitNotice notice(path, false);
  while (locked_by_another(path, false) && Clock::now() < deadline) {
    notice.waiting();
    pause_before_retry();
  }
  if (stat(path.c_str(), &st) == 0 && H5Fis_hdf5(path.c_str()) <= 0)
    throw H5Error(path + " exists and is not an HDF5 file; not touching it");
  for (;;) {
    errno = 0;
    hid_t id = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
    if (id >= 0) return File(Handle(id, H5Fclose, "opening " + path), path);
    bool locked = errno == EWOULDBLOCK || locked_by_another(path, false);
    if (!locked || Clock::now() > deadline) throw H5Error("cannot open " + path + " as an HDF5 file");
    notice.waiting();
    pause_before_retry();
  }
}

void File::abandon() { Location::release(); }

void File::flush() const {
  // Room beyond the end of allocation in case the flush places more (measured: it only gives
  // back what its aggregators did not use); the file is trimmed back to that end afterwards.
  constexpr hsize_t kSlack = 64 * 1024;
  haddr_t eoa = 0;
  check_status(H5Fget_eoa(id(), &eoa), "reading the file's end of allocation");
  int fd = ::open(path_.c_str(), O_WRONLY | O_CLOEXEC);
  if (fd < 0) throw H5Error("HDF5: flushing " + path_ + ": cannot open it to make room: " + std::strerror(errno));
  struct stat st {};
  int err = fstat(fd, &st) != 0 ? errno : 0;
  if (!err && static_cast<hsize_t>(st.st_size) < eoa + kSlack)
    err = posix_fallocate(fd, st.st_size, static_cast<off_t>(eoa + kSlack - st.st_size));
  if (err) {
    ::close(fd);
    throw H5Error("HDF5: no room to flush " + path_ + ": " + std::strerror(err));
  }
  herr_t flushed = H5Fflush(id(), H5F_SCOPE_GLOBAL);
  if (flushed >= 0 && H5Fget_eoa(id(), &eoa) >= 0 && fstat(fd, &st) == 0 && static_cast<hsize_t>(st.st_size) > eoa)
    (void)!ftruncate(fd, static_cast<off_t>(eoa));
  ::close(fd);
  check_status(flushed, "flushing the file");
}

}  // namespace sb::h5
