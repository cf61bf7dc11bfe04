// cuda_multi, the backend: its entry and its refusals everywhere (CI included); the handshake of
// one process per GPU (the ranks, the NCCL id file, NCCL_COMM_ID) between processes of this host,
// and under srun from scripts/test_slurm.sh; and on a GPU, K slabs on one GPU through copies and
// one slab per GPU through NCCL, bit for bit as cpu_naive. Its slab schedule and halo exchange run
// without a GPU in test_cuda_emulation.cpp (CudaSlabs.*, the CudaEmulation.Slabs* tests) and its
// diagnostics in test_device_diagnostics.cpp.
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "backends/cuda_multi/nccl_id_file.hpp"
#include "backends/registry.hpp"
#include "core/backend.hpp"
#include "core/h5.hpp"
#include "test_cuda_util.hpp"
#include "test_util.hpp"

#if SPRINGBENCH_HAVE_CUDA
#include <cuda_runtime_api.h>
#endif
#if SPRINGBENCH_HAVE_NCCL
#include <dlfcn.h>

#include "backends/cuda_multi/nccl_library.hpp"
#endif

namespace {

using sb::HostState;
using sb::Integrator;
using sb::RunSetup;

const long long kFrames = 12;

sb::BackendOptions multi_options(int slabs, int gpus = 0, const std::string& transport = "auto") {
  sb::BackendOptions o = sbtest::render_off();
  o.slabs = slabs;
  o.slab_gpus = gpus;
  o.halo_transport = transport;
  return o;
}

// init's refusal, as one line.
std::string init_error(const RunSetup& setup, const sb::BackendOptions& options) {
  const sb::BackendEntry* e = sb::find_backend("cuda_multi");
  if (!e || !e->create) return "not built";
  std::unique_ptr<sb::Backend> b = e->create();
  try {
    b->init(setup, options, nullptr);
  } catch (const sb::BackendError& err) {
    return err.what();
  }
  return "";
}

// ---------------------------------------------------------------------------------------------
// Everywhere.

TEST(CudaMulti, IsListedOutOfTheDefaultSweepWithItsOptionsAndLabels) {
  const sb::BackendEntry* e = sb::find_backend("cuda_multi");
  ASSERT_NE(e, nullptr);
  EXPECT_FALSE(e->in_default_sweep);
  EXPECT_NE(e->description.find("slabs"), std::string::npos) << e->description;
  const sb::Availability a = e->probe(sbtest::render_off());
  EXPECT_FALSE(a.reason.empty());
  if (!SPRINGBENCH_HAVE_NCCL) {  // built only where CMake found CUDA and NCCL's header
    EXPECT_NE(a.reason.find("not built"), std::string::npos) << a.reason;
    EXPECT_NE(a.reason.find(SPRINGBENCH_HAVE_CUDA ? "no NCCL" : "no CUDA"), std::string::npos) << a.reason;
    return;
  }
  for (const char* flag : {"--slabs", "--slab-gpus", "--halo-transport", "--nccl-id-file", "--block", "--cuda-math"})
    EXPECT_NE(std::find(e->reads_options.begin(), e->reads_options.end(), flag), e->reads_options.end()) << flag;
  EXPECT_EQ(sb::run_label(*e, sbtest::render_off()), "cuda_multi");
  sb::BackendOptions o = multi_options(4, 1, "copy");
  o.cuda_math = "fast";
  EXPECT_EQ(sb::run_label(*e, o), "cuda_multi+slabs4+gpus1+copy+fast");
  // Asking what it needs touches no device: the whole cloth's state and the diagnostics' positions.
  const size_t nodes = size_t(2048) * 2048;
  EXPECT_EQ(e->create()->memory_need(2048, Integrator::Rk4).device_bytes, (10 + 1) * 16 * nodes);
}

// What can be refused without a device is refused before one is looked for, with the reason.
TEST(CudaMulti, RefusesSlabsAndTransportsItCannotRunWithTheReason) {
  if (!SPRINGBENCH_HAVE_NCCL) GTEST_SKIP() << "cuda_multi is not built (it needs CUDA and NCCL's header)";
  RunSetup setup(sbtest::everything_scenario(), 37, Integrator::SemiImplicitEuler);
  std::string m = init_error(setup, multi_options(19));
  EXPECT_NE(m.find("at most 18 slabs"), std::string::npos) << m;
  EXPECT_NE(m.find("37^2"), std::string::npos) << m;
  m = init_error(setup, multi_options(2, 0, "pigeon"));
  EXPECT_NE(m.find("--halo-transport pigeon"), std::string::npos) << m;
  // One process per GPU, with no rank in the environment (no srun, no SPRINGBENCH_NCCL_RANK).
  unsetenv("SLURM_PROCID");
  unsetenv("SPRINGBENCH_NCCL_RANK");
  sb::BackendOptions ranks = sbtest::render_off();
  ranks.nccl_id_file = sbtest::temp_dir() + "/id";
  m = init_error(setup, ranks);
  EXPECT_NE(m.find("SLURM_PROCID"), std::string::npos) << m;
  EXPECT_EQ(m.find('\n'), std::string::npos) << m;
  // The id through the environment, with no NCCL_COMM_ID to make it from.
  setenv("SPRINGBENCH_NCCL_RANK", "0", 1);
  setenv("SPRINGBENCH_NCCL_RANKS", "2", 1);
  unsetenv("NCCL_COMM_ID");
  ranks.nccl_id_file = "env";
  m = init_error(setup, ranks);
  EXPECT_NE(m.find("--nccl-id-file env: NCCL_COMM_ID is not set"), std::string::npos) << m;
  EXPECT_EQ(m.find('\n'), std::string::npos) << m;
  unsetenv("SPRINGBENCH_NCCL_RANK");
  unsetenv("SPRINGBENCH_NCCL_RANKS");
}

TEST(CudaMulti, TheCommandLineRefusesBadSlabOptions) {
  const std::string run = sbtest::springbench() + " run --quiet --backend cuda_multi --grid 16 --frames 1 --out " +
                          sbtest::temp_dir() + "/never.h5";
  sbtest::expect_one_line_error(sbtest::run_command(run + " --slabs 0"), "--slabs");
  sbtest::expect_one_line_error(sbtest::run_command(run + " --slab-gpus x"), "--slab-gpus");
  sbtest::expect_one_line_error(sbtest::run_command(run + " --halo-transport mpi"), "not auto, copy or nccl");
}

// ---------------------------------------------------------------------------------------------
// NCCL, loaded at run time (nccl_library.hpp): no GPU needed.

// A library that cannot be opened, or that is not NCCL, leaves NCCL unavailable with one line that
// names the library and says why.
TEST(CudaMultiNccl, ALibraryThatIsNotThereOrNotNcclLeavesItUnavailableWithTheReason) {
#if SPRINGBENCH_HAVE_NCCL
  const sb::gpu::NcclLibrary missing({"libnccl_springbench_absent.so.2"});
  EXPECT_FALSE(missing.loaded());
  const std::string m = missing.why_not();
  EXPECT_NE(m.find("cannot load libnccl_springbench_absent.so.2: "), std::string::npos) << m;
  ASSERT_EQ(dlopen("libnccl_springbench_absent.so.2", RTLD_NOW), nullptr);
  EXPECT_NE(m.find(dlerror()), std::string::npos) << m;  // dlerror()'s text
  EXPECT_EQ(m.find('\n'), std::string::npos) << m;
  EXPECT_EQ(missing.api().Send, nullptr);
  const sb::gpu::NcclLibrary not_nccl({"libnccl_springbench_absent.so.2", "libc.so.6"});
  EXPECT_FALSE(not_nccl.loaded());
  const std::string n = not_nccl.why_not();
  EXPECT_NE(n.find("cannot load libnccl_springbench_absent.so.2: "), std::string::npos) << n;
  EXPECT_NE(n.find("cannot use libc.so.6: it has no ncclAllGather"), std::string::npos) << n;
  const std::vector<std::string> names = sb::gpu::default_nccl_names();
  ASSERT_FALSE(names.empty());
  EXPECT_EQ(names[0], "libnccl.so.2");
#else
  GTEST_SKIP() << "cuda_multi is not built (it needs CUDA and NCCL's header)";
#endif
}

// Where this build found NCCL and the host's libnccl.so.2 opens, the process's NCCL is that one,
// every function resolved.
TEST(CudaMultiNccl, TheHostsLibncclLoadsWhereThereIsOne) {
#if SPRINGBENCH_HAVE_NCCL
  void* h = dlopen("libnccl.so.2", RTLD_NOW | RTLD_LOCAL);
  if (!h) GTEST_SKIP() << "libnccl.so.2 does not load on this host: " << dlerror();
  dlclose(h);
  const sb::gpu::NcclLibrary& l = sb::gpu::nccl_library();
  ASSERT_TRUE(l.loaded()) << l.why_not();
  EXPECT_EQ(l.path(), "libnccl.so.2");
  EXPECT_EQ(l.why_not(), "");
  int version = 0;
  ASSERT_NE(l.api().GetVersion, nullptr);
  EXPECT_EQ(l.api().GetVersion(&version), ncclSuccess);
  EXPECT_GE(version / 10000, 2) << version;  // 2.x: the soname's major
  EXPECT_NE(std::string(l.api().GetErrorString(ncclInvalidArgument)), "");
#else
  GTEST_SKIP() << "cuda_multi is not built (it needs CUDA and NCCL's header)";
#endif
}

// ---------------------------------------------------------------------------------------------
// One process per GPU: the ranks and the handover of NCCL's id, which need no GPU.

// The id file: rank 0's id reaches another process; a file left by an earlier job (another key) is
// not taken; a rank that never sees its job's id gives up with one line; a file that is not an id
// file is never replaced; rank 0 removes the file of its own job only.
TEST(CudaMultiIdFile, RankZerosIdReachesTheOtherRanksOfItsJobOnly) {
  const std::string path = sbtest::temp_dir() + "/nccl.id";
  const std::vector<unsigned char> id = {0x00, 0x7f, 0x80, 0xff, 0x12, 0xab};
  sb::gpu::publish_nccl_id(path, "job.1", {9, 9, 9, 9, 9, 9});  // an earlier job's, still there
  const pid_t child = fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    try {
      sb::gpu::publish_nccl_id(path, "job.2", id);
    } catch (...) {
      _exit(1);
    }
    _exit(0);
  }
  const std::vector<unsigned char> got = sb::gpu::wait_for_nccl_id(path, "job.2", id.size(), 30);
  int status = 0;
  waitpid(child, &status, 0);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0);
  EXPECT_EQ(got, id);
  try {
    sb::gpu::wait_for_nccl_id(path, "job.3", id.size(), 0.3);
    FAIL() << "no timeout";
  } catch (const std::runtime_error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("did not publish"), std::string::npos) << m;
    EXPECT_NE(m.find("job.3"), std::string::npos) << m;
  }
  sb::gpu::remove_nccl_id(path, "job.1");  // not its line: kept
  EXPECT_EQ(access(path.c_str(), F_OK), 0);
  sb::gpu::remove_nccl_id(path, "job.2");
  EXPECT_NE(access(path.c_str(), F_OK), 0);

  const std::string foreign = sbtest::temp_dir() + "/results.txt";
  std::ofstream(foreign) << "someone else's file\n";
  EXPECT_THROW(sb::gpu::publish_nccl_id(foreign, "job.4", id), std::runtime_error);
  EXPECT_EQ(sbtest::read_file(foreign), "someone else's file\n");
}

