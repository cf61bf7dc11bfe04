// The process's one headless OpenGL context: EGL's device platform (no window system, no
// surface), shared by the renderer and every GL backend so that they can use each other's buffers.
//
// --gl-device picks the EGL device: "auto" (an NVIDIA device if there is one, else Mesa's
// software device, llvmpipe), "nvidia", "llvmpipe" (or "software"), or a device index as
// `springbench list` shows them. Of several NVIDIA devices, "auto" and "nvidia" take the one on
// this process's CUDA device 0 first (EGL_NV_device_cuda), so that a process held to one GPU by
// CUDA_VISIBLE_DEVICES draws on that GPU: EGL lists every GPU whatever CUDA_VISIBLE_DEVICES says.
// GLEW loads the entry points.
#pragma once

#include <GL/glew.h>

#include <map>
#include <string>
#include <vector>

#include "core/backend.hpp"

namespace sb {

// One EGL device as eglQueryDevicesEXT lists it.
struct EglDeviceInfo {
  int index = 0;
  std::string extensions;        // the device's extension string
  std::string vendor;            // EGL_VENDOR through EGL_EXT_device_query_name, where the driver has it
  std::string renderer;          // EGL_RENDERER_EXT, likewise
  std::string drm_file;          // EGL_DRM_DEVICE_FILE_EXT or the render node, where known
  bool nvidia = false;           // NVIDIA's own EGL driver (EGL_NV_device_cuda, or vendor "NVIDIA")
  bool software = false;         // Mesa's software rasteriser (EGL_MESA_device_software): llvmpipe
  int cuda_device = -1;          // the CUDA device it is in this process (EGL_CUDA_DEVICE_NV); -1: none
  std::string describe() const;  // "device 1 (NVIDIA, /dev/dri/card1, CUDA device 0)"
};

// Every EGL device, or an empty list with `why_none` saying why (no device platform, no vendor).
std::vector<EglDeviceInfo> enumerate_egl_devices(std::string& why_none);

// The indices of `devices` that --gl-device `choice` accepts, in the order to try them; empty,
// with `why`, when none does.
std::vector<int> egl_device_candidates(const std::vector<EglDeviceInfo>& devices, const std::string& choice,
                                       std::string& why);

class GlContext {
 public:
  // The context on the device `choice` names, current on this thread. Made on first use and kept
  // for the life of the process. Throws BackendError with the reason when there is none; a
  // process holds one context, so a later call whose choice names another device throws too.
  static GlContext& acquire(const std::string& choice);
  // Whether acquire(choice) succeeds, with the reason or what it runs on. Never throws.
  static Availability probe(const std::string& choice);

  const std::string& vendor() const { return vendor_; }      // GL_VENDOR
  const std::string& renderer() const { return renderer_; }  // GL_RENDERER
  const std::string& version() const { return version_; }    // GL_VERSION
  const EglDeviceInfo& device() const { return device_; }
  int major_version() const { return major_; }
  int minor_version() const { return minor_; }
  bool has_extension(const std::string& name) const;
  // gl_vendor, gl_renderer, gl_version and egl_device: for `list`, sweep and run attributes.
  std::map<std::string, std::string> environment() const;
  // One line: "llvmpipe (LLVM 15.0.6, 256 bits), OpenGL 4.5 (Core Profile) Mesa 22.3.6, EGL device 0 (software)".
  std::string summary() const;

  GlContext(const GlContext&) = delete;
  GlContext& operator=(const GlContext&) = delete;

 private:
  GlContext() = default;
  void make_current() const;

  void* display_ = nullptr;  // EGLDisplay
  void* context_ = nullptr;  // EGLContext
  void* surface_ = nullptr;  // EGLSurface: EGL_NO_SURFACE where surfaceless contexts are supported
  EglDeviceInfo device_;
  std::string vendor_, renderer_, version_;
  std::vector<std::string> extensions_;
  int major_ = 0, minor_ = 0;

  friend struct GlContextFactory;
};

// A GL entry point that must be non-null after GLEW's init, by name (see require_gl_functions).
struct NamedGlFunction {
  const char* name;
  const void* address;
};
#define SB_GL_FUNCTION(f) \
  ::sb::NamedGlFunction { #f, reinterpret_cast < const void*>(f) }
// Throws BackendError naming every function in `functions` that GLEW left null (`who` says who needs them).
void require_gl_functions(const std::string& who, const std::vector<NamedGlFunction>& functions);

}  // namespace sb
