// The GL context and its failures: no GL at all, a device that is not there, a shader that does
// not compile, a GL error. Each must be a clear one-line reason, never a crash.
#include <gtest/gtest.h>

#include <string>

#include "gl_backend_checks.hpp"

#if SPRINGBENCH_HAVE_GL
#include "backends/gl_common/gl_context.hpp"
#include "backends/gl_common/gl_util.hpp"
#endif

namespace {

// Hides every EGL vendor library from glvnd: the machine then has no GL at all.
const std::string kNoEgl = "__EGL_VENDOR_LIBRARY_FILENAMES=/nonexistent.json ";

std::string line_with(const std::string& text, const std::string& needle, size_t after = 0) {
  size_t at = text.find(needle, after);
  if (at == std::string::npos) return "";
  size_t start = text.rfind('\n', at);
  size_t end = text.find('\n', at);
  return text.substr(start == std::string::npos ? 0 : start + 1, end == std::string::npos ? end : end - start - 1);
}

TEST(GlUnavailable, ListSaysSoWithTheReason) {
  auto r = sbtest::run_command(kNoEgl + sbtest::springbench() + " list");
  ASSERT_EQ(r.status, 0) << r.output;
  std::string entry = line_with(r.output, "  gl_tf ");
  EXPECT_NE(entry.find("unavailable"), std::string::npos) << r.output;
  // The reason is on the next line.
  size_t at = r.output.find(entry);
  std::string reason = line_with(r.output, "reason:", at);
  EXPECT_NE(reason.find("reason: "), std::string::npos) << r.output;
#if SPRINGBENCH_HAVE_GL
  EXPECT_NE(reason.find("EGL"), std::string::npos) << reason;
#endif
}

TEST(GlUnavailable, RunningGlTfExitsWithAUsageErrorAndTheReasonInOneLine) {
  std::string dir = sbtest::temp_dir();
  auto r = sbtest::run_command(kNoEgl + sbtest::springbench() + " run --quiet --backend gl_tf --grid 16 --out " + dir +
                               "/x.h5");
  EXPECT_EQ(r.status, 2) << r.output;
  std::string expected = "springbench: error: backend gl_tf is not available here: ";
  EXPECT_EQ(r.output.rfind(expected, 0), 0u) << r.output;
  EXPECT_GT(r.output.size(), expected.size() + 10) << r.output;
  EXPECT_EQ(r.output.find('\n'), r.output.size() - 1) << "not one line: " << r.output;
}

TEST(GlUnavailable, CpuRunsGoOnWithRenderingOff) {
  std::string dir = sbtest::temp_dir();
  auto r = sbtest::run_command(kNoEgl + sbtest::springbench() +
                               " run --quiet --backend cpu_naive --integrator verlet --grid 16 --frames 2 --warmup 0 "
                               "--out " +
                               dir + "/x.h5");
  EXPECT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("rendering off: "), std::string::npos) << r.output;
  // Asking for rendering without GL is a usage error with the reason, not a crash.
  auto on = sbtest::run_command(kNoEgl + sbtest::springbench() +
                                " run --quiet --render on --backend cpu_naive --integrator verlet --grid 16 --frames 2 "
                                "--warmup 0 --out " +
                                dir + "/y.h5");
  EXPECT_EQ(on.status, 2) << on.output;
  EXPECT_NE(on.output.find("--render off"), std::string::npos) << on.output;
}

#if SPRINGBENCH_HAVE_GL

using sbtest::gl_unavailable;

TEST(GlDevice, ADeviceThatIsNotThereIsUnavailableWithTheDeviceList) {
  for (const char* choice : {"99", "no-such-device"}) {
    auto r = sbtest::run_command(sbtest::springbench() + " list --gl-device " + choice);
    ASSERT_EQ(r.status, 0) << r.output;
    std::string entry = line_with(r.output, "  gl_tf ");
    EXPECT_NE(entry.find("unavailable"), std::string::npos) << r.output;
    std::string reason = line_with(r.output, "reason:", r.output.find(entry));
    if (gl_unavailable().empty()) {
      // With a device list to show, the reason names the choice and lists the devices.
      EXPECT_NE(reason.find(choice), std::string::npos) << reason;
      EXPECT_NE(reason.find("device 0"), std::string::npos) << reason;
    }
  }
}

TEST(GlDevice, AutoPicksNvidiaElseTheSoftwareDevice) {
  SKIP_WITHOUT_GL();
  std::string why;
  std::vector<sb::EglDeviceInfo> devices = sb::enumerate_egl_devices(why);
  ASSERT_FALSE(devices.empty()) << why;
  bool has_nvidia = false, has_software = false;
  for (const auto& d : devices) {
    has_nvidia |= d.nvidia;
    has_software |= d.software;
  }
  const sb::GlContext& c = sb::GlContext::acquire("auto");
  if (has_nvidia) {
    EXPECT_TRUE(c.device().nvidia) << c.summary();
  } else if (has_software) {
    EXPECT_TRUE(c.device().software) << c.summary();
  }
  EXPECT_GE(c.major_version(), 4);
  // The same device by index, once made, is the same context.
  EXPECT_EQ(&sb::GlContext::acquire(std::to_string(c.device().index)), &c);
}