// The rank from srun's variables, or springbench's own, which win.
TEST(CudaMultiIdFile, TheRankComesFromSrunOrSpringbenchsVariables) {
  const char* names[] = {"SPRINGBENCH_NCCL_RANK", "SPRINGBENCH_NCCL_RANKS", "SPRINGBENCH_NCCL_LOCAL_RANK",
                         "SPRINGBENCH_NCCL_KEY",  "SLURM_PROCID",           "SLURM_NTASKS",
                         "SLURM_LOCALID",         "SLURM_JOB_ID",           "SLURM_STEP_ID"};
  for (const char* n : names) unsetenv(n);
  EXPECT_THROW(sb::gpu::process_rank_from_environment(), std::runtime_error);
  setenv("SLURM_PROCID", "3", 1);
  setenv("SLURM_NTASKS", "8", 1);
  setenv("SLURM_LOCALID", "1", 1);
  setenv("SLURM_JOB_ID", "4242", 1);
  setenv("SLURM_STEP_ID", "0", 1);
  sb::gpu::ProcessRank r = sb::gpu::process_rank_from_environment();
  EXPECT_EQ(r.rank, 3);
  EXPECT_EQ(r.ranks, 8);
  EXPECT_EQ(r.local_rank, 1);
  EXPECT_EQ(r.key, "4242.0");
  setenv("SPRINGBENCH_NCCL_RANK", "1", 1);
  setenv("SPRINGBENCH_NCCL_RANKS", "2", 1);
  setenv("SPRINGBENCH_NCCL_KEY", "mine", 1);
  r = sb::gpu::process_rank_from_environment();
  EXPECT_EQ(r.rank, 1);
  EXPECT_EQ(r.ranks, 2);
  EXPECT_EQ(r.key, "mine");
  setenv("SPRINGBENCH_NCCL_RANK", "2", 1);  // rank 2 of 2
  EXPECT_THROW(sb::gpu::process_rank_from_environment(), std::runtime_error);
  setenv("SPRINGBENCH_NCCL_RANK", "one", 1);
  EXPECT_THROW(sb::gpu::process_rank_from_environment(), std::runtime_error);
  for (const char* n : names) unsetenv(n);
}

