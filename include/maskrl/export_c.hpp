#pragma once
/// \file
/// Exports a trained actor as dependency-free C99 for a microcontroller: the weights as constant
/// arrays, the forward pass, and the most probable or a sampled action under a mask. No heap, no
/// Eigen, nothing from the C library but <math.h> (tanhf, expf, roundf, fabsf) and the types of
/// <stdint.h>; NaN and infinity are told from the bits, so -ffast-math leaves those checks alone.
///
/// An actor is dense layers, optionally behind a GRU or behind a conv trunk (Conv2d + ReLU and
/// MaxPool2d(2) on a channel-major grid, as conv.hpp computes them), optionally after the
/// observation normalisation of a run trained with it (the statistics frozen as constants).
///
/// Two weight formats: float32, and int8 with one scale per output channel (row) whose products
/// accumulate in int32, the layer's input quantised to int8 with one scale per call (its largest
/// magnitude over 127). The generated functions keep their scratch in static arrays (the RAM
/// figure of ExportedC), so they are not re-entrant: one caller at a time.

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <initializer_list>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "maskrl/action_space.hpp"
#include "maskrl/detail/finite.hpp"
#include "maskrl/gru.hpp"
#include "maskrl/mlp.hpp"
#include "maskrl/observation_normalizer.hpp"
#include "maskrl/policy.hpp"
#include "maskrl/recurrent_policy.hpp"

