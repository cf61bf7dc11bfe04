#include "merge.hpp"

#include <fcntl.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <map>
#include <set>

#include "cli_parse.hpp"
#include "core/environment.hpp"
#include "core/h5.hpp"
#include "core/results_file.hpp"

namespace sb {

namespace {

using h5::File;
using h5::H5Error;
using h5::Handle;
using h5::Location;

struct SweepInfo {
  long long index = 0;
  bool from_root = false;  // a file from before /sweeps existed: the root is its only sweep
  long long shard_index = 0, shard_count = 0, shard_runs = -1;
  std::string digest;
};

struct RunInfo {
  std::string path;  // runs/<label>/<integrator>/<N>
  long long sweep = 0;
};

struct Input {
  std::string path;
  std::vector<SweepInfo> sweeps;  // by index
  std::vector<RunInfo> runs;
  const SweepInfo* sweep(long long index) const {
    for (const auto& s : sweeps)
      if (s.index == index) return &s;
    return nullptr;
  }
};

bool all_digits(const std::string& s) {
  return !s.empty() && s.size() < 12 && s.find_first_not_of("0123456789") == std::string::npos;
}

// What one input holds, read before anything is written: a damaged file is found here.
Input catalogue(const std::string& path) {
  struct stat st {};
  if (stat(path.c_str(), &st) != 0) usage_error("merge: input " + path + ": no such file");
  if (!S_ISREG(st.st_mode)) usage_error("merge: input " + path + ": not a regular file");
  Input in;
  in.path = path;
  std::string where = "/";
  try {
    File f = File::open_read_only(path);
    try {
      if (!f.has_attribute("schema_version"))
        usage_error("merge: input " + path + ": not a springbench sweep file (no schema_version attribute)");
      if (long long schema = f.int_attribute("schema_version"); schema != kSchemaVersion)
        usage_error("merge: input " + path + " has schema version " + std::to_string(schema) + ", this springbench " +
                    "merges version " + std::to_string(kSchemaVersion));
      where = "/sweeps";
      if (f.has_child("sweeps")) {
        Location sweeps = f.open_group("sweeps");
        for (const auto& name : sweeps.children()) {
          where = "/sweeps/" + name;
          if (!all_digits(name)) throw H5Error("not a sweep number");
          Location g = sweeps.open_group(name);
          SweepInfo s;
          s.index = std::stoll(name);
          if (g.has_attribute("shard_count")) {
            s.shard_index = g.int_attribute("shard_index");
            s.shard_count = g.int_attribute("shard_count");
            s.shard_runs = g.int_attribute("shard_runs");
            s.digest = g.string_attribute("plan_digest");
          }
          in.sweeps.push_back(s);
        }
      }
      if (in.sweeps.empty()) {
        SweepInfo root;
        root.from_root = true;
        in.sweeps.push_back(root);
      }
      std::sort(in.sweeps.begin(), in.sweeps.end(), [](const auto& a, const auto& b) { return a.index < b.index; });
      where = "/runs";
      if (f.has_child("runs")) {
        Location runs = f.open_group("runs");
        for (const auto& label : runs.children()) {
          where = "/runs/" + label;
          Location lg = runs.open_group(label);
          for (const auto& integrator : lg.children()) {
            where = "/runs/" + label + "/" + integrator;
            Location ig = lg.open_group(integrator);
            for (const auto& n : ig.children()) {
              RunInfo r;
              r.path = "runs/" + label + "/" + integrator + "/" + n;
              where = "/" + r.path;
              Location g = ig.open_group(n);
              r.sweep = g.has_attribute("sweep") ? g.int_attribute("sweep") : in.sweeps.front().index;
              if (!in.sweep(r.sweep))
                throw H5Error("its sweep attribute names /sweeps/" + std::to_string(r.sweep) +
                              ", which is not in the file");
              in.runs.push_back(r);
            }
          }
        }
      }
    } catch (const H5Error& e) {
      usage_error("merge: input " + path + " is damaged: cannot read " + where + " (" + e.what() + ")");
    }
  } catch (const H5Error& e) {
    usage_error("merge: input " + path + " is not a readable HDF5 file (" + e.what() + ")");
  }
  return in;
}

// ---- Whether two runs are the same run: every attribute (but the sweep number, which is the
// file's own) and every dataset, value for value.

struct Blob {
  int type_class = -1;
  std::vector<hsize_t> dims;
  std::vector<char> bytes;
  bool operator==(const Blob& o) const { return type_class == o.type_class && dims == o.dims && bytes == o.bytes; }
};

std::vector<hsize_t> dims_of(hid_t space) {
  int rank = H5Sget_simple_extent_ndims(space);
  std::vector<hsize_t> dims(static_cast<size_t>(std::max(rank, 0)));
  if (rank > 0) H5Sget_simple_extent_dims(space, dims.data(), nullptr);
  return dims;
}

Blob read_attribute(const Location& loc, const std::string& name) {
  Handle attr(H5Aopen(loc.id(), name.c_str(), H5P_DEFAULT), H5Aclose, "opening attribute " + name);
  Handle type(H5Aget_type(attr.id()), H5Tclose, "attribute type");
  Handle space(H5Aget_space(attr.id()), H5Sclose, "dataspace");
  Blob b;
  b.type_class = H5Tget_class(type.id());
  b.dims = dims_of(space.id());
  if (b.type_class == H5T_STRING) {
    std::string text = loc.string_attribute(name);
    b.bytes.assign(text.begin(), text.end());
    return b;
  }
  Handle native(H5Tget_native_type(type.id(), H5T_DIR_DEFAULT), H5Tclose, "native type of " + name);
  hssize_t count = H5Sget_simple_extent_npoints(space.id());
  b.bytes.resize(H5Tget_size(native.id()) * static_cast<size_t>(std::max<hssize_t>(count, 0)));
  if (H5Tdetect_class(native.id(), H5T_VLEN) > 0)
    throw H5Error("attribute " + name + " has a type merge cannot compare");
  if (!b.bytes.empty() && H5Aread(attr.id(), native.id(), b.bytes.data()) < 0)
    throw H5Error("reading attribute " + name);
  return b;
}

Blob read_dataset(const Location& loc, const std::string& name) {
  Handle set(H5Dopen2(loc.id(), name.c_str(), H5P_DEFAULT), H5Dclose, "opening dataset " + name);
  Handle type(H5Dget_type(set.id()), H5Tclose, "dataset type");
  Handle space(H5Dget_space(set.id()), H5Sclose, "dataspace");
  Handle native(H5Tget_native_type(type.id(), H5T_DIR_DEFAULT), H5Tclose, "native type of " + name);
  if (H5Tdetect_class(native.id(), H5T_VLEN) > 0 || H5Tis_variable_str(native.id()) > 0)
    throw H5Error("dataset " + name + " has a type merge cannot compare");
  Blob b;
  b.type_class = H5Tget_class(type.id());
  b.dims = dims_of(space.id());
  hssize_t count = H5Sget_simple_extent_npoints(space.id());
  b.bytes.resize(H5Tget_size(native.id()) * static_cast<size_t>(std::max<hssize_t>(count, 0)));
  if (!b.bytes.empty() && H5Dread(set.id(), native.id(), H5S_ALL, H5S_ALL, H5P_DEFAULT, b.bytes.data()) < 0)
    throw H5Error("reading dataset " + name);
  return b;
}

H5I_type_t object_type(const Location& loc, const std::string& name) {
  Handle o(H5Oopen(loc.id(), name.c_str(), H5P_DEFAULT), H5Oclose, "opening " + name);
  return H5Iget_type(o.id());
}

// "" when the groups hold the same, else what differs first.
std::string difference(const Location& a, const Location& b, bool top) {
  auto names = [&](const Location& g) {
    std::vector<std::string> n = g.attribute_names();
    if (top) n.erase(std::remove(n.begin(), n.end(), "sweep"), n.end());
    return n;
  };
  std::vector<std::string> an = names(a), bn = names(b);
  if (an != bn) return "their attributes differ";
  for (const auto& n : an)
    if (!(read_attribute(a, n) == read_attribute(b, n))) return "attribute " + n + " differs";
  std::vector<std::string> ac = a.children(), bc = b.children();
  if (ac != bc) return "their datasets differ";
  for (const auto& c : ac) {
    H5I_type_t at = object_type(a, c), bt = object_type(b, c);
    if (at != bt) return c + " differs";
    if (at == H5I_GROUP) {
      std::string d = difference(a.open_group(c), b.open_group(c), false);
      if (!d.empty()) return c + ": " + d;
    } else if (at == H5I_DATASET) {
      if (!(read_dataset(a, c) == read_dataset(b, c))) return "dataset " + c + " differs";
    }
  }
  return "";
}

// ---- Writing.

void copy_attributes(const Location& from, const Location& to) {
  for (const auto& name : from.attribute_names()) {
    Handle attr(H5Aopen(from.id(), name.c_str(), H5P_DEFAULT), H5Aclose, "opening attribute " + name);
    Handle type(H5Aget_type(attr.id()), H5Tclose, "attribute type");
    Handle space(H5Aget_space(attr.id()), H5Sclose, "dataspace");
    hssize_t count = H5Sget_simple_extent_npoints(space.id());
    std::vector<char> buf(H5Tget_size(type.id()) * static_cast<size_t>(std::max<hssize_t>(count, 1)));
    if (H5Aread(attr.id(), type.id(), buf.data()) < 0) throw H5Error("reading attribute " + name);
    bool variable = H5Tis_variable_str(type.id()) > 0 || H5Tdetect_class(type.id(), H5T_VLEN) > 0;
    herr_t written = -1;
    {
      Handle copy(H5Acreate2(to.id(), name.c_str(), type.id(), space.id(), H5P_DEFAULT, H5P_DEFAULT), H5Aclose,
                  "creating attribute " + name);
      written = H5Awrite(copy.id(), type.id(), buf.data());
    }
    if (variable) H5Dvlen_reclaim(type.id(), space.id(), H5P_DEFAULT, buf.data());
    if (written < 0) throw H5Error("writing attribute " + name);
  }
}

// The temporary output, removed unless it was linked into place: on every way out, and on
// SIGINT or SIGTERM, whose handler removes it and ends the process (exit status 130, as an
// interrupted sweep). The handler only unlinks and writes, which are async-signal-safe.
char g_temp_path[4096];
extern "C" void remove_temp_and_exit(int) {
  if (g_temp_path[0]) ::unlink(g_temp_path);
  static const char message[] = "springbench: merge interrupted; nothing written\n";
  (void)!::write(STDERR_FILENO, message, sizeof message - 1);
  ::_exit(130);
}

class TempFile {
 public:
  explicit TempFile(std::string path) : path_(std::move(path)) {
    if (path_.size() >= sizeof g_temp_path) usage_error("merge: the output's path is too long");
    std::memcpy(g_temp_path, path_.c_str(), path_.size() + 1);
    struct sigaction sa {};
    sa.sa_handler = remove_temp_and_exit;
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, &old_int_);
    sigaction(SIGTERM, &sa, &old_term_);
  }
  ~TempFile() {
    if (!path_.empty()) ::unlink(path_.c_str());
    g_temp_path[0] = '\0';
    sigaction(SIGINT, &old_int_, nullptr);
    sigaction(SIGTERM, &old_term_, nullptr);
  }
  const std::string& path() const { return path_; }
  // Linked into place: from here an interruption no longer undoes the merge, so the signals
  // wait (they stay blocked: merge is the process's last work).
  void linked() {
    sigset_t signals;
    sigemptyset(&signals);
    sigaddset(&signals, SIGINT);
    sigaddset(&signals, SIGTERM);
    sigprocmask(SIG_BLOCK, &signals, nullptr);
  }
  void forget() { path_.clear(); }

