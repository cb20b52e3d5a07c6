// Tests of the maskrl-nav example's parts: settings validation, a short end-to-end run
// (train, save, load, evaluate) and evaluation determinism.
#include <doctest/doctest.h>

#include <filesystem>
#include <fstream>

#include "evaluate.hpp"
#include "settings.hpp"
#include "train.hpp"

using namespace nav_example;
namespace fs = std::filesystem;

namespace {

std::string settings_error(const std::string& text) {
    TrainSettings s = quick_preset();
    try {
        apply_json(json::parse(text), "cfg.json", s);
    } catch (const SettingsError& e) {
        return e.what();
    }
    return "";
}

TrainSettings tiny_settings() {
    TrainSettings s = quick_preset();
    s.ppo.n_envs = 2;
    s.ppo.n_steps = 64;
    s.ppo.batch_size = 64;
    s.ppo.n_epochs = 1;
    s.ppo.network = {{16}, {16}, maskrl::Activation::tanh};
    s.curriculum = {{{MapKind::corridor, 2, 2, 2}, 256}, {{MapKind::random, 5, 3, 5}, 256}};
    return s;
}

}  // namespace

TEST_CASE("settings: config errors name the key, the value and the expected range") {
    struct Case {
        const char* json;
        const char* message;
    };
    const Case cases[] = {
        {R"({"ppo": {"n_stepz": 5}})", "unknown key 'ppo.n_stepz'"},
        {R"({"bogus": 1})", "unknown key 'bogus'"},
        {R"({"ppo": {"gamma": 1.5}})", "'ppo.gamma' = 1.5, expected (0, 1]"},
        {R"({"ppo": {"n_envs": "eight"}})", "'ppo.n_envs' = \"eight\", expected an integer"},
        {R"({"ppo": {"n_envs": 0}})", "'ppo.n_envs' = 0, expected an integer in [1, 4096]"},
        {R"({"ppo": {"n_steps": 1e300}})", "'ppo.n_steps' = 1e+300, expected an integer"},
        {R"({"seed": 184467440737095516150})", "'seed'"},
        {R"({"mask": "clever"})", "'mask' = \"clever\", expected none, simple or advanced"},
        {R"({"network": {"actor": [64, 0]}})", "'network.actor'"},
        {R"({"curriculum": []})", "'curriculum' = [], expected a list of 1 to 64 stages"},
        {R"({"curriculum": [{"map": "maze"}]})", "'curriculum[0].map' = \"maze\""},
        {R"({"curriculum": [{"map": "corridor", "target_min": 3, "target_max": 9}]})",
         "target_max"},
        {R"({"ppo": {"batch_size": 100000}})", "batch_size"},
        {R"([1, 2])", "expected an object"},
    };
    for (const auto& c : cases) {
        const std::string input = c.json;
        CAPTURE(input);
        const std::string err = settings_error(c.json);
        CHECK(err.find(c.message) != std::string::npos);
        CHECK(err.rfind("cfg.json: ", 0) == 0);
    }
}

TEST_CASE("settings: the whole 64-bit seed range is accepted") {
    TrainSettings s = quick_preset();
    apply_json(json::parse(R"({"seed": 18446744073709551615})"), "cfg", s);
    CHECK(s.seed == 18446744073709551615ULL);
    CHECK(settings_error(R"({"seed": -1})").find("'seed' = -1, expected an integer") !=
          std::string::npos);
}

TEST_CASE("settings: config.json round-trips through apply_json") {
    TrainSettings a = quick_preset();
    a.ppo.clip_range_vf = 0.3f;
    a.reward.angle = 0.5;
    TrainSettings b = paper_preset();
    apply_json(to_json(a), "round-trip", b);
    CHECK(to_json(b).dump() == to_json(a).dump());
    CHECK(paper_preset().ppo.network.actor_hidden == std::vector<int>{1024, 512, 256});
    CHECK(paper_preset().total_steps() == maskrl::envs::nav::training_curriculum_steps);
}

