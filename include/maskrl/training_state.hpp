#pragma once
/// \file
/// Saving and restoring a PPO trainer's (Ppo's or RecurrentPpo's) whole state (networks, optimiser, generators,
/// counters) for resuming training.

#include <algorithm>
#include <charconv>
#include <cstdio>
#include <limits>
#include <optional>
#include <span>
#include <sstream>
#include <string>
#include <string_view>
#include <utility>
#include <type_traits>
#include <vector>

#include "maskrl/checkpoint.hpp"
#include "maskrl/data_parallel.hpp"
#include "maskrl/ppo.hpp"
#include "maskrl/ppo_config.hpp"
#include "maskrl/recurrent_ppo.hpp"

namespace maskrl {

/// The first field in which a checkpoint's settings differ from a trainer's where resuming
/// would not mean the same run (every field but the thread counts and the learning-rate
/// schedule, which a caller may change between stages); empty when none does.
inline std::string resume_mismatch(const PpoConfig& saved, const PpoConfig& now) {
    std::string mismatch;
    const std::string saved_text = encode_ppo_config(saved), now_text = encode_ppo_config(now);
    std::istringstream a(saved_text), b(now_text);
    for (std::string x, y; mismatch.empty() && std::getline(a, x) && std::getline(b, y);) {
        const std::string name = x.substr(0, x.find(' '));
        if (name == "env_threads" || name == "learner_threads" || name == "learning_rate" ||
            name == "lr_schedule" || name == "lr_horizon")
            continue;
        if (x != y)
            mismatch = "PpoConfig." + name + " = " + x.substr(name.size() + 1) +
                       " in the checkpoint, " + y.substr(name.size() + 1) + " in the trainer";
    }
    return mismatch;
}

namespace detail {

/// The "progress" section: total steps and iterations.
inline std::string encode_progress(long long total_steps, long long iterations) {
    ByteWriter w;
    w.u64(static_cast<std::uint64_t>(total_steps));
    w.u64(static_cast<std::uint64_t>(iterations));
    return std::move(w.str());
}

/// Reads the "progress" section, checking that the counters are ones a real run reaches: at
/// most 2^53 steps, a whole number of iterations of `per_iteration` steps each.
inline std::pair<long long, long long> decode_progress(const CheckpointSections& sections,
                                                       const std::string& origin,
                                                       long long per_iteration) {
    ByteReader progress(require_section(sections, "progress", origin), origin + " (progress)");
    const std::uint64_t total_steps = progress.u64(), iterations = progress.u64();
    if (progress.remaining() != 0) progress.fail("trailing bytes after the counters");
    const auto per = static_cast<std::uint64_t>(per_iteration);
    // by division: a product of a crafted count could wrap around to the total
    if (per == 0 || total_steps > (std::uint64_t{1} << 53) || total_steps % per != 0 ||
        iterations != total_steps / per)
        progress.fail("field 'total_steps' = " + std::to_string(total_steps) +
                      " does not match " + std::to_string(iterations) + " iterations of " +
                      std::to_string(per) + " steps (at most 2^53 in all)");
    return {static_cast<long long>(total_steps), static_cast<long long>(iterations)};
}

/// The generators section `name`: the trainer's, then one per environment copy of `copies`.
inline std::vector<Rng::State> decode_trainer_rngs(const CheckpointSections& sections,
                                                   const std::string& origin,
                                                   const std::string& name, std::size_t copies) {
    auto rngs = decode_rngs(require_section(sections, name, origin), origin + " (" + name + ")");
    if (rngs.size() != copies + 1)
        throw CheckpointError(origin + ": saved with " + std::to_string(rngs.size() - 1) +
                              " environments, the trainer has " + std::to_string(copies));
    return rngs;
}

}  // namespace detail

/// RecurrentConfig as text (the "recurrent" section).
inline std::string encode_recurrent_config(const RecurrentConfig& c) {
    return "hidden " + std::to_string(c.hidden) + "\nactor_recurrent " +
           std::to_string(c.actor_recurrent ? 1 : 0) + "\ncritic_recurrent " +
           std::to_string(c.critic_recurrent ? 1 : 0) + "\nsequence_length " +
           std::to_string(c.sequence_length) + "\n";
}

namespace detail {

template <class T>
struct trainer_kind {
    static constexpr bool ppo = false, recurrent = false;
};
template <Environment E>
struct trainer_kind<Ppo<E>> {
    static constexpr bool ppo = true, recurrent = false;
};
template <Environment E>
struct trainer_kind<RecurrentPpo<E>> {
    static constexpr bool ppo = true, recurrent = true;
};

}  // namespace detail

/// Ppo or RecurrentPpo, of any environment.
template <class T>
concept PpoTrainer = detail::trainer_kind<T>::ppo;

/// Adds the trainer's policy (with its spaces), settings ("ppo", and "recurrent" for a
/// recurrent trainer), optimiser state ("adam." + each of Trainer::optimizer_names),
/// generators, counters and, with normalize_observations, the observation statistics
/// ("observation_normalizer") to `sections`. The environments' own state is not saved, nor a
/// recurrent trainer's memory (see restore_training). In data-parallel training (more than one
/// rank) every rank must call it (it gathers every rank's generators; each rank gets the same
/// sections, and one of them writes the file): "rng" holds rank 0's, "rng.rank<r>" rank r's,
/// "rng.shards" this process's other shards', and "data_parallel" the rank and shard counts.
template <PpoTrainer Trainer>
void store_training(CheckpointSections& sections, Trainer& trainer) {
    store_policy(sections, trainer.policy());
    sections["ppo"] = encode_ppo_config(trainer.config());
    if constexpr (detail::trainer_kind<Trainer>::recurrent)
        sections["recurrent"] = encode_recurrent_config(trainer.recurrent_config());
    for (std::size_t p = 0; p < Trainer::optimizer_names.size(); ++p)
        sections["adam." + std::string(Trainer::optimizer_names[p])] =
            encode_adam(trainer.optimizers()[p]);
    std::vector<Rng::State> rngs{trainer.rng().state()};
    for (auto& r : trainer.envs().episode_rngs()) rngs.push_back(r.state());
    const DataParallel& parallel = trainer.data_parallel();
    if (parallel.ranks() > 1) {
        const std::string mine = encode_rngs(rngs);
        const auto all = parallel.reducer->all_gather(std::span<const unsigned char>(
            reinterpret_cast<const unsigned char*>(mine.data()), mine.size()));
        for (std::size_t r = 0; r < all.size(); ++r)
            sections[r == 0 ? std::string("rng") : "rng.rank" + std::to_string(r)] =
                std::string(all[r].begin(), all[r].end());
    } else {
        sections["rng"] = encode_rngs(rngs);
    }
    if (parallel.shards > 1) {
        std::vector<Rng::State> shard_states;
        for (auto& r : trainer.shard_rngs()) shard_states.push_back(r.state());
        sections["rng.shards"] = encode_rngs(shard_states);
    }
    if (parallel.total_shards() > 1) {
        detail::ByteWriter dp;
        dp.u64(static_cast<std::uint64_t>(parallel.ranks()));
        dp.u64(static_cast<std::uint64_t>(parallel.shards));
        sections["data_parallel"] = std::move(dp.str());
    }
    if constexpr (!detail::trainer_kind<Trainer>::recurrent)
        if (trainer.config().normalize_observations)
            sections["observation_normalizer"] = trainer.observation_normalizer().encode();
    sections["progress"] = detail::encode_progress(trainer.total_steps(), trainer.iterations());
}

/// Restores what store_training saved into a trainer built with the same configuration.
/// Throws CheckpointError naming the file and the difference if a section is missing, its
/// shapes differ from the trainer's, or the saved settings differ from the trainer's
/// (resume_mismatch names the field; MLP files written before settings were saved skip that
/// check), leaving the trainer as it was. Environments are not saved: the trainer continues
/// from the copies as it reset them, so the result is bit-identical to an uninterrupted run
/// only where that run resets its copies at the same point (maskrl-nav checkpoints at
/// curriculum stage ends, where it resets every copy, and with memory
/// RecurrentPpo::reset_copies).
template <PpoTrainer Trainer>
void restore_training(const CheckpointSections& sections, const std::string& origin,
                      Trainer& trainer) {
    constexpr bool recurrent = detail::trainer_kind<Trainer>::recurrent;
    auto policy = [&] {
        if constexpr (recurrent)
            return load_recurrent_policy(sections, origin, trainer.observation_size(),
                                         trainer.action_space().size());
        else  // a file without a "space" section (older than it) is read for the trainer's
            return load_policy(sections, origin, trainer.observation_size(),
                               trainer.action_space());
    }();
    if (policy.action_space() != trainer.action_space())
        throw CheckpointError(origin + ": its policy acts in " + policy.action_space().describe() +
                              ", the trainer's environment in " +
                              trainer.action_space().describe());
    const auto ppo = sections.find("ppo");
    if (ppo == sections.end() && recurrent) (void)require_section(sections, "ppo", origin);
    if (ppo != sections.end()) {
        const std::string mismatch =
            resume_mismatch(decode_ppo_config(ppo->second, origin + " (ppo)"), trainer.config());
        if (!mismatch.empty()) throw CheckpointError(origin + ": " + mismatch);
    }
    if constexpr (recurrent) {
        const std::string& rec = require_section(sections, "recurrent", origin);
        const std::string expected = encode_recurrent_config(trainer.recurrent_config());
        if (rec != expected)
            throw CheckpointError(origin + " (recurrent): saved as '" + rec.substr(0, 120) +
                                  "', the trainer has '" + expected + "'");
    }
    for (const bool actor : {true, false}) {
        const auto& saved = actor ? policy.actor() : policy.critic();
        const auto& configured = actor ? trainer.policy().actor() : trainer.policy().critic();
        if (saved.same_shape(configured)) continue;
        if constexpr (recurrent)
            throw CheckpointError(origin + ": its network shapes differ from the configured ones");
        else
            throw CheckpointError(origin + ": its " + (actor ? "actor" : "critic") + " is " +
                                  saved.describe_shape() + "; the trainer's is " +
                                  configured.describe_shape());
    }
    // the rank and shard counts must be the run's (the generators are per rank and shard)
    const DataParallel& parallel = trainer.data_parallel();
    std::uint64_t saved_ranks = 1, saved_shards = 1;
    if (const auto it = sections.find("data_parallel"); it != sections.end()) {
        detail::ByteReader dp(it->second, origin + " (data_parallel)");
        saved_ranks = dp.u64();
        saved_shards = dp.u64();
        if (dp.remaining() != 0) dp.fail("trailing bytes after the counts");
    }
    if (saved_ranks != static_cast<std::uint64_t>(parallel.ranks()) ||
        saved_shards != static_cast<std::uint64_t>(parallel.shards))
        throw CheckpointError(origin + ": saved by a run of " + std::to_string(saved_ranks) +
                              " rank(s) of " + std::to_string(saved_shards) +
                              " shard(s) each; this run has " + std::to_string(parallel.ranks()) +
                              " of " + std::to_string(parallel.shards) +
                              " (resume with the same count)");
    const std::string rng_section =
        parallel.rank() == 0 ? std::string("rng") : "rng.rank" + std::to_string(parallel.rank());
    auto& env_rngs = trainer.envs().episode_rngs();
    const auto rngs = detail::decode_trainer_rngs(sections, origin, rng_section, env_rngs.size());
    std::vector<Rng::State> shard_states;
    if (parallel.shards > 1) {
        shard_states = decode_rngs(require_section(sections, "rng.shards", origin),
                                   origin + " (rng.shards)");
        if (shard_states.size() != trainer.shard_rngs().size())
            throw CheckpointError(origin + " (rng.shards): " +
                                  std::to_string(shard_states.size()) + " generators, expected " +
                                  std::to_string(trainer.shard_rngs().size()));
    }
    // the trainer's parts have the loaded policy's sizes (its shapes were checked above)
    std::vector<AdamState> adams;
    for (std::size_t p = 0; p < Trainer::optimizer_names.size(); ++p) {
        const std::string name = "adam." + std::string(Trainer::optimizer_names[p]);
        adams.push_back(decode_adam(require_section(sections, name, origin),
                                    trainer.optimizers()[p].first_moment.size(),
                                    origin + " (" + name + ")"));
    }
    std::optional<ObservationNormalizer> normalizer;  // the running observation statistics
    if constexpr (!recurrent) {
        if (trainer.config().normalize_observations) {
            const std::string& bytes = require_section(sections, "observation_normalizer", origin);
            try {
                normalizer = ObservationNormalizer::decode(bytes, trainer.observation_size(),
                                                           origin + " (observation_normalizer)");
            } catch (const std::invalid_argument& e) {
                throw CheckpointError(e.what());
            }
            // checked here, before anything changes (a file without a "ppo" section has no
            // observation_clip for resume_mismatch to compare)
            if (normalizer->clip() != trainer.observation_normalizer().clip())
                throw CheckpointError(origin + " (observation_normalizer): statistics clipped at " +
                                      std::to_string(normalizer->clip()) + ", the trainer clips at " +
                                      std::to_string(trainer.observation_normalizer().clip()));
        }
    }
    const auto [total_steps, iterations] =
        detail::decode_progress(sections, origin, trainer.steps_per_iteration());
    // everything is checked: only now is the trainer changed (a refused file leaves it whole)
    for (std::size_t p = 0; p < adams.size(); ++p) trainer.optimizers()[p] = std::move(adams[p]);
    trainer.set_parameters(std::move(policy));
    trainer.rng().set_state(rngs[0]);
    for (std::size_t i = 0; i < env_rngs.size(); ++i) env_rngs[i].set_state(rngs[i + 1]);
    for (std::size_t i = 0; i < shard_states.size(); ++i)
        trainer.shard_rngs()[i].set_state(shard_states[i]);
    if constexpr (!recurrent)
        if (normalizer) trainer.set_observation_normalizer(std::move(*normalizer));
    trainer.set_progress(total_steps, iterations);
}

}  // namespace maskrl
