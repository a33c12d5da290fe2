// oiio_shim.cpp: see oiio_shim.h. No exception crosses the C boundary: every entry point is
// wrapped in guard(), which turns std::exception (and anything else) into a thread-local message.

#include "oiio_shim.h"

#include <OpenImageIO/imageio.h>

#include <cstring>
#include <exception>
#include <memory>
#include <string>

namespace {

thread_local std::string g_error;

void set_error(std::string msg) {
    try {
        g_error = std::move(msg);
    } catch (...) {
        // Out of memory while reporting: keep whatever was there.
    }
}

template <class T, class F>
T guard(T on_fail, F&& f) noexcept {
    try {
        g_error.clear();
        return f();
    } catch (const std::exception& e) {
        set_error(std::string("OpenImageIO: ") + e.what());
    } catch (...) {
        set_error("OpenImageIO: unknown C++ exception");
    }
    return on_fail;
}

}  // namespace

struct OiioShimInput {
    std::unique_ptr<OIIO::ImageInput> in;
    OIIO::ImageSpec spec;  // subimage 0, miplevel 0
    int subimages = 1;
    int miplevels = 1;
};

extern "C" {

const char* oiio_shim_last_error(void) { return g_error.c_str(); }

OiioShimInput* oiio_shim_open(const char* path) {
    return guard<OiioShimInput*>(nullptr, [&]() -> OiioShimInput* {
        if (!path) {
            set_error("null path");
            return nullptr;
        }
        // Keep unassociated colour as stored (PNG, TIFF with ExtraSamples=2): by default OIIO
        // premultiplies it by alpha, which would darken colours that the caller keeps while
        // dropping alpha, and would mix alpha into 8-bit sRGB values before linearisation.
        OIIO::ImageSpec config;
        config.attribute("oiio:UnassociatedAlpha", 1);
        auto in = OIIO::ImageInput::open(path, &config);
        if (!in) {
            std::string e = OIIO::geterror();
            set_error(e.empty() ? std::string("cannot open ") + path : e);
            return nullptr;
        }
        auto h = std::make_unique<OiioShimInput>();
        // Count MIP levels of subimage 0, then subimages, then return to (0, 0).
        int mips = 1;
        while (in->seek_subimage(0, mips)) ++mips;
        int subs = 1;
        while (in->seek_subimage(subs, 0)) ++subs;
        if (!in->seek_subimage(0, 0)) {
            std::string e = in->geterror();
            set_error(e.empty() ? std::string("cannot seek to the first image of ") + path : e);
            return nullptr;
        }
        h->spec = in->spec();
        h->subimages = subs;
        h->miplevels = mips;
        h->in = std::move(in);
        return h.release();
    });
}

int oiio_shim_spec(const OiioShimInput* in, OiioShimSpec* out) {
    return guard(0, [&]() {
        if (!in || !out) {
            set_error("null argument");
            return 0;
        }
        const OIIO::ImageSpec& s = in->spec;
        out->width = s.width;
        out->height = s.height;
        out->depth = s.depth;
        out->nchannels = s.nchannels;
        out->subimages = in->subimages;
        out->miplevels = in->miplevels;
        out->tiled = s.tile_width > 0 ? 1 : 0;
        out->sampleborder = s.get_int_attribute("oiio:sampleborder", 0);
        out->bits_per_sample = s.get_int_attribute("oiio:BitsPerSample", 0);
        return 1;
    });
}

int64_t oiio_shim_colorspace(const OiioShimInput* in, char* buf, size_t cap) {
    return guard<int64_t>(-1, [&]() -> int64_t {
        if (!in) {
            set_error("null argument");
            return -1;
        }
        std::string cs = in->spec.get_string_attribute("oiio:ColorSpace", "");
        if (buf && cap > 0) {
            size_t n = cs.size() < cap - 1 ? cs.size() : cap - 1;
            std::memcpy(buf, cs.data(), n);
            buf[n] = '\0';
        }
        return static_cast<int64_t>(cs.size());
    });
}

int oiio_shim_read_float(OiioShimInput* in, int32_t chbegin, int32_t chend, float* data, size_t len) {
    return guard(0, [&]() {
        if (!in || !in->in || !data) {
            set_error("null argument");
            return 0;
        }
        const OIIO::ImageSpec& s = in->spec;
        if (chbegin < 0 || chend <= chbegin || chend > s.nchannels) {
            set_error("channel range [" + std::to_string(chbegin) + ", " + std::to_string(chend) +
                      ") outside the image's " + std::to_string(s.nchannels) + " channels");
            return 0;
        }
        if (s.width <= 0 || s.height <= 0 || s.depth != 1) {
            set_error("not a 2D image of positive size");
            return 0;
        }
        // Overflow-safe size check: the caller's buffer must hold the whole read.
        const unsigned long long need = static_cast<unsigned long long>(s.width) *
                                        static_cast<unsigned long long>(s.height) *
                                        static_cast<unsigned long long>(chend - chbegin);
        if (need > len) {
            set_error("buffer of " + std::to_string(len) + " floats is smaller than the " +
                      std::to_string(need) + " needed");
            return 0;
        }
        if (!in->in->read_image(0, 0, chbegin, chend, OIIO::TypeDesc::FLOAT, data)) {
            std::string e = in->in->geterror();
            set_error(e.empty() ? std::string("read_image failed") : e);
            return 0;
        }
        return 1;
    });
}

void oiio_shim_close(OiioShimInput* in) {
    guard(0, [&]() {
        std::unique_ptr<OiioShimInput> owner(in);  // freed even if close() throws
        if (owner && owner->in) owner->in->close();
        return 0;
    });
}

}  // extern "C"