TEST_CASE("nav example end to end: train, checkpoint, load, evaluate") {
    const fs::path out = fs::temp_directory_path() / "maskrl-nav-e2e";
    fs::remove_all(out);
    fs::create_directories(out);
    const TrainSettings s = tiny_settings();
    train(s, out, 0);
    for (const char* f : {"agent.mrl", "config.json", "train.csv", "curves.svg"})
        CHECK(fs::exists(out / f));
    std::ifstream csv(out / "train.csv");
    std::string header, line;
    std::getline(csv, header);
    int rows = 0;
    while (std::getline(csv, line)) ++rows;
    CHECK(header.rfind("total_steps,stage,", 0) == 0);
    CHECK(rows == 4);  // 512 steps / 128 per update

    const auto sections = maskrl::read_checkpoint_file(out / "agent.mrl");
    maskrl::ActorCritic policy = maskrl::load_policy(sections, "agent", 48, 5);
    const json meta = json::parse(sections.at("meta"));
    CHECK(meta["mask"] == "advanced");
    CHECK(meta["stages_done"] == 2);

    EvalOptions o;
    o.seed = 77;
    o.episodes_per_set = 1;
    o.progress_seconds = 0;
    o.mask = MaskKind::advanced;
    const auto results = evaluate(policy, o);
    REQUIRE(results.episodes.size() == 6);
    CHECK(results.set_of(5) == 5);
    CHECK(results.map_of(5) == 0);
    const json report = eval_report(results);
    for (const char* key : {"episodes", "success_rate", "reward_mean", "reward_std",
                            "length_mean", "length_std", "collision_steps_mean"}) {
        const std::string name = key;
        CAPTURE(name);
        REQUIRE(report["overall"].contains(key));
        for (const auto& set : report["sets"]) CHECK(set.contains(key));
    }
    CHECK(report["sets"].size() == 6);
    const double rate = report["overall"]["success_rate"];
    CHECK(rate >= 0.0);
    CHECK(rate <= 1.0);
    CHECK(report["overall"]["episodes"] == 6);
    for (const auto& e : results.episodes) {
        CHECK(e.done());
        CHECK(e.steps <= maskrl::envs::nav::evaluation_step_limit);
    }
}

TEST_CASE("nav example: evaluation is deterministic for a fixed seed") {
    maskrl::Rng rng(4);
    maskrl::ActorCritic policy(48, 5, {{16}, {16}, maskrl::Activation::tanh});
    policy.init(rng);
    EvalOptions o;
    o.seed = 5;
    o.episodes_per_set = 1;
    o.progress_seconds = 0;
    auto a = episodes_csv(evaluate(policy, o));
    auto b = episodes_csv(evaluate(policy, o));
    CHECK(a == b);
    o.threads = 1;
    CHECK(episodes_csv(evaluate(policy, o)) == a);  // thread count does not change results
    o.seed = 6;
    CHECK(episodes_csv(evaluate(policy, o)) != a);
    // the same maps for every agent: the plan depends on the seed only
    const auto p1 = evaluation_plan(5, 3), p2 = evaluation_plan(5, 3);
    REQUIRE(p1.size() == 18);
    for (std::size_t i = 0; i < p1.size(); ++i) CHECK(p1[i].second.target_cell == p2[i].second.target_cell);
}

TEST_CASE("nav example: an interrupted run resumed ends bit-identical to an uninterrupted one") {
    const fs::path base = fs::temp_directory_path() / "maskrl-nav-resume";
    fs::remove_all(base);
    TrainSettings s = tiny_settings();
    s.curriculum.push_back({{MapKind::corridor, 4, 3, 3}, 256});
    fs::create_directories(base / "full");
    fs::create_directories(base / "part");
    train(s, base / "full", 0);
    train(s, base / "part", 0, {.stop_after_stages = 2});
    CHECK(fs::exists(base / "part" / "train.csv.part"));
    const TrainSettings recorded = settings_of_checkpoint(base / "part" / "agent.mrl");
    CHECK(to_json(recorded).dump() == to_json(s).dump());
    train(recorded, base / "part", 0, {.resume = true});
    const auto a = maskrl::read_checkpoint_file(base / "full" / "agent.mrl");
    const auto b = maskrl::read_checkpoint_file(base / "part" / "agent.mrl");
    for (const char* section : {"actor", "critic", "adam.actor", "adam.critic", "rng", "progress"}) {
        const std::string name = section;
        CAPTURE(name);
        CHECK(a.at(section) == b.at(section));
    }
    std::ifstream fa(base / "full" / "train.csv"), fb(base / "part" / "train.csv");
    int rows_a = 0, rows_b = 0;
    for (std::string line; std::getline(fa, line);) ++rows_a;
    for (std::string line; std::getline(fb, line);) ++rows_b;
    CHECK(rows_a == rows_b);  // the resumed log has each update once
    CHECK_THROWS_WITH(train(recorded, base / "part", 0, {.resume = true}),
                      doctest::Contains("training already finished"));
}
