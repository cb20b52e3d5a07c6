#pragma once
/// \file
/// Exports a trained actor as dependency-free C99 for a microcontroller: the weights as constant
/// arrays, the forward pass, and the most probable or a sampled action under a mask. No heap, no
/// Eigen, nothing from the C library but <math.h> (tanhf, expf, roundf, fabsf).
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
#include <stdexcept>
#include <string>
#include <vector>

#include "maskrl/action_space.hpp"
#include "maskrl/gru.hpp"
#include "maskrl/mlp.hpp"
#include "maskrl/policy.hpp"
#include "maskrl/recurrent_policy.hpp"

namespace maskrl {

/// How the weights are written.
enum class CWeights { float32, int8 };

/// What to export.
struct ExportCOptions {
    std::string prefix = "policy";     ///< C identifier prefix and file stem (policy.h, policy.c)
    CWeights weights = CWeights::float32;
};

/// The generated files and what they cost on the target.
struct ExportedC {
    std::string header, source;   ///< <prefix>.h and <prefix>.c
    long long weight_bytes = 0;   ///< constant data: weights, biases, scales (flash)
    long long scratch_bytes = 0;  ///< static buffers (RAM)
    long long macs = 0;           ///< multiply-accumulates per decision
    long long parameters = 0;     ///< the actor's parameters
};

namespace detail {

inline bool valid_c_prefix(const std::string& p) {
    if (p.empty() || p.size() > 40 || !(std::isalpha(static_cast<unsigned char>(p[0])) || p[0] == '_'))
        return false;
    return std::all_of(p.begin(), p.end(), [](char c) {
        return std::isalnum(static_cast<unsigned char>(c)) || c == '_';
    });
}

/// A float as a C literal that reads back to the same bits ("%.9g", an 'f' suffix, and
/// always a decimal point or exponent).
inline std::string c_float(float x) {
    if (!std::isfinite(x)) throw std::invalid_argument("export_c: a non-finite parameter");
    char buf[40];
    std::snprintf(buf, sizeof buf, "%.9g", static_cast<double>(x));
    std::string s = buf;
    if (s.find_first_of(".eE") == std::string::npos) s += ".0";
    return s + "f";
}

/// `values` as the body of a C array initialiser, 8 to a line.
template <class T, class Format>
std::string c_array_body(const std::vector<T>& values, Format&& format) {
    std::string out;
    for (std::size_t i = 0; i < values.size(); ++i) {
        out += (i % 8 == 0 ? "\n    " : " ") + format(values[i]) + ",";
    }
    return out + "\n";
}

}  // namespace detail

namespace detail {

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
                c_array_body(row_major, c_float) + "};\n";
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
            c_array_body(scale, c_float) + "};\n";
    out.weight_bytes += 1LL * rows * cols + 4LL * rows;
}

/// Emits a bias vector as `id`_b.
template <class V>
void emit_bias(const std::string& id, const V& b, std::string& data, ExportedC& out) {
    std::vector<float> bias(static_cast<std::size_t>(b.size()));
    for (Eigen::Index i = 0; i < b.size(); ++i) bias[static_cast<std::size_t>(i)] = b(i);
    data += "static const float " + id + "_b[" + std::to_string(b.size()) + "] = {" +
            c_array_body(bias, c_float) + "};\n";
    out.weight_bytes += 4LL * static_cast<long long>(b.size());
}

/// A call of the dense routine: out = act(W in + b).
inline std::string dense_call(const std::string& P, bool int8, const std::string& in, int n_in,
                              const std::string& dst, int n_out, const std::string& id,
                              const std::string& act) {
    return "    " + P + (int8 ? "_dense_q8(" : "_dense(") + in + ", " + std::to_string(n_in) +
           ", " + dst + ", " + std::to_string(n_out) + ", " + id + "_w, " +
           (int8 ? id + "_s, " : "") + id + "_b, " + act + ");\n";
}

/// The C files for an actor made of an optional GRU and an MLP head (see export_c).
inline ExportedC export_policy_c(const Mlp& head, const Gru* gru, const ActionSpace& space,
                                 const ExportCOptions& options) {
    const std::string& P = options.prefix;
    if (!valid_c_prefix(P))
        throw std::invalid_argument("export_c: prefix '" + P.substr(0, 60) +
                                    "' is not a C identifier of 1 to 40 characters");
    for (Eigen::Index i = 0; i < head.parameters().size(); ++i)
        if (!std::isfinite(head.parameters()(i)))
            throw std::invalid_argument("export_c: a non-finite parameter in the actor");
    if (gru)
        for (Eigen::Index i = 0; i < gru->parameters().size(); ++i)
            if (!std::isfinite(gru->parameters()(i)))
                throw std::invalid_argument("export_c: a non-finite parameter in the GRU");
    const bool int8 = options.weights == CWeights::int8;
    const int inputs = gru ? gru->input_size() : head.input_size();
    const int units = gru ? gru->hidden_size() : 0;
    ExportedC out;
    out.parameters = static_cast<long long>(head.parameters().size()) +
                     (gru ? static_cast<long long>(gru->parameters().size()) : 0);
    int widest = head.input_size();
    for (int l = 0; l < head.layer_count(); ++l) widest = std::max(widest, head.sizes()[l + 1]);
    const int quantised = std::max({widest, inputs, units});

    std::string data, layers, gru_step;
    if (gru) {
        const std::string id_i = P + "_gru_i", id_h = P + "_gru_h";
        emit_weights(id_i, gru->input_weights(), int8, data, out);
        emit_bias(id_i, gru->input_bias(), data, out);
        emit_weights(id_h, gru->hidden_weights(), int8, data, out);
        emit_bias(id_h, gru->hidden_bias(), data, out);
        out.macs += 3LL * units * (inputs + units);
        const std::string H = std::to_string(units), G = std::to_string(3 * units);
        data += "static float " + P + "_h[" + H + "], " + P + "_gx[" + G + "], " + P + "_gh[" + G +
                "];\n";
        out.scratch_bytes += 4LL * (units + 6 * units);
        gru_step =
            "\n/* One GRU step (gates r, z, n): h = (1 - z) n + z h. */\n"
            "static void " + P + "_gru_step(const float *x) {\n"
            "    int i;\n" +
            dense_call(P, int8, "x", inputs, P + "_gx", 3 * units, id_i, "0") +
            dense_call(P, int8, P + "_h", units, P + "_gh", 3 * units, id_h, "0") +
            "    for (i = 0; i < " + H + "; ++i) {\n"
            "        const float r = 1.0f / (1.0f + expf(-(" + P + "_gx[i] + " + P + "_gh[i])));\n"
            "        const float z = 1.0f / (1.0f + expf(-(" + P + "_gx[" + H + " + i] + " + P +
            "_gh[" + H + " + i])));\n"
            "        const float n = tanhf(" + P + "_gx[" + G + " - " + H + " + i] + r * " + P +
            "_gh[" + G + " - " + H + " + i]);\n"
            "        " + P + "_gx[i] = (1.0f - z) * n + z * " + P + "_h[i];\n"
            "    }\n"
            "    for (i = 0; i < " + H + "; ++i) " + P + "_h[i] = " + P + "_gx[i];\n"
            "}\n";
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
        const std::string in = l % 2 == 0 ? P + "_a" : P + "_b";
        const std::string dst =
            l + 1 == head.layer_count() ? "logits" : (l % 2 == 0 ? P + "_b" : P + "_a");
        layers += dense_call(P, int8, in, cols, dst, rows, id, act);
    }
    const std::string widest_s = std::to_string(widest);
    out.scratch_bytes += (head.layer_count() > 1 ? 2LL : 1LL) * 4 * widest +
                         (int8 ? 1LL * quantised : 0) + 4LL * space.size();

    // ---- header ----
    std::string guard = P + "_H";
    for (char& c : guard) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
    std::string nvec, shape = std::to_string(inputs);
    for (std::size_t c = 0; c < space.nvec.size(); ++c)
        nvec += (c ? ", " : "") + std::to_string(space.nvec[c]);
    if (gru) shape += " -> GRU " + std::to_string(units);
    for (std::size_t i = 1; i < head.sizes().size(); ++i) shape += " x " + std::to_string(head.sizes()[i]);
    const std::string memory =
        gru ? " * It has memory: " + P + "_logits and the act functions advance the GRU state;\n"
              " * call " + P + "_reset() when an episode starts.\n"
            : "";
    out.header =
        "/* " + P + ".h: a masked policy exported by maskrl (" +
        (int8 ? "int8 weights, per-channel scales, int32 accumulation" : "float32 weights") +
        ").\n * Actor " + shape + (head.activation() == Activation::relu ? ", ReLU" : ", tanh") +
        "; action space " + space.describe() + ".\n" + memory +
        " * No heap; static scratch: not re-entrant. C99, <math.h> only. */\n"
        "#ifndef " + guard + "\n#define " + guard + "\n\n#ifdef __cplusplus\nextern \"C\" {\n#endif\n\n"
        "#define " + P + "_OBSERVATIONS " + std::to_string(inputs) + "\n"
        "#define " + P + "_MASK_SIZE " + std::to_string(space.size()) + "\n"
        "#define " + P + "_COMPONENTS " + std::to_string(space.components()) + "\n"
        "#define " + P + "_STATE_SIZE " + std::to_string(units) + "\n\n"
        "/* Choices per component, in order: " + nvec + ". */\n"
        "extern const int " + P + "_choices[" + P + "_COMPONENTS];\n\n"
        "/* Forgets the memory (zero state; nothing to do without a GRU). */\n"
        "void " + P + "_reset(void);\n\n"
        "/* The actor's output for one observation (" + P + "_MASK_SIZE logits). */\n"
        "void " + P + "_logits(const float *observation, float *logits);\n\n"
        "/* The most probable allowed choice of each component into action[" + P +
        "_COMPONENTS];\n"
        " * mask: " + P + "_MASK_SIZE entries, nonzero = allowed. Returns 0, or -1 when a "
        "component\n * has no allowed choice (action untouched). */\n"
        "int " + P + "_act_greedy(const float *observation, const unsigned char *mask, int *action);\n\n"
        "/* As " + P + "_act_greedy, drawing each component's choice from the masked softmax with\n"
        " * u[c], a uniform draw in [0, 1) from the caller's generator. */\n"
        "int " + P + "_act_sample(const float *observation, const unsigned char *mask, const float *u,\n"
        "                   int *action);\n\n"
        "#ifdef __cplusplus\n}\n#endif\n\n#endif\n";

    // ---- source ----
    std::string s;
    s += "/* " + P + ".c: generated by maskrl's export_c; see " + P + ".h. */\n";
    s += "#include \"" + P + ".h\"\n\n#include <math.h>\n\n";
    s += "const int " + P + "_choices[" + P + "_COMPONENTS] = {" + nvec + "};\n\n";
    s += data + "\n";
    if (head.layer_count() > 1)
        s += "static float " + P + "_a[" + widest_s + "], " + P + "_b[" + widest_s + "];\n";
    else
        s += "static float " + P + "_a[" + widest_s + "];\n";
    s += "static float " + P + "_out[" + P + "_MASK_SIZE];\n";
    if (!int8) {
        s += "\n/* out = act(W in + b); W row-major (n_out x n_in); act 0 none, 1 ReLU, 2 tanh */\n"
             "static void " + P + "_dense(const float *in, int n_in, float *out, int n_out,\n"
             "                         const float *w, const float *b, int act) {\n"
             "    int r, c;\n"
             "    for (r = 0; r < n_out; ++r) {\n"
             "        const float *row = w + (long)r * n_in;\n"
             "        float sum = 0.0f;\n"
             "        for (c = 0; c < n_in; ++c) sum += row[c] * in[c];\n"
             "        sum += b[r];\n"
             "        out[r] = act == 1 ? (sum > 0.0f ? sum : 0.0f) : act == 2 ? tanhf(sum) : sum;\n"
             "    }\n"
             "}\n";
    } else {
        s += "static signed char " + P + "_q[" + std::to_string(quantised) + "];\n";
        s += "\n/* The int8 layer: the input quantised with one scale (its largest magnitude / 127),\n"
             " * int32 sums of int8 products, then each row's weight scale, the bias and act. */\n"
             "static void " + P + "_dense_q8(const float *in, int n_in, float *out, int n_out,\n"
             "                            const signed char *w, const float *ws, const float *b,\n"
             "                            int act) {\n"
             "    int r, c;\n"
             "    float largest = 0.0f, scale;\n"
             "    for (c = 0; c < n_in; ++c)\n"
             "        if (fabsf(in[c]) > largest) largest = fabsf(in[c]);\n"
             "    scale = largest > 0.0f ? largest / 127.0f : 1.0f;\n"
             "    for (c = 0; c < n_in; ++c) {\n"
             "        float v = roundf(in[c] / scale);\n"
             "        " + P + "_q[c] = (signed char)(v > 127.0f ? 127.0f : v < -127.0f ? -127.0f : v);\n"
             "    }\n"
             "    for (r = 0; r < n_out; ++r) {\n"
             "        const signed char *row = w + (long)r * n_in;\n"
             "        long sum = 0;\n"
             "        float y;\n"
             "        for (c = 0; c < n_in; ++c) sum += (long)row[c] * (long)" + P + "_q[c];\n"
             "        y = (float)sum * (ws[r] * scale) + b[r];\n"
             "        out[r] = act == 1 ? (y > 0.0f ? y : 0.0f) : act == 2 ? tanhf(y) : y;\n"
             "    }\n"
             "}\n";
    }
    s += gru_step;
    s += "\nvoid " + P + "_reset(void) {\n";
    s += gru ? "    int i;\n    for (i = 0; i < " + std::to_string(units) + "; ++i) " + P +
                   "_h[i] = 0.0f;\n"
             : "";
    s += "}\n";
    s += "\nvoid " + P + "_logits(const float *observation, float *logits) {\n"
         "    int i;\n";
    if (gru)
        s += "    " + P + "_gru_step(observation);\n"
             "    for (i = 0; i < " + std::to_string(units) + "; ++i) " + P + "_a[i] = " + P + "_h[i];\n";
    else
        s += "    for (i = 0; i < " + P + "_OBSERVATIONS; ++i) " + P + "_a[i] = observation[i];\n";
    s += layers + "}\n";
    s += "\n/* u == 0: the most probable allowed choice; else drawn with u from the masked softmax. */\n"
         "static int " + P + "_choose(const float *observation, const unsigned char *mask,\n"
         "                         const float *u, int *action) {\n"
         "    int c, a, first = 0;\n"
         "    " + P + "_logits(observation, " + P + "_out);\n"
         "    for (c = 0; c < " + P + "_COMPONENTS; ++c) {\n"
         "        const int n = " + P + "_choices[c];\n"
         "        int any = 0;\n"
         "        for (a = 0; a < n; ++a) any = any || mask[first + a];\n"
         "        if (!any) return -1;\n"
         "        first += n;\n"
         "    }\n"
         "    first = 0;\n"
         "    for (c = 0; c < " + P + "_COMPONENTS; ++c) {\n"
         "        const int n = " + P + "_choices[c];\n"
         "        int best = -1;\n"
         "        for (a = 0; a < n; ++a)\n"
         "            if (mask[first + a] && (best < 0 || " + P + "_out[first + a] > " + P +
         "_out[first + best]))\n"
         "                best = a;\n"
         "        if (u != 0) {\n"
         "            float total = 0.0f, cumulative = 0.0f;\n"
         "            int last = best;\n"
         "            const float top = " + P + "_out[first + best];\n"
         "            for (a = 0; a < n; ++a)\n"
         "                if (mask[first + a]) total += expf(" + P + "_out[first + a] - top);\n"
         "            for (a = 0; a < n; ++a) {\n"
         "                if (!mask[first + a]) continue;\n"
         "                last = a;\n"
         "                cumulative += expf(" + P + "_out[first + a] - top) / total;\n"
         "                if (u[c] < cumulative) break;\n"
         "            }\n"
         "            best = last;\n"
         "        }\n"
         "        action[c] = best;\n"
         "        first += n;\n"
         "    }\n"
         "    return 0;\n"
         "}\n";
    s += "\nint " + P + "_act_greedy(const float *observation, const unsigned char *mask, int *action) {\n"
         "    return " + P + "_choose(observation, mask, 0, action);\n}\n";
    s += "\nint " + P + "_act_sample(const float *observation, const unsigned char *mask, const float *u,\n"
         "                   int *action) {\n"
         "    return " + P + "_choose(observation, mask, u, action);\n}\n";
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
/// return 0, or -1 when a component has no allowed choice (the action is then untouched; with
/// memory, the state has still advanced). Throws std::invalid_argument for a bad prefix or a
/// non-finite parameter.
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