namespace maskrl {

/// How the weights are written.
enum class CWeights { float32, int8 };

/// What to export.
struct ExportCOptions {
    std::string prefix = "policy";     ///< C identifier prefix and file stem (policy.h, policy.c)
    CWeights weights = CWeights::float32;
    /// The statistics of a run trained with normalize_observations (Ppo::observation_normalizer()):
    /// the C code then normalises each observation with them, in float, before the network
    /// reads it. Null: the observation goes to the network as it is.
    const ObservationNormalizer* observation_normalizer = nullptr;
};

/// The generated files and what they cost on the target.
struct ExportedC {
    std::string header, source;   ///< <prefix>.h and <prefix>.c
    long long weight_bytes = 0;   ///< constant data: weights, biases, scales (flash)
    long long scratch_bytes = 0;  ///< static buffers (RAM)
    long long macs = 0;           ///< multiply-accumulates of the layers per decision (not
                                  ///< counting the normalisation or the pools' comparisons)
    long long parameters = 0;     ///< the actor's parameters
};

/// Whether `p` can be export_c's prefix: a C identifier of 1 to 40 characters.
inline bool valid_c_prefix(const std::string& p) {
    if (p.empty() || p.size() > 40 ||
        !(std::isalpha(static_cast<unsigned char>(p[0])) || p[0] == '_'))
        return false;
    return std::all_of(p.begin(), p.end(), [](char c) {
        return std::isalnum(static_cast<unsigned char>(c)) || c == '_';
    });
}

/// A float as a C literal that reads back to the same bits ("%.9g", an 'f' suffix, and
/// always a decimal point or exponent).
inline std::string c_literal(float x) {
    if (!detail::is_finite(x)) throw std::invalid_argument("export_c: a non-finite parameter");
    char buf[40];
    std::snprintf(buf, sizeof buf, "%.9g", static_cast<double>(x));
    std::string s = buf;
    if (s.find_first_of(".eE") == std::string::npos) s += ".0";
    return s + "f";
}

/// `text` with each `@name@` replaced by its value in `values` (an unknown name is a bug in
/// the template and throws std::logic_error): how export_c writes its C, and how a program
/// writes C of its own beside an exported policy.
inline std::string fill_template(std::string_view text,
                                 std::initializer_list<std::pair<std::string_view, std::string>> values) {
    std::string out;
    out.reserve(text.size() * 2);
    std::size_t at = 0;
    while (true) {
        const std::size_t open = text.find('@', at);
        if (open == std::string_view::npos) break;
        const std::size_t close = text.find('@', open + 1);
        if (close == std::string_view::npos)
            throw std::logic_error("export_c: an unclosed @ in a template");
        const std::string_view name = text.substr(open + 1, close - open - 1);
        const auto it = std::find_if(values.begin(), values.end(),
                                     [&](const auto& v) { return v.first == name; });
        if (it == values.end())
            throw std::logic_error("export_c: no value for @" + std::string(name) + "@");
        out.append(text.substr(at, open - at));
        out += it->second;
        at = close + 1;
    }
    out.append(text.substr(at));
    return out;
}

namespace detail {

/// `values` as the body of a C array initialiser, 8 to a line.
template <class T, class Format>
std::string c_array_body(const std::vector<T>& values, Format&& format) {
    std::string out;
    for (std::size_t i = 0; i < values.size(); ++i) {
        out += (i % 8 == 0 ? "\n    " : " ") + format(values[i]) + ",";
    }
    return out + "\n";
}



/// Emits matrix `w` (rows x cols) as the C arrays `id`_w (row-major; int8 with `id`_s, one
/// scale per row) into `data`, counting its bytes.
template <class M>
void emit_weights(const std::string& id, const M& w, bool int8, std::string& data,
                  ExportedC& out) {
    const int rows = static_cast<int>(w.rows()), cols = static_cast<int>(w.cols());
    if (!int8) {
        std::vector<float> row_major(static_cast<std::size_t>(rows) * cols);
        for (int r = 0; r < rows; ++r)
            for (int c = 0; c < cols; ++c) row_major[static_cast<std::size_t>(r) * cols + c] = w(r, c);
        data += "static const float " + id + "_w[" + std::to_string(rows * cols) + "] = {" +
                c_array_body(row_major, c_literal) + "};\n";
        out.weight_bytes += 4LL * rows * cols;
        return;
    }
    std::vector<int> q(static_cast<std::size_t>(rows) * cols);
    std::vector<float> scale(static_cast<std::size_t>(rows));
    for (int r = 0; r < rows; ++r) {
        float largest = 0.0f;
        for (int c = 0; c < cols; ++c) largest = std::max(largest, std::abs(static_cast<float>(w(r, c))));
        const float sc = largest > 0.0f ? largest / 127.0f : 1.0f;
        scale[static_cast<std::size_t>(r)] = sc;
        for (int c = 0; c < cols; ++c)
            q[static_cast<std::size_t>(r) * cols + c] =
                static_cast<int>(std::clamp(std::lround(w(r, c) / sc), -127L, 127L));
    }
    data += "static const signed char " + id + "_w[" + std::to_string(rows * cols) + "] = {" +
            c_array_body(q, [](int v) { return std::to_string(v); }) + "};\n";
    data += "static const float " + id + "_s[" + std::to_string(rows) + "] = {" +
            c_array_body(scale, c_literal) + "};\n";
    out.weight_bytes += 1LL * rows * cols + 4LL * rows;
}

/// Emits a bias vector as `id`_b.
template <class V>
void emit_bias(const std::string& id, const V& b, std::string& data, ExportedC& out) {
    std::vector<float> bias(static_cast<std::size_t>(b.size()));
    for (Eigen::Index i = 0; i < b.size(); ++i) bias[static_cast<std::size_t>(i)] = b(i);
    data += "static const float " + id + "_b[" + std::to_string(b.size()) + "] = {" +
            c_array_body(bias, c_literal) + "};\n";
    out.weight_bytes += 4LL * static_cast<long long>(b.size());
}

// ---- The C templates, @name@ filled in by fill_template -----------------------------------

inline constexpr std::string_view header_template = R"C(/* @P@.h: a masked policy exported by maskrl (@weights@).
 * Actor @shape@; action space @space@.
@memory@ * No heap; static scratch: not re-entrant. C99, <math.h> only. */
#ifndef @GUARD@
#define @GUARD@

#ifdef __cplusplus
extern "C" {
#endif

#define @P@_OBSERVATIONS @inputs@
#define @P@_MASK_SIZE @mask_size@
#define @P@_COMPONENTS @components@
#define @P@_STATE_SIZE @units@

/* Choices per component, in order: @nvec@. */
extern const int @P@_choices[@P@_COMPONENTS];

/* Forgets the memory (zero state; nothing to do without a GRU). */
void @P@_reset(void);

/* The actor's output for one observation (@P@_MASK_SIZE logits). */
void @P@_logits(const float *observation, float *logits);

/* The most probable allowed choice of each component into action[@P@_COMPONENTS];
 * mask: @P@_MASK_SIZE entries, nonzero = allowed. Returns 0; -1 when a component
 * has no allowed choice, -2 when an observation value is NaN or infinite, -3 when
 * the logit of an allowed choice is NaN or infinite (an observation too large for
 * the weights); the action untouched in each case; with memory, the state is not
 * advanced for -2 and has advanced for -1 and -3. */
int @P@_act_greedy(const float *observation, const unsigned char *mask, int *action);

/* As @P@_act_greedy, drawing each component's choice from the masked softmax with
 * u[c], a uniform draw in [0, 1) from the caller's generator. */
int @P@_act_sample(const float *observation, const unsigned char *mask, const float *u,
                   int *action);

#ifdef __cplusplus
}
#endif

#endif
)C";

inline constexpr std::string_view memory_note_template =
    R"C( * It has memory: @P@_logits and the act functions advance the GRU state;
 * call @P@_reset() when an episode starts.
)C";

