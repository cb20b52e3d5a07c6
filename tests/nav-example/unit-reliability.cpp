// maskrl-nav against crafted files and hostile folders (issue 33): agents whose action space is
// not the environment's, hard links at the names it writes, oversized metadata, strict JSON.
#include <doctest/doctest.h>

#include <unistd.h>

#include <cmath>
#include <csignal>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <maskrl/training_state.hpp>

#include "agent.hpp"
#include "files.hpp"
#include "scratch_files.hpp"
#include "tiny_runs.hpp"
#include "train.hpp"

using namespace nav_example;
namespace fs = std::filesystem;
using maskrl::envs::nav::NavEnv;

namespace {

using testing::read_all;

void write_all(const fs::path& path, const std::string& text) {
    std::ofstream(path, std::ios::binary) << text;
}

/// A small agent's sections (an MLP, or a GRU with `recurrent`) with valid metadata.
maskrl::CheckpointSections small_agent(bool recurrent) {
    const maskrl::NetworkConfig net{{8}, {8}, maskrl::Activation::tanh};
    const auto space = maskrl::ActionSpace::discrete(NavEnv::action_count);
    maskrl::CheckpointSections sections;
    if (recurrent)
        maskrl::store_policy(sections, maskrl::RecurrentActorCritic(NavEnv::observation_size,
                                                                    space, net, {.hidden = 4}));
    else
        maskrl::store_policy(sections,
                             maskrl::ActorCritic(NavEnv::observation_size, space, net));
    sections["meta"] = agent_metadata(quick_preset(), 1, 16384).dump();
    return sections;
}

/// The message of the exception `f` throws ("" when it throws none).
template <class F>
std::string error_of(F&& f) {
    try {
        f();
    } catch (const std::exception& e) {
        return e.what();
    }
    return "";
}

}  // namespace

TEST_CASE("agent: an action space other than the environment's is refused, naming the file") {
    const fs::path dir = testing::scratch("reliability-space");
    for (const bool recurrent : {false, true}) {
        // 2 + 3 = 5 logits fit the head, so the logit count alone cannot tell
        for (const auto& crafted : {maskrl::ActionSpace::multi_discrete({2, 3}),
                                    maskrl::ActionSpace::multi_discrete({5}),
                                    maskrl::ActionSpace::multi_discrete({1, 1, 1, 1, 1})}) {
            maskrl::CheckpointSections sections = small_agent(recurrent);
            sections["space"] = maskrl::encode_spaces({NavEnv::observation_size, crafted});
            const fs::path file = dir / (recurrent ? "gru.mrl" : "mlp.mrl");
            maskrl::write_checkpoint_file(file, sections);
            CAPTURE(crafted.describe());
            CHECK(error_of([&] { (void)load_agent(file); }) ==
                  file.string() + " (space): the policy's action space is " +
                      crafted.describe() + ", the environment's is Discrete(5)");
        }
        // the agent as training writes it loads
        const fs::path good = dir / "good.mrl";
        maskrl::write_checkpoint_file(good, small_agent(recurrent));
        CHECK(load_agent(good).policy.recurrent() == recurrent);
    }
}

TEST_CASE("files: a hard link at the lock file or the log is refused, the file it shares stays") {
    const fs::path dir = testing::scratch("reliability-links");
    write_all(dir / "victim.txt", "precious\n");
    fs::create_hard_link(dir / "victim.txt", dir / ".maskrl-lock");
    CHECK(error_of([&] { FolderLock lock(dir, "test"); }) ==
          "--out " + dir.string() + ": " + (dir / ".maskrl-lock").string() +
              " has 2 hard links (its contents belong to another name as well); remove it and "
              "run again");
    CHECK(read_all(dir / "victim.txt") == "precious\n");
    fs::remove(dir / ".maskrl-lock");
    { const FolderLock lock(dir, "test"); }  // a lock file of its own is made and used

    for (const bool append : {false, true}) {
        fs::create_hard_link(dir / "victim.txt", dir / "train.csv.part");
        CHECK(error_of([&] { LogFile log(dir / "train.csv.part", append); }) ==
              (dir / "train.csv.part").string() +
                  ": has 2 hard links (its contents belong to another name as well); not written");
        CHECK(read_all(dir / "victim.txt") == "precious\n");  // not emptied, not written on
        fs::remove(dir / "train.csv.part");
    }
    // a log of one name is emptied as before
    write_all(dir / "log.csv", "old rows\n");
    {
        LogFile log(dir / "log.csv");
        log.write("new\n");
        log.close();
    }
    CHECK(read_all(dir / "log.csv") == "new\n");
}

