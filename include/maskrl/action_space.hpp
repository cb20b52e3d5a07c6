#pragma once
/// \file
/// Action spaces: Discrete(n), MultiDiscrete({n1, ..., nk}) and MultiBinary(k), with
/// sb3-contrib's masking semantics.
///
/// A space is a list of components, component c offering `nvec[c]` choices; an action is one
/// choice per component. Its mask is one flat vector of nvec[0] + ... + nvec[k-1] entries,
/// component c's choices at `offset(c)`. The policy has one logit per mask entry and an
/// independent masked categorical per component; an action's log-probability and entropy are
/// the sums over its components. MultiBinary(k) is k components of 2 choices (off, on), as
/// sb3-contrib masks it.

#include <cstdint>
#include <numeric>
#include <stdexcept>
#include <string>
#include <vector>

namespace maskrl {

/// A discrete, multi-discrete or multi-binary action space.
struct ActionSpace {
    /// How the space was declared (the same list of components either way).
    enum class Kind : std::uint8_t { discrete = 0, multi_discrete = 1, multi_binary = 2 };

    Kind kind = Kind::discrete;
    std::vector<int> nvec;  ///< choices per component

    /// Most choices in one component, and components in one space.
    static constexpr int max_choices = 1 << 20;
    static constexpr int max_components = 4096;
    /// Most mask entries in all (the policy's output size).
    static constexpr int max_size = 1 << 22;

    /// n actions, one component.
    static ActionSpace discrete(int n) { return checked({Kind::discrete, {n}}); }
    /// One component per entry of `nvec`, with that many choices.
    static ActionSpace multi_discrete(std::vector<int> nvec) {
        return checked({Kind::multi_discrete, std::move(nvec)});
    }
    /// k on/off components.
    static ActionSpace multi_binary(int k) {
        if (k < 1 || k > max_components)
            throw std::invalid_argument("MultiBinary(" + std::to_string(k) +
                                        "): expected 1 to " + std::to_string(max_components) +
                                        " components");
        return checked({Kind::multi_binary, std::vector<int>(static_cast<std::size_t>(k), 2)});
    }

    /// Number of components (1 for Discrete).
    int components() const { return static_cast<int>(nvec.size()); }
    /// Entries of the flat mask, and logits of the policy: the sum of nvec.
    int size() const { return std::accumulate(nvec.begin(), nvec.end(), 0); }
    /// Where component c's entries start in the flat mask.
    int offset(int c) const {
        return std::accumulate(nvec.begin(), nvec.begin() + c, 0);
    }
    bool operator==(const ActionSpace&) const = default;

    /// "Discrete(5)", "MultiDiscrete([5, 5, 5])", "MultiBinary(7)".
    std::string describe() const {
        if (kind == Kind::discrete && nvec.size() == 1)
            return "Discrete(" + std::to_string(nvec[0]) + ")";
        if (kind == Kind::multi_binary) return "MultiBinary(" + std::to_string(nvec.size()) + ")";
        std::string s = "MultiDiscrete([";
        for (std::size_t c = 0; c < nvec.size(); ++c)
            s += (c ? ", " : "") + std::to_string(nvec[c]);
        return s + "])";
    }

    /// Throws std::invalid_argument when the space is empty or too large.
    void validate() const { checked(*this); }
    /// `*this` once validate() passed: for constructors that size something from a space.
    const ActionSpace& validated() const {
        validate();
        return *this;
    }

private:
    static ActionSpace checked(ActionSpace s) {
        if (s.nvec.empty() || s.components() > max_components)
            throw std::invalid_argument("action space: expected 1 to " +
                                        std::to_string(max_components) + " components, got " +
                                        std::to_string(s.nvec.size()));
        if (s.kind == Kind::discrete && s.nvec.size() != 1)
            throw std::invalid_argument("action space: Discrete has one component");
        long long total = 0;
        for (std::size_t c = 0; c < s.nvec.size(); ++c) {
            if (s.nvec[c] < 1 || s.nvec[c] > max_choices)
                throw std::invalid_argument("action space: component " + std::to_string(c) +
                                            " has " + std::to_string(s.nvec[c]) +
                                            " choices, expected 1 to " +
                                            std::to_string(max_choices));
            if (s.kind == Kind::multi_binary && s.nvec[c] != 2)
                throw std::invalid_argument("action space: MultiBinary components have 2 choices");
            total += s.nvec[c];
        }
        if (total > max_size)
            throw std::invalid_argument("action space: " + std::to_string(total) +
                                        " mask entries in all, expected at most " +
                                        std::to_string(max_size));
        return s;
    }
};

}  // namespace maskrl
