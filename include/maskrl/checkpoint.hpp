#pragma once
/// \file
/// Versioned binary checkpoints of policies and training state.
///
/// File layout (all integers little-endian):
///
///     "MASKRLCK"            8 bytes  magic
///     version               u32      format version (checkpoint_version)
///     section count         u32
///     payload length        u64      bytes of the sections that follow
///     sections              name length u32, name, data length u64, data
///     checksum              u64      FNV-1a 64 of every byte before it
///
/// Sections hold the actor and critic (activation, layer sizes, parameters; a conv trunk's grid
/// and layers in "actor.conv" and "critic.conv", its parameters first in the network's),
/// optionally the optimiser state, generators, counters, and free-form metadata (the example
/// stores JSON). Reading checks size, magic, version, length and checksum before parsing
/// anything, and every parse is bounds-checked, so a truncated, corrupt or foreign file gives a
/// CheckpointError that names the file and the problem. Writing goes to a temporary file that
/// is flushed, synced and renamed over the target, so a crash mid-save leaves the previous
/// checkpoint intact.

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <map>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>
#include <vector>
#if __has_include(<unistd.h>) && __has_include(<fcntl.h>)
#include <fcntl.h>
#include <unistd.h>
#endif

#include "maskrl/adam.hpp"
#include "maskrl/conv.hpp"
#include "maskrl/detail/finite.hpp"
#include "maskrl/detail/fnv1a.hpp"
#include "maskrl/file_io.hpp"
#include "maskrl/gru.hpp"
#include "maskrl/mlp.hpp"
#include "maskrl/observation_normalizer.hpp"
#include "maskrl/policy.hpp"
#include "maskrl/ppo_config.hpp"
#include "maskrl/random.hpp"
#include "maskrl/recurrent_policy.hpp"