#if SPRINGBENCH_HAVE_GL
// EGL lists every GPU, in its own order, whatever CUDA_VISIBLE_DEVICES says. auto and nvidia take
// the NVIDIA device that is this process's CUDA device 0 first, so that a process held to one GPU
// (run --gpus gives each shard one) draws on that GPU, where its CUDA backends run.
TEST(GlDevice, AutoAndNvidiaTakeTheDeviceOfCudaDevice0First) {
  auto device = [](int index, bool nvidia, int cuda) {
    sb::EglDeviceInfo d;
    d.index = index;
    d.nvidia = nvidia;
    d.software = !nvidia;
    d.cuda_device = cuda;
    return d;
  };
  std::string why;
  // Held to the third GPU: CUDA sees it alone, as device 0, and the others not at all.
  std::vector<sb::EglDeviceInfo> held = {device(0, true, -1), device(1, true, -1), device(2, true, 0),
                                         device(3, false, -1)};
  EXPECT_EQ(sb::egl_device_candidates(held, "auto", why), (std::vector<int>{2, 0, 1, 3}));
  EXPECT_EQ(sb::egl_device_candidates(held, "nvidia", why), (std::vector<int>{2, 0, 1}));
  // Every GPU visible, EGL's order not CUDA's.
  std::vector<sb::EglDeviceInfo> all = {device(0, true, 1), device(1, true, 0), device(2, false, -1)};
  EXPECT_EQ(sb::egl_device_candidates(all, "auto", why), (std::vector<int>{1, 0, 2}));
  // No CUDA device known (a driver without EGL_NV_device_cuda): EGL's order.
  std::vector<sb::EglDeviceInfo> unknown = {device(0, true, -1), device(1, true, -1), device(2, false, -1)};
  EXPECT_EQ(sb::egl_device_candidates(unknown, "auto", why), (std::vector<int>{0, 1, 2}));
  // A device named by the user is the one taken.
  EXPECT_EQ(sb::egl_device_candidates(held, "llvmpipe", why), (std::vector<int>{3}));
  EXPECT_EQ(sb::egl_device_candidates(held, "1", why), (std::vector<int>{1}));
  EXPECT_TRUE(sb::egl_device_candidates(held, "7", why).empty());
  EXPECT_NE(why.find("no EGL device 7 (EGL devices: device 0 (NVIDIA)"), std::string::npos) << why;
  EXPECT_NE(why.find("device 2 (NVIDIA, CUDA device 0)"), std::string::npos) << why;
}
#endif

TEST(GlShaders, ACompileFailureNamesTheShaderAndGivesTheDriversLog) {
  SKIP_WITHOUT_GL();
  sb::GlContext::acquire("auto");
  try {
    sb::compile_shader(GL_VERTEX_SHADER, "broken_on_purpose.vert",
                       "#version 400 core\nvoid main() { gl_Position = no_such_variable; }\n");
    FAIL() << "the broken shader compiled";
  } catch (const sb::BackendError& e) {
    std::string m = e.what();
    EXPECT_NE(m.find("broken_on_purpose.vert"), std::string::npos) << m;
    EXPECT_NE(m.find("failed to compile"), std::string::npos) << m;
    EXPECT_NE(m.find("no_such_variable"), std::string::npos) << "the driver's log is missing: " << m;
    EXPECT_EQ(m.find('\n'), std::string::npos) << "not one line: " << m;
  }
}

TEST(GlShaders, AnAssembledShaderNamesItsFilesAndAMissingFileIsAnError) {
  SKIP_WITHOUT_GL();
  sb::GlContext::acquire("auto");
  // update_pass.glsl + tf_update.vert without physics.glsl: the calls to the physics functions
  // fail to compile.
  try {
    sb::compile_shader_files(GL_VERTEX_SHADER, {"update_pass.glsl", "tf_update.vert"}, "#define PASS_EXPLICIT_EULER\n");
    FAIL() << "the update pass compiled without physics.glsl";
  } catch (const sb::BackendError& e) {
    std::string m = e.what();
    EXPECT_NE(m.find("tf_update.vert"), std::string::npos) << m;
    EXPECT_NE(m.find("PASS_EXPLICIT_EULER"), std::string::npos) << m;
    EXPECT_NE(m.find("explicit_euler_node"), std::string::npos) << m;
  }
  EXPECT_THROW(sb::compile_shader_files(GL_VERTEX_SHADER, {"no_such_file.vert"}), sb::BackendError);
  // Every embedded shader the backends use compiles.
  GLuint points = sb::compile_shader_files(GL_VERTEX_SHADER, {"point_colour.glsl", "points.vert"});
  EXPECT_NE(points, 0u);
  glDeleteShader(points);
}

TEST(GlErrors, AGlErrorFailsWithItsName) {
  SKIP_WITHOUT_GL();
  sb::GlContext::acquire("auto");
  sb::check_gl("a clean start");
  glEnable(0x7fff);  // not a capability: GL_INVALID_ENUM
  try {
    sb::check_gl("enabling nothing");
    FAIL() << "no error";
  } catch (const sb::BackendError& e) {
    EXPECT_EQ(std::string(e.what()), "GL error GL_INVALID_ENUM after enabling nothing");
  }
  sb::check_gl("the error was taken");  // does not throw again
}

#endif

}  // namespace