// --nccl-id-file env: every rank's NCCL makes the id from NCCL_COMM_ID, which must name one address
// (a host or IPv4 address and a port, or a bracketed IPv6 address and a port) before NCCL starts.
TEST(CudaMultiIdFile, NcclCommIdIsCheckedBeforeNcclStarts) {
  EXPECT_TRUE(sb::gpu::nccl_id_from_environment("env"));
  EXPECT_FALSE(sb::gpu::nccl_id_from_environment("./env"));
  const char* saved = std::getenv("NCCL_COMM_ID");
  const std::string keep = saved ? saved : "";
  unsetenv("NCCL_COMM_ID");
  EXPECT_NE(sb::gpu::nccl_comm_id_problem().find("NCCL_COMM_ID is not set"), std::string::npos);
  for (const char* good : {"node001:29500", "10.1.2.3:1", "[fe80::1]:65535"}) {
    setenv("NCCL_COMM_ID", good, 1);
    EXPECT_EQ(sb::gpu::nccl_comm_id_problem(), "") << good;
  }
  for (const char* bad : {"node001", ":29500", "node001:", "node001:0", "node001:65536", "fe80::1:29500", "h:2x"}) {
    setenv("NCCL_COMM_ID", bad, 1);
    const std::string m = sb::gpu::nccl_comm_id_problem();
    EXPECT_NE(m.find("is not <host>:<port>"), std::string::npos) << bad << ": " << m;
    EXPECT_EQ(m.find('\n'), std::string::npos) << m;
  }
  if (saved)
    setenv("NCCL_COMM_ID", keep.c_str(), 1);
  else
    unsetenv("NCCL_COMM_ID");
}

