# The headless EGL context, the renderer and what GL backends share. Built only when CMake found
# EGL, OpenGL and GLEW (SPRINGBENCH_HAVE_GL); the registry then lists the GL backends.
if(NOT SPRINGBENCH_HAVE_GL)
  return()
endif()

# shaders/* built into the binary: sb::embedded_shaders() (core/embedded.hpp). The generated
# source lives in an object library of this folder, where its generating rule is.
file(GLOB shader_files CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/shaders/*.glsl ${PROJECT_SOURCE_DIR}/shaders/*.vert
     ${PROJECT_SOURCE_DIR}/shaders/*.frag ${PROJECT_SOURCE_DIR}/shaders/*.comp)
sb_embed_files(embedded_shaders_cpp embedded_shaders ${shader_files})
add_library(springbench_embedded_shaders OBJECT ${embedded_shaders_cpp})
target_include_directories(springbench_embedded_shaders PRIVATE ${PROJECT_SOURCE_DIR}/core)

target_sources(springbench_backends PRIVATE
  ${CMAKE_CURRENT_SOURCE_DIR}/gl_context.cpp ${CMAKE_CURRENT_SOURCE_DIR}/gl_util.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/gl_renderer.cpp ${CMAKE_CURRENT_SOURCE_DIR}/gl_state.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/png_writer.cpp ${CMAKE_CURRENT_SOURCE_DIR}/gl_external.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/mesh_geometry.cpp ${CMAKE_CURRENT_SOURCE_DIR}/compute_dispatch.cpp
  $<TARGET_OBJECTS:springbench_embedded_shaders>)
target_link_libraries(springbench_backends PUBLIC OpenGL::OpenGL OpenGL::EGL GLEW::GLEW)

# Vulkan, where found, only allocates and exports memory and semaphores that CUDA and GL import
# (vulkan_export.hpp): the CUDA backends' --render-path external.
find_package(Vulkan QUIET)
if(Vulkan_FOUND)
  target_sources(springbench_backends PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/vulkan_export.cpp)
  target_link_libraries(springbench_backends PUBLIC Vulkan::Vulkan)
  target_compile_definitions(springbench_backends PUBLIC SB_VULKAN_EXPORT=1)
else()
  message(STATUS "springbench: no Vulkan (libvulkan-dev): --render-path external is not built")
  target_compile_definitions(springbench_backends PUBLIC SB_VULKAN_EXPORT=0)
endif()
