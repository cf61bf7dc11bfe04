// springbench: the driver. `springbench --help` says what it does.
#include <algorithm>
#include <cerrno>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "backends/registry.hpp"
#include "core/environment.hpp"
#include "core/h5.hpp"
#include "agree.hpp"
#include "gpus.hpp"
#include "merge.hpp"
#include "sweep.hpp"

namespace sb {
namespace {

const char* kHelp = R"(springbench: a GPU mass-spring benchmark (Movania & Lin, "A Novel GPU-Based Deformation
Pipeline", 2012) over several backends.

usage:
  springbench list [--gl-device D]
  springbench run [options] [--gpus N|all]
  springbench plan [run options]
  springbench merge [--shards N] OUT.h5 IN.h5 ...
  springbench agree [options]
  springbench study order|stability [options]
  springbench --help | --version

list   Every backend (available here or not, with the reason), the integrators and the built-in
       scenarios.

run    A sweep: every selected backend x integrator x grid size, one run after another, each
       written to the output file as soon as it finishes, then a summary table on stdout.
  --scenario NAME|FILE   built-in scenario name or a JSON file of at most 1 MiB, each field once
                         (default: paper)
  --backend a,b          backends (default: every available backend of the default sweep)
  --integrator x,y       integrators, or "all" (default: the paper's five)
  --grid 64,128,...      grid sizes N of N x N grids (default: the scenario's grid_sizes)
                         A name or size given twice in --backend, --integrator or --grid, or one
                         of these options given twice, is an error, before anything runs. Of any
                         other option given twice, the later value counts.
  --frames F             measured frames per run (default: the scenario's)
  --warmup W             warm-up frames run first and left out of the statistics (default: the scenario's)
  --substeps S           substeps per frame (default: the scenario's)
  --threads T            OpenMP threads for cpu_omp and cpu_f64, 1..4096 (default: OMP_NUM_THREADS,
                         which must be 1..4096 too, or every core)
  --cpu-simd P           cpu_omp's vector kernel: auto (the widest this CPU has: avx512, else avx2,
                         else scalar), scalar, avx2 or avx512; one this CPU lacks is an error
  --cpu-stream-stores on|off
                         cpu_omp: write each pass's output state with non-temporal stores (no read
                         for ownership; same results; stored as cpu_omp+streaming) or through the
                         caches (default off)
  --cpu-schedule guided|dynamic|static
                         cpu_omp: the rows of each pass in blocks that shrink from rows/threads to 4,
                         each to whichever thread is free (guided, the default), 4 at a time
                         (dynamic), or in one contiguous block per thread (static); same results;
                         stored as cpu_omp+dynamic and cpu_omp+static
  --out FILE.h5          output file (default: sweep-<UTC time>.h5 in the current folder); an
                         existing springbench sweep file is added to, never overwritten: a run
                         already in it is an error; any other existing file (not HDF5, another
                         program's HDF5 file, a folder, a FIFO) is refused and left as it was
  --render on|off        draw every frame through the renderer (default: on when a renderer can
                         be made here, else off with a note)
  --render-path interop|external|readback
                         CUDA backends: CUDA-GL interop (map, copy, unmap each frame; the default),
                         external (a buffer shared once as external memory, ordered with external
                         semaphores; needs GL_EXT_memory_object_fd, GL_EXT_semaphore_fd and Vulkan to
                         export them) or copy to host + upload; runs are stored as <backend>+external
                         and <backend>+readback
  --renderer points|compute|cuda
                         draw with GL_POINTS (the paper's, the default), the compute-shader
                         rasteriser (one pixel per point; runs stored as <backend>+compute) or, for
                         the CUDA backends only, the same rasteriser as CUDA kernels on the
                         backend's stream into an image shared with GL (no GL work per frame; needs
                         what --render-path external needs; runs stored as <backend>+cuda)
  --block WxH            CUDA block shape (default 8x8; cuda_fused: the output region, 32x16;
                         cuda_march: 32xH, H warps per block, default 32x4; cuda_lanes: W a
                         multiple of 16, W/16 nodes per block row, default 32x4)
  --cuda-math exact|fast CUDA kernels compiled exact (bit-identical to cpu_naive, the default) or with
                         fast math (fused multiply-add, approximate division and square root); fast
                         runs are stored as <backend>+fast
  --cuda-graph on|off    CUDA backends: replay each frame as one captured CUDA graph (default on) or
                         launch its passes one by one (stored as <backend>+nograph)
  --cuda-pdl on|off      CUDA backends: launch each kernel while the one before runs (programmatic
                         dependent launch, compute capability 9.0+; stored as <backend>+pdl) or after
                         it (default off); results are the same bit for bit
  --fuse K               cuda_fused: substeps per launch (default: up to 4, as many as the card's shared
                         memory holds for the integrator; a given K is stored as cuda_fused+kK)
  --slabs K              cuda_multi: cut the cloth into K row slabs, 2 <= 2K <= N (default: one per
                         GPU of --slab-gpus; stored as cuda_multi+slabsK)
  --slab-gpus G          cuda_multi: the GPUs the slabs spread over, consecutive slabs per GPU
                         (default: every visible GPU, at most K; stored as cuda_multi+gpusG)
  --halo-transport auto|copy|nccl
                         cuda_multi: how the halo rows move before every pass: NCCL (one rank per GPU,
                         so K == G), copies (cudaMemcpyAsync, any K and G), or auto: NCCL where each
                         slab has a GPU of its own, else copies
  --nccl-id-file FILE    cuda_multi: one process per GPU (e.g. an srun task per GPU), each holding the
                         slab of its rank (SLURM_PROCID of SLURM_NTASKS, or SPRINGBENCH_NCCL_RANK of
                         SPRINGBENCH_NCCL_RANKS); rank 0 hands NCCL's unique id to the others through
                         FILE, which every rank must be able to read; with FILE = env, through the
                         environment: NCCL_COMM_ID=<host>:<port> of rank 0, the same for every rank
  --gl-device D          EGL device: auto (NVIDIA if present, else llvmpipe), nvidia, llvmpipe, or an
                         index; auto and nvidia take the NVIDIA device of this process's CUDA
                         device 0 first (EGL_NV_device_cuda)
  --resolution WxH       offscreen framebuffer size (default 1024x1024)
  --workgroup N|WxH      gl_compute work group: N consecutive nodes (default 256), or a tile of W
                         columns by H rows of the grid, dispatched in 2-D
  --snapshot DIR         write a PNG of each run's final frame into DIR (made if missing); a picture
                         that cannot be written (a full disk) is left out, the run kept without
                         it and said so, and the sweep exits 1
  --snapshot-style points|mesh
                         points: the last frame as the renderer drew it (the default); mesh: the
                         final state drawn once more, untimed, as a lit triangle mesh with the
                         scenario's sphere and ground, so that the cloth's shape shows
  --final-states-max N   store final positions and velocities only for grids up to N (default: all)
  --compress L           deflate level 0-9 for the final states (default 0: none)
  --diagnostics-every K  energies, displacement and the divergence check every K frames (default: the scenario's)
  --shard K/N            run only the K-th (1..N) of N disjoint parts of the plan, balanced by
                         estimated cost (node-substeps x force evaluations); N shards with the same
                         options run every planned run once (the shard is recorded in /sweeps/<k>)
  --gpus N|all           run the plan's shards at once, one process per GPU, on N (or all) of the
                         CUDA devices this process sees (CUDA_VISIBLE_DEVICES applies): shard K is
                         run --shard K/N (fewer shards if the plan has fewer runs), held to GPU K by
                         CUDA_VISIBLE_DEVICES (--gl-device auto and nvidia then draw on it) and to
                         its own block of CPU cores, with every shard's progress on stderr. The
                         shards' files and logs go in a new folder beside --out (<out>.shards-<pid>),
                         then the shards are merged into --out, which must be a new file (as for
                         merge), and their files removed. A shard that fails or is killed is named
                         with its exit status and log; the others are merged into --out, its log
                         (and its file, where it holds a finished run) is kept, the command that
                         runs it into --out is printed, and the exit status is 1. SIGINT and
                         SIGTERM are passed on to the shards (exit 130, what finished is merged,
                         no other file is left); if this process dies, the shards get SIGTERM.
                         --gpus 1 is a plain run. Not with --shard. Test hook:
                         SPRINGBENCH_TEST_GPUS=G pretends that G GPUs are visible, without CUDA
  --quiet                no progress on stderr
  A backend option that a planned backend does not read (--threads for cpu_naive, --block for a
  CPU backend, --resolution with rendering off) is said once on stderr, and recorded with the
  run as ignored_options.

plan   The runs that run would make with the same options (--shard K/N: that shard's), one JSON
       object per line: the run's backend, integrator, N and every option that shapes it, and
       ignored_options where the backend ignores some. Nothing runs, nothing is written; what run
       would refuse before its first run (the output file, memory, the snapshot folder, the
       renderer) plan refuses too. stderr says the plan's digest and run count.

merge  OUT.h5 (a new file, never an existing one; written whole under a temporary name, then
       renamed) with every run and every sweep's provenance of the inputs: /sweeps/<k> renumbered
       in input order, each run's sweep attribute following its sweep. A run in two inputs is an
       error naming both files, unless the two are identical (then kept once). Inputs are only read.
       Room for OUT (at most the inputs' size) is made sure of first, on the disk and under the
       file-size limit; on any failure, and on SIGINT or SIGTERM (exit 130), the temporary file
       is removed and OUT not made.
  --shards N             the inputs are the N shards of one plan (run --shard K/N): every shard
                         must be there, complete and of the same plan, else the missing or
                         incomplete shards are named and nothing is written

agree  Every selected backend x integrator x grid against the float64 CPU model and against
       cpu_naive, frame by frame; fails (exit 1) when a backend leaves its bound, printing the
       backend, integrator, frame, node and both positions, and when the float64 reference itself
       diverges within the checked frames (nothing to check against). Bounds: docs/user-guide.md, "Agreement".
  --scenario, --backend, --integrator, --threads, --cpu-simd, --cpu-stream-stores, --cpu-schedule,
  --gl-device, --block,
  --cuda-math, --fuse as for run
  --grid N,...           grid sizes (default 32)
  --frames F             the checked horizon (default 50)
  --long-frames L        also run to frame L and report how the deviation grows (not checked)
  --margin M             bound = M x the deviation the float32 rounding model gives; finite, > 0
                         (default 10)
  --seeds S              runs of the rounding model (default 3)
  --out FILE.h5          per-frame deviations and bounds (a new file; scripts/plot_agreement.py draws them)

study  order: each integrator's error against a float64 RK4 reference at h = dt/256, for
       h = dt/1..dt/16, and the observed order. stability: the largest stable dt of each
       integrator by bisection. Both on the scenario's own run length.
  --scenario, --integrator, --threads, --frames, --warmup as for run
  --grid N,...           (default 16 for order, 32,128 for stability)
  --out DIR              write <kind>.csv and <kind>.md there (made if missing; either file
                         there already is an error: tables are never replaced)

Exit status: 0 when every run finished (ok or diverged), 1 when a run or a --gpus shard failed, a
snapshot could not be written or the output file had no room for a run (the runs before it are
kept), 2 for a usage error (found before anything is written), 130 when interrupted. Errors are
one line on stderr.
)";

// The command line as a POSIX shell reads it back.
std::string join_command_line(int argc, char** argv) {
  std::string out;
  for (int i = 0; i < argc; ++i) out += (i ? " " : "") + shell_quote(argv[i]);
  return out;
}

// The options one command takes: those with a value (--flag value or --flag=value) and switches.
struct OptionSpec {
  std::vector<std::string> valued, switches;
  bool positionals = false;  // words that are not options (merge's files) are allowed
};

// The backends' options (BackendOptions), which run, plan, agree and list read alike.
const std::vector<std::string> kBackendOptionFlags = {
    "--threads",   "--cpu-simd",       "--cpu-stream-stores", "--cpu-schedule", "--render-path",
    "--renderer",  "--block",          "--cuda-math",         "--fuse",         "--cuda-graph",
    "--cuda-pdl",  "--gl-device",      "--resolution",        "--workgroup",    "--slabs",
    "--slab-gpus", "--halo-transport", "--nccl-id-file"};

// The list options: given twice, which list was meant is unclear, so it is an error (as is a name
// given twice in one list). A later value of any other option replaces an earlier one.
const std::vector<std::string> kListFlags = {"--backend", "--integrator", "--grid"};

OptionSpec with_backend_options(std::vector<std::string> valued) {
  valued.insert(valued.end(), kBackendOptionFlags.begin(), kBackendOptionFlags.end());
  return {valued, {"--quiet", "--help"}};
}

OptionSpec options_of(const std::string& command) {
  if (command == "run" || command == "plan") {
    std::vector<std::string> valued = {
        "--scenario",       "--backend",          "--integrator",        "--grid",   "--frames",
        "--warmup",         "--substeps",         "--diagnostics-every", "--render", "--snapshot",
        "--snapshot-style", "--final-states-max", "--compress",          "--shard",  "--out"};
    if (command == "run") valued.push_back("--gpus");
    return with_backend_options(valued);
  }
  if (command == "agree")
    return with_backend_options({"--scenario", "--backend", "--integrator", "--grid", "--frames", "--long-frames",
                                 "--seeds", "--margin", "--out"});
  if (command == "list") {
    OptionSpec spec = with_backend_options({});
    spec.switches = {"--help"};
    return spec;
  }
  if (command == "study")
    return {{"--scenario", "--frames", "--warmup", "--grid", "--integrator", "--threads", "--out"},
            {"--quiet", "--help"}};
  if (command == "merge") return {{"--shards"}, {"--quiet", "--help"}, true};
  return {{}, {"--help"}};
}

// --flag value and --flag=value, in any order. Every word is checked against the command's
// options as it is read: an unknown option is named as such, never taken for a value.
class Args {
 public:
  Args(int argc, char** argv, int first, const std::string& command) {
    const OptionSpec spec = options_of(command);
    auto in = [](const std::vector<std::string>& names, const std::string& name) {
      return std::find(names.begin(), names.end(), name) != names.end();
    };
    for (int i = first; i < argc; ++i) {
      std::string a = argv[i];
      if (a == "-h") a = "--help";
      if (a.size() <= 2 || a.rfind("--", 0) != 0) {
        if (spec.positionals && (a.empty() || a[0] != '-')) {
          positionals_.push_back(a);
          continue;
        }
        usage_error("unexpected argument '" + a + "' (options start with --; see springbench " + command + " --help)");
      }
      auto eq = a.find('=');
      std::string flag = a.substr(0, eq);
      bool valued = in(spec.valued, flag);
      if (!valued && !in(spec.switches, flag))
        usage_error("unknown option " + flag + " for springbench " + command + " (see springbench --help)");
      if (!valued) {
        if (eq != std::string::npos) usage_error(flag + " is a switch and takes no value (got " + a + ")");
        items_.push_back({flag, ""});
      } else if (eq != std::string::npos) {
        items_.push_back({flag, a.substr(eq + 1)});
      } else {
        if (i + 1 >= argc) usage_error(flag + " needs a value");
        std::string value = argv[i + 1];
        if (value.rfind("--", 0) == 0)
          usage_error(flag + " needs a value (the next word, " + value +
                      ", is an option; for a value that starts "
                      "with --, write " +
                      flag + "=VALUE)");
        items_.push_back({flag, value});
        ++i;
      }
    }
  }
  // The value of a flag, if given: the last one given, except for a list option, which may be
  // given once.
  bool get(const std::string& flag, std::string& value) const {
    int found = 0;
    for (const auto& it : items_)
      if (it.flag == flag) {
        if (found++ && std::count(kListFlags.begin(), kListFlags.end(), flag))
          usage_error(flag + " is given twice (" + value + ", then " + it.value + "); give one list, e.g. " + flag +
                      " " + value + "," + it.value);
        value = it.value;
      }
    return found > 0;
  }
  bool has(const std::string& flag) const {
    std::string ignored;
    return get(flag, ignored);
  }
  const std::vector<std::string>& positionals() const { return positionals_; }

 private:
  struct Item {
    std::string flag, value;
  };
  std::vector<Item> items_;
  std::vector<std::string> positionals_;
};

void read_backend_options(Args& args, BackendOptions& o) {
  std::string v;
  if (args.get("--threads", v)) o.threads = static_cast<int>(parse_int("--threads", v, 1, kMaxThreads));
  if (args.get("--cpu-simd", v)) o.cpu_simd = parse_cpu_simd("--cpu-simd", v);
  if (args.get("--cpu-stream-stores", v)) o.cpu_stream_stores = parse_on_off("--cpu-stream-stores", v);
  if (args.get("--cpu-schedule", v)) o.cpu_schedule = parse_cpu_schedule("--cpu-schedule", v);
  if (args.get("--render-path", v)) {
    if (v != "interop" && v != "external" && v != "readback")
      usage_error("--render-path: '" + v + "' is not interop, external or readback");
    o.render_path = v;
  }
  if (args.get("--renderer", v)) {
    if (std::string why = renderer_name_problem(v); !why.empty()) usage_error(why);
    o.renderer = v;
  }
  if (o.renderer == "cuda" && args.has("--render-path"))
    usage_error("--render-path does not apply to --renderer cuda: its positions never leave CUDA");
  if (args.get("--block", v)) parse_shape("--block", v, o.block_x, o.block_y, 1, 1024);
  if (o.block_x * o.block_y > 1024) usage_error("--block: " + v + " has more than 1024 threads");
  if (args.get("--cuda-math", v)) {
    if (v != "exact" && v != "fast") usage_error("--cuda-math: '" + v + "' is not exact or fast");
    o.cuda_math = v;
  }
  if (args.get("--fuse", v)) o.fuse_substeps = static_cast<int>(parse_int("--fuse", v, 1, 64));
  if (args.get("--cuda-graph", v)) o.cuda_graph = parse_on_off("--cuda-graph", v);
  if (args.get("--cuda-pdl", v)) o.cuda_pdl = parse_on_off("--cuda-pdl", v);
  if (args.get("--gl-device", v)) o.gl_device = v;
  if (args.get("--resolution", v)) parse_shape("--resolution", v, o.resolution_x, o.resolution_y, 16, 16384);
  if (args.get("--workgroup", v)) o.gl_workgroup = parse_workgroup("--workgroup", v);
  if (args.get("--slabs", v)) o.slabs = static_cast<int>(parse_int("--slabs", v, 1, 16384));
  if (args.get("--slab-gpus", v)) o.slab_gpus = static_cast<int>(parse_int("--slab-gpus", v, 1, 1024));
  if (args.get("--halo-transport", v)) {
    if (v != "auto" && v != "copy" && v != "nccl")
      usage_error("--halo-transport: '" + v + "' is not auto, copy or nccl");
    o.halo_transport = v;
  }
  if (args.get("--nccl-id-file", v)) {
    if (v.empty()) usage_error("--nccl-id-file: an empty path");
    o.nccl_id_file = v;
  }
}

std::vector<Integrator> select_integrators(Args& args) {
  std::vector<Integrator> out;
  std::string v;
  if (!args.get("--integrator", v)) {
    for (const auto& i : all_integrators())
      if (i.in_default_sweep) out.push_back(i.id);
    return out;
  }
  for (const auto& name : split_list(v)) {
    if (name == "all") {
      for (const auto& i : all_integrators()) out.push_back(i.id);
      continue;
    }
    auto id = parse_integrator(name);
    if (!id) usage_error("unknown integrator '" + name + "' (known: " + integrator_names() + ", or all)");
    out.push_back(*id);
  }
  if (out.empty()) usage_error("--integrator: none given");
  for (size_t i = 0; i < out.size(); ++i)
    if (std::count(out.begin(), out.begin() + i, out[i]))
      usage_error(std::string("--integrator: ") + integrator_info(out[i]).name + " is given twice (" + v +
                  "); each integrator runs once");
  return out;
}

std::vector<int> select_grids(Args& args, const std::vector<int>& fallback) {
  std::string v;
  if (!args.get("--grid", v)) return fallback;
  std::vector<int> out;
  for (const auto& g : split_list(v)) {
    int n = static_cast<int>(parse_int("--grid", g, 4, 32768));
    if (std::count(out.begin(), out.end(), n))
      usage_error("--grid: " + std::to_string(n) + " is given twice (" + v + "); each size runs once");
    out.push_back(n);
  }
  if (out.empty()) usage_error("--grid: no sizes given");
  return out;
}

// A pinned or dragged node named by index must lie inside every planned grid.
void check_nodes_fit_every_grid(const Scenario& scenario, const std::vector<int>& grids) {
  for (int n : grids) check_nodes_fit(scenario, n);
}

// Named backends must exist and be available here; without --backend, every available backend
// of the default sweep, the others skipped with a message.
std::vector<const BackendEntry*> select_backends(Args& args, const BackendOptions& options,
                                                 std::vector<std::string>& notes) {
  std::string v;
  bool explicit_backends = args.get("--backend", v);
  std::vector<std::string> names;
  if (explicit_backends) {
    names = split_list(v);
    if (names.empty()) usage_error("--backend: none given");
  } else {
    for (const auto& e : backend_registry())
      if (e.in_default_sweep) names.push_back(e.name);
  }
  std::string known;
  for (const auto& e : backend_registry()) known += (known.empty() ? "" : ", ") + e.name;
  std::vector<const BackendEntry*> out;
  for (size_t i = 0; i < names.size(); ++i) {
    const std::string& name = names[i];
    const BackendEntry* e = find_backend(name);
    if (!e) usage_error("unknown backend '" + name + "' (known: " + known + ")");
    if (std::count(names.begin(), names.begin() + i, name))
      usage_error("--backend: " + name + " is given twice (" + v + "); each backend runs once");
    Availability a = probe_backend(*e, options);
    if (!a.available) {
      if (explicit_backends) usage_error("backend " + name + " is not available here: " + a.reason);
      notes.push_back("skipping " + name + ": " + a.reason);
      continue;
    }
    out.push_back(e);
  }
  return out;
}

int command_list(Args& args) {
  BackendOptions options;
  read_backend_options(args, options);
  // Columns as wide as the longest name; what several backends run on (one GL context, one CUDA
  // device) is printed once, under the backends that share it.
  size_t width = 0;
  for (const auto& e : backend_registry()) width = std::max(width, e.name.size());
  const int name_width = static_cast<int>(width), status_width = 13;
  const std::string indent(2 + width + 1 + status_width + 1, ' ');
  using Environment = std::map<std::string, std::string>;
  std::vector<std::pair<Environment, std::vector<std::string>>> shared;  // environment, its backends
  std::printf("backends:\n");
  for (const auto& e : backend_registry()) {
    Availability a = probe_backend(e, options);
    std::printf("  %-*s %-*s %s\n", name_width, e.name.c_str(), status_width, a.available ? "available" : "unavailable",
                e.description.c_str());
    Environment env = a.available && e.environment ? e.environment(options) : Environment{};
    // An availability line that names the device (GL's renderer, version and EGL device) would
    // repeat what the environment block says: it holds one of its longer values (a short one,
    // such as a thread count, may occur in it by chance).
    bool repeats = std::any_of(env.begin(), env.end(), [&](const auto& kv) {
      return kv.second.size() >= 12 && a.reason.find(kv.second) != std::string::npos;
    });
    std::printf("%s%s%s\n", indent.c_str(),
                a.available ? "" : "reason: ", repeats ? "runs on: the device listed below" : a.reason.c_str());
    if (env.empty()) continue;
    auto group = std::find_if(shared.begin(), shared.end(), [&](const auto& g) { return g.first == env; });
    if (group == shared.end()) group = shared.insert(shared.end(), {env, {}});
    group->second.push_back(e.name);
  }
  for (const auto& [env, names] : shared) {
    std::string who;
    for (const auto& n : names) who += (who.empty() ? "" : ", ") + n;
    size_t key_width = 0;
    for (const auto& kv : env) key_width = std::max(key_width, kv.first.size());
    std::printf("\nwhat %s run%s on:\n", who.c_str(), names.size() == 1 ? "s" : "");
    for (const auto& [k, val] : env) std::printf("  %-*s %s\n", static_cast<int>(key_width), k.c_str(), val.c_str());
  }
  std::printf("\nintegrators:\n");
  for (const auto& i : all_integrators())
    std::printf("  %-20s %s%s\n", i.name, i.description, i.in_default_sweep ? "" : " [not in default sweeps]");
  std::printf("\nscenarios (built in; --scenario also takes a JSON file):\n");
  for (const auto& s : builtin_scenarios()) std::printf("  %-12s %s\n", s.name.c_str(), s.description.c_str());
  return 0;
}

// The backend options given on the command line.
std::vector<std::string> given_backend_options(const Args& args) {
  std::vector<std::string> given;
  for (const auto& flag : kBackendOptionFlags)
    if (args.has(flag)) given.push_back(flag);
  return given;
}

// One note per given option that some planned backend ignores: "--threads does not apply to
// cpu_naive, gl_tf (ignored for their runs)".
void note_ignored_options(const std::vector<const BackendEntry*>& backends, const BackendOptions& options,
                          const std::vector<std::string>& given, std::vector<std::string>& notes) {
  for (const auto& flag : given) {
    std::string who;
    for (const BackendEntry* e : backends) {
      auto ignored = ignored_options(*e, options, given);
      if (std::count(ignored.begin(), ignored.end(), flag)) who += (who.empty() ? "" : ", ") + e->name;
    }
    if (!who.empty())
      notes.push_back(flag + " does not apply to " + who +
                      (options.render || (flag != "--renderer" && flag != "--resolution" && flag != "--render-path" &&
                                          flag != "--gl-device")
                           ? ""
                           : " with rendering off") +
                      " (ignored for those runs)");
  }
}

// --out, or sweep-<UTC time>.h5 in the current folder (results/ is the project's archive of
// published runs).
std::string out_path(const Args& args) {
  std::string v;
  if (args.get("--out", v)) return v;
  std::string now = utc_timestamp();  // YYYY-MM-DDTHH:MM:SSZ -> YYYYMMDDTHHMMSSZ
  now.erase(std::remove_if(now.begin(), now.end(), [](char c) { return c == '-' || c == ':'; }), now.end());
  return "sweep-" + now + ".h5";
}

// The options of run (and plan, which prints what run would do): one parser for both, so that
// a plan is exactly what the same options run.
SweepPlan read_sweep_plan(Args& args, const std::string& command_line) {
  SweepPlan plan;
  plan.command_line = command_line;
  std::string v;

  plan.scenario = load_scenario(args.get("--scenario", v) ? v : "paper");
  Scenario& sc = plan.scenario;
  if (args.get("--frames", v)) sc.frames = static_cast<int>(parse_int("--frames", v, 1, 100000000));
  if (args.get("--warmup", v)) sc.warmup = static_cast<int>(parse_int("--warmup", v, 0, 100000000));
  if (args.get("--substeps", v)) sc.substeps = static_cast<int>(parse_int("--substeps", v, 1, 100000));
  if (args.get("--diagnostics-every", v))
    sc.diagnostics_every = static_cast<int>(parse_int("--diagnostics-every", v, 1, 100000000));
  // Keep the stored scenario text in step with the overrides.
  sc.json = scenario_to_json(sc);

  read_backend_options(args, plan.options);

  plan.grids = select_grids(args, sc.grid_sizes);
  check_nodes_fit_every_grid(sc, plan.grids);
  plan.integrators = select_integrators(args);
  plan.backends = select_backends(args, plan.options, plan.notes);

  std::string render = "auto";
  if (args.get("--render", v)) {
    render = parse_on_off("--render", v) ? "on" : "off";
  }
  if (render == "auto") {
    // On when a renderer can be made here; otherwise off, and said so.
    try {
      BackendOptions probe = plan.options;
      create_renderer(probe);
      plan.options.render = true;
    } catch (const BackendError& e) {
      plan.options.render = false;
      plan.notes.push_back(std::string("rendering off: ") + e.what());
    }
  } else {
    plan.options.render = render == "on";
  }

  if (args.get("--snapshot", v)) {
    if (!plan.options.render && render == "off") usage_error("--snapshot needs rendering on");
    if (plan.options.render)
      plan.snapshot_dir = v;
    else
      plan.notes.push_back("no snapshots: rendering is off here");
  }
  if (args.get("--snapshot-style", v)) {
    if (v != "points" && v != "mesh") usage_error("--snapshot-style: '" + v + "' is not points or mesh");
    plan.snapshot_style = v;
  }
  if (args.get("--final-states-max", v))
    plan.final_states_max = static_cast<int>(parse_int("--final-states-max", v, 0, 1 << 30));
  if (args.get("--compress", v)) plan.deflate_level = static_cast<int>(parse_int("--compress", v, 0, 9));
  plan.quiet = args.has("--quiet");
  if (args.get("--shard", v)) parse_shard("--shard", v, plan.shard_index, plan.shard_count);

  plan.out_path = out_path(args);
  plan.given_options = given_backend_options(args);
  note_ignored_options(plan.backends, plan.options, plan.given_options, plan.notes);
  return plan;
}

// run --gpus N (N > 1): the sweep's shards at once, one process per GPU. The shards get the
// options as given (words 2.. of argv), less --gpus and --out.
int command_run_on_gpus(const Args& args, std::vector<std::string> devices, int argc, char** argv,
                        const std::string& command_line) {
  GpuSweep sweep;
  sweep.devices = std::move(devices);
  sweep.program = argv[0];
  for (int i = 2; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--gpus" || a == "--out") {
      ++i;  // and its value (Args has checked that there is one)
      continue;
    }
    if (a.rfind("--gpus=", 0) == 0 || a.rfind("--out=", 0) == 0) continue;
    sweep.run_args.push_back(a);
  }
  sweep.backend_given = args.has("--backend");
  sweep.render_given = args.has("--render");
  sweep.out_path = out_path(args);
  sweep.quiet = args.has("--quiet");
  sweep.command_line = command_line;
  return run_gpu_sweep(sweep);
}

int command_run(Args& args, int argc, char** argv, const std::string& command_line) {
  std::string v;
  if (args.get("--gpus", v)) {
    if (args.has("--shard"))
      usage_error("--gpus and --shard together: --gpus runs every shard of the plan, one per GPU; give one of them");
    std::vector<std::string> devices = select_gpus(v);
    // One GPU: a plain run, on the first device this process sees.
    if (devices.size() > 1) return command_run_on_gpus(args, std::move(devices), argc, argv, command_line);
  }
  SweepPlan plan = read_sweep_plan(args, command_line);
  SweepResult result = run_sweep(plan);
  print_summary_table(result, plan.out_path);
  if (result.interrupted) return 130;
  for (const auto& r : result.runs)
    if (r.status == "failed" || !r.snapshot_error.empty()) return 1;
  return 0;
}

// The plan (or one shard of it) as JSON lines on stdout; nothing runs and nothing is written.
int command_plan(Args& args, const std::string& command_line) {
  SweepPlan plan = read_sweep_plan(args, command_line);
  std::vector<PlannedRun> runs = plan_runs(plan);
  // What run would refuse before writing anything (the output file, memory, the snapshot
  // folder, the renderer), checked without writing.
  check_sweep(plan, plan.shard_count > 0 ? shard_runs(runs, plan.shard_index, plan.shard_count) : runs);
  std::string shard;
  std::vector<int> owner;  // empty: every run is shown
  if (plan.shard_count > 0) {
    shard = std::to_string(plan.shard_index) + "/" + std::to_string(plan.shard_count);
    owner = shard_owners(runs, plan.shard_count);
  }
  for (size_t i = 0; i < runs.size(); ++i)
    if (owner.empty() || owner[i] == plan.shard_index) std::printf("%s\n", plan_run_json(plan, runs[i], i + 1).c_str());
  if (!plan.quiet) {
    for (const auto& note : plan.notes) std::fprintf(stderr, "springbench: %s\n", note.c_str());
    std::fprintf(stderr, "springbench: plan %s: %zu runs%s\n", plan_digest(plan, runs).c_str(), runs.size(),
                 shard.empty() ? "" : (", shown: shard " + shard).c_str());
  }
  return 0;
}

int command_merge(Args& args, const std::string& command_line) {
  MergePlan plan;
  plan.command_line = command_line;
  std::string v;
  if (args.get("--shards", v)) plan.expect_shards = static_cast<int>(parse_int("--shards", v, 1, 1000000));
  plan.quiet = args.has("--quiet");
  const std::vector<std::string>& positional = args.positionals();
  if (positional.size() < 2)
    usage_error("merge needs an output and at least one input: springbench merge OUT.h5 IN.h5 ...");
  plan.out_path = positional[0];
  plan.inputs.assign(positional.begin() + 1, positional.end());
  return run_merge(plan);
}

int command_agree(Args& args, const std::string& command_line) {
  AgreePlan plan;
  plan.command_line = command_line;
  std::string v;
  plan.scenario = load_scenario(args.get("--scenario", v) ? v : "paper");
  read_backend_options(args, plan.options);
  plan.options.render = false;
  plan.grids = select_grids(args, {32});
  check_nodes_fit_every_grid(plan.scenario, plan.grids);
  plan.integrators = select_integrators(args);
  std::vector<std::string> notes;
  plan.backends = select_backends(args, plan.options, notes);
  if (args.get("--frames", v)) plan.frames = static_cast<int>(parse_int("--frames", v, 1, 100000000));
  if (args.get("--long-frames", v)) plan.long_frames = static_cast<int>(parse_int("--long-frames", v, 0, 100000000));
  if (args.get("--seeds", v)) plan.seeds = static_cast<int>(parse_int("--seeds", v, 1, 100));
  if (args.get("--margin", v)) {
    char* end = nullptr;
    errno = 0;
    plan.margin = std::strtod(v.c_str(), &end);
    // A bound of infinitely many times the rounding model's deviation would be a check that cannot fail.
    if (v.empty() || *end || errno == ERANGE || !std::isfinite(plan.margin) || !(plan.margin > 0))
      usage_error("--margin: '" + v + "' is not a finite positive number");
  }
  if (args.get("--out", v)) plan.out_path = v;
  plan.quiet = args.has("--quiet");
  if (plan.backends.empty()) usage_error("nothing to compare: no available backend was selected");
  // Said once every check has passed, so that an error stays one line.
  note_ignored_options(plan.backends, plan.options, given_backend_options(args), notes);
  for (const auto& note : notes) std::fprintf(stderr, "springbench: %s\n", note.c_str());
  return run_agree(plan);
}

int command_study(int argc, char** argv, const std::string& command_line) {
  if (argc < 3) usage_error("study needs a kind: springbench study order|stability [options]");
  if (!std::strcmp(argv[2], "--help") || !std::strcmp(argv[2], "-h")) {
    std::fputs(kHelp, stdout);
    return 0;
  }
  if (std::strcmp(argv[2], "order") && std::strcmp(argv[2], "stability"))
    usage_error(std::string("unknown study '") + argv[2] + "' (known: order, stability)");
  StudyPlan plan;
  plan.kind = argv[2];
  plan.command_line = command_line;
  Args args(argc, argv, 3, "study");
  std::string v;
  plan.scenario = load_scenario(args.get("--scenario", v) ? v : "paper");
  if (args.get("--frames", v)) plan.scenario.frames = static_cast<int>(parse_int("--frames", v, 1, 100000000));
  if (args.get("--warmup", v)) plan.scenario.warmup = static_cast<int>(parse_int("--warmup", v, 0, 100000000));
  plan.grids = select_grids(args, plan.kind == "order" ? std::vector<int>{16} : std::vector<int>{32, 128});
  check_nodes_fit_every_grid(plan.scenario, plan.grids);
  plan.integrators = select_integrators(args);
  if (args.get("--threads", v)) plan.threads = static_cast<int>(parse_int("--threads", v, 1, kMaxThreads));
  if (args.get("--out", v)) plan.out_dir = v;
  plan.quiet = args.has("--quiet");
  return run_study(plan);
}

}  // namespace
}  // namespace sb

int main(int argc, char** argv) {
  using namespace sb;
  // A write past the file-size limit (ulimit -f) then fails with EFBIG, which is reported,
  // instead of killing the process half-way through the write.
  std::signal(SIGXFSZ, SIG_IGN);
  std::string command_line = join_command_line(argc, argv);
  try {
    if (argc < 2 || !std::strcmp(argv[1], "--help") || !std::strcmp(argv[1], "-h") || !std::strcmp(argv[1], "help")) {
      std::fputs(kHelp, stdout);
      return argc < 2 ? 2 : 0;
    }
    if (!std::strcmp(argv[1], "--version")) {
      std::fputs(version_line("springbench").c_str(), stdout);
      return 0;
    }
    std::string command = argv[1];
    const std::vector<std::string> commands = {"list", "run", "plan", "merge", "agree", "study"};
    if (!std::count(commands.begin(), commands.end(), command))
      throw UsageError("unknown command '" + command +
                       "' (list, run, plan, merge, agree, study; see springbench --help)");
    // OpenMP reads OMP_NUM_THREADS when it first starts a team; merge starts none.
    if (command != "merge") check_omp_num_threads_environment();
    if (command == "study") return command_study(argc, argv, command_line);
    Args args(argc, argv, 2, command);
    if (args.has("--help")) {
      std::fputs(kHelp, stdout);
      return 0;
    }
    if (command == "list") return command_list(args);
    if (command == "run") return command_run(args, argc, argv, command_line);
    if (command == "plan") return command_plan(args, command_line);
    if (command == "merge") return command_merge(args, command_line);
    return command_agree(args, command_line);
  } catch (const UsageError& e) {
    std::fprintf(stderr, "springbench: error: %s\n", e.what());
    return 2;
  } catch (const ScenarioError& e) {
    std::fprintf(stderr, "springbench: error: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "springbench: error: %s\n", e.what());
    return 1;
  }
}