namespace maskrl {

/// Format version this build writes and reads.
inline constexpr std::uint32_t checkpoint_version = 1;

/// A checkpoint that cannot be read or written; the message names the file and the problem.
class CheckpointError : public FileError {
public:
    using FileError::FileError;
};

/// Named binary sections, the unit a checkpoint file stores.
using CheckpointSections = std::map<std::string, std::string>;

namespace detail {

/// Appends little-endian values to a byte string.
class ByteWriter {
public:
    void u32(std::uint32_t v) { put(v, 4); }
    void u64(std::uint64_t v) { put(v, 8); }
    void i32(std::int32_t v) { put(static_cast<std::uint32_t>(v), 4); }
    void f64(double v) {
        std::uint64_t bits;
        std::memcpy(&bits, &v, 8);
        u64(bits);
    }
    void floats(const float* data, std::size_t n) {
        for (std::size_t i = 0; i < n; ++i) {
            std::uint32_t bits;
            std::memcpy(&bits, data + i, 4);
            u32(bits);
        }
    }
    void bytes(std::string_view s) { out_.append(s); }
    std::string& str() { return out_; }

private:
    void put(std::uint64_t v, int n) {
        for (int i = 0; i < n; ++i) out_.push_back(static_cast<char>((v >> (8 * i)) & 0xff));
    }
    std::string out_;
};

/// Reads little-endian values with bounds checks; errors name `what_` (file and section).
class ByteReader {
public:
    ByteReader(std::string_view data, std::string what) : data_(data), what_(std::move(what)) {}
    std::uint32_t u32() { return static_cast<std::uint32_t>(get(4)); }
    std::uint64_t u64() { return get(8); }
    std::int32_t i32() { return static_cast<std::int32_t>(u32()); }
    double f64() {
        const std::uint64_t bits = u64();
        double v;
        std::memcpy(&v, &bits, 8);
        return v;
    }
    void floats(float* out, std::size_t n) {
        need(4 * n);
        for (std::size_t i = 0; i < n; ++i) {
            const std::uint32_t bits = u32();
            std::memcpy(out + i, &bits, 4);
        }
    }
    std::string_view bytes(std::size_t n) {
        need(n);
        std::string_view s = data_.substr(pos_, n);
        pos_ += n;
        return s;
    }
    std::size_t remaining() const { return data_.size() - pos_; }
    [[noreturn]] void fail(const std::string& problem) const {
        throw CheckpointError(what_ + ": " + problem);
    }
    void need(std::size_t n) const {
        if (n > remaining())
            fail("truncated: needs " + std::to_string(n) + " more bytes at offset " +
                 std::to_string(pos_) + ", only " + std::to_string(remaining()) + " left");
    }

private:
    std::uint64_t get(int n) {
        need(static_cast<std::size_t>(n));
        std::uint64_t v = 0;
        for (int i = 0; i < n; ++i)
            v |= static_cast<std::uint64_t>(static_cast<unsigned char>(data_[pos_ + i])) << (8 * i);
        pos_ += n;
        return v;
    }
    std::string_view data_;
    std::size_t pos_ = 0;
    std::string what_;
};

inline constexpr char checkpoint_magic[8] = {'M', 'A', 'S', 'K', 'R', 'L', 'C', 'K'};
inline constexpr std::size_t checkpoint_header_size = 8 + 4 + 4 + 8;

}  // namespace detail

/// Serialises sections into the file format (header, sections, checksum).
inline std::string encode_checkpoint(const CheckpointSections& sections) {
    detail::ByteWriter body;
    for (const auto& [name, data] : sections) {
        body.u32(static_cast<std::uint32_t>(name.size()));
        body.bytes(name);
        body.u64(data.size());
        body.bytes(data);
    }
    detail::ByteWriter file;
    file.bytes(std::string_view(detail::checkpoint_magic, 8));
    file.u32(checkpoint_version);
    file.u32(static_cast<std::uint32_t>(sections.size()));
    file.u64(body.str().size());
    file.bytes(body.str());
    file.u64(detail::fnv1a64(file.str()));
    return std::move(file.str());
}

/// Parses the file format; `origin` (usually the path) prefixes every error message.
inline CheckpointSections decode_checkpoint(std::string_view bytes, const std::string& origin) {
    const auto fail = [&](const std::string& problem) -> void {
        throw CheckpointError(origin + ": " + problem);
    };
    if (bytes.empty()) fail("empty file (0 bytes), not a maskrl checkpoint");
    if (bytes.size() < 8 || std::memcmp(bytes.data(), detail::checkpoint_magic,
                                        std::min<std::size_t>(8, bytes.size())) != 0)
        fail("not a maskrl checkpoint (bad magic bytes)");
    if (bytes.size() < detail::checkpoint_header_size + 8)
        fail("truncated: " + std::to_string(bytes.size()) + " bytes is shorter than the header");
    detail::ByteReader header(bytes.substr(8, detail::checkpoint_header_size - 8), origin);
    const std::uint32_t version = header.u32();
    const std::uint32_t count = header.u32();
    const std::uint64_t payload = header.u64();
    if (version != checkpoint_version)
        fail("format version " + std::to_string(version) + ", this build reads version " +
             std::to_string(checkpoint_version));
    const std::uint64_t expected = detail::checkpoint_header_size + payload + 8;
    if (payload > bytes.size() || expected != bytes.size())
        fail("truncated or padded: header says " + std::to_string(expected) + " bytes, file has " +
             std::to_string(bytes.size()));
    detail::ByteReader tail(bytes.substr(bytes.size() - 8), origin);
    if (tail.u64() != detail::fnv1a64(bytes.substr(0, bytes.size() - 8)))
        fail("corrupt: checksum mismatch");
    detail::ByteReader body(bytes.substr(detail::checkpoint_header_size, payload),
                            origin + " (sections)");
    CheckpointSections sections;
    for (std::uint32_t s = 0; s < count; ++s) {
        const std::uint32_t name_size = body.u32();
        if (name_size > 256) body.fail("section name of " + std::to_string(name_size) + " bytes");
        std::string name(body.bytes(name_size));
        const std::uint64_t size = body.u64();
        if (size > body.remaining()) body.fail("section '" + name + "' runs past the end");
        // a second section of one name would replace the first without a word
        if (!sections.emplace(name, std::string(body.bytes(static_cast<std::size_t>(size))))
                 .second)
            body.fail("section '" + name.substr(0, 80) + "' appears twice");
    }
    if (body.remaining() != 0) fail("trailing bytes after the last section");
    return sections;
}

/// Largest checkpoint file read (1 GiB: the paper's networks with Adam state take 55 MB).
inline constexpr std::uint64_t max_checkpoint_bytes = std::uint64_t{1} << 30;

/// Writes sections to `path` atomically (write_file_atomically; its errors as CheckpointError).
inline void write_checkpoint_file(const std::filesystem::path& path,
                                  const CheckpointSections& sections) {
    try {
        write_file_atomically(path, encode_checkpoint(sections));
    } catch (const CheckpointError&) {
        throw;
    } catch (const FileError& e) {
        throw CheckpointError(e.what());
    }
}

/// Reads and validates a checkpoint file (read_regular_file's errors as CheckpointError).
inline CheckpointSections read_checkpoint_file(const std::filesystem::path& path) {
    std::string bytes;
    try {
        bytes = read_regular_file(path, max_checkpoint_bytes, path.string());
    } catch (const CheckpointError&) {
        throw;
    } catch (const FileError& e) {
        throw CheckpointError(e.what());
    }
    return decode_checkpoint(bytes, path.string());
}

/// Serialises a conv trunk ("actor.conv", "critic.conv"): its grid (channels, height, width),
/// its layer count, and per layer its kind (0 conv, 1 maxpool2), output planes and kernel.
inline std::string encode_conv(const ConvStack& trunk) {
    detail::ByteWriter w;
    const GridShape grid = trunk.input_shape();
    for (int extent : {grid.channels, grid.height, grid.width})
        w.u32(static_cast<std::uint32_t>(extent));
    w.u32(static_cast<std::uint32_t>(trunk.layers().size()));
    for (const ConvLayer& layer : trunk.layers()) {
        w.u32(static_cast<std::uint32_t>(layer.kind));
        w.u32(static_cast<std::uint32_t>(layer.out_channels));
        w.u32(static_cast<std::uint32_t>(layer.kernel));
    }
    return std::move(w.str());
}

/// Parses a trunk written by encode_conv; `what` names it in errors (a layer that does not fit
/// its grid, as ConvStack's constructor says).
inline ConvStack decode_conv(std::string_view data, const std::string& what) {
    detail::ByteReader r(data, what);
    GridShape grid;
    for (int* extent : {&grid.channels, &grid.height, &grid.width}) {
        const std::uint32_t x = r.u32();
        if (x < 1 || x > static_cast<std::uint32_t>(ConvStack::max_extent))
            r.fail("implausible grid extent " + std::to_string(x));
        *extent = static_cast<int>(x);
    }
    const std::uint32_t count = r.u32();
    if (count < 1 || count > static_cast<std::uint32_t>(ConvStack::max_layers))
        r.fail("implausible conv layer count " + std::to_string(count));
    r.need(12 * static_cast<std::size_t>(count));
    std::vector<ConvLayer> layers(count);
    for (ConvLayer& layer : layers) {
        const std::uint32_t kind = r.u32(), out = r.u32(), kernel = r.u32();
        if (kind > 1) r.fail("unknown conv layer kind " + std::to_string(kind));
        if (out > static_cast<std::uint32_t>(ConvLayer::max_out_channels) ||
            kernel > static_cast<std::uint32_t>(ConvLayer::max_kernel))
            r.fail("implausible conv layer (" + std::to_string(out) + " planes, kernel " +
                   std::to_string(kernel) + ")");
        layer = kind == 1 ? ConvLayer::maxpool2()
                          : ConvLayer::conv(static_cast<int>(out), static_cast<int>(kernel));
    }
    if (r.remaining() != 0) r.fail("trailing bytes after the conv layers");
    try {
        return ConvStack(grid, std::move(layers));
    } catch (const std::invalid_argument& e) {
        r.fail(e.what());
    }
    return {};
}

/// Serialises a network: activation, dense layer sizes, parameters (a conv trunk's first; its
/// shape goes in a section of its own, encode_conv).
inline std::string encode_mlp(const Mlp& net) {
    detail::ByteWriter w;
    w.u32(static_cast<std::uint32_t>(net.activation()));
    w.u32(static_cast<std::uint32_t>(net.sizes().size()));
    for (int s : net.sizes()) w.i32(s);
    w.u64(static_cast<std::uint64_t>(net.parameters().size()));
    w.floats(net.parameters().data(), static_cast<std::size_t>(net.parameters().size()));
    return std::move(w.str());
}

/// Parses a network written by encode_mlp (behind `trunk`, when given); `what` names it in
/// errors.
inline Mlp decode_mlp(std::string_view data, const std::string& what,
                      const ConvStack& trunk = {}) {
    detail::ByteReader r(data, what);
    const std::uint32_t activation = r.u32();
    if (activation > 1) r.fail("unknown activation " + std::to_string(activation));
    const std::uint32_t layers = r.u32();
    if (layers < 2 || layers > 64) r.fail("implausible layer count " + std::to_string(layers));
    std::vector<int> sizes(layers);
    for (std::size_t l = 0; l < sizes.size(); ++l) {  // the limits of Mlp's constructor
        sizes[l] = r.i32();
        const int most = l == 0 ? Mlp::max_input_size : Mlp::max_layer_size;
        if (sizes[l] <= 0 || sizes[l] > most)
            r.fail("implausible size " + std::to_string(sizes[l]) + " of layer " +
                   std::to_string(l) + " (expected 1 to " + std::to_string(most) + ")");
    }
    // Check the claimed shape against the bytes present before allocating anything, so a
    // hostile file cannot make us reserve gigabytes.
    if (!trunk.empty() && sizes[0] != trunk.output_size())
        r.fail("its dense layers take " + std::to_string(sizes[0]) + " inputs, its conv trunk (" +
               trunk.describe() + ") gives " + std::to_string(trunk.output_size()));
    std::uint64_t expected = static_cast<std::uint64_t>(trunk.parameter_count());
    for (std::size_t l = 0; l + 1 < sizes.size(); ++l)
        expected += static_cast<std::uint64_t>(sizes[l + 1]) * (sizes[l] + 1);
    const std::uint64_t count = r.u64();
    if (count != expected)
        r.fail("parameter count " + std::to_string(count) + " does not match the layer sizes (" +
               std::to_string(expected) + ")");
    r.need(static_cast<std::size_t>(count) * 4);
    Mlp net(sizes, static_cast<Activation>(activation), trunk);
    r.floats(net.parameters().data(), static_cast<std::size_t>(count));
    if (r.remaining() != 0) r.fail("trailing bytes after the parameters");
    for (Eigen::Index i = 0; i < net.parameters().size(); ++i)
        if (!detail::is_finite(net.parameters()(i))) r.fail("non-finite parameter at index " +
                                                        std::to_string(i));
    return net;
}

/// Serialises an Adam state.
inline std::string encode_adam(const AdamState& s) {
    detail::ByteWriter w;
    w.u64(static_cast<std::uint64_t>(s.steps));
    w.u64(static_cast<std::uint64_t>(s.first_moment.size()));
    w.floats(s.first_moment.data(), static_cast<std::size_t>(s.first_moment.size()));
    w.floats(s.second_moment.data(), static_cast<std::size_t>(s.second_moment.size()));
    return std::move(w.str());
}

/// Parses an Adam state for `expected_size` parameters.
inline AdamState decode_adam(std::string_view data, Eigen::Index expected_size,
                             const std::string& what) {
    detail::ByteReader r(data, what);
    const auto steps = static_cast<long long>(r.u64());
    const std::uint64_t n = r.u64();
    if (n != static_cast<std::uint64_t>(expected_size))
        r.fail("optimiser state for " + std::to_string(n) + " parameters, network has " +
               std::to_string(expected_size));
    r.need(static_cast<std::size_t>(n) * 8);
    // an optimiser step count beyond 2^53 (no run gets near: one step per minibatch) would
    // make the bias corrections meaningless
    if (steps < 0 || steps > (1LL << 53))
        r.fail("field 'steps' = " + std::to_string(static_cast<std::uint64_t>(steps)) +
               ", expected 0 to 2^53");
    AdamState s;
    s.reset(expected_size);
    s.steps = steps;
    r.floats(s.first_moment.data(), n);
    r.floats(s.second_moment.data(), n);
    if (r.remaining() != 0) r.fail("trailing bytes after the optimiser state");
    for (Eigen::Index i = 0; i < expected_size; ++i) {
        if (!detail::is_finite(s.first_moment(i)))
            r.fail("field 'first_moment' has a non-finite value at index " + std::to_string(i));
        if (!detail::is_finite(s.second_moment(i)) || s.second_moment(i) < 0.0f)
            r.fail("field 'second_moment' has " +
                   std::string(detail::is_finite(s.second_moment(i)) ? "a negative" : "a non-finite") +
                   " value at index " + std::to_string(i));
    }
    return s;
}

/// Serialises generator states.
inline std::string encode_rngs(const std::vector<Rng::State>& states) {
    detail::ByteWriter w;
    w.u64(states.size());
    for (const auto& s : states) {
        for (auto word : s.words) w.u64(word);
        w.u64(s.has_spare);
        w.f64(s.spare);
    }
    return std::move(w.str());
}

/// Parses generator states.
inline std::vector<Rng::State> decode_rngs(std::string_view data, const std::string& what) {
    detail::ByteReader r(data, what);
    const std::uint64_t n = r.u64();
    if (n > 1'000'000) r.fail("implausible generator count " + std::to_string(n));
    r.need(static_cast<std::size_t>(n) * 48);
    if (n == 0) r.fail("no generator states");
    std::vector<Rng::State> states(static_cast<std::size_t>(n));
    for (std::size_t k = 0; k < states.size(); ++k) {
        auto& s = states[k];
        for (auto& word : s.words) word = r.u64();
        s.has_spare = r.u64();
        s.spare = r.f64();
        // xoshiro256** never leaves the all-zero state, and never reaches it: such a state
        // would draw zeros for ever (and hang a rejection loop)
        if (s.words == std::array<std::uint64_t, 4>{})
            r.fail("generator " + std::to_string(k) + " has the all-zero state, which xoshiro "
                   "never reaches");
        if (s.has_spare > 1) r.fail("generator " + std::to_string(k) + ": field 'has_spare' = " +
                                    std::to_string(s.has_spare) + ", expected 0 or 1");
        if (!detail::is_finite(s.spare))
            r.fail("generator " + std::to_string(k) + ": field 'spare' is not finite");
    }
    if (r.remaining() != 0) r.fail("trailing bytes after the generator states");
    return states;
}

/// Looks up a section, with an error naming the file if it is absent.
inline const std::string& require_section(const CheckpointSections& sections,
                                          const std::string& name, const std::string& origin) {
    const auto it = sections.find(name);
    if (it == sections.end())
        throw CheckpointError(origin + ": missing section '" + name + "'");
    return it->second;
}

/// The spaces a policy was made for: its observation size and its action space.
struct PolicySpaces {
    int observation_size = 0;
    ActionSpace actions;

