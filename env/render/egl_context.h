#pragma once

/// A headless OpenGL context through EGL, with no X server and no window (docs/platform.md):
/// the EGL device platform (eglQueryDevicesEXT), preferring the first hardware device over
/// Mesa's software one, and the surfaceless Mesa platform as fallback. CLEANARENA_EGL_DEVICE
/// picks a device by index. EGL and GL types stay in the .cc (pimpl).

#include <memory>
#include <string>

namespace cleanarena::render {

class EglContext {
 public:
  /// Creates a context (OpenGL 3.3 core or newer) and makes it current on this thread.
  /// Throws std::runtime_error with what EGL said when no headless EGL is available.
  EglContext();
  ~EglContext();
  EglContext(const EglContext&) = delete;
  EglContext& operator=(const EglContext&) = delete;

  /// Makes the context current on the calling thread.
  void MakeCurrent();
  /// Releases it from the calling thread, so that another thread may make it current.
  void Release();

  /// The context current on this thread for a scope: made current at construction, released
  /// at the end of the scope however it ends (an exception included), so that the next call
  /// — perhaps on another thread of a server's pool — can make it current.
  class Current {
   public:
    explicit Current(EglContext& context) : context_(context) { context_.MakeCurrent(); }
    ~Current() { context_.Release(); }
    Current(const Current&) = delete;
    Current& operator=(const Current&) = delete;

   private:
    EglContext& context_;
  };

  /// GL_RENDERER, e.g. "llvmpipe (LLVM 15.0.6, 256 bits)" or an NVIDIA GPU's name.
  const std::string& renderer() const;
  /// How the display was opened: "device <i> (<extensions>)" or "surfaceless".
  const std::string& platform() const;
  /// True when the renderer is Mesa's software rasteriser.
  bool software() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cleanarena::render
