// A headless OpenGL context for MuJoCo's renderer: EGL on Mesa's surfaceless platform (llvmpipe on a
// machine without a GPU, the GPU driver where there is one). No display or X server is needed, which
// is why the simulated robot renders with it in CI. One context per process, made current on first use.
#pragma once

#include <track2act/core/error.hpp>

#include <EGL/egl.h>
#include <EGL/eglext.h>

#include <mutex>
#include <string>

namespace t2a::sim {

class GlContext {
 public:
  // The process-wide context, created on first call; throws t2a::Error when no EGL/OpenGL is available. It lives
  // until the process ends and is never terminated: eglTerminate unloads Mesa's driver, which leaves two blocks of
  // its own behind (LeakSanitizer reports them against an unloaded module), and the process's end frees it all.
  static GlContext& instance() {
    static GlContext* context = new GlContext();
    return *context;
  }
  // Makes the context current on the calling thread (the renderer calls this before drawing).
  void make_current() {
    if (!eglMakeCurrent(display_, EGL_NO_SURFACE, EGL_NO_SURFACE, context_)) {
      throw Error("EGL: eglMakeCurrent failed (error 0x" + hex(eglGetError()) + ")");
    }
  }
  // Releases the context from the calling thread, so that another thread may render (a context is current on at
  // most one thread).
  void release() { eglMakeCurrent(display_, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT); }

  // The context current on this thread for one scope (a render), released after it: any thread may render next,
  // one at a time.
  class Scope {
   public:
    Scope() { instance().make_current(); }
    ~Scope() { instance().release(); }
    Scope(const Scope&) = delete;
    Scope& operator=(const Scope&) = delete;
  };
  GlContext(const GlContext&) = delete;
  GlContext& operator=(const GlContext&) = delete;

 private:
  GlContext() {
    auto get_platform_display =
        reinterpret_cast<PFNEGLGETPLATFORMDISPLAYEXTPROC>(eglGetProcAddress("eglGetPlatformDisplayEXT"));
    display_ = get_platform_display ? get_platform_display(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, nullptr)
                                    : eglGetDisplay(EGL_DEFAULT_DISPLAY);
    EGLint major = 0, minor = 0;
    if (display_ == EGL_NO_DISPLAY || !eglInitialize(display_, &major, &minor)) {
      throw Error("EGL: no display (install libegl-mesa0 and libgl1-mesa-dri for headless rendering)");
    }
    // The default surface type is "window", which a surfaceless display has none of: ask for pbuffer.
    const EGLint attributes[] = {EGL_RED_SIZE,
                                 8,
                                 EGL_GREEN_SIZE,
                                 8,
                                 EGL_BLUE_SIZE,
                                 8,
                                 EGL_DEPTH_SIZE,
                                 24,
                                 EGL_RENDERABLE_TYPE,
                                 EGL_OPENGL_BIT,
                                 EGL_SURFACE_TYPE,
                                 EGL_PBUFFER_BIT,
                                 EGL_NONE};
    EGLConfig config;
    EGLint count = 0;
    if (!eglChooseConfig(display_, attributes, &config, 1, &count) || count < 1) {
      throw Error("EGL: no OpenGL-capable pbuffer config");
    }
    if (!eglBindAPI(EGL_OPENGL_API)) throw Error("EGL: cannot bind the desktop OpenGL API");
    context_ = eglCreateContext(display_, config, EGL_NO_CONTEXT, nullptr);
    if (context_ == EGL_NO_CONTEXT) throw Error("EGL: cannot create an OpenGL context (0x" + hex(eglGetError()) + ")");
    make_current();
    release();
  }
  static std::string hex(EGLint v) {
    static const char digits[] = "0123456789abcdef";
    std::string s;
    for (int shift = 12; shift >= 0; shift -= 4) s += digits[(v >> shift) & 15];
    return s;
  }

  EGLDisplay display_ = EGL_NO_DISPLAY;
  EGLContext context_ = EGL_NO_CONTEXT;
};

}  // namespace t2a::sim