// The ranks of one srun step, as cuda_multi's processes are started across hosts: each reads its
// rank, the step's size, its local rank and the job's key from srun's variables, and rank 0's id
// reaches every other rank through the file; rank 0 checks what each received, then removes the
// file. scripts/test_slurm.sh runs it (srun --ntasks 3, SPRINGBENCH_TEST_SRUN_ID_FILE naming the
// file); anywhere else it skips.
TEST(CudaMultiIdFile, TheRanksOfAnSrunStepShareRankZerosId) {
  const char* path = std::getenv("SPRINGBENCH_TEST_SRUN_ID_FILE");
  if (!path || !std::getenv("SLURM_PROCID"))
    GTEST_SKIP() << "runs under srun from scripts/test_slurm.sh (SPRINGBENCH_TEST_SRUN_ID_FILE and SLURM_PROCID unset)";
  const sb::gpu::ProcessRank who = sb::gpu::process_rank_from_environment();
  EXPECT_EQ(who.rank, std::atoi(std::getenv("SLURM_PROCID")));
  EXPECT_EQ(who.ranks, std::atoi(std::getenv("SLURM_NTASKS")));
  ASSERT_NE(std::getenv("SLURM_JOB_ID"), nullptr);
  EXPECT_EQ(who.key, std::string(std::getenv("SLURM_JOB_ID")) + "." +
                         (std::getenv("SLURM_STEP_ID") ? std::getenv("SLURM_STEP_ID") : "0"));
  if (std::getenv("SLURM_LOCALID")) {
    EXPECT_EQ(who.local_rank, std::atoi(std::getenv("SLURM_LOCALID")));
  }
  ASSERT_GE(who.ranks, 2) << "run it with srun --ntasks 2 or more";
  const size_t bytes = 128;  // sizeof(ncclUniqueId)
  auto hex = [](const std::vector<unsigned char>& v) {
    std::string out;
    char d[3];
    for (unsigned char c : v) {
      std::snprintf(d, sizeof d, "%02x", c);
      out += d;
    }
    return out;
  };
  const std::string file = path;
  if (who.rank != 0) {
    const std::vector<unsigned char> id = sb::gpu::wait_for_nccl_id(file, who.key, bytes, 60);
    ASSERT_EQ(id.size(), bytes);
    // What this rank received, for rank 0 to check (a new file renamed into place: whole or absent).
    const std::string got = file + ".got" + std::to_string(who.rank);
    std::ofstream(got + ".tmp") << hex(id) << "\n";
    ASSERT_EQ(std::rename((got + ".tmp").c_str(), got.c_str()), 0);
    return;
  }
  std::vector<unsigned char> id(bytes);
  std::ifstream random("/dev/urandom", std::ios::binary);
  random.read(reinterpret_cast<char*>(id.data()), static_cast<std::streamsize>(bytes));
  ASSERT_TRUE(random) << "no /dev/urandom";
  sb::gpu::publish_nccl_id(file, who.key, id);
  for (int r = 1; r < who.ranks; ++r) {
    const std::string got = file + ".got" + std::to_string(r);
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    while (access(got.c_str(), F_OK) != 0 && std::chrono::steady_clock::now() < deadline)
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    ASSERT_EQ(access(got.c_str(), F_OK), 0) << "rank " << r << " received nothing";
    EXPECT_EQ(sbtest::read_file(got), hex(id) + "\n") << "rank " << r;
    std::remove(got.c_str());
  }
  sb::gpu::remove_nccl_id(file, who.key);
  EXPECT_NE(access(file.c_str(), F_OK), 0) << "rank 0 leaves no id file";
}

