# shellcheck shell=bash
# The environment of an installed springbench or an extracted bundle, for bash:
#
#   source <prefix>/bin/springbench_env.sh
#
# - PATH starts with <prefix>/bin, and SPRINGBENCH_BINARY names its springbench (the program that
#   springbench_tests starts).
# - EGL: the bundle's libglvnd reads the vendor files in /etc/glvnd/egl_vendor.d and
#   /usr/share/glvnd/egl_vendor.d. Where the NVIDIA driver's file is elsewhere (a container
#   with the driver mounted under /usr/local/nvidia), __EGL_VENDOR_LIBRARY_FILENAMES names it,
#   and the folder of its libEGL_nvidia joins LD_LIBRARY_PATH if the loader cannot find it.
# - Vulkan (--render-path external and --renderer cuda share memory through it): where the
#   driver has libGLX_nvidia but no ICD file in the loader's folders, VK_ADD_DRIVER_FILES names
#   one (under /usr/local/nvidia, else the one in share/springbench/, naming libGLX_nvidia.so.0).
# What is already set is left as it is. Nothing is printed.
springbench_prefix=$(cd "$(dirname "$(readlink -f "${BASH_SOURCE[0]:-$0}")")/.." && pwd)
case ":$PATH:" in *":$springbench_prefix/bin:"*) ;; *) export PATH="$springbench_prefix/bin:$PATH" ;; esac
export SPRINGBENCH_BINARY="$springbench_prefix/bin/springbench"

springbench_loadable() {  # springbench_loadable SONAME: the dynamic loader's cache knows it
  { ldconfig -p 2>/dev/null || /sbin/ldconfig -p 2>/dev/null; } | grep -q "^[[:space:]]*$1 "
}
springbench_driver_lib() {  # springbench_driver_lib SONAME: adds the driver's library folder if needed
  local d path=${LD_LIBRARY_PATH:-}
  springbench_loadable "$1" && return 0
  for d in /usr/local/nvidia/lib64 /usr/local/nvidia/lib ${path//:/ }; do
    if [ -e "$d/$1" ]; then
      case ":${LD_LIBRARY_PATH:-}:" in *":$d:"*) ;; *) export LD_LIBRARY_PATH="$d${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}" ;; esac
      return 0
    fi
  done
  return 1
}
if [ -z "${__EGL_VENDOR_LIBRARY_FILENAMES:-}" ] && [ -z "${__EGL_VENDOR_LIBRARY_DIRS:-}" ] &&
   [ ! -e /usr/share/glvnd/egl_vendor.d/10_nvidia.json ] && [ ! -e /etc/glvnd/egl_vendor.d/10_nvidia.json ] &&
   [ -e /usr/local/nvidia/share/glvnd/egl_vendor.d/10_nvidia.json ]; then
  export __EGL_VENDOR_LIBRARY_FILENAMES=/usr/local/nvidia/share/glvnd/egl_vendor.d/10_nvidia.json
  springbench_driver_lib libEGL_nvidia.so.0
fi
if [ -z "${VK_ICD_FILENAMES:-}${VK_DRIVER_FILES:-}${VK_ADD_DRIVER_FILES:-}" ] &&
   ! ls /etc/vulkan/icd.d/nvidia_icd*.json /usr/share/vulkan/icd.d/nvidia_icd*.json \
        /usr/local/share/vulkan/icd.d/nvidia_icd*.json >/dev/null 2>&1; then
  for springbench_icd in /usr/local/nvidia/share/vulkan/icd.d/nvidia_icd*.json /usr/local/nvidia/etc/vulkan/icd.d/nvidia_icd*.json; do
    [ -e "$springbench_icd" ] && break
    springbench_icd=""
  done
  if [ -n "$springbench_icd" ]; then
    export VK_ADD_DRIVER_FILES="$springbench_icd"
  elif springbench_driver_lib libGLX_nvidia.so.0; then
    export VK_ADD_DRIVER_FILES="$springbench_prefix/share/springbench/nvidia_icd.json"
  fi
  unset springbench_icd
fi
unset -f springbench_loadable springbench_driver_lib