    bool operator==(const PolicySpaces&) const = default;
};

/// Serialises PolicySpaces ("space" section): observation size, the space's kind (0
/// Discrete, 1 MultiDiscrete, 2 MultiBinary), its component count and sizes.
inline std::string encode_spaces(const PolicySpaces& s) {
    detail::ByteWriter w;
    w.u32(static_cast<std::uint32_t>(s.observation_size));
    w.u32(static_cast<std::uint32_t>(s.actions.kind));
    w.u32(static_cast<std::uint32_t>(s.actions.nvec.size()));
    for (int n : s.actions.nvec) w.i32(n);
    return std::move(w.str());
}

/// Parses a "space" section; `what` names it in errors.
inline PolicySpaces decode_spaces(std::string_view data, const std::string& what) {
    detail::ByteReader r(data, what);
    PolicySpaces s;
    const std::uint32_t observation_size = r.u32();
    if (observation_size < 1 || observation_size > (1u << 24))
        r.fail("implausible observation size " + std::to_string(observation_size));
    s.observation_size = static_cast<int>(observation_size);
    const std::uint32_t kind = r.u32();
    if (kind > 2) r.fail("unknown action space kind " + std::to_string(kind));
    const std::uint32_t components = r.u32();
    if (components < 1 || components > static_cast<std::uint32_t>(ActionSpace::max_components))
        r.fail("implausible component count " + std::to_string(components));
    r.need(4 * static_cast<std::size_t>(components));
    s.actions.kind = static_cast<ActionSpace::Kind>(kind);
    for (std::uint32_t c = 0; c < components; ++c) s.actions.nvec.push_back(r.i32());
    try {
        s.actions.validate();
    } catch (const std::invalid_argument& e) {
        r.fail(e.what());
    }
    if (r.remaining() != 0) r.fail("trailing bytes after the action space");
    return s;
}

/// Adds the policy's networks ("actor", "critic") and the spaces they were made for ("space")
/// to `sections`, so that a reader needs no shapes of its own.
inline void store_policy(CheckpointSections& sections, const ActorCritic& policy) {
    sections["actor"] = encode_mlp(policy.actor());
    sections["critic"] = encode_mlp(policy.critic());
    using Named = std::pair<const char*, const Mlp*>;
    for (const auto& [name, net] :
         {Named{"actor.conv", &policy.actor()}, Named{"critic.conv", &policy.critic()}}) {
        if (net->trunk().empty())
            sections.erase(name);
        else
            sections[name] = encode_conv(net->trunk());
    }
    sections["space"] = encode_spaces({policy.observation_size(), policy.action_space()});
}

namespace detail {

/// The action space recorded beside a policy whose actor head is `actor` (from the head's
/// shape in files without a "space" section), checked against the head, `observation_size`
/// and `action_count` (0 skips a check). `inputs` is what the policy reads (the head's inputs,
/// or its GRU's).
inline ActionSpace checked_space(const CheckpointSections& sections, const std::string& origin,
                                 int inputs, int outputs, int observation_size, int action_count) {
    ActionSpace space;
    if (const auto it = sections.find("space"); it == sections.end()) {
        // an older file: one Discrete component, which must fit one
        if (outputs < 1 || outputs > ActionSpace::max_choices)
            throw CheckpointError(origin + ": no \"space\" section, and its actor's " +
                                  std::to_string(outputs) +
                                  " outputs are not one Discrete component (1 to " +
                                  std::to_string(ActionSpace::max_choices) + " choices)");
        space = ActionSpace::discrete(outputs);
    } else {
        const PolicySpaces spaces = decode_spaces(it->second, origin + " (space)");
        if (spaces.observation_size != inputs || spaces.actions.size() != outputs)
            throw CheckpointError(origin + ": its space (" +
                                  std::to_string(spaces.observation_size) + " observation values, " +
                                  spaces.actions.describe() + ") does not fit its actor (" +
                                  std::to_string(inputs) + " inputs, " + std::to_string(outputs) +
                                  " outputs)");
        space = spaces.actions;
    }
    if (observation_size > 0 && inputs != observation_size)
        throw CheckpointError(origin + ": the policy takes " + std::to_string(inputs) +
                              " observation values, the environment gives " +
                              std::to_string(observation_size));
    if (action_count > 0 && outputs != action_count)
        throw CheckpointError(origin + ": the policy has " + std::to_string(outputs) +
                              " actions, the environment " + std::to_string(action_count));
    return space;
}

inline ActionSpace checked_space(const CheckpointSections& sections, const std::string& origin,
                                 const Mlp& actor, int observation_size, int action_count) {
    return checked_space(sections, origin, actor.input_size(), actor.output_size(),
                         observation_size, action_count);
}

/// `recorded` (the file's space) against the space the caller acts in: a file with a "space"
/// section must name exactly `expected`; one written before the section existed records only
/// the head's size (`recorded` is then Discrete(outputs)) and takes `expected` when the sizes
/// agree.
inline ActionSpace expected_space(const CheckpointSections& sections, const std::string& origin,
                                  const ActionSpace& recorded, const ActionSpace& expected) {
    expected.validate();
    if (sections.count("space") == 0 ? recorded.size() != expected.size() : recorded != expected)
        throw CheckpointError(origin + ": the policy acts in " + recorded.describe() +
                              ", the environment in " + expected.describe());
    return expected;
}

}  // namespace detail

/// Reads the policy from `sections` (its shapes come from the file), checking that it fits
/// `observation_size` and `action_count` (pass 0 to skip a check). Files written before the
/// "space" section existed are read from the networks' shapes alone. Sizes alone cannot tell
/// MultiDiscrete([4, 3, 5]) from MultiDiscrete([6, 6]): prefer the overload with the space.
/// The networks alone: a policy trained on normalised observations needs the statistics
/// load_observation_normalizer reads as well.
inline ActorCritic load_policy(const CheckpointSections& sections, const std::string& origin,
                               int observation_size = 0, int action_count = 0) {
    if (sections.count("actor.gru") || sections.count("critic.gru"))
        throw CheckpointError(origin + ": it holds a recurrent policy (a GRU in its actor or "
                                       "critic); read it with load_recurrent_policy");
    const auto network = [&](const std::string& name) {
        ConvStack trunk;
        if (const auto it = sections.find(name + ".conv"); it != sections.end())
            trunk = decode_conv(it->second, origin + " (" + name + ".conv)");
        return decode_mlp(require_section(sections, name, origin), origin + " (" + name + ")",
                          trunk);
    };
    Mlp actor = network("actor");
    Mlp critic = network("critic");
    if (actor.input_size() != critic.input_size() || critic.output_size() != 1 ||
        actor.trunk().input_shape() != critic.trunk().input_shape())
        throw CheckpointError(origin + ": actor and critic do not fit together");
    ActionSpace space = detail::checked_space(sections, origin, actor, observation_size,
                                              action_count);
    return ActorCritic(std::move(actor), std::move(critic), std::move(space));
}

/// Reads the policy from `sections` for an environment of `observation_size` values acting in
/// `space`: a policy recorded for another space (its kind or any component's size) is refused
/// by name, as CheckpointError. A file without a "space" section (written before it existed)
/// is read as a policy for `space` when its head has space.size() outputs. A conv policy's grid
/// is checked only for its size here (observation_size): the overload for an environment, or
/// ActorCritic::require_grid_of, checks its shape too.
inline ActorCritic load_policy(const CheckpointSections& sections, const std::string& origin,
                               int observation_size, const ActionSpace& space) {
    ActorCritic loaded = load_policy(sections, origin, observation_size, 0);
    ActionSpace checked = detail::expected_space(sections, origin, loaded.action_space(), space);
    return ActorCritic(std::move(loaded.actor()), std::move(loaded.critic()), std::move(checked));
}

/// Reads the policy for `env`: its observation size and action space (see above), and for a
/// conv policy the grid `env` declares.
template <Environment E>
ActorCritic load_policy(const CheckpointSections& sections, const std::string& origin,
                        const E& env) {
    ActorCritic policy =
        load_policy(sections, origin, observation_size_of(env), action_space_of(env));
    try {
        policy.require_grid_of(env, origin);
    } catch (const std::invalid_argument& e) {
        throw CheckpointError(e.what());
    }
    return policy;
}

namespace detail {

/// Reads NetworkConfig::conv as encode_ppo_config writes it: "-" (none), or layers joined by
/// commas, each "conv<planes>k<kernel>" or "maxpool2".
inline std::vector<ConvLayer> parse_conv_layers(const std::string& text, const std::string& what) {
    std::vector<ConvLayer> layers;
    if (text == "-") return layers;
    std::istringstream items(text);
    for (std::string item; std::getline(items, item, ',');) {
        if (item == "maxpool2") {
            layers.push_back(ConvLayer::maxpool2());
            continue;
        }
        int planes = 0, kernel = 0;
        const char* end = item.data() + item.size();
        const auto k = item.find('k');
        bool ok = item.rfind("conv", 0) == 0 && k != std::string::npos && k > 4;
        if (ok) {
            const auto a = std::from_chars(item.data() + 4, item.data() + k, planes);
            const auto b = std::from_chars(item.data() + k + 1, end, kernel);
            ok = a.ec == std::errc() && a.ptr == item.data() + k && b.ec == std::errc() &&
                 b.ptr == end;
        }
        if (!ok)
            throw CheckpointError(what + ": field 'network.conv' has '" + item.substr(0, 40) +
                                  "', expected conv<planes>k<kernel> or maxpool2");
        layers.push_back(ConvLayer::conv(planes, kernel));
    }
    return layers;
}

}  // namespace detail

/// PpoConfig as text, one `name value` line per field of its table (floats to 9 significant
/// digits, so they read back exactly), then the networks: the "ppo" section of a checkpoint.
inline std::string encode_ppo_config(const PpoConfig& config) {
    std::string out;
    PpoConfig::for_each_field(config, [&](const PpoField& f, const auto& member) {
        using T = std::remove_cvref_t<decltype(member)>;
        char value[64];
        if constexpr (std::is_same_v<T, std::optional<float>>) {
            if (member)
                std::snprintf(value, sizeof value, "%.9g", static_cast<double>(*member));
            else
                std::snprintf(value, sizeof value, "null");
        } else if constexpr (std::is_floating_point_v<T>) {
            std::snprintf(value, sizeof value, "%.9g", static_cast<double>(member));
        } else {
            std::snprintf(value, sizeof value, "%lld", static_cast<long long>(member));
        }
        out += std::string(f.name) + " " + value + "\n";
    });
    const auto layers = [](const std::vector<int>& sizes) {
        std::string list;
        for (std::size_t i = 0; i < sizes.size(); ++i)
            list += (i ? "," : "") + std::to_string(sizes[i]);
        return list.empty() ? std::string("-") : list;
    };
    out += "network.actor_hidden " + layers(config.network.actor_hidden) + "\n";
    out += "network.critic_hidden " + layers(config.network.critic_hidden) + "\n";
    out += "network.activation " + std::to_string(static_cast<int>(config.network.activation)) +
           "\n";
    std::string conv;
    for (const ConvLayer& layer : config.network.conv)
        conv += (conv.empty() ? "" : ",") + layer.describe();
    out += "network.conv " + (conv.empty() ? std::string("-") : conv) + "\n";
    char gain[32];
    std::snprintf(gain, sizeof gain, "%.9g", static_cast<double>(config.network.policy_head_gain));
    out += "network.policy_head_gain " + std::string(gain) + "\n";
    out += "precision " + std::string(to_string(config.precision)) + "\n";
    return out;
}

/// Parses what encode_ppo_config wrote; every field must be present and in range. `what`
/// names the section in errors.
inline PpoConfig decode_ppo_config(std::string_view text, const std::string& what) {
    std::vector<std::pair<std::string, std::string>> lines;
    std::istringstream in{std::string(text)};
    for (std::string line; std::getline(in, line);) {
        const auto space = line.find(' ');
        if (space == std::string::npos) throw CheckpointError(what + ": malformed line '" +
                                                              line.substr(0, 80) + "'");
        std::string key = line.substr(0, space);
        for (const auto& seen : lines)  // the first would win over a second without a word
            if (seen.first == key)
                throw CheckpointError(what + ": field '" + key.substr(0, 80) + "' appears twice");
        lines.emplace_back(std::move(key), line.substr(space + 1));
    }
    const auto value_of = [&](std::string_view name) -> const std::string& {
        for (const auto& [key, value] : lines)
            if (key == name) return value;
        throw CheckpointError(what + ": missing field '" + std::string(name) + "'");
    };
    const auto number = [&](std::string_view name, const std::string& text) {
        double x = 0;
        const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), x);
        if (ec != std::errc() || end != text.data() + text.size())
            throw CheckpointError(what + ": field '" + std::string(name) + "' = '" +
                                  text.substr(0, 40) + "' is not a number");
        return x;
    };
    // integer fields are read as integers: "4.5", "1e300" or "nan" is no count of anything,
    // and converting them would truncate or be undefined
    const auto integer = [&](std::string_view name, const std::string& text, long long lowest,
                             long long highest) {
        long long x = 0;
        const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), x);
        if (ec != std::errc() || end != text.data() + text.size() || x < lowest || x > highest)
            throw CheckpointError(what + ": field '" + std::string(name) + "' = '" +
                                  text.substr(0, 40) + "', expected an integer in [" +
                                  std::to_string(lowest) + ", " + std::to_string(highest) + "]");
        return x;
    };
    PpoConfig c;
    std::size_t known = 3;  // the network lines
    PpoConfig::for_each_field(c, [&](const PpoField& f, auto& member) {
        using T = std::remove_cvref_t<decltype(member)>;
        if (f.may_be_absent && std::none_of(lines.begin(), lines.end(), [&](const auto& l) {
                return l.first == f.name;
            }))
            return;  // a file from before the field: its default
        const std::string& text = value_of(f.name);
        ++known;
        if constexpr (std::is_same_v<T, std::optional<float>>) {
            if (text == "null")
                member.reset();
            else
                member = static_cast<float>(number(f.name, text));
        } else if constexpr (std::is_same_v<T, bool>) {
            member = integer(f.name, text, 0, 1) != 0;
        } else if constexpr (std::is_integral_v<T>) {
            constexpr long long lowest = std::numeric_limits<T>::min();
            constexpr long long highest =
                std::numeric_limits<T>::max() > std::numeric_limits<long long>::max()
                    ? std::numeric_limits<long long>::max()
                    : static_cast<long long>(std::numeric_limits<T>::max());
            member = static_cast<T>(integer(f.name, text, lowest, highest));
        } else if constexpr (std::is_same_v<T, LrSchedule>) {
            // written as its integer; "0.5" or "nan" is no schedule
            member = static_cast<T>(integer(f.name, text, static_cast<int>(LrSchedule::constant),
                                            static_cast<int>(LrSchedule::linear)));
        } else {
            static_assert(std::is_floating_point_v<T>, "a PpoConfig field of a type this reader "
                                                       "does not know");
            member = static_cast<T>(number(f.name, text));
        }
    });
    // files written before conv trunks existed had none
    for (const auto& [key, value] : lines) {
        if (key != "network.conv") continue;
        c.network.conv = detail::parse_conv_layers(value, what);
        ++known;
    }
    // files written before the head's gain was a setting initialised it with 0.01
    for (const auto& [key, value] : lines) {
        if (key != "network.policy_head_gain") continue;
        c.network.policy_head_gain = static_cast<float>(number(key, value));
        ++known;
    }
    // files written before the precision was recorded trained in fp32
    for (const auto& [key, value] : lines) {
        if (key != "precision") continue;
        const auto p = parse_precision(value);
        if (!p)
            throw CheckpointError(what + ": field 'precision' = '" + value.substr(0, 40) +
                                  "', expected fp32 or bf16");
        c.precision = *p;
        ++known;
    }
    if (lines.size() != known) {  // a field no reader took: name it
        std::vector<std::string> names = {"network.actor_hidden", "network.critic_hidden",
                                          "network.activation", "network.conv",
                                          "network.policy_head_gain", "precision"};
        PpoConfig::for_each_field(c, [&](const PpoField& f, auto&) { names.emplace_back(f.name); });
        for (const auto& [key, value] : lines)
            if (std::find(names.begin(), names.end(), key) == names.end())
                throw CheckpointError(what + ": unknown field '" + key.substr(0, 80) + "' (" +
                                      std::to_string(lines.size()) + " fields, expected " +
                                      std::to_string(known) + ")");
        throw CheckpointError(what + ": " + std::to_string(lines.size()) + " fields, expected " +
                              std::to_string(known));
    }
    const auto layers = [&](std::string_view name) {
        std::vector<int> sizes;
        const std::string& list = value_of(name);
        if (list == "-") return sizes;
        std::istringstream items(list);
        for (std::string item; std::getline(items, item, ',');)
            sizes.push_back(static_cast<int>(integer(name, item, 1, 1 << 20)));
        return sizes;
    };
    c.network.actor_hidden = layers("network.actor_hidden");
    c.network.critic_hidden = layers("network.critic_hidden");
    c.network.activation = static_cast<Activation>(
        integer("network.activation", value_of("network.activation"), 0, 1));
    try {
        c.validate();
    } catch (const std::invalid_argument& e) {
        throw CheckpointError(what + ": " + e.what());
    }
    return c;
}

