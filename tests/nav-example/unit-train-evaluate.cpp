// Tests of the maskrl-nav example's parts: settings validation, a short end-to-end run
// (train, save, load, evaluate) and evaluation determinism.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <set>
#include <string>
#include <vector>

#include "evaluate.hpp"
#include "periodic_eval.hpp"
#include "settings.hpp"
#include "agent.hpp"
#include "train.hpp"
#include "tiny_runs.hpp"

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

/// An untrained policy of two 16-unit networks, initialised from `seed`.
maskrl::ActorCritic small_policy(std::uint64_t seed) {
    maskrl::Rng rng(seed);
    maskrl::ActorCritic policy(48, 5, {{16}, {16}, maskrl::Activation::tanh});
    policy.init(rng);
    return policy;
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

    NavEvaluateOptions o;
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
    const maskrl::ActorCritic policy = small_policy(4);
    NavEvaluateOptions o = one_map_per_set(5);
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

TEST_CASE("nav example: the critic's value over the states near the target") {
    const maskrl::ActorCritic policy = small_policy(4);
    NavEvaluateOptions o = one_map_per_set(5);
    const NavEvaluationResult plain = evaluate(policy, o);
    CHECK(plain.value_near_states == 0);
    CHECK(std::isnan(plain.value_near_target()));
    // a radius that takes in every state: one value per step, and the same episodes
    o.value_radius = 1e9;
    const NavEvaluationResult all = evaluate(policy, o);
    long long steps = 0;
    for (const auto& e : all.episodes) steps += e.steps;
    CHECK(all.value_near_states == steps);
    CHECK(std::isfinite(all.value_near_target()));
    CHECK(episodes_csv(all) == episodes_csv(plain));
    // a critic that says 12.5 everywhere averages to 12.5
    maskrl::ActorCritic constant = policy;
    constant.critic().parameters().setZero();
    constant.critic().bias(constant.critic().layer_count() - 1)(0) = 12.5f;
    CHECK(evaluate(constant, o).value_near_target() == 12.5);
    // within 1 m: a subset of the states
    o.value_radius = near_target_m;
    const NavEvaluationResult near = evaluate(policy, o);
    CHECK(near.value_near_states <= steps);
    int reached = 0;  // a reached target was approached through the last metre
    for (const auto& e : near.episodes)
        reached += e.outcome == maskrl::envs::nav::EpisodeOutcome::reached_target;
    if (reached > 0) CHECK(near.value_near_states > 0);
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

TEST_CASE("nav example: a resumed run logs the rolling means an uninterrupted one logs") {
    // episodes that end within a stage (a target one cell ahead in an empty corridor), so the
    // rolling window holds some when the run stops
    const fs::path base = fs::temp_directory_path() / "maskrl-nav-resume-window";
    fs::remove_all(base);
    TrainSettings s = tiny_settings();
    s.rolling_window = 5;
    s.curriculum.assign(3, {{MapKind::corridor, 0, 1, 1}, 4096});
    fs::create_directories(base / "full");
    fs::create_directories(base / "part");
    train(s, base / "full", 0);
    train(s, base / "part", 0, {.stop_after_stages = 1});
    const json meta = json::parse(maskrl::read_checkpoint_file(base / "part" / "agent.mrl").at("meta"));
    REQUIRE(meta.contains("episode_window"));
    const json& kept = meta["episode_window"];
    REQUIRE(kept["episodes"].size() > 0);  // else the check below would be idle
    CHECK(kept["total"].get<long long>() >= static_cast<long long>(kept["episodes"].size()));
    CHECK(kept["episodes"].size() <= 5);
    train(settings_of_checkpoint(base / "part" / "agent.mrl"), base / "part", 0, {.resume = true});
    // every row the same but its rate (steps_per_second, column 14)
    const auto without_rate = [](const fs::path& file) {
        std::vector<std::string> rows;
        std::ifstream in(file);
        for (std::string line; std::getline(in, line);) {
            std::size_t at = 0;
            for (int c = 0; c < 13; ++c) at = line.find(',', at) + 1;
            rows.push_back(line.substr(0, at) + line.substr(line.find(',', at)));
        }
        return rows;
    };
    const auto a = without_rate(base / "full" / "train.csv");
    const auto b = without_rate(base / "part" / "train.csv");
    REQUIRE(a.size() == b.size());
    for (std::size_t i = 0; i < a.size(); ++i) {
        CAPTURE(i);
        CHECK(a[i] == b[i]);
    }
    // a damaged window is refused by name
    EpisodeWindow w = EpisodeWindow::from_json(kept, 5, "a.mrl (meta)");
    CHECK(w.to_json() == kept);
    json bad = kept;
    bad["episodes"][0][1] = 0;
    CHECK_THROWS_WITH(EpisodeWindow::from_json(bad, 5, "a.mrl (meta)"),
                      doctest::Contains("a.mrl (meta): field 'episode_window' episode 0"));
    bad = kept;
    bad["total"] = 0;
    CHECK_THROWS_WITH(EpisodeWindow::from_json(bad, 5, "a.mrl (meta)"),
                      doctest::Contains("no more than the total"));
    CHECK_THROWS_WITH(EpisodeWindow::from_json(kept, 0, "a.mrl (meta)"),
                      doctest::Contains("at most the window's 0"));
}

namespace {

std::vector<std::string> lines_of(const fs::path& file) {
    std::ifstream in(file);
    std::vector<std::string> out;
    for (std::string line; std::getline(in, line);) out.push_back(line);
    return out;
}

/// The periodic evaluation's fields of a train.csv row (its last log_eval_columns before the
/// run id).
std::string eval_fields(const std::string& row) {
    const std::size_t id = row.rfind(',');
    std::size_t at = id;
    for (int commas = 0; commas < log_eval_columns && at > 0;) {
        --at;
        if (row[at] == ',') ++commas;
    }
    return row.substr(at + 1, id - at - 1);
}

}  // namespace

TEST_CASE("train --eval-every: evaluation columns, best.mrl, and the training left unchanged") {
    const fs::path base = fs::temp_directory_path() / "maskrl-nav-periodic-eval";
    fs::remove_all(base);
    for (const char* d : {"plain", "eval", "again", "part"}) fs::create_directories(base / d);
    TrainSettings plain = tiny_settings();
    TrainSettings s = plain;
    s.periodic_eval = {.every = 256, .seed = 99, .maps_per_set = 1};
    train(plain, base / "plain", 0);
    train(s, base / "eval", 0);
    train(s, base / "again", 0);

    // the training is the same, bit for bit, with the evaluation running beside it
    const auto a = maskrl::read_checkpoint_file(base / "plain" / "agent.mrl");
    const auto b = maskrl::read_checkpoint_file(base / "eval" / "agent.mrl");
    for (const char* section : {"actor", "critic", "adam.actor", "adam.critic", "rng", "progress"})
        CHECK(a.at(section) == b.at(section));

    const auto rows = lines_of(base / "eval" / "train.csv");
    REQUIRE(rows.size() == 5);  // the header and 512 / 128 updates
    CHECK(rows[0].ends_with(",eval_success_rate,eval_reward_mean,eval_length_mean,"
                            "eval_contact_steps_mean,eval_pressed_on_obstacle,eval_wedged,"
                            "eval_parked_near_target,eval_parked_elsewhere,eval_moving,"
                            "eval_value_near_target,run_id"));
    // due at 256 and 512 steps: those rows hold the evaluation's numbers, the others empty
    // fields
    int evaluated = 0;
    for (std::size_t i = 1; i < rows.size(); ++i) {
        const std::string fields = eval_fields(rows[i]);
        const bool due = rows[i].rfind("256,", 0) == 0 || rows[i].rfind("512,", 0) == 0;
        CAPTURE(rows[i]);
        CHECK(std::count(rows[i].begin(), rows[i].end(), ',') == log_columns);  // and the id
        if (!due) {
            CHECK(fields == std::string(log_eval_columns - 1, ','));
            continue;
        }
        ++evaluated;
        double e[log_eval_columns] = {};
        char value[32] = {};
        REQUIRE(std::sscanf(fields.c_str(), "%lf,%lf,%lf,%lf,%lf,%lf,%lf,%lf,%lf,%31s", &e[0],
                            &e[1], &e[2], &e[3], &e[4], &e[5], &e[6], &e[7], &e[8],
                            value) == 10);
        const double success = e[0], length = e[2], contact = e[3];
        CHECK(success >= 0);
        CHECK(success <= 1);
        CHECK(length >= 1);
        CHECK(length <= maskrl::envs::nav::evaluation_step_limit);
        CHECK(contact >= 0);
        // every map either succeeded or failed by exactly one cause (6 maps: shares in sixths)
        double failed = 0;
        for (int k = 4; k < 9; ++k) {
            CHECK(e[k] >= 0);
            CHECK(std::fabs(e[k] * 6 - std::round(e[k] * 6)) < 1e-4);
            failed += e[k];
        }
        CHECK(std::fabs(success + failed - 1) < 1e-4);
        // the value near the target: a number, or nan where no episode came within 1 m
        CHECK((std::string(value) == "nan" || std::isfinite(std::strtod(value, nullptr))));
    }
    CHECK(evaluated == 2);

    // the same figures on a second run (the evaluation depends on the policy and its seed only)
    const auto again = lines_of(base / "again" / "train.csv");
    REQUIRE(again.size() == rows.size());
    for (std::size_t i = 1; i < rows.size(); ++i) CHECK(eval_fields(again[i]) == eval_fields(rows[i]));

    // best.mrl is the best evaluated policy; evaluating it again gives the logged success
    REQUIRE(fs::exists(base / "eval" / "best.mrl"));
    const auto best = maskrl::read_checkpoint_file(base / "eval" / "best.mrl");
    const json meta = json::parse(best.at("meta"));
    const double logged = meta["periodic_eval"]["success_rate"];
    const maskrl::ActorCritic policy = maskrl::load_policy(best, "best", 48, 5);
    const PeriodicEvalResult r =
        run_periodic_eval(policy,
                          periodic_eval_options(s.periodic_eval, s.mask, s.decision_steps, false,
                                                s.contact),
                          meta["periodic_eval"]["total_steps"]);
    CHECK(r.success_rate == logged);
    CHECK(r.episodes == 6);
    CHECK(best_periodic_success(base / "eval" / "best.mrl") == logged);

    // interrupted after stage 1 and resumed: the same log, evaluation columns included
    train(s, base / "part", 0, {.stop_after_stages = 1});
    train(settings_of_checkpoint(base / "part" / "agent.mrl"), base / "part", 0, {.resume = true});
    const auto resumed = lines_of(base / "part" / "train.csv");
    REQUIRE(resumed.size() == rows.size());
    for (std::size_t i = 1; i < rows.size(); ++i) CHECK(eval_fields(resumed[i]) == eval_fields(rows[i]));

    // a later run without the evaluation does not leave the old best.mrl beside its agent
    train(plain, base / "eval", 0);
    CHECK_FALSE(fs::exists(base / "eval" / "best.mrl"));
}

TEST_CASE("train --eval-every: the evaluation's maps are not the training's") {
    // Maps carry continuous random yaws, so two maps agree on them only if one generator drew
    // both. The training's maps (every copy's current map after each update, over the 25-obstacle
    // stage) share no start yaw with the periodic evaluation's maps, nor with the protocol's.
    TrainSettings s = tiny_settings();
    s.ppo.n_envs = 8;
    maskrl::envs::nav::NavConfig c = maskrl::envs::nav::NavConfig::training();
    c.difficulty = maskrl::envs::nav::training_curriculum[5].difficulty;
    c.step_limit = 32;  // short episodes: many maps
    maskrl::Ppo<NavEnv> trainer(NavEnv(c), s.ppo, s.seed);
    std::set<double> training_yaws;
    for (int i = 0; i < 20; ++i) {
        trainer.iterate();
        for (int e = 0; e < trainer.envs().size(); ++e)
            training_yaws.insert(trainer.envs().env(e).map().robot_yaw);
    }
    CHECK(training_yaws.size() > 100);
    const PeriodicEvalSettings pe;
    int shared = 0;
    for (const auto& [set, map] : evaluation_plan(pe.seed, pe.maps_per_set))
        shared += static_cast<int>(training_yaws.count(map.robot_yaw));
    for (const auto& [set, map] : evaluation_plan(20261212, 100))
        shared += static_cast<int>(training_yaws.count(map.robot_yaw));
    CHECK(shared == 0);
    // and the periodic evaluation's maps are not the protocol's
    std::set<double> protocol;
    for (const auto& [set, map] : evaluation_plan(20261212, 100)) protocol.insert(map.robot_yaw);
    for (const auto& [set, map] : evaluation_plan(pe.seed, pe.maps_per_set))
        CHECK(protocol.count(map.robot_yaw) == 0);
}

TEST_CASE("settings: the periodic evaluation's keys are read, checked and recorded") {
    TrainSettings s = quick_preset();
    apply_json(json::parse(R"({"periodic_eval": {"every": 5000, "seed": 7, "maps_per_set": 3}})"),
               "cfg.json", s);
    CHECK(s.periodic_eval.every == 5000);
    CHECK(s.periodic_eval.seed == 7);
    CHECK(s.periodic_eval.maps_per_set == 3);
    TrainSettings back = quick_preset();
    apply_json(to_json(s), "config.json", back);
    CHECK(to_json(back).dump() == to_json(s).dump());
    CHECK(settings_error(R"({"periodic_eval": {"every": -1}})").find("'periodic_eval.every' = -1") !=
          std::string::npos);
    CHECK(settings_error(R"({"periodic_eval": {"maps_per_set": 0}})")
              .find("'periodic_eval.maps_per_set' = 0") != std::string::npos);
    CHECK(settings_error(R"({"periodic_eval": {"seed": -3}})").find("'periodic_eval.seed' = -3") !=
          std::string::npos);
    CHECK(settings_error(R"({"periodic_eval": {"evry": 5}})")
              .find("unknown key 'periodic_eval.evry'") != std::string::npos);
}

TEST_CASE("settings: decision_steps and the shaping weights are read, checked and recorded") {
    TrainSettings s = quick_preset();
    apply_json(json::parse(R"({"decision_steps": 4, "reward": {"progress": 100, "step_cost": 0.01,
                                "distance": 0}})"),
               "cfg.json", s);
    CHECK(s.decision_steps == 4);
    CHECK(s.reward.progress == doctest::Approx(100));
    CHECK(s.reward.step_cost == doctest::Approx(0.01));
    CHECK(s.reward.distance == 0);
    TrainSettings back = quick_preset();
    apply_json(to_json(s), "config.json", back);
    CHECK(to_json(back).dump() == to_json(s).dump());
    CHECK(settings_error(R"({"decision_steps": 0})").find("'decision_steps' = 0") !=
          std::string::npos);
    CHECK(settings_error(R"({"decision_steps": 65})").find("'decision_steps' = 65") !=
          std::string::npos);
    // an agent records it, and evaluation takes it from there (1 for agents from before it)
    const json meta = agent_metadata(s, 1, 100);
    CHECK(decision_steps_of_metadata(meta, "a.mrl") == 4);
    CHECK(decision_steps_of_metadata(json{{"mask", "advanced"}}, "a.mrl") == 1);
    json bad = meta;
    bad["settings"]["decision_steps"] = "four";
    CHECK_THROWS_WITH(decision_steps_of_metadata(bad, "a.mrl"),
                      doctest::Contains("a.mrl (meta): field 'settings.decision_steps' = \"four\""));
    // the stall escape: read, recorded, taken by evaluation from the agent
    CHECK_FALSE(stall_escape_of_metadata(meta, "a.mrl"));
    apply_json(json::parse(R"({"stall_escape": true})"), "cfg.json", s);
    CHECK(s.stall_escape);
    CHECK(stall_escape_of_metadata(agent_metadata(s, 1, 100), "a.mrl"));
    CHECK(settings_error(R"({"stall_escape": 1})").find("'stall_escape' = 1, expected true or false") !=
          std::string::npos);
    bad["settings"]["stall_escape"] = "yes";
    CHECK_THROWS_WITH(stall_escape_of_metadata(bad, "a.mrl"),
                      doctest::Contains("field 'settings.stall_escape' = \"yes\""));
}

