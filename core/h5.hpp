// Small RAII wrappers over the HDF5 C API: what springbench writes and its tests read back.
// Every failing call throws H5Error naming what failed; HDF5's own error stack printing is off.
#pragma once

#include <hdf5.h>

#include <cstdint>
#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

namespace sb::h5 {

struct H5Error : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// Owns one hid_t and closes it with the right H5*close.
class Handle {
 public:
  using Closer = herr_t (*)(hid_t);
  Handle() = default;
  Handle(hid_t id, Closer closer, const std::string& what);
  Handle(Handle&& o) noexcept : id_(o.id_), closer_(o.closer_) { o.id_ = -1; }
  Handle& operator=(Handle&& o) noexcept;
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;
  ~Handle() { reset(); }
  hid_t id() const { return id_; }
  bool valid() const { return id_ >= 0; }
  void reset();
  // Forgets the id without closing it (File::abandon).
  void release() { id_ = -1; }

 private:
  hid_t id_ = -1;
  Closer closer_ = nullptr;
};

// A group or a file: both hold attributes, groups and datasets.
class Location {
 public:
  explicit Location(Handle h) : h_(std::move(h)) {}
  hid_t id() const { return h_.id(); }

  bool has_child(const std::string& path) const;  // "a/b/c" relative to this location
  Location open_group(const std::string& path) const;
  Location create_group(const std::string& name) const;                  // one level
  Location require_groups(const std::string& path) const;                // creates each missing level
  std::vector<std::string> children() const;                             // names, in creation order
  void move_link(const std::string& from, const std::string& to) const;  // paths relative to this
  void remove_link(const std::string& path) const;

  bool has_attribute(const std::string& name) const;
  void set_attribute(const std::string& name, const std::string& value) const;
  void set_attribute(const std::string& name, const char* value) const { set_attribute(name, std::string(value)); }
  void set_attribute(const std::string& name, double value) const;
  void set_attribute(const std::string& name, long long value) const;
  void set_attribute(const std::string& name, int value) const { set_attribute(name, static_cast<long long>(value)); }
  std::string string_attribute(const std::string& name) const;
  double double_attribute(const std::string& name) const;
  long long int_attribute(const std::string& name) const;
  std::vector<std::string> attribute_names() const;

  // 1-D float64 dataset.
  void write_doubles(const std::string& name, const std::vector<double>& values) const;
  std::vector<double> read_doubles(const std::string& name) const;
  // float32 dataset of the given shape (row-major), deflate-compressed at `deflate_level` 1-9
  // (0: none).
  void write_floats(const std::string& name, const std::vector<float>& values, const std::vector<hsize_t>& shape,
                    int deflate_level) const;
  std::vector<float> read_floats(const std::string& name, std::vector<hsize_t>* shape = nullptr) const;

 protected:
  void release() { h_.release(); }

 private:
  Handle h_;
};

class File : public Location {
 public:
  // Opens an existing file for writing, or creates it. Throws H5Error naming the path. HDF5
  // locks a file it opens (flock: exclusive for writing, shared for reading) and fails at once
  // while another process holds a conflicting lock; both opens wait for such a lock to go (two
  // sweeps appending to one file take turns, each holding it only while it writes a run); a wait
  // of more than a second is said once on stderr. A new file is given to `initialise_new` (its
  // root attributes, say) before it appears under its name, so that no other process meets it
  // without them. A path that is there but not a regular file is refused before any open.
  static File open_or_create(const std::string& path,
                             const std::function<void(const Location&)>& initialise_new = nullptr);
  static File open_read_only(const std::string& path);
  // Writes what HDF5 holds in memory. The file is first grown, its blocks allocated, to where
  // HDF5 has placed everything (its end of allocation, and some room): HDF5 rewrites some of its
  // metadata in place, so a flush that ran out of room half-way (ulimit -f, a full disk) could
  // leave a file it no longer opens. A flush that cannot get that room throws and writes nothing.
  void flush() const;
  // After a write failed half-way: leaves the file open and never closes it, so that HDF5 does
  // not flush the metadata it holds for the half-written part. Closing would write what fits
  // in place and could leave a file that HDF5 no longer opens, losing what was in it before;
  // abandoned, the file stays as it was at its last flush. Call it only on a way out.
  void abandon();

 private:
  File(Handle h, std::string path) : Location(std::move(h)), path_(std::move(path)) {}
  std::string path_;
};

// Once, before the first HDF5 call: HDF5's automatic error printing off (the wrappers report
// errors themselves), and no HDF5 clean-up at exit (it would flush an abandoned file, and HDF5
// 1.10 crashes closing a file whose close has failed); every file is closed where it is used.
void silence_hdf5_errors();

}  // namespace sb::h5