inline constexpr std::string_view source_start_template = R"C(/* @P@.c: generated by maskrl's export_c; see @P@.h. */
#include "@P@.h"

#include <math.h>
#include <stdint.h>

const int @P@_choices[@P@_COMPONENTS] = {@nvec@};

/* Whether x is neither NaN nor infinite, read from its bits: unlike isfinite, this holds in a
   build with -ffast-math, which lets the compiler assume that no value is either. */
static int @P@_finite(float x) {
    union { float f; uint32_t u; } bits;
    bits.f = x;
    return (bits.u & 0x7f800000u) != 0x7f800000u;
}

)C";

inline constexpr std::string_view dense_template = R"C(
/* out = act(W in + b); W row-major (n_out x n_in); act 0 none, 1 ReLU, 2 tanh */
static void @P@_dense(const float *in, int n_in, float *out, int n_out,
                         const float *w, const float *b, int act) {
    int r, c;
    for (r = 0; r < n_out; ++r) {
        const float *row = w + (long)r * n_in;
        float sum = 0.0f;
        for (c = 0; c < n_in; ++c) sum += row[c] * in[c];
        sum += b[r];
        out[r] = act == 1 ? (sum > 0.0f ? sum : 0.0f) : act == 2 ? tanhf(sum) : sum;
    }
}
)C";

inline constexpr std::string_view dense_q8_template = R"C(static signed char @P@_q[@quantised@];

/* in[0 .. n) into @P@_q as int8 with one scale (its largest magnitude / 127); returns it.
 * A NaN or infinite input has no scale (and converting it to int8 would be undefined): the
 * scale returned is then NaN, and the layer writes NaN outputs, which the act functions
 * report as -3. */
static float @P@_quantise(const float *in, long n) {
    long i;
    float largest = 0.0f, scale;
    for (i = 0; i < n; ++i) {
        if (!@P@_finite(in[i])) {
            union { uint32_t u; float f; } nan_bits;
            nan_bits.u = 0x7fc00000u;
            for (i = 0; i < n; ++i) @P@_q[i] = 0;
            return nan_bits.f;
        }
        if (fabsf(in[i]) > largest) largest = fabsf(in[i]);
    }
    scale = largest > 0.0f ? largest / 127.0f : 1.0f;
    for (i = 0; i < n; ++i) {
        float v = roundf(in[i] / scale);
        @P@_q[i] = (signed char)(v > 127.0f ? 127.0f : v < -127.0f ? -127.0f : v);
    }
    return scale;
}

/* The int8 layer: the input quantised (@P@_quantise), int32 sums of int8 products, then
 * each row's weight scale, the bias and act. */
static void @P@_dense_q8(const float *in, int n_in, float *out, int n_out,
                            const signed char *w, const float *ws, const float *b,
                            int act) {
    int r, c;
    const float scale = @P@_quantise(in, n_in);
    if (!@P@_finite(scale)) {
        for (r = 0; r < n_out; ++r) out[r] = scale;
        return;
    }
    for (r = 0; r < n_out; ++r) {
        const signed char *row = w + (long)r * n_in;
        long sum = 0;
        float y;
        for (c = 0; c < n_in; ++c) sum += (long)row[c] * (long)@P@_q[c];
        y = (float)sum * (ws[r] * scale) + b[r];
        out[r] = act == 1 ? (y > 0.0f ? y : 0.0f) : act == 2 ? tanhf(y) : y;
    }
}
)C";

inline constexpr std::string_view conv_template = R"C(
/* out = relu(b + the k x k convolution of in), stride 1, no padding: in C x H x W
 * channel-major, w row-major (O x C k k: [o][c][dy][dx]), out O x (H - k + 1) x (W - k + 1) */
