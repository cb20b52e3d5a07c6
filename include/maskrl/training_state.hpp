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