// ---------------------------------------------------------------------------------------------
// On a GPU.

int cuda_devices() {
#if SPRINGBENCH_HAVE_CUDA
  int count = 0;
  if (cudaGetDeviceCount(&count) != cudaSuccess) {
    (void)cudaGetLastError();
    return 0;
  }
  return count;
#else
  return 0;
#endif
}

void expect_identical(const HostState& ref, const HostState& got, const std::string& what) {
  const sbtest::StateDiff d = sbtest::compare_states(ref, got);
  EXPECT_TRUE(d.identical) << what << ": differs from cpu_naive by up to " << d.max_position << " in position (node "
                           << d.position_node << ") and " << d.max_velocity << " in velocity (node " << d.velocity_node
                           << ")";
}

// K slabs on one GPU, their halo rows copied between them before every pass.
TEST(CudaMulti, SlabsOnOneGpuMatchCpuNaiveBitForBit) {
  SKIP_WITHOUT_BACKEND("cuda_multi");
  const sb::Scenario sc = sbtest::everything_scenario();
  for (Integrator in : sbtest::all_integrator_ids())
    for (int n : {37, 64, 93}) {
      RunSetup setup(sc, n, in);
      const HostState ref = sbtest::run_backend("cpu_naive", setup, kFrames);
      for (int slabs : {2, 3, 4})
        expect_identical(
            ref, sbtest::run_backend("cuda_multi", setup, kFrames, multi_options(slabs, 1, "copy")),
            std::to_string(slabs) + " slabs on one GPU " + sb::integrator_info(in).name + " n " + std::to_string(n));
      if (n == 37)
        expect_identical(ref, sbtest::run_backend("cuda_multi", setup, kFrames, multi_options(18, 1, "copy")),
                         std::string("18 slabs of 2 and 3 rows ") + sb::integrator_info(in).name);
    }
}