static void @P@_conv(const float *in, int C, int H, int W, int k, float *out, int O,
                        const float *w, const float *b) {
    const int Ho = H - k + 1, Wo = W - k + 1;
    int o, c, dy, dx, y, x;
    for (o = 0; o < O; ++o) {
        float *plane = out + (long)o * Ho * Wo;
        for (y = 0; y < Ho * Wo; ++y) plane[y] = 0.0f;
        for (c = 0; c < C; ++c)
            for (dy = 0; dy < k; ++dy)
                for (dx = 0; dx < k; ++dx) {
                    const float v = w[(((long)o * C + c) * k + dy) * k + dx];
                    const float *src = in + ((long)c * H + dy) * W + dx;
                    for (y = 0; y < Ho; ++y)
                        for (x = 0; x < Wo; ++x) plane[y * Wo + x] += v * src[(long)y * W + x];
                }
        for (y = 0; y < Ho * Wo; ++y) {
            const float z = plane[y] + b[o];
            plane[y] = z > 0.0f ? z : 0.0f;
        }
    }
}
)C";

inline constexpr std::string_view conv_q8_template = R"C(
/* The int8 convolution: the input grid quantised (@P@_quantise), int32 sums of int8
 * products, then each output plane's weight scale, the bias and a ReLU (layout as in a
 * float convolution). */
static void @P@_conv_q8(const float *in, int C, int H, int W, int k, float *out, int O,
                           const signed char *w, const float *ws, const float *b) {
    const int Ho = H - k + 1, Wo = W - k + 1;
    const float scale = @P@_quantise(in, (long)C * H * W);
    int o, c, dy, dx, y, x;
    if (!@P@_finite(scale)) {
        for (y = 0; y < O * Ho * Wo; ++y) out[y] = scale;
        return;
    }
    for (o = 0; o < O; ++o)
        for (y = 0; y < Ho; ++y)
            for (x = 0; x < Wo; ++x) {
                long sum = 0;
                float z;
                for (c = 0; c < C; ++c)
                    for (dy = 0; dy < k; ++dy)
                        for (dx = 0; dx < k; ++dx)
                            sum += (long)w[(((long)o * C + c) * k + dy) * k + dx] *
                                   (long)@P@_q[((long)c * H + y + dy) * W + x + dx];
                z = (float)sum * (ws[o] * scale) + b[o];
                out[((long)o * Ho + y) * Wo + x] = z > 0.0f ? z : 0.0f;
            }
}
)C";

inline constexpr std::string_view maxpool_template = R"C(
/* out = the maximum of each 2 x 2 window of in (C x H x W; an odd last row or column is
 * dropped), C x H/2 x W/2 */
static void @P@_maxpool2(const float *in, int C, int H, int W, float *out) {
    const int Ho = H / 2, Wo = W / 2;
    int c, y, x;
    for (c = 0; c < C; ++c)
        for (y = 0; y < Ho; ++y)
            for (x = 0; x < Wo; ++x) {
                const float *p = in + ((long)c * H + 2 * y) * W + 2 * x;
                float m = p[0];
                if (p[1] > m) m = p[1];
                if (p[W] > m) m = p[W];
                if (p[W + 1] > m) m = p[W + 1];
                out[((long)c * Ho + y) * Wo + x] = m;
            }
}
)C";

inline constexpr std::string_view gru_step_template = R"C(
/* One GRU step (gates r, z, n): h = (1 - z) n + z h. */
static void @P@_gru_step(const float *x) {
    int i;
@input_gates@@hidden_gates@    for (i = 0; i < @H@; ++i) {
        const float r = 1.0f / (1.0f + expf(-(@P@_gx[i] + @P@_gh[i])));
        const float z = 1.0f / (1.0f + expf(-(@P@_gx[@H@ + i] + @P@_gh[@H@ + i])));
        const float n = tanhf(@P@_gx[@G@ - @H@ + i] + r * @P@_gh[@G@ - @H@ + i]);
        @P@_gx[i] = (1.0f - z) * n + z * @P@_h[i];
    }
    for (i = 0; i < @H@; ++i) @P@_h[i] = @P@_gx[i];
}
)C";

inline constexpr std::string_view reset_template = R"C(
void @P@_reset(void) {
@clear_state@}

void @P@_logits(const float *observation, float *logits) {
    int i;
@first_layer_input@@layers@}
)C";

inline constexpr std::string_view choose_template = R"C(
/* u == 0: the most probable allowed choice (the lowest index on a tie); else drawn with u
   from the masked softmax. */
