#include "env/render/egl_context.h"

#include <EGL/egl.h>
#include <EGL/eglext.h>
#define GL_GLEXT_PROTOTYPES
#include <GL/glcorearb.h>

#include <cstdlib>
#include <map>
#include <mutex>
#include <sstream>
#include <stdexcept>
#include <string_view>
#include <vector>

#if defined(__SANITIZE_THREAD__)
#define CLEANARENA_TSAN 1
#elif defined(__has_feature)
#if __has_feature(thread_sanitizer)
#define CLEANARENA_TSAN 1
#endif
#endif
#ifdef CLEANARENA_TSAN
#include <dlfcn.h>
#include <link.h>
#endif

namespace cleanarena::render {
namespace {

#ifdef CLEANARENA_TSAN
// ThreadSanitizer builds only. TSan ends the process when a library that one of its
// called_from_lib suppressions matched is unloaded (tests/tsan.supp names Mesa's driver and the
// LLVM it JITs with), and Mesa unloads its driver whenever a display's last user terminates it
// (a test, or a session worker, destroying its last renderer): the drivers loaded by now are
// made to stay (RTLD_NOLOAD: nothing is loaded anew).
void KeepGlDriversLoaded() {
  dl_iterate_phdr(
      [](dl_phdr_info* info, size_t, void*) {
        const std::string_view name = info->dlpi_name;
        if (name.ends_with("_dri.so")) dlopen(info->dlpi_name, RTLD_NOW | RTLD_NOLOAD | RTLD_NODELETE);
        return 0;
      },
      nullptr);
}
#endif

// Extension lists are matched as whole, space-separated tokens.
bool HasToken(const char* list, std::string_view token) {
  if (!list) return false;
  std::string_view s(list);
  size_t pos = 0;
  while (pos < s.size()) {
    size_t end = s.find(' ', pos);
    if (end == std::string_view::npos) end = s.size();
    if (s.substr(pos, end - pos) == token) return true;
    pos = end + 1;
  }
  return false;
}

std::string EglError(const char* what) {
  std::ostringstream m;
  m << "EGL: " << what << " failed (error 0x" << std::hex << eglGetError() << ")";
  return m.str();
}

// EGL displays are process-wide: several contexts (one per renderer, renderers on several
// threads) share one, and it is terminated only when its last context goes.
std::mutex g_display_mutex;
std::map<EGLDisplay, int> g_display_users;

}  // namespace

// Owns one reference to the display and the context: released when the Impl goes, also when
// EglContext's constructor throws half-way (a display reference is never leaked).
struct EglContext::Impl {
  EGLDisplay display = EGL_NO_DISPLAY;  // referenced in g_display_users while set
  EGLContext context = EGL_NO_CONTEXT;
  std::string renderer;
  std::string platform;