TEST_CASE("settings: the stall escape outside training is its own setting, as in training unless set") {
    TrainSettings s = quick_preset();
    CHECK_FALSE(s.eval_stall_escape.has_value());
    CHECK_FALSE(s.acting_stall_escape());
    CHECK_FALSE(acting_stall_escape_of_metadata(agent_metadata(s, 1, 100), "a.mrl"));
    s.stall_escape = true;  // unset: the agent acts as it was trained
    CHECK(s.acting_stall_escape());
    CHECK(acting_stall_escape_of_metadata(agent_metadata(s, 1, 100), "a.mrl"));
    apply_json(json::parse(R"({"stall_escape": false, "eval_stall_escape": true})"), "cfg.json", s);
    CHECK(s.acting_stall_escape());
    const json meta = agent_metadata(s, 1, 100);
    CHECK_FALSE(stall_escape_of_metadata(meta, "a.mrl"));
    CHECK(acting_stall_escape_of_metadata(meta, "a.mrl"));
    TrainSettings back = quick_preset();
    apply_json(to_json(s), "config.json", back);
    CHECK(back.eval_stall_escape == std::optional<bool>(true));
    apply_json(json::parse(R"({"eval_stall_escape": null})"), "cfg.json", back);
    CHECK_FALSE(back.eval_stall_escape.has_value());
    CHECK(settings_error(R"({"eval_stall_escape": "on"})")
              .find("'eval_stall_escape' = \"on\", expected true, false or null") != std::string::npos);
    json bad = meta;
    bad["settings"]["eval_stall_escape"] = 1;
    CHECK_THROWS_WITH(acting_stall_escape_of_metadata(bad, "a.mrl"),
                      doctest::Contains("a.mrl (meta): field 'settings.eval_stall_escape' = 1"));
    // agents written before the setting existed act as they were trained
    json old = meta;
    old["settings"].erase("eval_stall_escape");
    CHECK_FALSE(acting_stall_escape_of_metadata(old, "a.mrl"));
}

