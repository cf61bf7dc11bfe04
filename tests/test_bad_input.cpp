// Bad input and faults as a hostile but fair user meets them, through the real springbench: every
// refusal is one line naming the problem with an exit status below 128 (2 for a usage error), no
// exception text, no hang, and every file that was there before is left byte for byte as it was.
// Faults are the real thing: a FIFO, a full disk (a small tmpfs in a private mount namespace
// where this machine allows it), the file-size limit, SIGINT.
#include <gtest/gtest.h>

#include <sys/stat.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <regex>

#include "core/h5.hpp"
#include "test_util.hpp"

namespace {

namespace fs = std::filesystem;
using sbtest::count_lines;
using sbtest::run_command;
using sbtest::run_with_timeout;

// Everything under `dir`: each path with its kind and, for a regular file, a hash of its bytes
// (a FIFO is never read).
using FolderState = std::map<std::string, std::string>;
FolderState folder_state(const std::string& dir) {
  FolderState state;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    std::string rel = fs::relative(e.path(), dir).string();
    if (e.is_fifo())
      state[rel] = "fifo";
    else if (e.is_directory())
      state[rel] = "folder";
    else if (e.is_regular_file())
      state[rel] = std::to_string(std::hash<std::string>{}(sbtest::read_file(e.path().string())));
    else
      state[rel] = "other";
  }
  return state;
}

// The paths made, changed or removed between two states ("" when none).
std::string changes(const FolderState& before, const FolderState& after) {
  std::string out;
  for (const auto& [path, what] : after)
    if (!before.count(path))
      out += " made " + path + ";";
    else if (before.at(path) != what)
      out += " changed " + path + ";";
  for (const auto& [path, what] : before)
    if (!after.count(path)) out += " removed " + path + ";";
  return out;
}

// What a refusal must not print: a crash's or an exception's own words.
void expect_no_exception_text(const std::string& output) {
  for (const char* text : {"terminate called", "what()", "json.exception", "Segmentation", "Traceback", "Aborted",
                           "core dumped", "HDF5-DIAG"})
    EXPECT_EQ(output.find(text), std::string::npos) << text << " in: " << output;
}

std::string write_text(const std::string& path, const std::string& text) {
  std::ofstream(path, std::ios::binary) << text;
  return path;
}

std::string with(std::string s, const std::string& from, const std::string& to) {
  s.replace(s.find(from), from.size(), to);
  return s;
}

// A private mount namespace with a small tmpfs, for a real full disk: "unshare -m" as root,
// "unshare -rm" (a user namespace) otherwise; "" where neither may mount here.
std::string mount_namespace_command() {
  static const std::string command = [] {
    std::string dir = sbtest::temp_dir();
    for (const char* unshare : {"unshare -m", "unshare -rm"}) {
      auto r = run_with_timeout(std::string(unshare) + " sh -c 'mount -t tmpfs -o size=64k tmpfs " + dir + "'", 30);
      if (r.status == 0) return std::string(unshare);
    }
    return std::string();
  }();
  return command;
}

// Runs `script` (sh) with a tmpfs of `size` mounted at `dir`, which exists; "" if no tmpfs may be
// mounted here. The mount goes with the namespace when the script ends.
std::string on_tmpfs(const std::string& dir, const std::string& size, const std::string& script) {
  const std::string unshare = mount_namespace_command();
  if (unshare.empty()) return "";
  std::string file = write_text(sbtest::temp_dir() + "/script.sh",
                                "mount -t tmpfs -o size=" + size + " tmpfs '" + dir + "' || exit 99\n" + script + "\n");
  return unshare + " sh " + file;
}

// A sweep file, as springbench writes it: by default one small run.
std::string make_sweep(const std::string& path,
                       const std::string& options = "--backend cpu_naive --integrator rk4 --grid 8 --frames 2") {
  auto r = run_command(sbtest::springbench() + " run --render off --quiet --warmup 0 " + options + " --out " + path);
  if (r.status != 0) throw std::runtime_error("making " + path + ": " + r.output);
  return path;
}

struct Refusal {
  std::string command;  // after "springbench", run in the test's folder
  int status;
  std::string message;  // a part of the one line
};