 private:
  std::string path_;
  struct sigaction old_int_ {
  }, old_term_{};
};

// An upper bound on the merged file's size: every input whole (the output copies at most every
// run and sweep of each), and room for HDF5's own structures and the merge's attributes.
double merged_size_bound(const std::vector<Input>& inputs) {
  double bytes = 256.0 * 1024.0;
  for (const auto& in : inputs) {
    struct stat st {};
    if (stat(in.path.c_str(), &st) == 0) bytes += double(st.st_size) + 64.0 * 1024.0;
  }
  return bytes;
}

std::string shard_name(long long k, long long n) { return std::to_string(k) + "/" + std::to_string(n); }

struct Kept {
  size_t input;
  const RunInfo* run;
};

// --shards N: every sweep a shard of one plan, every shard there with all its planned runs.
void check_shards(const std::vector<Input>& inputs, const std::vector<Kept>& kept, int expected,
                  const std::vector<int>& absent) {
  const std::string what = "merge --shards " + std::to_string(expected) + ": ";
  std::string digest, digest_from;
  std::map<long long, long long> planned;            // shard -> its planned runs
  std::map<long long, std::set<std::string>> have;   // shard -> its runs in the inputs
  std::map<long long, std::set<std::string>> files;  // shard -> the inputs that hold it
  for (const auto& in : inputs)
    for (const auto& s : in.sweeps) {
      std::string where = in.path + (s.from_root ? "" : " /sweeps/" + std::to_string(s.index));
      if (s.shard_count == 0) usage_error(what + where + " is not a shard (it was not run with --shard K/N)");
      if (s.shard_count != expected)
        usage_error(what + where + " is shard " + shard_name(s.shard_index, s.shard_count) + ", not one of " +
                    std::to_string(expected));
      if (digest.empty()) {
        digest = s.digest;
        digest_from = where;
      } else if (s.digest != digest) {
        usage_error(what + where + " is a shard of plan " + s.digest + ", " + digest_from + " of plan " + digest +
                    ": shards of different plans (other options, or machines that plan differently)");
      }
      planned[s.shard_index] = std::max(planned[s.shard_index], s.shard_runs);
      files[s.shard_index].insert(in.path);
    }
  for (const auto& k : kept) {
    const SweepInfo* s = inputs[k.input].sweep(k.run->sweep);
    have[s->shard_index].insert(k.run->path);
  }
  std::vector<std::string> missing, incomplete;
  for (long long k = 1; k <= expected; ++k) {
    if (std::count(absent.begin(), absent.end(), k)) {
      if (planned.count(k))
        usage_error(what + "shard " + shard_name(k, expected) + " was to be left out, but is given");
      continue;
    }
    if (!planned.count(k)) {
      missing.push_back(shard_name(k, expected));
      continue;
    }
    long long got = static_cast<long long>(have[k].size());
    if (got < planned[k]) {
      std::string in_files;
      for (const auto& f : files[k]) in_files += (in_files.empty() ? "" : ", ") + f;
      incomplete.push_back("shard " + shard_name(k, expected) + " is incomplete: " + std::to_string(got) + " of its " +
                           std::to_string(planned[k]) + " planned runs are in " + in_files);
    }
  }
  std::string problems;
  if (!missing.empty()) {
    std::string list;
    for (const auto& m : missing) list += (list.empty() ? "" : ", ") + m;
    problems = (missing.size() == 1 ? "shard " + list + " is missing" : "shards " + list + " are missing") +
               " (no input holds it: did its task fail?)";
  }
  for (const auto& i : incomplete) problems += (problems.empty() ? "" : "; ") + i;
  if (!problems.empty()) usage_error(what + problems + "; nothing written");
}

}  // namespace