TEST_CASE("files: JSON over 1 MiB, a NUL byte, a key given twice: each refused by name") {
    const std::string big = "{\"a\": \"" + std::string(max_json_bytes, 'x') + "\"}";
    CHECK(error_of([&] { parse_json_limited(big, "m.mrl (meta)"); }) ==
          "m.mrl (meta): " + std::to_string(big.size()) +
              " bytes of JSON, more than the 1048576 (1 MiB) accepted");
    const std::string nul = std::string("{\"seed\": 5}") + '\0' + "garbage";
    CHECK(error_of([&] { parse_json_limited(nul, "c.json"); }) ==
          "c.json: a NUL byte at offset 11 (JSON text holds none; nothing may follow the "
          "document)");
    CHECK(error_of([&] { parse_json_limited(R"({"seed": 5} x)", "c.json"); })
              .starts_with("c.json: not valid JSON"));
    CHECK(error_of([&] {
              parse_json_limited(R"({"ppo": {"gamma": 2.0, "gamma": 0.5}})", "c.json");
          }) ==
          "c.json: key 'ppo.gamma' given twice (a JSON object holds each key once)");
    CHECK(error_of([&] { parse_json_limited(R"({"ppo": {}, "seed": 1, "ppo": {}})", "c.json"); }) ==
          "c.json: key 'ppo' given twice (a JSON object holds each key once)");
    CHECK(error_of([&] {
              parse_json_limited(R"({"curriculum": [{"steps": 1}, {"steps": 1, "steps": 2}]})",
                                 "c.json");
          }) == "c.json: key 'curriculum.[].steps' given twice (a JSON object holds each key "
                "once)");
    // the same key in two objects, or in objects of an array, is no duplicate
    CHECK(parse_json_limited(R"({"a": {"x": 1}, "b": {"x": 2}, "c": [{"x": 1}, {"x": 2}]})",
                             "c.json")["b"]["x"] == 2);
    CHECK(error_of([] { read_json_file(""); }) ==
          "--config: an empty path (leave the flag out for none)");
}

TEST_CASE("agent: metadata over 1 MiB is refused naming the file, before it is parsed") {
    const fs::path dir = testing::scratch("reliability-meta");
    maskrl::CheckpointSections sections = small_agent(false);
    json meta = json::parse(sections["meta"]);
    meta["padding"] = std::string(2 << 20, ' ');
    sections["meta"] = meta.dump();
    maskrl::write_checkpoint_file(dir / "fat.mrl", sections);
    CHECK(error_of([&] { (void)load_agent(dir / "fat.mrl"); }) ==
          (dir / "fat.mrl").string() + " (meta): " + std::to_string(sections["meta"].size()) +
              " bytes of JSON, more than the 1048576 (1 MiB) accepted");
    CHECK(error_of([&] { (void)settings_of_checkpoint(dir / "fat.mrl"); })
              .starts_with((dir / "fat.mrl").string() + " (meta): "));
}