/// The observation statistics stored beside a policy ("observation_normalizer": store_training
/// writes them under PpoConfig::normalize_observations, and a program may store them with its
/// agent), or none when `sections` holds none. load_policy reads the networks alone, and a
/// policy trained on normalised observations acts through these statistics: pass them to
/// evaluate (EvaluateOptions::observation_normalizer), to act_greedy's callers and to export_c.
/// A training checkpoint whose "ppo" section says normalize_observations but which lacks them,
/// and statistics of another size than `observation_size` (required: 0 is no size) or not
/// finite, are CheckpointError.
inline std::optional<ObservationNormalizer> load_observation_normalizer(
    const CheckpointSections& sections, const std::string& origin, int observation_size) {
    const auto it = sections.find("observation_normalizer");
    if (it == sections.end()) {
        // a training checkpoint says in its settings whether there must be statistics (a
        // corrupt "ppo" section is refused here too: it cannot tell)
        const auto ppo = sections.find("ppo");
        if (ppo != sections.end() &&
            decode_ppo_config(ppo->second, origin + " (ppo)").normalize_observations)
            throw CheckpointError(origin + ": its \"ppo\" section says normalize_observations "
                                           "1, and it has no \"observation_normalizer\" section");
        return std::nullopt;
    }
    try {
        return ObservationNormalizer::decode(it->second, observation_size,
                                             origin + " (observation_normalizer)");
    } catch (const std::invalid_argument& e) {
        throw CheckpointError(e.what());
    }
}