int run_merge(const MergePlan& plan) {
  h5::silence_hdf5_errors();
  struct stat st {};
  if (lstat(plan.out_path.c_str(), &st) == 0)
    usage_error("merge: " + plan.out_path + " already exists; merge writes a new file and never replaces one");
  auto slash = plan.out_path.rfind('/');
  std::string folder = slash == std::string::npos ? "." : plan.out_path.substr(0, slash);
  std::string base = slash == std::string::npos ? plan.out_path : plan.out_path.substr(slash + 1);
  if (folder.empty()) folder = "/";
  if (stat(folder.c_str(), &st) != 0 || !S_ISDIR(st.st_mode))
    usage_error("merge: " + plan.out_path + ": folder " + folder + " does not exist");

  std::vector<Input> inputs;
  std::map<std::pair<dev_t, ino_t>, std::string> files;  // the same file under two names is one input
  for (const auto& path : plan.inputs) {
    inputs.push_back(catalogue(path));
    stat(path.c_str(), &st);
    auto [it, fresh] = files.emplace(std::make_pair(st.st_dev, st.st_ino), path);
    if (!fresh) usage_error("merge: input " + path + " is given twice (as " + it->second + "); give each file once");
  }

  // Every run once: a run in two inputs is kept once if the two are identical, else an error.
  std::vector<Kept> kept;
  std::map<std::string, Kept> first;
  size_t folded = 0;
  for (size_t i = 0; i < inputs.size(); ++i)
    for (const auto& r : inputs[i].runs) {
      auto seen = first.find(r.path);
      if (seen == first.end()) {
        first.emplace(r.path, Kept{i, &r});
        kept.push_back({i, &r});
        continue;
      }
      const std::string& a = inputs[seen->second.input].path;
      const std::string& b = inputs[i].path;
      std::string diff;
      try {
        File fa = File::open_read_only(a), fb = File::open_read_only(b);
        diff = difference(fa.open_group(r.path), fb.open_group(r.path), true);
      } catch (const H5Error& e) {
        usage_error("merge: comparing /" + r.path + " in " + a + " and " + b + ": one is damaged (" + e.what() + ")");
      }
      if (!diff.empty())
        usage_error("merge: /" + r.path + " is in both " + a + " and " + b + " and they differ (" + diff +
                    "); each run may come from one input only");
      ++folded;
    }
  if (plan.expect_shards > 0) check_shards(inputs, kept, plan.expect_shards, plan.absent_shards);

  // Written whole under a temporary name in OUT's folder, then linked to OUT, which fails rather
  // than replace a file that appeared in the meantime.
  TempFile temp(folder + "/." + base + ".merging-" + std::to_string(getpid()) + "-" +
                std::to_string(std::chrono::steady_clock::now().time_since_epoch().count()));
  const double room = merged_size_bound(inputs);
  size_t sweep_count = 0;
  {
    hid_t id = H5Fcreate(temp.path().c_str(), H5F_ACC_EXCL, H5P_DEFAULT, H5P_DEFAULT);
    if (id < 0) {
      temp.forget();
      usage_error("merge: cannot create " + plan.out_path + " (is " + folder + " writable?)");
    }
    // Room first, as a sweep makes sure of it before each run: HDF5 cannot take back a write that
    // fails half-way (past the file-size limit or on a full disk it may crash in H5Ocopy).
    try {
      ensure_room(temp.path(), room);
    } catch (const OutputFullError& e) {
      usage_error("merge: " + plan.out_path + ": " + e.what() + " (an upper bound: the inputs' size); nothing written");
    }
    // Not closed on a failure: closing would flush what HDF5 holds for the half-written part. The
    // temporary file goes either way.
    Location out(Handle(id, nullptr, "creating " + temp.path()));
    std::string reading;  // the input being read, for a message if it is damaged
    try {
      Handle lcpl(H5Pcreate(H5P_LINK_CREATE), H5Pclose, "link property list");
      if (H5Pset_create_intermediate_group(lcpl.id(), 1) < 0) throw H5Error("intermediate groups");
      Location sweeps = out.create_group("sweeps");
      std::vector<std::map<long long, long long>> renumbered(inputs.size());
      for (size_t i = 0; i < inputs.size(); ++i) {
        reading = inputs[i].path;
        File in = File::open_read_only(inputs[i].path);
        if (i == 0) copy_attributes(in, out);  // the root: the first input's, as "the sweep that created it"
        for (const auto& s : inputs[i].sweeps) {
          std::string to = std::to_string(sweep_count);
          if (s.from_root) {
            copy_attributes(in, sweeps.create_group(to));
          } else if (H5Ocopy(in.id(), ("sweeps/" + std::to_string(s.index)).c_str(), sweeps.id(), to.c_str(),
                             H5P_DEFAULT, H5P_DEFAULT) < 0) {
            throw H5Error("copying /sweeps/" + std::to_string(s.index));
          }
          Location g = sweeps.open_group(to);
          g.set_attribute("merged_from", inputs[i].path);
          g.set_attribute("merged_from_sweep", s.index);
          renumbered[i][s.index] = static_cast<long long>(sweep_count++);
        }
      }
      for (size_t i = 0; i < inputs.size(); ++i) {
        reading = inputs[i].path;
        File in = File::open_read_only(inputs[i].path);
        for (const auto& k : kept) {
          if (k.input != i) continue;
          if (H5Ocopy(in.id(), k.run->path.c_str(), out.id(), k.run->path.c_str(), H5P_DEFAULT, lcpl.id()) < 0)
            throw H5Error("copying /" + k.run->path);
          out.open_group(k.run->path).set_attribute("sweep", renumbered[i][k.run->sweep]);
        }
      }
      reading.clear();
      std::string list;
      for (const auto& in : inputs) list += (list.empty() ? "" : "\n") + in.path;
      out.set_attribute("merged_inputs", list);
      out.set_attribute("merge_command_line", plan.command_line);
      out.set_attribute("merge_date", utc_timestamp());
      if (H5Fflush(out.id(), H5F_SCOPE_GLOBAL) < 0) throw H5Error("HDF5: flushing the file failed");
      sweeps = Location(Handle());
      if (H5Fclose(id) < 0) throw H5Error("HDF5: closing the file failed");
    } catch (const H5Error& e) {
      if (!reading.empty()) usage_error("merge: input " + reading + " is damaged: " + e.what() + "; nothing written");
      throw std::runtime_error("merge: writing " + plan.out_path + ": " + e.what() + "; nothing written");
    }
  }
  release_room(temp.path(), room);
  int fd = ::open(temp.path().c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0 || fsync(fd) != 0) {
    int err = errno;
    if (fd >= 0) ::close(fd);
    throw std::runtime_error("merge: writing " + plan.out_path + ": " + std::strerror(err) + "; nothing written");
  }
  ::close(fd);
  if (::link(temp.path().c_str(), plan.out_path.c_str()) != 0) {
    int err = errno;
    if (err == EEXIST)
      usage_error("merge: " + plan.out_path + " appeared while merging; not replacing it (nothing written)");
    throw std::runtime_error("merge: cannot create " + plan.out_path + ": " + std::strerror(err) + "; nothing written");
  }
  temp.linked();
  if (!plan.quiet)
    std::printf("merged %zu runs%s and %zu sweeps from %zu files into %s\n", kept.size(),
                folded ? (" (" + std::to_string(folded) + " identical duplicates kept once)").c_str() : "", sweep_count,
                inputs.size(), plan.out_path.c_str());
  return 0;
}

}  // namespace sb
