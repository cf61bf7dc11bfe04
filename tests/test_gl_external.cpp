// GL's side of --render-path external, on whatever GL and Vulkan run here (llvmpipe and lavapipe
// in CI): the check of what the context lacks, and memory that Vulkan allocates and exports as an
// opaque fd, imported as a GL buffer's storage, drawn by both renderers exactly as the same
// positions uploaded. The semaphores and the CUDA side need an NVIDIA GPU:
// CudaGpu.ExternalPathDrawsTheSameImageAsInterop (tests/test_cuda_gpu.cpp).
#include <gtest/gtest.h>

#include <cstring>
#include <string>
#include <vector>

#include "gl_backend_checks.hpp"

#if SPRINGBENCH_HAVE_GL
#include "backends/gl_common/gl_context.hpp"
#include "backends/gl_common/gl_external.hpp"
#include "backends/gl_common/gl_renderer.hpp"
#include "rgb_images.hpp"
#if SB_VULKAN_EXPORT
#include "backends/gl_common/vulkan_export.hpp"
#endif

namespace {

// The check names exactly the extensions the context lacks.
TEST(GlExternal, TheCheckNamesEveryMissingExtension) {
  SKIP_WITHOUT_GL();
  const sb::GlContext& context = sb::GlContext::acquire("auto");
  const std::string why = sb::gl_external_memory_problem(context);
  bool all = true;
  for (const char* e : {"GL_EXT_memory_object", "GL_EXT_memory_object_fd", "GL_EXT_semaphore", "GL_EXT_semaphore_fd"}) {
    SCOPED_TRACE(e);
    // "GL_EXT_semaphore" is a prefix of "GL_EXT_semaphore_fd": look for it with what follows it.
    const bool named =
        why.find(std::string(e) + ",") != std::string::npos ||
        (why.size() >= std::strlen(e) && why.compare(why.size() - std::strlen(e), std::string::npos, e) == 0);
    EXPECT_EQ(named, !context.has_extension(e)) << why;
    all = all && context.has_extension(e);
  }
  if (all) {
    EXPECT_EQ(why.find("lacks"), std::string::npos) << why;
  }
  std::printf("[ external ] %s: %s\n", context.renderer().c_str(),
              why.empty() ? "has what the path needs" : why.c_str());
}

#if SB_VULKAN_EXPORT
// The grid's positions written by the host into Vulkan's memory, read by GL through the imported
// storage: both renderers draw what they draw from the same positions uploaded.
TEST(GlExternal, MemoryExportedByVulkanIsDrawnAsTheSamePositionsUploaded) {
  SKIP_WITHOUT_GL();
  const sb::GlContext& context = sb::GlContext::acquire("auto");
  for (const char* e : {"GL_EXT_memory_object", "GL_EXT_memory_object_fd"})
    if (!context.has_extension(e)) GTEST_SKIP() << context.renderer() << " lacks " << e;
  std::unique_ptr<sb::VulkanExporter> exporter;
  try {
    exporter = std::make_unique<sb::VulkanExporter>(sb::gl_device_uuid(), sb::gl_driver_uuid(), false);
  } catch (const sb::BackendError& e) {
    GTEST_SKIP() << "no Vulkan device to export memory from: " << e.what();
  }
  const int n = 48;
  sb::RunSetup setup(sbtest::builtin("paper"), n, sb::Integrator::ExplicitEuler);
  // The initial layout with a bump, so that the picture has more than one colour.
  std::vector<float> xyzw(4 * n * n);
  const sb::HostState& s0 = setup.initial_state();
  for (int i = 0; i < n * n; ++i) {
    xyzw[4 * i + 0] = float(s0.x[i].x);
    xyzw[4 * i + 1] = float(s0.x[i].y - 0.5 * std::exp(-double((i % n - n / 2) * (i % n - n / 2)) / 40.0));
    xyzw[4 * i + 2] = float(s0.x[i].z);
    xyzw[4 * i + 3] = float(s0.w[i]);
  }
  const size_t bytes = xyzw.size() * sizeof(float);
  const size_t allocation = exporter->allocate_memory(bytes);
  ASSERT_GE(allocation, bytes);
  if (!exporter->write_from_host(xyzw.data(), bytes))
    GTEST_SKIP() << "the Vulkan device " << exporter->device_name() << " has no host-visible memory to fill";
  sb::GlImportedBuffer imported(exporter->memory_fd(), allocation, bytes, exporter->dedicated());
  for (const char* kind : {"points", "compute"}) {
    SCOPED_TRACE(kind);
    sb::BackendOptions o;
    o.renderer = kind;
    o.resolution_x = o.resolution_y = 256;
    sb::GlRenderer renderer(o);
    renderer.begin_run(setup);
    renderer.draw_host_positions(xyzw.data(), n);
    const std::vector<unsigned char> uploaded = renderer.read_rgb();
    renderer.draw_gl_buffer(imported.buffer(), n, 16);
    const std::vector<unsigned char> shared = renderer.read_rgb();
    renderer.release_gl_buffer(imported.buffer());
    EXPECT_GT(sbtest::drawn_pixels(uploaded), 500u);
    EXPECT_TRUE(uploaded == shared) << "the imported memory is not drawn as the uploaded positions";
  }
}
#endif

}  // namespace

#else

TEST(GlExternal, NotBuilt) { GTEST_SKIP() << "built without GL (CMake found no EGL, OpenGL or GLEW)"; }

#endif
