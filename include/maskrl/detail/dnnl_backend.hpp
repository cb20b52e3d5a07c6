#pragma once
/// \file
/// The optional oneDNN backend: matrix products with bf16 inputs and float32 accumulation and
/// output, on the CPU's bf16 instructions (AVX-512 BF16) or matrix units (AMX). Include it, or
/// link the CMake target `maskrl::dnnl` (which defines MASKRL_WITH_DNNL, so that `mlp.hpp`
/// includes it), to let networks use Precision::bf16. Needs oneDNN (Debian: libdnnl-dev).
///
/// Each shape gets one oneDNN primitive, made on first use and kept (per thread), so a training
/// loop creates a handful and then only runs them.

#include <oneapi/dnnl/dnnl.hpp>

#include <cstdint>
#include <map>
#include <stdexcept>
#include <string>
#include <tuple>

#include "maskrl/precision.hpp"

// oneDNN runs its products on OpenMP threads (Debian builds it so); maskrl sets their number
// per product to the caller's team size. libgomp is linked by maskrl::dnnl.
extern "C" void omp_set_num_threads(int);
extern "C" int omp_get_max_threads(void);

#define MASKRL_HAS_DNNL_BACKEND 1

namespace maskrl::dnnl_backend {

/// What the CPU offers oneDNN for bf16 products.
enum class Bf16Support : int {
    none = 0,     ///< no bf16 instructions: oneDNN would emulate them, slower than float32
    avx512 = 1,   ///< AVX-512 BF16 (vdpbf16ps)
    amx = 2,      ///< AMX tiles (the kernel granted the tile state)
};

/// oneDNN's view of this CPU (its effective ISA already accounts for the kernel's AMX grant).
inline Bf16Support bf16_support() {
    const auto isa = static_cast<unsigned>(dnnl::get_effective_cpu_isa());
    const auto has = [&](dnnl::cpu_isa want) {
        const auto bits = static_cast<unsigned>(want);
        return (isa & bits) == bits;
    };
    if (has(dnnl::cpu_isa::avx512_core_amx)) return Bf16Support::amx;
    if (has(dnnl::cpu_isa::avx512_core_bf16)) return Bf16Support::avx512;
    return Bf16Support::none;
}

inline const char* to_string(Bf16Support s) {
    switch (s) {
        case Bf16Support::amx: return "AMX";
        case Bf16Support::avx512: return "AVX-512 BF16";
        default: return "none";
    }
}

/// One product dst (m x n) = src (m x k) * wei (k x n), all row-major (a column-major Eigen
/// matrix is its transpose stored row-major), src and wei bf16, dst float32. `transposed_wei`:
/// wei is stored as its transpose (n x k, row-major). src and dst are always plain: oneDNN's
/// fast kernels do not take a transposed source (it falls back to its reference code).
struct GemmShape {
    std::int64_t m = 0, n = 0, k = 0;
    bool transposed_wei = false;
    auto key() const { return std::tuple(m, n, k, transposed_wei); }
};

/// The primitives of the shapes a thread has used, kept for reuse.
class GemmCache {
  public:
    /// dst = src * wei for `s`, on `threads` OpenMP threads.
    void run(const GemmShape& s, const std::uint16_t* src, const std::uint16_t* wei, float* dst,
             int threads) {
        auto it = primitives_.find(s.key());
        if (it == primitives_.end()) it = primitives_.emplace(s.key(), make(s)).first;
        Entry& e = it->second;
        e.src.set_data_handle(const_cast<std::uint16_t*>(src));
        e.wei.set_data_handle(const_cast<std::uint16_t*>(wei));
        e.dst.set_data_handle(dst);
        if (omp_get_max_threads() != threads) omp_set_num_threads(threads);
        e.product.execute(stream_,
                          {{DNNL_ARG_SRC, e.src}, {DNNL_ARG_WEIGHTS, e.wei}, {DNNL_ARG_DST, e.dst}});
        stream_.wait();
    }

    /// The implementation oneDNN chose for `s` ("brg:avx512_core_bf16", ...).
    std::string implementation(const GemmShape& s) {
        auto it = primitives_.find(s.key());
        if (it == primitives_.end()) it = primitives_.emplace(s.key(), make(s)).first;
        return it->second.implementation;
    }

    /// The cache of the calling thread.
    static GemmCache& of_this_thread() {
        thread_local GemmCache cache;
        return cache;
    }

  private:
    struct Entry {
        dnnl::matmul product;
        dnnl::memory src, wei, dst;
        std::string implementation;
    };

    static dnnl::engine& engine() {
        static dnnl::engine e(dnnl::engine::kind::cpu, 0);
        return e;
    }

    static Entry make(const GemmShape& s) {
        using dt = dnnl::memory::data_type;
        using dims = dnnl::memory::dims;
        const dnnl::memory::desc src({s.m, s.k}, dt::bf16, dims{s.k, 1});
        const dnnl::memory::desc wei({s.k, s.n}, dt::bf16,
                                     s.transposed_wei ? dims{1, s.k} : dims{s.n, 1});
        const dnnl::memory::desc dst({s.m, s.n}, dt::f32, dims{s.n, 1});
        const dnnl::matmul::primitive_desc pd(dnnl::matmul::desc(src, wei, dst), engine());
        return {dnnl::matmul(pd), dnnl::memory(src, engine(), DNNL_MEMORY_NONE),
                dnnl::memory(wei, engine(), DNNL_MEMORY_NONE),
                dnnl::memory(dst, engine(), DNNL_MEMORY_NONE), pd.impl_info_str()};
    }

    dnnl::stream stream_{engine()};
    std::map<decltype(GemmShape{}.key()), Entry> primitives_;
};

/// dst = src * wei in bf16 with float32 accumulation, on the calling thread's primitives.
inline void gemm_bf16(const GemmShape& s, const std::uint16_t* src, const std::uint16_t* wei,
                      float* dst, int threads = 1) {
    GemmCache::of_this_thread().run(s, src, wei, dst, threads);
}

}  // namespace maskrl::dnnl_backend