// One slab per GPU, through NCCL and through peer copies. NCCL runs one rank per GPU (a
// communicator with two ranks on one device is refused), so this needs two GPUs or more.
TEST(CudaMulti, OneSlabPerGpuMatchesCpuNaiveBitForBitThroughNcclAndCopies) {
  SKIP_WITHOUT_BACKEND("cuda_multi");
  const int gpus = std::min(cuda_devices(), 8);
  if (gpus < 2) GTEST_SKIP() << "one GPU here: NCCL runs one rank per GPU, so one slab per GPU needs two or more";
  const sb::Availability nccl = sb::find_backend("cuda_multi")->probe(multi_options(gpus, gpus, "nccl"));
  const sb::Scenario sc = sbtest::everything_scenario();
  for (Integrator in : sbtest::all_integrator_ids())
    for (int n : {37, 64, 93}) {
      RunSetup setup(sc, n, in);
      const HostState ref = sbtest::run_backend("cpu_naive", setup, kFrames);
      const std::string what =
          std::to_string(gpus) + " GPUs " + sb::integrator_info(in).name + " n " + std::to_string(n);
      expect_identical(ref, sbtest::run_backend("cuda_multi", setup, kFrames, multi_options(gpus, gpus, "copy")),
                       what + " copies");
      if (nccl.available)
        expect_identical(ref, sbtest::run_backend("cuda_multi", setup, kFrames, multi_options(gpus, gpus, "nccl")),
                         what + " NCCL");
    }
  if (!nccl.available) GTEST_SKIP() << "the copies agree; NCCL: " << nccl.reason;
}

// The run record: the slabs, their rows and GPUs, the transport, and the halo exchange's time apart
// (and NCCL's all-reduce bandwidth where NCCL moves the rows).
TEST(CudaMulti, RunRecordsSlabsTransportAndTheHaloExchangeTime) {
  SKIP_WITHOUT_BACKEND("cuda_multi");
  RunSetup setup(sbtest::everything_scenario(), 64, Integrator::Rk4);
  std::unique_ptr<sb::Backend> b = sb::find_backend("cuda_multi")->create();
  b->init(setup, multi_options(3, 1), nullptr);
  for (int f = 0; f < 5; ++f) b->step(f);
  std::map<std::string, std::string> a = b->run_attributes();
  EXPECT_EQ(a["slabs"], "3");
  EXPECT_EQ(a["slab_rows"], "22,21,21");
  EXPECT_EQ(a["halo_rows"], "2");
  EXPECT_EQ(a["gpus"], "1");
  EXPECT_EQ(a["slab_devices"], "0,0,0");
  EXPECT_EQ(a["halo_transport"].rfind("copy: ", 0), 0u) << a["halo_transport"];
  EXPECT_EQ(a["halo_exchange_frames"], "5");
  EXPECT_GT(std::stod(a["halo_exchange_ms_median"]), 0.0);
  // RK4's four stages a substep, each a pass with its exchange; the times per pass beside the frame's.
  EXPECT_EQ(a["passes_per_frame"], std::to_string(4 * setup.substeps()));
  EXPECT_GT(std::stod(a["sim_ms_per_pass_median"]), 0.0);
  EXPECT_GT(std::stod(a["halo_exchange_ms_per_pass_median"]), 0.0);
  EXPECT_GT(b->last_frame_times().sim_ms, 0.0);
  const int gpus = std::min(cuda_devices(), 8);
  if (gpus < 2 || !sb::find_backend("cuda_multi")->probe(multi_options(gpus, gpus, "nccl")).available)
    GTEST_SKIP() << "NCCL's attributes need two GPUs and NCCL";
  b = sb::find_backend("cuda_multi")->create();
  b->init(setup, multi_options(gpus, gpus, "nccl"), nullptr);
  b->step(0);
  a = b->run_attributes();
  EXPECT_EQ(a["halo_transport"].rfind("nccl: ", 0), 0u) << a["halo_transport"];
  EXPECT_GT(std::stod(a["nccl_allreduce_busbw_gbs"]), 0.0) << a["nccl_allreduce_busbw_gbs"];
  const char* user = std::getenv("NCCL_NVLS_ENABLE");
  EXPECT_EQ(a["nccl_nvls_enable"], user ? user : "0");
}

// A TCP port of this host that nothing listens on now, for NCCL_COMM_ID.
int free_port() {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  socklen_t len = sizeof a;
  if (fd < 0 || bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0 ||
      getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len) != 0) {
    if (fd >= 0) close(fd);
    return 0;
  }
  close(fd);
  return ntohs(a.sin_port);
}