TEST_CASE("checkpoint: a section given twice, and integer fields that are no integers, refused") {
    // two sections of names of one length, then the second renamed to the first
    std::string bytes = maskrl::encode_checkpoint({{"meta", "{}"}, {"metb", "{}"}});
    const std::size_t at = bytes.find("metb");
    REQUIRE(at != std::string::npos);
    bytes[at + 3] = 'a';
    const std::uint64_t sum =
        maskrl::detail::fnv1a64(std::string_view(bytes).substr(0, bytes.size() - 8));
    for (int i = 0; i < 8; ++i)
        bytes[bytes.size() - 8 + i] = static_cast<char>((sum >> (8 * i)) & 0xff);
    CHECK(error_of([&] { (void)maskrl::decode_checkpoint(bytes, "d.mrl"); })
              .find("section 'meta' appears twice") != std::string::npos);

    const std::string good = maskrl::encode_ppo_config(tiny_settings().ppo);
    CHECK(maskrl::decode_ppo_config(good, "a.mrl (ppo)").n_envs == 2);
    // `good` with the line of `field` holding `value`
    const auto with = [&](const std::string& field, const std::string& value) {
        std::string text = "\n" + good;
        const std::size_t line = text.find("\n" + field + " ") + 1;
        REQUIRE(line != 0);
        const std::size_t end = text.find('\n', line);
        return text.replace(line, end - line, field + " " + value).substr(1);
    };
    for (const char* value : {"4.5", "1e300", "nan", "99999999999", "0x10", ""}) {
        CAPTURE(value);
        CHECK(error_of([&] {
                  (void)maskrl::decode_ppo_config(with("n_envs", value), "a.mrl (ppo)");
              }) == "a.mrl (ppo): field 'n_envs' = '" + std::string(value) +
                        "', expected an integer in [-2147483648, 2147483647]");
    }
    CHECK(error_of([&] { (void)maskrl::decode_ppo_config(with("n_envs", "-1"), "a.mrl (ppo)"); })
              .find("n_envs") != std::string::npos);  // an integer, then out of its range
    CHECK(error_of([&] {
              (void)maskrl::decode_ppo_config(with("normalize_advantage", "0.5"), "a.mrl (ppo)");
          }) == "a.mrl (ppo): field 'normalize_advantage' = '0.5', expected an integer in [0, 1]");
    CHECK(error_of([&] { (void)maskrl::decode_ppo_config(good + "n_envs 2\n", "a.mrl (ppo)"); }) ==
          "a.mrl (ppo): field 'n_envs' appears twice");
}

namespace {

/// The run id that `dir`'s agent.mrl records.
std::string agent_run_id(const fs::path& dir) {
    const auto sections = maskrl::read_checkpoint_file(dir / "agent.mrl");
    return run_id_of(json::parse(sections.at("meta")), "agent.mrl");
}

/// SIGTERM as received already: the next safe point of a training stops it.
struct StopAsked {
    StopAsked() {
        signals::polled = true;
        signals::received = SIGTERM;
    }
    ~StopAsked() { signals::received = 0; }
};

}  // namespace

TEST_CASE("train: one run per folder, told apart by the run id in every file") {
    const fs::path a = testing::scratch("reliability-run-a");
    const fs::path b = testing::scratch("reliability-run-b");
    TrainSettings s = tiny_settings();
    train(s, a, 0, {.stop_after_stages = 1});
    s.seed = 9;
    train(s, b, 0, {.stop_after_stages = 1});
    const std::string id_a = agent_run_id(a), id_b = agent_run_id(b);
    CHECK(valid_run_id(id_a));
    CHECK(id_a != id_b);
    CHECK(id_a == run_id_of_settings(tiny_settings()));  // the same settings, the same id
    CHECK(json::parse(read_all(a / "config.json"))["run_id"] == id_a);
    const std::string log = read_all(a / "train.csv.part");
    CHECK(log.find("," + id_a + "\n") != std::string::npos);
    CHECK(log.find(id_b) == std::string::npos);

    // another run's checkpoint beside this run's config and log: refused, naming both
    fs::copy_file(a / "agent.mrl", a / "agent.mrl.mine");
    fs::copy_file(b / "agent.mrl", a / "agent.mrl", fs::copy_options::overwrite_existing);
    const TrainSettings recorded = settings_of_checkpoint(a / "agent.mrl");
    CHECK(error_of([&] { train(recorded, a, 0, {.resume = true}); }) ==
          (a / "config.json").string() + ": of run " + id_a + ", but " +
              (a / "agent.mrl").string() + " is of run " + id_b +
              ": the folder mixes two runs, and resuming would continue one under the other's "
              "files");
    // another run's log beside this run's checkpoint and config
    fs::rename(a / "agent.mrl.mine", a / "agent.mrl");
    fs::copy_file(b / "train.csv.part", a / "train.csv.part", fs::copy_options::overwrite_existing);
    CHECK(error_of([&] { train(settings_of_checkpoint(a / "agent.mrl"), a, 0, {.resume = true}); })
              .starts_with((a / "train.csv.part").string() + " (line 2): of run " + id_b));
    // the run's own files resume to the end
    fs::remove(a / "train.csv.part");
    train(settings_of_checkpoint(a / "agent.mrl"), a, 0, {.resume = true});
    CHECK(agent_run_id(a) == id_a);
    CHECK(read_all(a / "train.csv").find("," + id_a + "\n") != std::string::npos);
}