/// Serialises a GRU layer: inputs, units, parameters.
inline std::string encode_gru(const Gru& gru) {
    detail::ByteWriter w;
    w.u32(static_cast<std::uint32_t>(gru.input_size()));
    w.u32(static_cast<std::uint32_t>(gru.hidden_size()));
    w.u64(static_cast<std::uint64_t>(gru.parameters().size()));
    w.floats(gru.parameters().data(), static_cast<std::size_t>(gru.parameters().size()));
    return std::move(w.str());
}

/// Parses a GRU written by encode_gru; `what` names it in errors.
inline Gru decode_gru(std::string_view data, const std::string& what) {
    detail::ByteReader r(data, what);
    const std::uint32_t inputs = r.u32(), hidden = r.u32();
    if (inputs < 1 || inputs > (1u << 24)) r.fail("implausible input count " + std::to_string(inputs));
    if (hidden < 1 || hidden > 4096) r.fail("implausible unit count " + std::to_string(hidden));
    const std::uint64_t expected = 3ull * hidden * (inputs + hidden + 2ull);
    const std::uint64_t count = r.u64();
    if (count != expected)
        r.fail("parameter count " + std::to_string(count) + " does not match " +
               std::to_string(inputs) + " inputs and " + std::to_string(hidden) + " units (" +
               std::to_string(expected) + ")");
    r.need(static_cast<std::size_t>(count) * 4);
    Gru gru(static_cast<int>(inputs), static_cast<int>(hidden));
    r.floats(gru.parameters().data(), static_cast<std::size_t>(count));
    if (r.remaining() != 0) r.fail("trailing bytes after the parameters");
    for (Eigen::Index i = 0; i < gru.parameters().size(); ++i)
        if (!detail::is_finite(gru.parameters()(i)))
            r.fail("non-finite parameter at index " + std::to_string(i));
    return gru;
}