// One process per GPU on this host, as srun would start them: each rank's run through the driver,
// the unique id handed over by the file, then made from NCCL_COMM_ID (--nccl-id-file env), every
// rank's final state cpu_naive's bit for bit.
// As the one-GPU backends' frames (CudaGpu.NoFrameGateOpensByItsTimeoutInARun): the first slab's
// stream waits at the gate while the host enqueues every slab's passes and exchanges, and never
// long enough for the gate to open by itself.
TEST(CudaMulti, TheFrameGateHoldsEverySlabUntilTheFrameIsEnqueued) {
  SKIP_WITHOUT_BACKEND("cuda_multi");
  RunSetup setup(sbtest::everything_scenario(), 64, Integrator::SemiImplicitEuler);
  std::unique_ptr<sb::Backend> b = sb::find_backend("cuda_multi")->create();
  b->init(setup, multi_options(3, 1), nullptr);
  for (long long f = 0; f < 20; ++f) b->step(f);
  const std::string timer = b->run_attributes()["timer"];
  if (timer.find("without the frame gate") != std::string::npos) GTEST_SKIP() << timer;
  EXPECT_NE(timer.find("first slab's compute stream"), std::string::npos) << timer;
  EXPECT_NE(timer.find("held at a gate kernel"), std::string::npos) << timer;
  EXPECT_EQ(timer.find("opened by its timeout"), std::string::npos) << timer;
}

TEST(CudaMulti, OneProcessPerGpuOnThisHostMatchesCpuNaive) {
  SKIP_WITHOUT_BACKEND("cuda_multi");
  const int gpus = std::min(cuda_devices(), 4);
  if (gpus < 2) GTEST_SKIP() << "one GPU here: one process per GPU needs two or more";
  sb::BackendOptions probe = sbtest::render_off();
  probe.nccl_id_file = "probe";
  if (const sb::Availability a = sb::find_backend("cuda_multi")->probe(probe); !a.available) GTEST_SKIP() << a.reason;
  const std::string dir = sbtest::temp_dir();
  for (const bool from_env : {false, true}) {
    SCOPED_TRACE(from_env ? "NCCL_COMM_ID" : "id file");
    const int port = free_port();
    ASSERT_GT(port, 0) << "no free port";
    const std::string id = from_env ? "env" : dir + "/id";
    const std::string run = from_env ? "env" : "file";
    std::vector<std::unique_ptr<sbtest::Child>> ranks;
    for (int r = 0; r < gpus; ++r)
      ranks.push_back(std::make_unique<sbtest::Child>(
          "SPRINGBENCH_NCCL_RANK=" + std::to_string(r) + " SPRINGBENCH_NCCL_RANKS=" + std::to_string(gpus) +
          " SPRINGBENCH_NCCL_LOCAL_RANK=" + std::to_string(r) + " SPRINGBENCH_NCCL_KEY=test" +
          (from_env ? " NCCL_COMM_ID=127.0.0.1:" + std::to_string(port) : std::string()) + " " + sbtest::springbench() +
          " run --quiet --render off --backend cpu_naive,cuda_multi --integrator rk4 --grid 64 --frames 6 "
          "--nccl-id-file " +
          id + " --out " + dir + "/" + run + "-rank" + std::to_string(r) + ".h5"));
    for (int r = 0; r < gpus; ++r) {
      ASSERT_EQ(ranks[r]->wait(300), 0) << "rank " << r << ": " << ranks[r]->output();
      sb::h5::File f = sb::h5::File::open_read_only(dir + "/" + run + "-rank" + std::to_string(r) + ".h5");
      const std::vector<float> ref = f.open_group("runs/cpu_naive/rk4/64").read_floats("final_positions");
      const std::vector<float> got = f.open_group("runs/cuda_multi+ranks/rk4/64").read_floats("final_positions");
      ASSERT_EQ(ref.size(), got.size());
      EXPECT_TRUE(ref == got) << "rank " << r;
    }
  }
  EXPECT_NE(access((dir + "/id").c_str(), F_OK), 0) << "rank 0 leaves no id file";
}

}  // namespace