static int @P@_choose(const float *observation, const unsigned char *mask,
                         const float *u, int *action) {
    int c, a, first = 0;
    for (a = 0; a < @P@_OBSERVATIONS; ++a)
        if (!@P@_finite(observation[a])) return -2;
    @P@_logits(observation, @P@_out);
    for (c = 0; c < @P@_COMPONENTS; ++c) {
        const int n = @P@_choices[c];
        int any = 0;
        for (a = 0; a < n; ++a) {
            if (!mask[first + a]) continue;
            if (!@P@_finite(@P@_out[first + a])) return -3;
            any = 1;
        }
        if (!any) return -1;
        first += n;
    }
    first = 0;
    for (c = 0; c < @P@_COMPONENTS; ++c) {
        const int n = @P@_choices[c];
        int best = -1;
        for (a = 0; a < n; ++a)
            if (mask[first + a] && (best < 0 || @P@_out[first + a] > @P@_out[first + best]))
                best = a;
        if (u != 0) {
            float total = 0.0f, cumulative = 0.0f;
            int last = best;
            const float top = @P@_out[first + best];
            for (a = 0; a < n; ++a)
                if (mask[first + a]) total += expf(@P@_out[first + a] - top);
            for (a = 0; a < n; ++a) {
                if (!mask[first + a]) continue;
                last = a;
                cumulative += expf(@P@_out[first + a] - top) / total;
                if (u[c] < cumulative) break;
            }
            best = last;
        }
        action[c] = best;
        first += n;
    }
    return 0;
}

int @P@_act_greedy(const float *observation, const unsigned char *mask, int *action) {
    return @P@_choose(observation, mask, 0, action);
}

int @P@_act_sample(const float *observation, const unsigned char *mask, const float *u,
                   int *action) {
    return @P@_choose(observation, mask, u, action);
}
)C";

/// A call of the dense routine: out = act(W in + b).
inline std::string dense_call(const std::string& P, bool int8, const std::string& in, int n_in,
                              const std::string& dst, int n_out, const std::string& id,
                              const std::string& act) {
    return fill_template(
        "    @P@_dense@q8@(@in@, @n_in@, @dst@, @n_out@, @id@_w, @scales@@id@_b, @act@);\n",
        {{"P", P},
         {"q8", int8 ? "_q8" : ""},
         {"in", in},
         {"n_in", std::to_string(n_in)},
         {"dst", dst},
         {"n_out", std::to_string(n_out)},
         {"id", id},
         {"scales", int8 ? id + "_s, " : ""},
         {"act", act}});
}

/// A call of a conv routine: out = relu(conv(in) + b), float or int8.
inline std::string conv_call(const std::string& P, bool int8, const std::string& in,
                             const GridShape& grid, int kernel, const std::string& dst,
                             int out_planes, const std::string& id) {
    return fill_template(
        "    @P@_conv@q8@(@in@, @C@, @H@, @W@, @k@, @dst@, @O@, @id@_w, @scales@@id@_b);\n",
        {{"P", P},
         {"q8", int8 ? "_q8" : ""},
         {"in", in},
         {"C", std::to_string(grid.channels)},
         {"H", std::to_string(grid.height)},
         {"W", std::to_string(grid.width)},
         {"k", std::to_string(kernel)},
         {"dst", dst},
         {"O", std::to_string(out_planes)},
         {"id", id},
         {"scales", int8 ? id + "_s, " : ""}});
}

