/* oiio_shim.h: a C interface over the few OpenImageIO 2.4 calls prtbake needs (read one image as
 * float). Every function catches every C++ exception; on failure it returns 0 / NULL and leaves a
 * message for oiio_shim_last_error(). This is the only header bindgen sees. */
#ifndef PRTBAKE_OIIO_SHIM_H
#define PRTBAKE_OIIO_SHIM_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* An open image file (an OIIO::ImageInput). */
typedef struct OiioShimInput OiioShimInput;

/* What the header of subimage 0, miplevel 0 says. */
typedef struct OiioShimSpec {
    int32_t width;        /* data window width in pixels */
    int32_t height;       /* data window height */
    int32_t depth;        /* 1 for 2D images */
    int32_t nchannels;
    int32_t subimages;    /* number of subimages (parts, layers, cube faces of some formats) */
    int32_t miplevels;    /* number of MIP levels of subimage 0 (1 if not mipmapped) */
    int32_t tiled;        /* 1 if the file is tiled */
    int32_t sampleborder; /* attribute oiio:sampleborder (0 if absent) */
    int32_t bits_per_sample; /* attribute oiio:BitsPerSample (0 if absent) */
} OiioShimSpec;

/* The message of the last failure on this thread ("" if none). Valid until the next shim call on
 * the same thread. */
const char* oiio_shim_last_error(void);

/* Opens `path` (UTF-8) for reading. NULL on failure. Close with oiio_shim_close. */
OiioShimInput* oiio_shim_open(const char* path);

/* Fills `out` with the header of subimage 0, miplevel 0. Returns 1, or 0 on failure. */
int oiio_shim_spec(const OiioShimInput* in, OiioShimSpec* out);

/* Copies the attribute oiio:ColorSpace (or "" if absent) into buf (capacity cap, NUL-terminated,
 * truncated if needed). Returns the attribute's full length in bytes, or -1 on failure. */
int64_t oiio_shim_colorspace(const OiioShimInput* in, char* buf, size_t cap);

/* Reads channels [chbegin, chend) of subimage 0, miplevel 0 as 32-bit float, interleaved,
 * row 0 on top, into `data`, which holds `len` floats and must hold at least
 * width * height * (chend - chbegin). Returns 1, or 0 on failure (a short buffer is a failure,
 * never an overrun). Pixel values are as stored: no colour conversion. */
int oiio_shim_read_float(OiioShimInput* in, int32_t chbegin, int32_t chend, float* data, size_t len);

/* Closes the file and frees `in` (NULL is a no-op). */
void oiio_shim_close(OiioShimInput* in);

#ifdef __cplusplus
}
#endif

#endif