TEST(BadInput, EveryRefusalIsOneLineBelow128AndLeavesEveryFileAsItWas) {
  const std::string dir = sbtest::temp_dir();
  const std::string good = sbtest::small_scenario_json();
  const std::string sweep = make_sweep(dir + "/sweep.h5");
  {
    // Another program's HDF5 file, and an empty one (as h5py leaves a file it only opened).
    sb::h5::File foreign = sb::h5::File::open_or_create(dir + "/foreign.h5");
    foreign.create_group("data").write_doubles("x", {1, 2, 3});
    foreign.flush();
    sb::h5::File::open_or_create(dir + "/empty.h5");
  }
  write_text(dir + "/notes.txt", "keep me");
  ASSERT_EQ(mkfifo((dir + "/fifo.h5").c_str(), 0644), 0);
  ASSERT_EQ(mkfifo((dir + "/fifo.json").c_str(), 0644), 0);
  fs::create_directory(dir + "/folder");
  write_text(dir + "/overflow.json", with(good, "\"mass\": 1.0", "\"mass\": 1e999"));
  write_text(dir + "/overflow_vec.json", with(good, "\"gravity\": [0, -0.5, 0]", "\"gravity\": [0, -1e999, 0]"));
  write_text(dir + "/twice.json", with(good, "\"shear\": {\"ks\": 50,", "\"shear\": {\"ks\": 50, \"ks\": 60,"));
  write_text(dir + "/twice_top.json", with(good, "\"mass\": 1.0,", "\"mass\": 1.0, \"mass\": 2.0,"));
  // One byte over the limit: a valid scenario padded with spaces.
  write_text(dir + "/huge.json", good + std::string(1024 * 1024 + 1 - good.size(), ' '));
  const std::string run = "run --render off --integrator rk4 --grid 8 --frames 2 --backend cpu_naive ";
  const std::string omp = "env OMP_NUM_THREADS=100000 ";

  std::vector<Refusal> cases = {
      // The parser names an unknown option as one, never as a value or a stray argument.
      {"run --nosuchflag", 2, "unknown option --nosuchflag"},
      {"run --backend cpu_naive --nosuchflag --out x.h5", 2, "unknown option --nosuchflag"},
      {run + "--frames --grid 16 --out x.h5", 2, "--frames needs a value"},
      {"run --out", 2, "--out needs a value"},
      {run + "--quiet=no --out x.h5", 2, "--quiet is a switch and takes no value"},
      {run + "stray --out x.h5", 2, "unexpected argument 'stray'"},
      // A list option given twice.
      {"run --render off --backend cpu_omp --backend cpu_naive --grid 8 --out x.h5", 2, "--backend is given twice"},
      {"run --render off --backend cpu_naive --grid 8 --grid 16 --out x.h5", 2, "--grid is given twice"},
      {"run --render off --backend cpu_naive --integrator rk4 --integrator verlet --out x.h5", 2,
       "--integrator is given twice"},
      {"agree --backend cpu_naive --frames 2 --grid 8 --grid 16", 2, "--grid is given twice"},
      {"study order --frames 2 --grid 8 --grid 16", 2, "--grid is given twice"},
      // A usage error found after the options are read: nothing written, to a new file or an old one.
      {"run --backend cpu_naive --grid 8 --frames 2 --gl-device 99 --render on --out x.h5", 2,
       "(use --render off to measure the simulation alone)"},
      {"run --backend cpu_naive --integrator verlet --grid 8 --frames 2 --gl-device 99 --render on --out sweep.h5", 2,
       "(use --render off to measure the simulation alone)"},
      {"plan --backend cpu_naive --grid 8 --gl-device 99 --render on", 2,
       "(use --render off to measure the simulation alone)"},
      // A number beyond a double, named with its field and file.
      {run + "--scenario overflow.json --out x.h5", 2, "scenario overflow.json: mass: 1e999 is beyond the range"},
      {run + "--scenario overflow_vec.json --out x.h5", 2, "overflow_vec.json: gravity[1]: -1e999 is beyond"},
      {"plan --backend cpu_naive --scenario overflow.json", 2, "scenario overflow.json: mass: 1e999"},
      {"agree --backend cpu_naive --scenario overflow.json", 2, "scenario overflow.json: mass: 1e999"},
      {"study order --scenario overflow.json", 2, "scenario overflow.json: mass: 1e999"},
      // A key given twice, a file too large, a folder, a FIFO.
      {run + "--scenario twice.json --out x.h5", 2, "twice.json: springs.shear.ks: given twice"},
      {"plan --backend cpu_naive --scenario twice_top.json", 2, "twice_top.json: mass: given twice"},
      {run + "--scenario huge.json --out x.h5", 2,
       "huge.json is 1048577 bytes; scenario files are at most 1048576 bytes"},
      {run + "--scenario folder --out x.h5", 2, "scenario folder is a folder"},
      {run + "--scenario fifo.json --out x.h5", 2, "scenario fifo.json is not a regular file"},
      // --out that is not a new file or a springbench sweep file.
      {run + "--out fifo.h5", 2, "--out fifo.h5 is a FIFO"},
      {"plan --backend cpu_naive --grid 8 --out fifo.h5", 2, "--out fifo.h5 is a FIFO"},
      {run + "--out folder", 2, "--out folder is a folder"},
      {run + "--out foreign.h5", 2, "--out foreign.h5 is an HDF5 file but not a springbench sweep file"},
      {run + "--out empty.h5", 2, "--out empty.h5 is an HDF5 file but not a springbench sweep file"},
      {"plan --backend cpu_naive --grid 8 --out empty.h5", 2, "not a springbench sweep file"},
      {run + "--out notes.txt", 2, "not an HDF5 file"},
      {run + "--out sweep.h5", 2, "--out sweep.h5 already holds /runs/cpu_naive/rk4/8"},
      {"plan --backend cpu_naive --integrator rk4 --grid 8 --out sweep.h5", 2, "already holds /runs/cpu_naive/rk4/8"},
      {"agree --backend cpu_naive --grid 8 --out fifo.h5", 2, "--out fifo.h5 exists"},
      // agree's margin must make a check that can fail.
      {"agree --backend cpu_naive --grid 8 --margin inf", 2, "--margin: 'inf' is not a finite positive number"},
      {"agree --backend cpu_naive --grid 8 --margin nan", 2, "--margin: 'nan' is not a finite positive number"},
      {"agree --backend cpu_naive --grid 8 --margin 1e400", 2, "--margin: '1e400' is not a finite positive number"},
      {"agree --backend cpu_naive --grid 8 --margin 0", 2, "--margin: '0' is not a finite positive number"},
      {"agree --backend cpu_naive --grid 8 --margin -3", 2, "--margin: '-3' is not a finite positive number"},
      // OpenMP's thread count from the environment, checked as --threads is.
      {omp + sbtest::springbench() + " run --render off --backend cpu_omp --grid 8 --out x.h5", 2,
       "OMP_NUM_THREADS=100000 asks for more than 4096 threads"},
      {omp + sbtest::springbench() + " plan --backend cpu_omp --grid 8", 2, "OMP_NUM_THREADS=100000"},
      {omp + sbtest::springbench() + " agree --backend cpu_omp --grid 8", 2, "OMP_NUM_THREADS=100000"},
      {omp + sbtest::springbench() + " study order --grid 8", 2, "OMP_NUM_THREADS=100000"},
      {omp + sbtest::springbench() + " list", 2, "OMP_NUM_THREADS=100000"},
      // merge's own.
      {"merge --nosuch m.h5 sweep.h5", 2, "unknown option --nosuch"},
      {"merge m.h5 fifo.h5", 2, "merge: input fifo.h5: not a regular file"},
      {"merge m.h5 foreign.h5", 2, "not a springbench sweep file"},
      {"merge fifo.h5 sweep.h5", 2, "merge: fifo.h5 already exists"},
      {"merge --shards=x m.h5 sweep.h5", 2, "--shards: 'x' is not an integer"},
      // study and list.
      {"study order --out notes.txt", 2, "--out notes.txt is not a folder"},
      {"study order --nosuch 1", 2, "unknown option --nosuch"},
      {"list --grid 8", 2, "unknown option --grid for springbench list"},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(c.command);
    auto before = folder_state(dir);
    // A command that starts with "env" names the program itself.
    std::string command = c.command.rfind("env ", 0) == 0 ? c.command : sbtest::springbench() + " " + c.command;
    auto r = run_with_timeout("cd " + dir + " && " + command, 120);
    EXPECT_GE(r.status, 0) << "it hung";
    EXPECT_EQ(r.status, c.status) << r.output;
    EXPECT_LT(r.status, 128) << r.output;
    EXPECT_EQ(count_lines(r.output), 1) << r.output;
    EXPECT_EQ(r.output.rfind("springbench: error: ", 0), 0u) << r.output;
    EXPECT_NE(r.output.find(c.message), std::string::npos) << r.output;
    expect_no_exception_text(r.output);
    EXPECT_EQ(changes(before, folder_state(dir)), "");
  }
}