TEST_CASE("settings: the tuned preset is the recipe of docs/RESULTS.md") {
    const auto t = preset_by_name("tuned");
    REQUIRE(t.has_value());
    const TrainSettings q = quick_preset();
    CHECK(t->preset == "tuned");
    CHECK(t->decision_steps == 4);
    CHECK(t->ppo.network.actor_hidden == std::vector<int>{256, 256});
    CHECK(t->ppo.network.critic_hidden == std::vector<int>{256, 256});
    CHECK_FALSE(t->stall_escape);  // not while training
    CHECK(t->acting_stall_escape());
    // the quick preset's learner and reward, its curriculum scaled to 1 M decisions: the same
    // stages as `--preset quick --steps 1000000`
    CHECK(t->ppo.n_envs == q.ppo.n_envs);
    CHECK(t->ppo.batch_size == q.ppo.batch_size);
    CHECK(t->reward.collision == q.reward.collision);
    TrainSettings scaled = q;
    scale_curriculum(scaled, 1'000'000);
    REQUIRE(t->curriculum.size() == scaled.curriculum.size());
    for (std::size_t k = 0; k < scaled.curriculum.size(); ++k)
        CHECK(t->curriculum[k].steps == scaled.curriculum[k].steps);
    CHECK(std::abs(t->total_steps() - 1'000'000) < 8192 * 6);
    // a tuned agent's recorded settings read back as the tuned preset
    const TrainSettings back =
        settings_of_metadata(agent_metadata(*t, 6, t->total_steps()).dump(), "a.mrl");
    CHECK(to_json(back).dump() == to_json(*t).dump());
}

