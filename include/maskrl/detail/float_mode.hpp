#pragma once
/// \file
/// Flush-to-zero for the network and optimiser arithmetic.
///
/// As training goes on, some gradients and Adam moments fall below float's normal range
/// (about 1.2e-38). x86 processors compute on such denormal numbers through a slow microcode
/// path, and a PPO update on the paper's networks became two to four times slower after a few
/// iterations. Flushing them to zero (the MXCSR FTZ and DAZ bits) changes results only for
/// values that small. Elsewhere than x86 this header does nothing.

#if defined(__SSE__) || defined(_M_X64)
#include <xmmintrin.h>
#define MASKRL_HAS_MXCSR 1
#else
#define MASKRL_HAS_MXCSR 0
#endif

namespace maskrl {

/// The calling thread's floating-point control bits (MXCSR without its sticky exception
/// flags; 0 where there is none).
inline unsigned float_mode() {
#if MASKRL_HAS_MXCSR
    return _mm_getcsr() & ~0x3Fu;
#else
    return 0;
#endif
}

/// Sets the calling thread's floating-point control bits; its exception flags stay as they are.
inline void set_float_mode([[maybe_unused]] unsigned mode) {
#if MASKRL_HAS_MXCSR
    _mm_setcsr((_mm_getcsr() & 0x3Fu) | (mode & ~0x3Fu));
#endif
}

/// While alive, the calling thread flushes denormal results to zero and reads denormal inputs
/// as zero (when `enable`); the previous mode comes back on destruction.
class FlushDenormals {
public:
    explicit FlushDenormals(bool enable = true) : saved_(float_mode()) {
#if MASKRL_HAS_MXCSR
        if (enable) set_float_mode(saved_ | ftz_daz);
#endif
    }
    FlushDenormals(const FlushDenormals&) = delete;
    FlushDenormals& operator=(const FlushDenormals&) = delete;
    ~FlushDenormals() { set_float_mode(saved_); }

    /// MXCSR flush-to-zero (bit 15) and denormals-are-zero (bit 6).
    static constexpr unsigned ftz_daz = 0x8040;

private:
    unsigned saved_;
};

}  // namespace maskrl
