#include "gl_external.hpp"

#include <unistd.h>

#include <cstdio>
#include <vector>

#include "core/backend.hpp"
#include "core/environment.hpp"
#include "gl_context.hpp"
#include "gl_util.hpp"

namespace sb {

std::string gl_external_memory_problem(const GlContext& context) {
  std::string missing;
  for (const char* e : {"GL_EXT_memory_object", "GL_EXT_memory_object_fd", "GL_EXT_semaphore", "GL_EXT_semaphore_fd"})
    if (!context.has_extension(e)) missing += (missing.empty() ? "" : ", ") + std::string(e);
  if (!missing.empty()) return "the GL context (" + context.renderer() + ") lacks " + missing;
  const std::vector<NamedGlFunction> functions = {
      SB_GL_FUNCTION(glCreateMemoryObjectsEXT),     SB_GL_FUNCTION(glDeleteMemoryObjectsEXT),
      SB_GL_FUNCTION(glImportMemoryFdEXT),          SB_GL_FUNCTION(glBufferStorageMemEXT),
      SB_GL_FUNCTION(glMemoryObjectParameterivEXT), SB_GL_FUNCTION(glGetUnsignedBytevEXT),
      SB_GL_FUNCTION(glGetUnsignedBytei_vEXT),      SB_GL_FUNCTION(glGenSemaphoresEXT),
      SB_GL_FUNCTION(glDeleteSemaphoresEXT),        SB_GL_FUNCTION(glImportSemaphoreFdEXT),
      SB_GL_FUNCTION(glWaitSemaphoreEXT),           SB_GL_FUNCTION(glSignalSemaphoreEXT)};
  for (const auto& f : functions)
    if (!f.address) missing += (missing.empty() ? "" : ", ") + std::string(f.name);
  if (!missing.empty())
    return "the GL context (" + context.renderer() + ") lists the extensions but GLEW loaded no " + missing;
  return "";
}

Uuid gl_device_uuid() {
  Uuid u{};
  glGetUnsignedBytei_vEXT(GL_DEVICE_UUID_EXT, 0, u.data());
  check_gl("glGetUnsignedBytei_vEXT(GL_DEVICE_UUID_EXT)");
  return u;
}

Uuid gl_driver_uuid() {
  Uuid u{};
  glGetUnsignedBytevEXT(GL_DRIVER_UUID_EXT, u.data());
  check_gl("glGetUnsignedBytevEXT(GL_DRIVER_UUID_EXT)");
  return u;
}

std::string uuid_text(const Uuid& uuid) {
  std::string out;
  char b[3];
  for (size_t i = 0; i < uuid.size(); ++i) {
    std::snprintf(b, sizeof b, "%02x", uuid[i]);
    out += b;
    if (i == 3 || i == 5 || i == 7 || i == 9) out += '-';
  }
  return out;
}

GlImportedBuffer::GlImportedBuffer(int fd, size_t allocation_bytes, size_t bytes, bool dedicated) {
  glCreateMemoryObjectsEXT(1, &memory_);
  if (dedicated) {
    const GLint yes = GL_TRUE;
    glMemoryObjectParameterivEXT(memory_, GL_DEDICATED_MEMORY_OBJECT_EXT, &yes);
  }
  glImportMemoryFdEXT(memory_, static_cast<GLuint64>(allocation_bytes), GL_HANDLE_TYPE_OPAQUE_FD_EXT, fd);
  GLenum e = glGetError();
  if (e != GL_NO_ERROR) {
    close(fd);  // not imported: still ours
    glDeleteMemoryObjectsEXT(1, &memory_);
    throw BackendError(std::string("GL error ") + gl_error_name(e) + " after glImportMemoryFdEXT of " +
                       format_bytes(double(allocation_bytes)) + " (GL_HANDLE_TYPE_OPAQUE_FD_EXT)");
  }
  glGenBuffers(1, &buffer_);
  glBindBuffer(GL_ARRAY_BUFFER, buffer_);
  glBufferStorageMemEXT(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(bytes), memory_, 0);
  glBindBuffer(GL_ARRAY_BUFFER, 0);
  e = glGetError();
  if (e != GL_NO_ERROR) {
    glDeleteBuffers(1, &buffer_);
    glDeleteMemoryObjectsEXT(1, &memory_);
    throw BackendError(std::string("GL error ") + gl_error_name(e) + " after glBufferStorageMemEXT of " +
                       format_bytes(double(bytes)) + " from the imported memory");
  }
}

GlImportedBuffer::~GlImportedBuffer() {
  if (buffer_) glDeleteBuffers(1, &buffer_);
  if (memory_) glDeleteMemoryObjectsEXT(1, &memory_);
}

GlImportedSemaphore::GlImportedSemaphore(int fd) {
  glGenSemaphoresEXT(1, &semaphore_);
  glImportSemaphoreFdEXT(semaphore_, GL_HANDLE_TYPE_OPAQUE_FD_EXT, fd);
  GLenum e = glGetError();
  if (e != GL_NO_ERROR) {
    close(fd);
    glDeleteSemaphoresEXT(1, &semaphore_);
    throw BackendError(std::string("GL error ") + gl_error_name(e) +
                       " after glImportSemaphoreFdEXT (GL_HANDLE_TYPE_OPAQUE_FD_EXT)");
  }
}

GlImportedSemaphore::~GlImportedSemaphore() {
  if (semaphore_) glDeleteSemaphoresEXT(1, &semaphore_);
}

void GlImportedSemaphore::wait_before_reading(GLuint buffer) {
  glWaitSemaphoreEXT(semaphore_, 1, &buffer, 0, nullptr, nullptr);
  check_gl("glWaitSemaphoreEXT before drawing the shared positions");
}

void GlImportedSemaphore::signal_after_reading(GLuint buffer) {
  glSignalSemaphoreEXT(semaphore_, 1, &buffer, 0, nullptr, nullptr);
  glFlush();
  check_gl("glSignalSemaphoreEXT after drawing the shared positions");
}

}  // namespace sb