/// The C files for an actor made of an optional GRU or conv trunk and an MLP head (see
/// export_c).
inline ExportedC export_policy_c(const Mlp& head, const Gru* gru, const ActionSpace& space,
                                 const ExportCOptions& options) {
    const std::string& P = options.prefix;
    const ConvStack& trunk = head.trunk();
    const ObservationNormalizer* normalizer = options.observation_normalizer;
    if (gru && !trunk.empty())
        throw std::invalid_argument("export_c: a GRU before a conv trunk is not a network "
                                    "maskrl builds");
    if (!valid_c_prefix(P))
        throw std::invalid_argument("export_c: prefix '" + P.substr(0, 60) +
                                    "' is not a C identifier of 1 to 40 characters");
    for (Eigen::Index i = 0; i < head.parameters().size(); ++i)
        if (!detail::is_finite(head.parameters()(i)))
            throw std::invalid_argument("export_c: a non-finite parameter in the actor");
    if (gru)
        for (Eigen::Index i = 0; i < gru->parameters().size(); ++i)
            if (!detail::is_finite(gru->parameters()(i)))
                throw std::invalid_argument("export_c: a non-finite parameter in the GRU");
    const bool int8 = options.weights == CWeights::int8;
    const int inputs = gru ? gru->input_size() : head.input_size();
    const int units = gru ? gru->hidden_size() : 0;
    if (normalizer && normalizer->size() != inputs)
        throw std::invalid_argument("export_c: the observation statistics are of " +
                                    std::to_string(normalizer->size()) +
                                    "-value observations, the actor reads " +
                                    std::to_string(inputs));
    if (normalizer) {
        const auto finite = [](double x) { return detail::is_finite(static_cast<float>(x)); };
        if (!finite(normalizer->clip()))
            throw std::invalid_argument("export_c: the observation statistics' clip is not a "
                                        "finite float");
        for (int i = 0; i < inputs; ++i)
            if (!finite(normalizer->mean()(i)) ||
                !finite(1.0 / std::sqrt(normalizer->variance()(i) + 1e-8)))
                throw std::invalid_argument(
                    "export_c: the observation statistics of value " + std::to_string(i) +
                    " (mean " + std::to_string(normalizer->mean()(i)) + ", variance " +
                    std::to_string(normalizer->variance()(i)) +
                    ") give a non-finite float mean or scale");
    }
    ExportedC out;
    out.parameters = static_cast<long long>(head.parameters().size()) +
                     (gru ? static_cast<long long>(gru->parameters().size()) : 0);
    // the scratch arrays _a and _b hold every layer's input and output in turn: the widest
    // dense layer, the trunk's grids, and the normalised observation
    int widest = head.input_size();
    for (int l = 0; l < head.layer_count(); ++l) widest = std::max(widest, head.sizes()[l + 1]);
    int largest_grid = 0;  // the largest grid a convolution reads (int8: quantised at once)
    for (int l = 0; l < trunk.layer_count(); ++l) {
        const GridShape in = l == 0 ? trunk.input_shape() : trunk.output_shape(l - 1);
        widest = std::max(widest, static_cast<int>(in.size()));
        widest = std::max(widest, static_cast<int>(trunk.output_shape(l).size()));
        if (trunk.layers()[static_cast<std::size_t>(l)].kind == ConvLayer::Kind::conv)
            largest_grid = std::max(largest_grid, static_cast<int>(in.size()));
    }
    if (normalizer) widest = std::max(widest, inputs);
    const int quantised = std::max({widest, inputs, units, largest_grid});
    const std::string H = std::to_string(units), G = std::to_string(3 * units);

    // the constant data (weights, biases, scales) and the static state, in the order used
    std::string data, gru_step, layers, routines;
    if (normalizer) {
        std::vector<float> mean(static_cast<std::size_t>(inputs)),
            inverse_deviation(static_cast<std::size_t>(inputs));
        for (int i = 0; i < inputs; ++i) {
            mean[static_cast<std::size_t>(i)] = static_cast<float>(normalizer->mean()(i));
            inverse_deviation[static_cast<std::size_t>(i)] =
                static_cast<float>(1.0 / std::sqrt(normalizer->variance()(i) + 1e-8));
        }
        data += "static const float " + P + "_obs_mean[" + std::to_string(inputs) + "] = {" +
                c_array_body(mean, c_literal) + "};\n";
        data += "static const float " + P + "_obs_scale[" + std::to_string(inputs) + "] = {" +
                c_array_body(inverse_deviation, c_literal) + "};\n";
        out.weight_bytes += 8LL * inputs;
    }
    if (gru) {
        const std::string id_i = P + "_gru_i", id_h = P + "_gru_h";
        emit_weights(id_i, gru->input_weights(), int8, data, out);
        emit_bias(id_i, gru->input_bias(), data, out);
        emit_weights(id_h, gru->hidden_weights(), int8, data, out);
        emit_bias(id_h, gru->hidden_bias(), data, out);
        out.macs += 3LL * units * (inputs + units);
        data += fill_template("static float @P@_h[@H@], @P@_gx[@G@], @P@_gh[@G@];\n",
                     {{"P", P}, {"H", H}, {"G", G}});
        out.scratch_bytes += 4LL * (units + 6 * units);
        gru_step = fill_template(gru_step_template,
                        {{"P", P},
                         {"H", H},
                         {"G", G},
                         {"input_gates", dense_call(P, int8, "x", inputs, P + "_gx", 3 * units,
                                                    id_i, "0")},
                         {"hidden_gates", dense_call(P, int8, P + "_h", units, P + "_gh",
                                                     3 * units, id_h, "0")}});
    }
    // each layer reads the scratch array `current` and writes the other, the last into logits
    std::string current = P + "_a";
    const auto other = [&] { return current == P + "_a" ? P + "_b" : P + "_a"; };
    const int stages = trunk.layer_count() + head.layer_count();
    bool any_conv = false, any_pool = false;
    for (int l = 0; l < trunk.layer_count(); ++l) {
        const ConvLayer& layer = trunk.layers()[static_cast<std::size_t>(l)];
        const GridShape in = l == 0 ? trunk.input_shape() : trunk.output_shape(l - 1);
        const GridShape o = trunk.output_shape(l);
        const std::string dst = other();
        if (layer.kind == ConvLayer::Kind::conv) {
            const std::string id = P + "_conv" + std::to_string(l);
            emit_weights(id, trunk.weight(head.parameters().data(), l), int8, data, out);
            emit_bias(id, trunk.bias(head.parameters().data(), l), data, out);
            out.macs += static_cast<long long>(o.size()) * in.channels * layer.kernel *
                        layer.kernel;
            layers += conv_call(P, int8, current, in, layer.kernel, dst, o.channels, id);
            any_conv = true;
        } else {
            layers += fill_template("    @P@_maxpool2(@in@, @C@, @H@, @W@, @dst@);\n",
                                    {{"P", P},
                                     {"in", current},
                                     {"C", std::to_string(in.channels)},
                                     {"H", std::to_string(in.height)},
                                     {"W", std::to_string(in.width)},
                                     {"dst", dst}});
            any_pool = true;
        }
        current = dst;
    }
    for (int l = 0; l < head.layer_count(); ++l) {
        const auto w = head.weight(l);
        const int rows = static_cast<int>(w.rows()), cols = static_cast<int>(w.cols());
        const std::string id = P + "_layer" + std::to_string(l);
        emit_weights(id, w, int8, data, out);
        emit_bias(id, head.bias(l), data, out);
        out.macs += static_cast<long long>(rows) * cols;
        const bool hidden = l + 1 < head.layer_count();
        const std::string act = !hidden ? "0" : head.activation() == Activation::relu ? "1" : "2";
        const std::string dst = hidden ? other() : "logits";
        layers += dense_call(P, int8, current, cols, dst, rows, id, act);
        current = dst;
    }
    if (any_conv)
        routines += fill_template(int8 ? conv_q8_template : conv_template, {{"P", P}});
    if (any_pool) routines += fill_template(maxpool_template, {{"P", P}});
    out.scratch_bytes += (stages > 1 ? 2LL : 1LL) * 4 * widest +
                         (int8 ? 1LL * quantised : 0) + 4LL * space.size();

    std::string guard = P + "_H";
    for (char& c : guard) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
    std::string nvec, shape = std::to_string(inputs);
    for (std::size_t c = 0; c < space.nvec.size(); ++c)
        nvec += (c ? ", " : "") + std::to_string(space.nvec[c]);
    if (!trunk.empty()) shape = trunk.describe() + ", then " + std::to_string(head.sizes()[0]);
    if (gru) shape += " -> GRU " + H;
    for (std::size_t i = 1; i < head.sizes().size(); ++i)
        shape += " x " + std::to_string(head.sizes()[i]);
    shape += head.activation() == Activation::relu ? ", ReLU" : ", tanh";
    std::string notes = gru ? fill_template(memory_note_template, {{"P", P}}) : "";
    if (!trunk.empty())
        notes += " * The observation is the grid, channel-major: plane c, row y, column x at\n"
                 " * (c * H + y) * W + x.\n";
    if (normalizer)
        notes += fill_template(
            " * The observation is normalised first, with the training run's statistics frozen:\n"
            " * clip((x - mean) / sqrt(var + 1e-8), -@clip@, @clip@), in float.\n",
            {{"clip", c_literal(normalizer->clip())}});
    out.header = fill_template(header_template,
                      {{"P", P},
                       {"GUARD", guard},
                       {"weights", int8 ? "int8 weights, per-channel scales, int32 accumulation"
                                        : "float32 weights"},
                       {"shape", shape},
                       {"space", space.describe()},
                       {"memory", notes},
                       {"inputs", std::to_string(inputs)},
                       {"mask_size", std::to_string(space.size())},
                       {"components", std::to_string(space.components())},
                       {"units", H},
                       {"nvec", nvec}});

    const std::string widest_s = std::to_string(widest);
    std::string s = fill_template(source_start_template, {{"P", P}, {"nvec", nvec}});
    s += data + "\n";
    s += fill_template(stages > 1 ? "static float @P@_a[@W@], @P@_b[@W@];\n"
                                  : "static float @P@_a[@W@];\n",
              {{"P", P}, {"W", widest_s}});
    s += fill_template("static float @P@_out[@P@_MASK_SIZE];\n", {{"P", P}});
    s += fill_template(int8 ? dense_q8_template : dense_template,
              {{"P", P}, {"quantised", std::to_string(quantised)}});
    s += routines;
    s += gru_step;
    // the observation into _a (normalised where the run was), through the GRU if there is one
    std::string first;
    if (normalizer)
        first = fill_template(
            "    for (i = 0; i < @P@_OBSERVATIONS; ++i) {\n"
            "        const float z = (observation[i] - @P@_obs_mean[i]) * @P@_obs_scale[i];\n"
            "        @P@_a[i] = z > @clip@ ? @clip@ : z < -@clip@ ? -@clip@ : z;\n"
            "    }\n",
            {{"P", P}, {"clip", c_literal(normalizer->clip())}});
    else if (!gru)
        first = fill_template(
            "    for (i = 0; i < @P@_OBSERVATIONS; ++i) @P@_a[i] = observation[i];\n", {{"P", P}});
    if (gru)
        first += fill_template("    @P@_gru_step(@x@);\n"
                               "    for (i = 0; i < @H@; ++i) @P@_a[i] = @P@_h[i];\n",
                               {{"P", P}, {"H", H}, {"x", normalizer ? P + "_a" : "observation"}});
    s += fill_template(reset_template,
              {{"P", P},
               {"clear_state",
                gru ? fill_template("    int i;\n    for (i = 0; i < @H@; ++i) @P@_h[i] = 0.0f;\n",
                           {{"P", P}, {"H", H}})
                    : ""},
               {"first_layer_input", first},
               {"layers", layers}});
    s += fill_template(choose_template, {{"P", P}});
    out.source = std::move(s);
    return out;
}

}  // namespace detail

