#pragma once
/// \file
/// Othello (Reversi) on 8 x 8 against a built-in opponent: 65 actions (the 64 squares and
/// "pass"), of which only the legal moves of the turn are allowed, so the mask changes every
/// step and needs more than 64 bits. The agent plays black and moves first; after each of its
/// moves the opponent (white) replies at once, as a uniformly random player or a greedy one
/// (the move that turns the most discs, ties broken at random). A player without a legal move
/// passes ("pass" is then the agent's only allowed action). The game ends when neither side can
/// move; the agent's reward is +1 for a win, -1 for a loss, 0 for a draw, given at the end.
///
/// Observation (192 values): the agent's discs, the opponent's discs, and the agent's legal
/// moves, one 64-square plane each (square = row * 8 + column).

#include <array>
#include <bit>
#include <cstdint>
#include <span>
#include <stdexcept>
#include <string>

#include "maskrl/environment.hpp"
#include "maskrl/mask.hpp"
#include "maskrl/random.hpp"

namespace maskrl::envs {

/// The opponent Othello's agent plays against.
enum class OthelloOpponent : std::uint8_t { random, greedy };

class Othello {
public:
    static constexpr int observation_size = 192;
    static constexpr int action_count = 65;
    static constexpr int pass = 64;  ///< the action "pass"

    explicit Othello(OthelloOpponent opponent = OthelloOpponent::random) : opponent_(opponent) {}

    void reset(std::uint64_t seed, std::span<float> obs) {
        rng_.seed(seed);
        // the standard start: white on d4 and e5, black on e4 and d5
        black_ = square(3, 4) | square(4, 3);
        white_ = square(3, 3) | square(4, 4);
        over_ = false;
        write(obs);
    }

    StepResult step(int action, std::span<float> obs) {
        const std::uint64_t legal = legal_moves(black_, white_);
        if (action == pass ? legal != 0 : (legal >> action & 1u) == 0)
            throw std::invalid_argument("Othello: move " + std::to_string(action) +
                                        " is not legal here");
        if (action != pass) play(black_, white_, action);
        opponent_move();
        over_ = legal_moves(black_, white_) == 0 && legal_moves(white_, black_) == 0;
        write(obs);
        if (!over_) return {};
        const int diff = std::popcount(black_) - std::popcount(white_);
        return {.reward = diff > 0 ? 1.0f : diff < 0 ? -1.0f : 0.0f, .terminated = true};
    }

    /// The legal moves, or "pass" alone when there is none.
    Mask<action_count> action_mask() const {
        const std::uint64_t legal = legal_moves(black_, white_);
        if (legal == 0) return Mask<action_count>::only({pass});
        Mask<action_count> m = Mask<action_count>::none();
        for (std::uint64_t b = legal; b; b &= b - 1) m.allow(std::countr_zero(b));
        return m;
    }

    /// Whether the game that just ended was won.
    bool success() const { return over_ && std::popcount(black_) > std::popcount(white_); }

    /// The agent's and the opponent's discs (bit = square).
    std::uint64_t agent_discs() const { return black_; }
    std::uint64_t opponent_discs() const { return white_; }

    /// The squares where `own` may play against `other` (bit = square).
    static std::uint64_t legal_moves(std::uint64_t own, std::uint64_t other) {
        const std::uint64_t empty = ~(own | other);
        std::uint64_t moves = 0;
        for (int d = 0; d < 8; ++d) {
            std::uint64_t run = shift(own, d) & other;
            for (int k = 0; k < 5; ++k) run |= shift(run, d) & other;
            moves |= shift(run, d) & empty;
        }
        return moves;
    }

    /// The discs of `other` that a move of `own` on `at` turns.
    static std::uint64_t flips(std::uint64_t own, std::uint64_t other, int at) {
        std::uint64_t turned = 0;
        for (int d = 0; d < 8; ++d) {
            std::uint64_t line = 0, cursor = shift(std::uint64_t{1} << at, d);
            while (cursor & other) {
                line |= cursor;
                cursor = shift(cursor, d);
            }
            if (cursor & own) turned |= line;
        }
        return turned;
    }

private:
    static constexpr std::uint64_t square(int row, int col) {
        return std::uint64_t{1} << (row * 8 + col);
    }

    // One step in direction d (N, S, E, W, NE, NW, SE, SW), dropping what leaves the board.
    static std::uint64_t shift(std::uint64_t b, int d) {
        constexpr std::uint64_t not_first_col = 0xfefefefefefefefeULL;
        constexpr std::uint64_t not_last_col = 0x7f7f7f7f7f7f7f7fULL;
        switch (d) {
            case 0: return b >> 8;
            case 1: return b << 8;
            case 2: return (b << 1) & not_first_col;
            case 3: return (b >> 1) & not_last_col;
            case 4: return (b >> 7) & not_first_col;
            case 5: return (b >> 9) & not_last_col;
            case 6: return (b << 9) & not_first_col;
            default: return (b << 7) & not_last_col;
        }
    }

    static void play(std::uint64_t& own, std::uint64_t& other, int at) {
        const std::uint64_t turned = flips(own, other, at);
        own |= turned | std::uint64_t{1} << at;
        other &= ~turned;
    }

    void opponent_move() {
        const std::uint64_t legal = legal_moves(white_, black_);
        if (legal == 0) return;  // white passes
        int best = -1, best_flips = -1, ties = 0;
        for (std::uint64_t b = legal; b; b &= b - 1) {
            const int at = std::countr_zero(b);
            const int n = opponent_ == OthelloOpponent::greedy
                              ? std::popcount(flips(white_, black_, at))
                              : 0;  // random: every move ties
            if (n > best_flips) {
                best = at;
                best_flips = n;
                ties = 1;
            } else if (n == best_flips && rng_.below(static_cast<std::uint64_t>(++ties)) == 0) {
                best = at;  // reservoir choice: uniform among the tied moves
            }
        }
        play(white_, black_, best);
    }

    void write(std::span<float> obs) const {
        const std::uint64_t legal = legal_moves(black_, white_);
        for (int s = 0; s < 64; ++s) {
            obs[s] = static_cast<float>(black_ >> s & 1u);
            obs[64 + s] = static_cast<float>(white_ >> s & 1u);
            obs[128 + s] = static_cast<float>(legal >> s & 1u);
        }
    }

    OthelloOpponent opponent_;
    Rng rng_;
    std::uint64_t black_ = 0, white_ = 0;
    bool over_ = false;
};

static_assert(MaskedEnvironment<Othello>);

}  // namespace maskrl::envs
