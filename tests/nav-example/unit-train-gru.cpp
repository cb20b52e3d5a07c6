// maskrl-nav with a recurrent policy (`train --policy gru`): training, its checkpoint, resuming,
// evaluation and search carrying the GRU state, and the settings that describe it.
#include <doctest/doctest.h>

#include <filesystem>
#include <string>

#include "agent.hpp"
#include "evaluate.hpp"
#include "search/run_searches.hpp"
#include "settings.hpp"
#include "tiny_runs.hpp"
#include "train.hpp"

using namespace nav_example;
namespace fs = std::filesystem;

namespace {

/// tiny_settings() with a GRU of 8 units and a third stage.
TrainSettings tiny_gru_settings() {
    TrainSettings s = tiny_settings();
    s.policy = PolicyKind::gru;
    s.gru = {.hidden = 8, .sequence_length = 16};
    s.curriculum.push_back({{MapKind::corridor, 4, 3, 3}, 256});
    return s;
}

}  // namespace

TEST_CASE("train --policy gru: the agent has its GRU, evaluates the same way twice, and resumes to the same bits") {
    const fs::path base = fs::temp_directory_path() / "maskrl-nav-gru";
    fs::remove_all(base);
    fs::create_directories(base / "full");
    fs::create_directories(base / "part");
    const TrainSettings s = tiny_gru_settings();
    train(s, base / "full", 0);
    train(s, base / "part", 0, {.stop_after_stages = 1});
    train(settings_of_checkpoint(base / "part" / "agent.mrl"), base / "part", 0, {.resume = true});
    const auto a = maskrl::read_checkpoint_file(base / "full" / "agent.mrl");
    const auto b = maskrl::read_checkpoint_file(base / "part" / "agent.mrl");
    for (const char* section : {"actor", "actor.gru", "critic", "critic.gru", "adam.actor.gru",
                                "adam.critic", "recurrent", "rng", "progress"}) {
        const std::string name = section;
        CAPTURE(name);
        REQUIRE(a.count(section) == 1);
        CHECK(a.at(section) == b.at(section));
    }
    const json config = read_json_file((base / "full" / "config.json").string());
    CHECK(config["policy"] == "gru");
    CHECK(config["gru"]["hidden"] == 8);
    CHECK(config["ppo"]["learner_threads"] == 1);

    const LoadedAgent agent = load_agent(base / "full" / "agent.mrl");
    REQUIRE(agent.policy.recurrent());
    CHECK(agent.policy.kind() == "gru");
    NavEvaluateOptions o = one_map_per_set(31);
    o.value_radius = 1e9;  // the critic, with memory, sees every step
    const NavEvaluationResult one = evaluate(agent.policy, o), two = evaluate(agent.policy, o);
    CHECK(episodes_csv(one) == episodes_csv(two));
    long long steps = 0;
    for (const auto& e : one.episodes) steps += e.steps;
    CHECK(one.value_near_states == steps);
    // run in blocks of one episode, the memory of each episode is its own
    o.max_concurrent = 1;
    CHECK(episodes_csv(evaluate(agent.policy, o)) == episodes_csv(one));
    // the same episode alone (as render runs it) follows the same path
    maskrl::envs::nav::NavEnv env;
    const auto path = run_single_episode(agent.policy, o, 2, env);
    CHECK(static_cast<long long>(path.size()) == one.episodes[2].steps + 1);

    // a plain loader refuses the recurrent agent with a reason
    CHECK_THROWS_WITH_AS(maskrl::load_policy(a, "agent.mrl"), doctest::Contains("recurrent"),
                         maskrl::CheckpointError);
}

TEST_CASE("search --agent with a GRU agent: the same searches twice") {
    const fs::path base = fs::temp_directory_path() / "maskrl-nav-gru-search";
    fs::remove_all(base);
    fs::create_directories(base);
    TrainSettings s = tiny_gru_settings();
    s.curriculum.resize(1);
    train(s, base, 0);
    const LoadedAgent agent = load_agent(base / "agent.mrl");
    SearchOptions so;
    so.seed = 3;
    so.maps = 2;
    so.threads = 1;
    so.pictures = 0;
    so.progress_seconds = 0;
    const auto first = run_searches(agent.policy, so), second = run_searches(agent.policy, so);
    REQUIRE(first.size() == 2);
    for (std::size_t i = 0; i < first.size(); ++i) {
        CHECK(first[i].result.steps == second[i].result.steps);
        CHECK(first[i].result.success == second[i].result.success);
    }
}

TEST_CASE("settings: policy and gru are read, checked and recorded") {
    TrainSettings s = quick_preset();
    apply_json(json::parse(R"({"policy": "gru", "gru": {"hidden": 32, "critic": false,
                                "sequence_length": 8}})"),
               "cfg.json", s);
    CHECK(s.policy == PolicyKind::gru);
    CHECK(s.gru.hidden == 32);
    CHECK(s.gru.actor_recurrent);
    CHECK_FALSE(s.gru.critic_recurrent);
    CHECK(s.gru.sequence_length == 8);
    TrainSettings back = quick_preset();
    apply_json(to_json(s), "config.json", back);
    CHECK(to_json(back).dump() == to_json(s).dump());
    const auto error = [](const char* text) {
        TrainSettings t = quick_preset();
        try {
            apply_json(json::parse(text), "cfg.json", t);
        } catch (const SettingsError& e) {
            return std::string(e.what());
        }
        return std::string();
    };
    CHECK(error(R"({"policy": "lstm"})").find("'policy' = \"lstm\", expected mlp or gru") !=
          std::string::npos);
    CHECK(error(R"({"gru": {"hidden": 0}})").find("'gru.hidden' = 0") != std::string::npos);
    CHECK(error(R"({"gru": {"units": 8}})").find("unknown key 'gru.units'") != std::string::npos);
    CHECK(error(R"({"gru": {"actor": false, "critic": false}})").find("a GRU in the actor") !=
          std::string::npos);
    // a config from before the setting trains MLPs
    TrainSettings old = quick_preset();
    json j = to_json(old);
    j.erase("policy");
    j.erase("gru");
    apply_json(j, "old.json", old);
    CHECK(old.policy == PolicyKind::mlp);
}