/// Writes `policy`'s actor as C99 (see the file comment). The header declares, for prefix P:
///
///     #define P_OBSERVATIONS, P_MASK_SIZE (the flat mask's entries), P_COMPONENTS,
///             P_STATE_SIZE (0: no memory)
///     void P_reset(void);
///     void P_logits(const float *observation, float *logits);
///     int P_act_greedy(const float *observation, const unsigned char *mask, int *action);
///     int P_act_sample(const float *observation, const unsigned char *mask, const float *u,
///                      int *action);
///
/// `mask` holds P_MASK_SIZE entries (nonzero: allowed); `action` receives one choice per
/// component; `u` holds one uniform draw in [0, 1) per component (the caller's generator). Both
/// return 0; -1 when a component has no allowed choice (the action is then untouched; with
/// memory, the state has still advanced); -2 when an observation value is NaN or infinite (the
/// action untouched and the state not advanced: the library refuses such an observation too,
/// and int8 weights would convert it with undefined behaviour); -3 when the logit of an allowed
/// choice is NaN or infinite, as a finite observation far out of the weights' range can give
/// (the action untouched, the state advanced: the library raises NonFiniteError there). Throws std::invalid_argument for a bad prefix, a
/// non-finite parameter, or observation statistics (ExportCOptions::observation_normalizer) of
/// another size than the actor's input or with a non-finite float mean, scale or clip.
inline ExportedC export_c(const ActorCritic& policy, const ExportCOptions& options = {}) {
    return detail::export_policy_c(policy.actor(), nullptr, policy.action_space(), options);
}

/// The same for a recurrent policy's actor: its GRU's state lives in the C file (P_STATE_SIZE
/// floats), advanced by every P_logits / act call and zeroed by P_reset(), which the caller
/// runs where an episode starts, as RecurrentState::reset.
inline ExportedC export_c(const RecurrentActorCritic& policy, const ExportCOptions& options = {}) {
    const RecurrentNet& actor = policy.actor();
    return detail::export_policy_c(actor.head(), actor.recurrent() ? &actor.gru() : nullptr,
                                   policy.action_space(), options);
}

}  // namespace maskrl
