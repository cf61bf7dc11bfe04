#include "gl_context.hpp"

#include <EGL/egl.h>
#include <EGL/eglext.h>

#include <cctype>
#include <memory>
#include <sstream>

namespace sb {

namespace {

// The core-profile version asked for first; drivers give the newest compatible one anyway, but
// some refuse a newer request, so it steps down to 4.0 (what the shaders' "#version 400" needs).
constexpr int kMajor = 4;
constexpr int kNewestMinor = 6;

std::string egl_error_name(EGLint e) {
  switch (e) {
    case EGL_SUCCESS: return "EGL_SUCCESS";
    case EGL_NOT_INITIALIZED: return "EGL_NOT_INITIALIZED";
    case EGL_BAD_ACCESS: return "EGL_BAD_ACCESS";
    case EGL_BAD_ALLOC: return "EGL_BAD_ALLOC";
    case EGL_BAD_ATTRIBUTE: return "EGL_BAD_ATTRIBUTE";
    case EGL_BAD_CONFIG: return "EGL_BAD_CONFIG";
    case EGL_BAD_CONTEXT: return "EGL_BAD_CONTEXT";
    case EGL_BAD_CURRENT_SURFACE: return "EGL_BAD_CURRENT_SURFACE";
    case EGL_BAD_DISPLAY: return "EGL_BAD_DISPLAY";
    case EGL_BAD_MATCH: return "EGL_BAD_MATCH";
    case EGL_BAD_NATIVE_PIXMAP: return "EGL_BAD_NATIVE_PIXMAP";
    case EGL_BAD_NATIVE_WINDOW: return "EGL_BAD_NATIVE_WINDOW";
    case EGL_BAD_PARAMETER: return "EGL_BAD_PARAMETER";
    case EGL_BAD_SURFACE: return "EGL_BAD_SURFACE";
    case EGL_CONTEXT_LOST: return "EGL_CONTEXT_LOST";
    default: {
      std::ostringstream s;
      s << "EGL error 0x" << std::hex << e;
      return s.str();
    }
  }
}
std::string last_egl_error() { return egl_error_name(eglGetError()); }

bool has_word(const char* list, const char* word) {
  if (!list) return false;
  std::istringstream in(list);
  std::string w;
  while (in >> w)
    if (w == word) return true;
  return false;
}

std::string safe(const char* s) { return s ? s : ""; }

struct DeviceList {
  std::vector<EglDeviceInfo> info;
  std::vector<EGLDeviceEXT> handles;
  std::string why_none;
};

// Enumerated once: the list does not change while the process runs.
const DeviceList& devices() {
  static const DeviceList list = [] {
    DeviceList out;
    const char* client = eglQueryString(EGL_NO_DISPLAY, EGL_EXTENSIONS);
    if (!client) {
      out.why_none = "EGL gives no client extensions (" + last_egl_error() + "): no EGL vendor library?";
      return out;
    }
    auto query_devices = reinterpret_cast<PFNEGLQUERYDEVICESEXTPROC>(eglGetProcAddress("eglQueryDevicesEXT"));
    auto query_string = reinterpret_cast<PFNEGLQUERYDEVICESTRINGEXTPROC>(eglGetProcAddress("eglQueryDeviceStringEXT"));
    auto query_attrib = reinterpret_cast<PFNEGLQUERYDEVICEATTRIBEXTPROC>(eglGetProcAddress("eglQueryDeviceAttribEXT"));
    // EGL_EXT_device_base is enumeration + query in one name (some drivers list only that one);
    // and where the entry points exist, they are tried even if the string leaves them out.
    bool enumeration = has_word(client, "EGL_EXT_device_enumeration") || has_word(client, "EGL_EXT_device_base");
    for (const char* need : {"EGL_EXT_device_enumeration", "EGL_EXT_platform_device"}) {
      bool listed = std::string(need) == "EGL_EXT_device_enumeration" ? enumeration : has_word(client, need);
      if (!listed && !(query_devices && query_string)) {
        out.why_none = std::string("EGL lacks ") + need +
                       ": no EGL vendor library (NVIDIA's or Mesa's) with the device platform was found (client "
                       "extensions: " +
                       client + ")";
        return out;
      }
    }
    if (!query_devices || !query_string) {
      out.why_none = "EGL lacks eglQueryDevicesEXT or eglQueryDeviceStringEXT";
      return out;
    }
    EGLint count = 0;
    if (!query_devices(0, nullptr, &count) || count <= 0) {
      out.why_none = "EGL found no device (eglQueryDevicesEXT: " + std::to_string(count) + " devices, " +
                     last_egl_error() + "): no GPU driver's or Mesa's EGL vendor library is installed or visible";
      return out;
    }
    out.handles.resize(count);
    if (!query_devices(count, out.handles.data(), &count)) {
      out.why_none = "eglQueryDevicesEXT failed: " + last_egl_error();
      out.handles.clear();
      return out;
    }
    out.handles.resize(count);
    for (EGLint i = 0; i < count; ++i) {
      EglDeviceInfo d;
      d.index = i;
      const char* ext = query_string(out.handles[i], EGL_EXTENSIONS);
      d.extensions = safe(ext);
      if (has_word(ext, "EGL_EXT_device_query_name")) {
        d.vendor = safe(query_string(out.handles[i], EGL_VENDOR));
        d.renderer = safe(query_string(out.handles[i], EGL_RENDERER_EXT));
      }
      if (has_word(ext, "EGL_EXT_device_drm")) d.drm_file = safe(query_string(out.handles[i], EGL_DRM_DEVICE_FILE_EXT));
      if (d.drm_file.empty() && has_word(ext, "EGL_EXT_device_drm_render_node"))
        d.drm_file = safe(query_string(out.handles[i], EGL_DRM_RENDER_NODE_FILE_EXT));
      d.nvidia = has_word(ext, "EGL_NV_device_cuda") || d.vendor.find("NVIDIA") != std::string::npos;
      d.software = has_word(ext, "EGL_MESA_device_software");
      // The CUDA device handle of this process's CUDA (CUDA_VISIBLE_DEVICES applies to it); a GPU
      // that CUDA does not see here gives none.
      EGLAttrib cuda = -1;
      if (has_word(ext, "EGL_NV_device_cuda") && query_attrib &&
          query_attrib(out.handles[i], EGL_CUDA_DEVICE_NV, &cuda))
        d.cuda_device = static_cast<int>(cuda);
      eglGetError();  // a string the driver lacks is not an error of ours
      out.info.push_back(d);
    }
    return out;
  }();
  return list;
}

std::string device_list_text(const std::vector<EglDeviceInfo>& devices) {
  std::string out;
  for (const auto& d : devices) out += (out.empty() ? "" : "; ") + d.describe();
  return out;
}

bool all_digits(const std::string& s) {
  if (s.empty()) return false;
  for (char c : s)
    if (!std::isdigit(static_cast<unsigned char>(c))) return false;
  return true;
}

// The devices `choice` accepts, in the order to try them; empty with `why` when none.
std::vector<int> candidates(const std::string& choice, std::string& why) {
  const DeviceList& list = devices();
  if (list.info.empty()) {
    why = list.why_none;
    return {};
  }
  return egl_device_candidates(list.info, choice, why);
}

std::unique_ptr<GlContext> g_context;
std::map<std::string, std::string> g_failures;  // choice -> why it gave no context

// The GL 2+ functions gl_common itself calls (GL 1.1 ones are linked directly, never null).
std::vector<NamedGlFunction> common_functions() {
  return {SB_GL_FUNCTION(glGetStringi),
          SB_GL_FUNCTION(glGenBuffers),
          SB_GL_FUNCTION(glBindBuffer),
          SB_GL_FUNCTION(glBufferData),
          SB_GL_FUNCTION(glBufferSubData),
          SB_GL_FUNCTION(glGetBufferSubData),
          SB_GL_FUNCTION(glDeleteBuffers),
          SB_GL_FUNCTION(glGenVertexArrays),
          SB_GL_FUNCTION(glBindVertexArray),
          SB_GL_FUNCTION(glDeleteVertexArrays),
          SB_GL_FUNCTION(glVertexAttribPointer),
          SB_GL_FUNCTION(glEnableVertexAttribArray),
          SB_GL_FUNCTION(glCreateShader),
          SB_GL_FUNCTION(glShaderSource),
          SB_GL_FUNCTION(glCompileShader),
          SB_GL_FUNCTION(glGetShaderiv),
          SB_GL_FUNCTION(glGetShaderInfoLog),
          SB_GL_FUNCTION(glDeleteShader),
          SB_GL_FUNCTION(glCreateProgram),
          SB_GL_FUNCTION(glAttachShader),
          SB_GL_FUNCTION(glDetachShader),
          SB_GL_FUNCTION(glLinkProgram),
          SB_GL_FUNCTION(glGetProgramiv),
          SB_GL_FUNCTION(glGetProgramInfoLog),
          SB_GL_FUNCTION(glDeleteProgram),
          SB_GL_FUNCTION(glUseProgram),
          SB_GL_FUNCTION(glTransformFeedbackVaryings),
          SB_GL_FUNCTION(glGetUniformLocation),
          SB_GL_FUNCTION(glUniform1i),
          SB_GL_FUNCTION(glUniformMatrix4fv),
          SB_GL_FUNCTION(glGenQueries),
          SB_GL_FUNCTION(glDeleteQueries),
          SB_GL_FUNCTION(glGetQueryiv),
          SB_GL_FUNCTION(glBeginQuery),
          SB_GL_FUNCTION(glEndQuery),
          SB_GL_FUNCTION(glGetQueryObjectui64v),
          SB_GL_FUNCTION(glGenFramebuffers),
          SB_GL_FUNCTION(glBindFramebuffer),
          SB_GL_FUNCTION(glFramebufferRenderbuffer),
          SB_GL_FUNCTION(glCheckFramebufferStatus),
          SB_GL_FUNCTION(glDeleteFramebuffers),
          SB_GL_FUNCTION(glGenRenderbuffers),
          SB_GL_FUNCTION(glBindRenderbuffer),
          SB_GL_FUNCTION(glRenderbufferStorage),
          SB_GL_FUNCTION(glDeleteRenderbuffers)};
}

}  // namespace

std::string EglDeviceInfo::describe() const {
  std::string what = nvidia ? "NVIDIA" : software ? "Mesa software rasteriser" : "other";
  if (!renderer.empty()) what += " " + renderer;
  if (!drm_file.empty()) what += ", " + drm_file;
  if (cuda_device >= 0) what += ", CUDA device " + std::to_string(cuda_device);
  return "device " + std::to_string(index) + " (" + what + ")";
}

std::vector<int> egl_device_candidates(const std::vector<EglDeviceInfo>& devices, const std::string& choice,
                                       std::string& why) {
  std::vector<int> out;
  auto add_if = [&](auto pred) {
    for (const auto& d : devices)
      if (pred(d)) out.push_back(d.index);
  };
  // NVIDIA first (the GPU this project measures): the one on this process's CUDA device 0, which
  // is where the CUDA backends run, then the others in EGL's order.
  auto add_nvidia = [&] {
    add_if([](const EglDeviceInfo& d) { return d.nvidia && d.cuda_device == 0; });
    add_if([](const EglDeviceInfo& d) { return d.nvidia && d.cuda_device != 0; });
  };
  if (choice == "auto") {
    add_nvidia();
    add_if([](const EglDeviceInfo& d) { return d.software; });
    add_if([](const EglDeviceInfo& d) { return !d.nvidia && !d.software; });
    if (out.empty()) why = "no EGL device";
  } else if (choice == "nvidia") {
    add_nvidia();
    if (out.empty()) why = "no NVIDIA EGL device (EGL devices: " + device_list_text(devices) + ")";
  } else if (choice == "llvmpipe" || choice == "software") {
    add_if([](const EglDeviceInfo& d) { return d.software; });
    if (out.empty()) why = "no Mesa software EGL device (EGL devices: " + device_list_text(devices) + ")";
  } else if (all_digits(choice) && choice.size() < 6) {
    int i = std::stoi(choice);
    if (i < static_cast<int>(devices.size()))
      out.push_back(devices[i].index);
    else
      why = "no EGL device " + choice + " (EGL devices: " + device_list_text(devices) + ")";
  } else {
    why = "unknown --gl-device '" + choice +
          "' (auto, nvidia, llvmpipe, or a device index; EGL devices: " + device_list_text(devices) + ")";
  }
  return out;
}

std::vector<EglDeviceInfo> enumerate_egl_devices(std::string& why_none) {
  why_none = devices().why_none;
  return devices().info;
}

void require_gl_functions(const std::string& who, const std::vector<NamedGlFunction>& functions) {
  std::string missing;
  for (const auto& f : functions)
    if (!f.address) missing += (missing.empty() ? "" : ", ") + std::string(f.name);
  if (!missing.empty()) throw BackendError(who + " needs GL functions the driver did not give: " + missing);
}

// Makes a context on one device, or throws std::string with the reason.
struct GlContextFactory {
  static std::unique_ptr<GlContext> create(int index) {
    const DeviceList& list = devices();
    std::unique_ptr<GlContext> c(new GlContext());
    c->device_ = list.info[index];
    auto fail = [&](const std::string& why) {
      if (c->display_) {
        EGLDisplay dpy = c->display_;
        eglMakeCurrent(dpy, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
        if (c->surface_) eglDestroySurface(dpy, c->surface_);
        if (c->context_) eglDestroyContext(dpy, c->context_);
        eglTerminate(dpy);
      }
      throw c->device_.describe() + ": " + why;
    };
    auto get_display = reinterpret_cast<PFNEGLGETPLATFORMDISPLAYEXTPROC>(eglGetProcAddress("eglGetPlatformDisplayEXT"));
    if (!get_display) fail("EGL lacks eglGetPlatformDisplayEXT");
    EGLDisplay dpy = get_display(EGL_PLATFORM_DEVICE_EXT, list.handles[index], nullptr);
    if (dpy == EGL_NO_DISPLAY) fail("eglGetPlatformDisplayEXT: " + last_egl_error());
    EGLint egl_major = 0, egl_minor = 0;
    if (!eglInitialize(dpy, &egl_major, &egl_minor)) fail("eglInitialize: " + last_egl_error());
    c->display_ = dpy;
    if (!eglBindAPI(EGL_OPENGL_API)) fail("eglBindAPI(EGL_OPENGL_API): " + last_egl_error());
    const char* display_ext = eglQueryString(dpy, EGL_EXTENSIONS);

    const EGLint config_attribs[] = {EGL_SURFACE_TYPE, EGL_PBUFFER_BIT, EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT, EGL_NONE};
    EGLConfig config = nullptr;
    EGLint configs = 0;
    if (!eglChooseConfig(dpy, config_attribs, &config, 1, &configs) || configs < 1) {
      if (!has_word(display_ext, "EGL_KHR_no_config_context")) fail("no EGL config renders OpenGL");
      config = EGL_NO_CONFIG_KHR;
    }
    for (int minor = kNewestMinor; minor >= 0 && !c->context_; --minor) {
      const EGLint attribs[] = {EGL_CONTEXT_MAJOR_VERSION,
                                kMajor,
                                EGL_CONTEXT_MINOR_VERSION,
                                minor,
                                EGL_CONTEXT_OPENGL_PROFILE_MASK,
                                EGL_CONTEXT_OPENGL_CORE_PROFILE_BIT,
#ifndef NDEBUG
                                EGL_CONTEXT_OPENGL_DEBUG,
                                EGL_TRUE,
#endif
                                EGL_NONE};
      EGLContext ctx = eglCreateContext(dpy, config, EGL_NO_CONTEXT, attribs);
      if (ctx != EGL_NO_CONTEXT) c->context_ = ctx;
    }
    if (!c->context_) fail("no OpenGL 4.x core context (eglCreateContext: " + last_egl_error() + ")");
    // Surfaceless where the driver allows it (both Mesa and NVIDIA do); else a 1 x 1 pbuffer. The
    // renderer draws into its own framebuffer object either way.
    if (!has_word(display_ext, "EGL_KHR_surfaceless_context")) {
      if (config == EGL_NO_CONFIG_KHR) fail("neither EGL_KHR_surfaceless_context nor a pbuffer config");
      const EGLint pbuffer_attribs[] = {EGL_WIDTH, 1, EGL_HEIGHT, 1, EGL_NONE};
      c->surface_ = eglCreatePbufferSurface(dpy, config, pbuffer_attribs);
      if (c->surface_ == EGL_NO_SURFACE) fail("eglCreatePbufferSurface: " + last_egl_error());
    }
    if (!eglMakeCurrent(dpy, c->surface_, c->surface_, c->context_)) fail("eglMakeCurrent: " + last_egl_error());

    // Debian's GLEW is built for GLX: under EGL it loads the core functions and then reports that
    // it found no GLX display. That one code is expected; the functions are checked one by one.
    glewExperimental = GL_TRUE;
    GLenum glew = glewInit();
    if (glew != GLEW_OK && glew != GLEW_ERROR_NO_GLX_DISPLAY)
      fail(std::string("glewInit: ") + reinterpret_cast<const char*>(glewGetErrorString(glew)));
    while (glGetError() != GL_NO_ERROR) {
      // GLEW's probing of a core context leaves GL_INVALID_ENUM behind: not ours to report.
    }
    glGetIntegerv(GL_MAJOR_VERSION, &c->major_);
    glGetIntegerv(GL_MINOR_VERSION, &c->minor_);
    c->vendor_ = safe(reinterpret_cast<const char*>(glGetString(GL_VENDOR)));
    c->renderer_ = safe(reinterpret_cast<const char*>(glGetString(GL_RENDERER)));
    c->version_ = safe(reinterpret_cast<const char*>(glGetString(GL_VERSION)));
    if (c->major_ < kMajor) fail("OpenGL " + c->version_ + " is older than 4.0");
    try {
      require_gl_functions("the GL renderer", common_functions());
    } catch (const BackendError& e) {
      fail(e.what());
    }
    GLint count = 0;
    glGetIntegerv(GL_NUM_EXTENSIONS, &count);
    for (GLint i = 0; i < count; ++i)
      c->extensions_.push_back(safe(reinterpret_cast<const char*>(glGetStringi(GL_EXTENSIONS, i))));
    while (glGetError() != GL_NO_ERROR) {}
    return c;
  }
};

GlContext& GlContext::acquire(const std::string& choice) {
  std::string why;
  std::vector<int> accepted = candidates(choice, why);
  if (g_context) {
    for (int i : accepted)
      if (i == g_context->device_.index) {
        g_context->make_current();
        return *g_context;
      }
    if (accepted.empty()) throw BackendError("no OpenGL context: " + why);
    throw BackendError("--gl-device " + choice + " asks for another device than this process's GL context on EGL " +
                       g_context->device_.describe());
  }
  auto failed = g_failures.find(choice);
  if (failed != g_failures.end()) throw BackendError(failed->second);
  std::string tried;
  for (int i : accepted) {
    try {
      g_context = GlContextFactory::create(i);
      return *g_context;
    } catch (const std::string& reason) {
      tried += (tried.empty() ? "" : "; ") + reason;
    }
  }
  std::string message = "no OpenGL 4.x context: " + (accepted.empty() ? why : tried);
  g_failures[choice] = message;
  throw BackendError(message);
}

Availability GlContext::probe(const std::string& choice) {
  try {
    return {true, acquire(choice).summary()};
  } catch (const BackendError& e) {
    return {false, e.what()};
  }
}

void GlContext::make_current() const {
  if (eglGetCurrentContext() != context_ && !eglMakeCurrent(display_, surface_, surface_, context_))
    throw BackendError("eglMakeCurrent: " + last_egl_error());
}

bool GlContext::has_extension(const std::string& name) const {
  for (const auto& e : extensions_)
    if (e == name) return true;
  return false;
}

std::map<std::string, std::string> GlContext::environment() const {
  return {
      {"gl_vendor", vendor_}, {"gl_renderer", renderer_}, {"gl_version", version_}, {"egl_device", device_.describe()}};
}

std::string GlContext::summary() const { return renderer_ + ", OpenGL " + version_ + ", EGL " + device_.describe(); }

}  // namespace sb