  ~Impl() {
    if (display == EGL_NO_DISPLAY) return;
    if (context != EGL_NO_CONTEXT) {
      if (eglGetCurrentContext() == context) eglMakeCurrent(display, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
      eglDestroyContext(display, context);
    }
    std::lock_guard lock(g_display_mutex);  // the last user terminates it; a new one cannot start meanwhile
    if (--g_display_users[display] == 0) {
      g_display_users.erase(display);
      eglTerminate(display);
    }
  }
};

EglContext::EglContext() : impl_(std::make_unique<Impl>()) {
  const char* client_ext = eglQueryString(EGL_NO_DISPLAY, EGL_EXTENSIONS);
  auto query_devices = reinterpret_cast<PFNEGLQUERYDEVICESEXTPROC>(eglGetProcAddress("eglQueryDevicesEXT"));
  auto query_device_string =
      reinterpret_cast<PFNEGLQUERYDEVICESTRINGEXTPROC>(eglGetProcAddress("eglQueryDeviceStringEXT"));
  auto get_platform_display =
      reinterpret_cast<PFNEGLGETPLATFORMDISPLAYEXTPROC>(eglGetProcAddress("eglGetPlatformDisplayEXT"));
  if (!get_platform_display) throw std::runtime_error("EGL: eglGetPlatformDisplayEXT is not available");

  std::vector<std::string> tried;
  // opening a display and counting it is one step under the mutex: otherwise the last user of
  // the same display could terminate it between this eglInitialize and the count
  std::unique_lock display_lock(g_display_mutex);
  if (query_devices && HasToken(client_ext, "EGL_EXT_platform_device")) {
    EGLDeviceEXT devices[16];
    EGLint count = 0;
    if (query_devices(16, devices, &count) && count > 0) {
      std::vector<int> order;
      if (const char* pick = std::getenv("CLEANARENA_EGL_DEVICE"); pick && *pick) {
        char* end = nullptr;
        const long i = std::strtol(pick, &end, 10);
        if (*end != '\0' || i < 0 || i >= count) {
          throw std::runtime_error("CLEANARENA_EGL_DEVICE = " + std::string(pick) + ": must be in [0, " +
                                   std::to_string(count - 1) + "]");
        }
        order.push_back(static_cast<int>(i));
      } else {
        // hardware devices first, Mesa's software device last
        for (int pass = 0; pass < 2; ++pass) {
          for (int i = 0; i < count; ++i) {
            const char* ext = query_device_string ? query_device_string(devices[i], EGL_EXTENSIONS) : nullptr;
            const bool software = HasToken(ext, "EGL_MESA_device_software");
            if (software == (pass == 1)) order.push_back(i);
          }
        }
      }
      for (int i : order) {
        EGLDisplay d = get_platform_display(EGL_PLATFORM_DEVICE_EXT, devices[i], nullptr);
        if (d != EGL_NO_DISPLAY && eglInitialize(d, nullptr, nullptr)) {
          impl_->display = d;
          const char* ext = query_device_string ? query_device_string(devices[i], EGL_EXTENSIONS) : nullptr;
          impl_->platform = "device " + std::to_string(i) + (ext ? " (" + std::string(ext) + ")" : "");
          break;
        }
        tried.push_back("device " + std::to_string(i));
      }
    }
  }
  if (impl_->display == EGL_NO_DISPLAY && HasToken(client_ext, "EGL_MESA_platform_surfaceless")) {
    EGLDisplay d = get_platform_display(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, nullptr);
    if (d != EGL_NO_DISPLAY && eglInitialize(d, nullptr, nullptr)) {
      impl_->display = d;
      impl_->platform = "surfaceless";
    } else {
      tried.push_back("surfaceless");
    }
  }
  if (impl_->display != EGL_NO_DISPLAY) ++g_display_users[impl_->display];
#ifdef CLEANARENA_TSAN
  if (impl_->display != EGL_NO_DISPLAY) KeepGlDriversLoaded();
#endif
  display_lock.unlock();
  if (impl_->display == EGL_NO_DISPLAY) {
    std::string t;
    for (const auto& s : tried) t += (t.empty() ? "" : ", ") + s;
    throw std::runtime_error("EGL: no headless display could be opened (tried: " +
                             (t.empty() ? std::string("none offered") : t) +
                             "); install libegl-mesa0 and libgl1-mesa-dri");
  }
  const EGLint config_attribs[] = {EGL_SURFACE_TYPE, EGL_PBUFFER_BIT, EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT,
                                   EGL_RED_SIZE, 8, EGL_GREEN_SIZE, 8, EGL_BLUE_SIZE, 8, EGL_NONE};
  EGLConfig config;
  EGLint configs = 0;
  if (!eglChooseConfig(impl_->display, config_attribs, &config, 1, &configs) || configs < 1) {
    throw std::runtime_error(EglError("eglChooseConfig"));
  }
  if (!eglBindAPI(EGL_OPENGL_API)) throw std::runtime_error(EglError("eglBindAPI(OpenGL)"));
  const EGLint context_attribs[] = {EGL_CONTEXT_MAJOR_VERSION, 3, EGL_CONTEXT_MINOR_VERSION, 3,
                                    EGL_CONTEXT_OPENGL_PROFILE_MASK, EGL_CONTEXT_OPENGL_CORE_PROFILE_BIT,
                                    EGL_NONE};
  impl_->context = eglCreateContext(impl_->display, config, EGL_NO_CONTEXT, context_attribs);
  if (impl_->context == EGL_NO_CONTEXT) throw std::runtime_error(EglError("eglCreateContext(GL 3.3 core)"));
  MakeCurrent();
  const GLubyte* name = glGetString(GL_RENDERER);
  impl_->renderer = name ? reinterpret_cast<const char*>(name) : "unknown";
}

EglContext::~EglContext() = default;

void EglContext::MakeCurrent() {
  if (!eglMakeCurrent(impl_->display, EGL_NO_SURFACE, EGL_NO_SURFACE, impl_->context)) {
    throw std::runtime_error(EglError("eglMakeCurrent (surfaceless)"));
  }
}

void EglContext::Release() { eglMakeCurrent(impl_->display, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT); }

const std::string& EglContext::renderer() const { return impl_->renderer; }
const std::string& EglContext::platform() const { return impl_->platform; }
bool EglContext::software() const {
  return impl_->renderer.find("llvmpipe") != std::string::npos ||
         impl_->renderer.find("softpipe") != std::string::npos;
}

}  // namespace cleanarena::render