TEST_CASE("eval: failures are told apart by how the episode ended") {
    using maskrl::envs::nav::EpisodeInfo;
    using maskrl::envs::nav::EpisodeOutcome;
    const EpisodeInfo reached{EpisodeOutcome::reached_target, 900, 990.0, 0};
    const EpisodeInfo timeout{EpisodeOutcome::timeout, 32768, -40.0, 40};
    CHECK(failure_cause(reached, {.final_distance = 0.05}) == FailureCause::none);
    CHECK(failure_cause(timeout, {.final_distance = 3, .in_contact = true}) ==
          FailureCause::pressed_on_obstacle);
    CHECK(failure_cause(timeout, {.final_distance = 3, .recent_travel = 0.01,
                                  .wheels_turning = true, .blocked = true}) ==
          FailureCause::wedged);
    CHECK(failure_cause(timeout, {.final_distance = 0.6, .recent_travel = 0.0}) ==
          FailureCause::parked_near_target);
    CHECK(failure_cause(timeout, {.final_distance = 2.5, .recent_travel = 0.02}) ==
          FailureCause::parked_elsewhere);
    CHECK(failure_cause(timeout, {.final_distance = 2.5, .recent_travel = 1.5,
                                  .wheels_turning = true}) == FailureCause::moving);

    // evaluate() records an end for every episode, and the report counts the failures
    const maskrl::ActorCritic policy(48, maskrl::ActionSpace::discrete(5),
                                     {{16}, {16}, maskrl::Activation::tanh});
    NavEvaluateOptions o;
    o.seed = 12;
    o.episodes_per_set = 1;
    o.progress_seconds = 0;
    const NavEvaluationResult ev = evaluate(std::optional<maskrl::ActorCritic>(policy), o);
    REQUIRE(ev.ends.size() == ev.episodes.size());
    const json report = eval_report(ev);
    int failed = 0, counted = 0;
    for (const auto& e : ev.episodes) failed += !e.done() || e.outcome != EpisodeOutcome::reached_target;
    for (const auto& [cause, n] : report["failures"].items()) counted += n.get<int>();
    CHECK(counted == failed);
    for (std::size_t i = 0; i < ev.ends.size(); ++i) {
        CHECK(ev.ends[i].final_distance >= 0);
        CHECK(ev.ends[i].recent_travel >= 0);
        if (ev.episodes[i].outcome == EpisodeOutcome::reached_target)
            CHECK(ev.ends[i].final_distance < maskrl::envs::nav::reach_distance);
    }
}
