# The headless EGL context, the renderer and what the GL backends share. Built only when CMake
# found EGL, OpenGL and GLEW (SPRINGBENCH_HAVE_GL); the registry then lists the GL backends.
if(NOT SPRINGBENCH_HAVE_GL)
  return()
endif()

# shaders/* built into the binary: sb::embedded_shaders() (embedded_shaders.hpp).
file(GLOB shader_files CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/shaders/*.glsl ${PROJECT_SOURCE_DIR}/shaders/*.vert
     ${PROJECT_SOURCE_DIR}/shaders/*.frag ${PROJECT_SOURCE_DIR}/shaders/*.comp)
sb_embed_files(embedded_shaders_cpp embedded_shaders backends/gl_common/embedded_shaders.hpp ${shader_files})

sb_add_backend_library(gl_common
  compute_dispatch.cpp gl_context.cpp gl_diagnostics.cpp gl_external.cpp gl_renderer.cpp gl_state.cpp gl_util.cpp
  mesh_geometry.cpp
  png_writer.cpp ${embedded_shaders_cpp})
target_link_libraries(springbench_gl_common PUBLIC OpenGL::OpenGL OpenGL::EGL GLEW::GLEW)

# Vulkan, where found, only allocates and exports memory and semaphores that CUDA and GL import
# (vulkan_export.hpp): the CUDA backends' --render-path external.
find_package(Vulkan QUIET)
if(Vulkan_FOUND)
  target_sources(springbench_gl_common PRIVATE vulkan_export.cpp)
  target_link_libraries(springbench_gl_common PUBLIC Vulkan::Vulkan)
  target_compile_definitions(springbench_gl_common PUBLIC SB_VULKAN_EXPORT=1)
else()
  message(STATUS "springbench: no Vulkan (libvulkan-dev): --render-path external is not built")
  target_compile_definitions(springbench_gl_common PUBLIC SB_VULKAN_EXPORT=0)
endif()