TEST_CASE("train --force: the earlier run's files go before the new run writes its first") {
    const fs::path dir = testing::scratch("reliability-force");
    TrainSettings s = tiny_settings();
    train(s, dir, 0);
    const std::string earlier = agent_run_id(dir);
    s.seed = 5;  // another run: other settings
    for (const char* name : {"agent.mrl", "config.json", "train.csv", "curves.svg"})
        REQUIRE(fs::exists(dir / name));
    {
        // stopped at its first safe point, long before its first stage ends
        const StopAsked stop;
        const std::string message = error_of([&] { train(s, dir, 0); });
        CHECK(message.starts_with("stopped by SIGTERM at 128 steps (stage 1 of 2), before the "
                                  "first stage ended: no checkpoint to resume from"));
        CHECK(message.ends_with("start again with: maskrl-nav train --out " + dir.string() +
                                " --force"));
    }
    // nothing of the earlier run stays beside the new run's config and partial log
    CHECK_FALSE(fs::exists(dir / "agent.mrl"));
    CHECK_FALSE(fs::exists(dir / "train.csv"));
    CHECK_FALSE(fs::exists(dir / "curves.svg"));
    const std::string now = json::parse(read_all(dir / "config.json"))["run_id"];
    CHECK(now != earlier);
    CHECK(read_all(dir / "train.csv.part").find(earlier) == std::string::npos);
}

TEST_CASE("train: SIGTERM stops at the next safe point, keeping the last checkpoint") {
    const fs::path dir = testing::scratch("reliability-stop");
    const fs::path full = testing::scratch("reliability-stop-full");
    TrainSettings s = tiny_settings();
    train(s, full, 0);
    train(s, dir, 0, {.stop_after_stages = 1});
    {
        const StopAsked stop;
        CHECK(error_of([&] { train(settings_of_checkpoint(dir / "agent.mrl"), dir, 0,
                                   {.resume = true}); }) ==
              "stopped by SIGTERM at 384 steps (stage 2 of 2): kept " +
                  (dir / "agent.mrl").string() +
                  ", the checkpoint at the end of stage 1 (256 steps), with the log and best.mrl "
                  "up to it; continue with: maskrl-nav train --resume " + dir.string());
    }
    // no temporary file is left, and resuming ends where the uninterrupted run did
    for (const auto& entry : fs::directory_iterator(dir))
        CHECK(entry.path().filename().string().find(".tmp-") == std::string::npos);
    train(settings_of_checkpoint(dir / "agent.mrl"), dir, 0, {.resume = true});
    const auto x = maskrl::read_checkpoint_file(full / "agent.mrl");
    const auto y = maskrl::read_checkpoint_file(dir / "agent.mrl");
    for (const char* section : {"actor", "critic", "adam.actor", "adam.critic", "rng", "progress"})
        CHECK(x.at(section) == y.at(section));
}

TEST_CASE("train --resume: a best.mrl whose policy does not load is refused by name") {
    const fs::path dir = testing::scratch("reliability-best");
    TrainSettings s = tiny_settings();
    s.periodic_eval = {.every = 128, .seed = 99, .maps_per_set = 1};
    train(s, dir, 0, {.stop_after_stages = 1});
    REQUIRE(fs::exists(dir / "best.mrl"));
    auto best = maskrl::read_checkpoint_file(dir / "best.mrl");
    maskrl::Mlp actor = maskrl::decode_mlp(best.at("actor"), "best.mrl (actor)");
    actor.parameters()(0) = std::nanf("");
    best["actor"] = maskrl::encode_mlp(actor);
    maskrl::write_checkpoint_file(dir / "best.mrl", best);
    CHECK(error_of([&] { train(settings_of_checkpoint(dir / "agent.mrl"), dir, 0,
                               {.resume = true}); })
              .starts_with((dir / "best.mrl").string() + " (actor): non-finite parameter"));
}