/// store_policy for a recurrent policy: the heads as "actor" and "critic", each GRU as
/// "actor.gru" / "critic.gru" (absent for a network without one), and "space".
inline void store_policy(CheckpointSections& sections, const RecurrentActorCritic& policy) {
    sections["actor"] = encode_mlp(policy.actor().head());
    sections["critic"] = encode_mlp(policy.critic().head());
    for (const char* name : {"actor.gru", "critic.gru", "actor.conv", "critic.conv"})
        sections.erase(name);
    if (policy.actor().recurrent()) sections["actor.gru"] = encode_gru(policy.actor().gru());
    if (policy.critic().recurrent()) sections["critic.gru"] = encode_gru(policy.critic().gru());
    sections["space"] = encode_spaces({policy.observation_size(), policy.action_space()});
}

/// Whether `sections` hold a recurrent policy (a GRU section).
inline bool holds_recurrent_policy(const CheckpointSections& sections) {
    return sections.count("actor.gru") != 0 || sections.count("critic.gru") != 0;
}

/// Reads a recurrent policy (as load_policy, whose checks it makes); a file without a GRU
/// section is refused, naming load_policy.
inline RecurrentActorCritic load_recurrent_policy(const CheckpointSections& sections,
                                                  const std::string& origin,
                                                  int observation_size = 0,
                                                  int action_count = 0) {
    if (!holds_recurrent_policy(sections))
        throw CheckpointError(origin + ": it holds a policy without memory (no GRU section); "
                                       "read it with load_policy");
    if (sections.count("actor.conv") || sections.count("critic.conv"))
        throw CheckpointError(origin + ": it holds conv trunks beside a GRU, which no policy "
                                       "has");
    const auto network = [&](const char* name) {
        Mlp head = decode_mlp(require_section(sections, name, origin),
                              origin + " (" + name + ")");
        const std::string gru_name = std::string(name) + ".gru";
        if (const auto it = sections.find(gru_name); it != sections.end()) {
            Gru gru = decode_gru(it->second, origin + " (" + gru_name + ")");
            if (head.input_size() != gru.hidden_size())
                throw CheckpointError(origin + ": the " + name + "'s head takes " +
                                      std::to_string(head.input_size()) + " inputs, its GRU has " +
                                      std::to_string(gru.hidden_size()) + " units");
            return RecurrentNet(std::move(gru), std::move(head));
        }
        return RecurrentNet(std::move(head));
    };
    RecurrentNet actor = network("actor"), critic = network("critic");
    if (actor.input_size() != critic.input_size() || critic.output_size() != 1)
        throw CheckpointError(origin + ": actor and critic do not fit together");
    ActionSpace space = detail::checked_space(sections, origin, actor.input_size(),
                                              actor.output_size(), observation_size, action_count);
    return RecurrentActorCritic(std::move(actor), std::move(critic), std::move(space));
}

/// load_recurrent_policy for an environment of `observation_size` values acting in `space`,
/// refusing a policy recorded for another space by name (as load_policy does).
inline RecurrentActorCritic load_recurrent_policy(const CheckpointSections& sections,
                                                  const std::string& origin, int observation_size,
                                                  const ActionSpace& space) {
    RecurrentActorCritic loaded = load_recurrent_policy(sections, origin, observation_size, 0);
    ActionSpace checked = detail::expected_space(sections, origin, loaded.action_space(), space);
    return RecurrentActorCritic(std::move(loaded.actor()), std::move(loaded.critic()),
                                std::move(checked));
}

}  // namespace maskrl