// A PNG that cannot be written (a full disk, or past the file-size limit) is neither left behind
// nor recorded: the run keeps its measurements, says why it has no snapshot, and the sweep exits 1.
TEST(Faults, ASnapshotOntoAFullDiskLeavesNoFileAndIsRecordedAsMissing) {
  auto renderer = run_command(sbtest::springbench() + " plan --backend cpu_naive --grid 8 --render on --quiet");
  if (renderer.status != 0) GTEST_SKIP() << "no renderer here: " << renderer.output;
  const std::string dir = sbtest::temp_dir(), snaps = dir + "/snaps", out = dir + "/out.h5";
  fs::create_directory(snaps);
  const std::string sweep = sbtest::springbench() +
                            " run --render on --backend cpu_naive --integrator rk4 --grid 8 "
                            "--frames 2 --warmup 0 --quiet --snapshot " +
                            snaps + " --out " + out;
  // On a tmpfs filled to its last block; else under a file-size limit that the sweep file keeps
  // under and a 4096 x 4096 picture does not.
  std::string command = on_tmpfs(
      snaps, "64k",
      "dd if=/dev/zero of=" + snaps + "/filler bs=4k 2>/dev/null\n" + sweep + "\necho \"exit=$?\"\nls -A " + snaps);
  const bool full_disk = !command.empty();
  auto r = full_disk
               ? run_with_timeout(command, 300)
               : run_with_timeout(sweep + " --resolution 4096x4096; echo \"exit=$?\"; ls -A " + snaps, 300, 256 * 1024);
  SCOPED_TRACE(full_disk ? "a full tmpfs" : "RLIMIT_FSIZE");
  EXPECT_NE(r.output.find("exit=1\n"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("springbench: cpu_naive rk4 8^2: no snapshot: cannot write " + snaps +
                          "/cpu_naive_rk4_8.png: writing: " +
                          (full_disk ? "No space left on device" : "File too large") + "; the run is kept without one"),
            std::string::npos)
      << r.output;
  EXPECT_NE(r.output.find("1 runs written to " + out + "; 1 snapshot could not be written"), std::string::npos)
      << r.output;
  // No picture, no partial file: the folder holds only what was there (the filler).
  std::string listing = r.output.substr(r.output.find("exit=1\n") + 7);
  EXPECT_EQ(listing, full_disk ? "filler\n" : "") << r.output;
  expect_no_exception_text(r.output);
  sb::h5::File f = sb::h5::File::open_read_only(out);
  sb::h5::Location g = f.open_group("runs/cpu_naive/rk4/8");
  EXPECT_EQ(g.string_attribute("status"), "ok");
  EXPECT_FALSE(g.has_attribute("snapshot"));
  EXPECT_NE(g.string_attribute("snapshot_error").find("cannot write " + snaps + "/cpu_naive_rk4_8.png"),
            std::string::npos);
}

// merge makes sure of its room before it writes: past the file-size limit or onto a full disk it
// refuses with one line, and neither OUT nor its temporary file is left (it used to crash in
// H5Ocopy, leaving .OUT.merging-<pid>-*).
TEST(Faults, MergeWithoutRoomRefusesAndLeavesNoFile) {
  const std::string dir = sbtest::temp_dir();
  const std::string a = make_sweep(dir + "/a.h5", "--backend cpu_naive --integrator rk4 --grid 64 --frames 20");
  const std::string b = make_sweep(dir + "/b.h5", "--backend cpu_naive --integrator rk4 --grid 96 --frames 20");
  auto before = folder_state(dir);
  {
    SCOPED_TRACE("RLIMIT_FSIZE");
    auto r = run_with_timeout(sbtest::springbench() + " merge " + dir + "/m.h5 " + a + " " + b, 120, 200 * 1024);
    EXPECT_EQ(r.status, 2) << r.output;
    EXPECT_EQ(count_lines(r.output), 1) << r.output;
    EXPECT_NE(r.output.find("springbench: error: merge: " + dir + "/m.h5: it would pass the file-size limit"),
              std::string::npos)
        << r.output;
    EXPECT_NE(r.output.find("nothing written"), std::string::npos) << r.output;
    EXPECT_EQ(changes(before, folder_state(dir)), "");
  }
  const std::string full = dir + "/full";
  fs::create_directory(full);
  std::string command =
      on_tmpfs(full, "300k",
               sbtest::springbench() + " merge " + full + "/m.h5 " + a + " " + b + "\necho \"exit=$?\"\nls -A " + full);
  if (command.empty()) GTEST_SKIP() << "no tmpfs may be mounted here: the full disk is not tested";
  SCOPED_TRACE("a full tmpfs");
  auto r = run_with_timeout(command, 120);
  EXPECT_NE(r.output.find("springbench: error: merge: " + full + "/m.h5: the disk is full"), std::string::npos)
      << r.output;
  EXPECT_NE(r.output.find("exit=2\n"), std::string::npos) << r.output;
  EXPECT_EQ(r.output.substr(r.output.find("exit=2\n") + 7), "") << "the tmpfs still holds: " << r.output;
  expect_no_exception_text(r.output);
}

// SIGINT or SIGTERM during a merge removes its temporary file and ends it with 130; OUT is not made.
TEST(Faults, AnInterruptedMergeLeavesNoFile) {
  const std::string dir = sbtest::temp_dir();
  // Two runs of 1024^2 with final states (50 MB): their copy and sync take long enough to be
  // interrupted in the middle.
  const std::string in =
      make_sweep(dir + "/big.h5", "--backend cpu_omp --integrator rk4,verlet --grid 1024 --frames 1");
  for (int signal : {SIGINT, SIGTERM}) {
    SCOPED_TRACE(signal == SIGINT ? "SIGINT" : "SIGTERM");
    const std::string out = dir + "/m.h5";
    bool interrupted = false;
    // The merge may finish before the signal lands: then it is tried again.
    for (int attempt = 0; attempt < 5 && !interrupted; ++attempt) {
      fs::remove(out);
      sbtest::Child merge("exec " + sbtest::springbench() + " merge " + out + " " + in);
      bool seen = false;
      while (!seen && !merge.ended())
        for (const auto& e : fs::directory_iterator(dir))
          if (e.path().filename().string().rfind(".m.h5.merging-", 0) == 0) seen = true;
      if (seen) kill(merge.pid(), signal);
      int status = merge.wait(120);
      if (status == 0) continue;  // it had finished
      interrupted = true;
      EXPECT_EQ(status, 130) << merge.output();
      EXPECT_EQ(merge.output(), "springbench: merge interrupted; nothing written\n");
    }
    EXPECT_TRUE(interrupted) << "the merge finished before every signal";
    std::vector<std::string> left;
    for (const auto& e : fs::directory_iterator(dir)) left.push_back(e.path().filename().string());
    EXPECT_EQ(left, std::vector<std::string>{"big.h5"}) << "a merged or temporary file was left";
  }
}

// A sweep that has to wait for a reader to close its file says so once, and goes on when it can.
TEST(Faults, ARunWaitingForAReadersLockSaysSoAndGoesOnWhenItIsReleased) {
  if (run_command("command -v flock").status != 0) GTEST_SKIP() << "no flock(1) here";
  const std::string dir = sbtest::temp_dir();
  const std::string out = make_sweep(dir + "/s.h5");
  // flock -s takes the shared lock an HDF5 reader holds.
  sbtest::Child reader("exec flock -s " + out + " sleep 3");
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  auto r = run_with_timeout(sbtest::springbench() +
                                " run --render off --quiet --backend cpu_naive --integrator verlet "
                                "--grid 8 --frames 2 --out " +
                                out,
                            120);
  EXPECT_EQ(r.status, 0) << r.output;
  const std::string notice = "springbench: waiting for " + out +
                             ": another process has it open (a reader or another "
                             "writer); waiting until it is closed, at most 300 s\n";
  ASSERT_NE(r.output.find(notice), std::string::npos) << r.output;
  EXPECT_EQ(r.output.find(notice, r.output.find(notice) + 1), std::string::npos) << "said more than once";
  EXPECT_NE(r.output.find("1 runs written to " + out), std::string::npos) << r.output;
  reader.wait(30);
  sb::h5::File f = sb::h5::File::open_read_only(out);
  EXPECT_TRUE(f.has_child("runs/cpu_naive/verlet/8"));
}

}  // namespace
