#include <doctest/doctest.h>

#include <cmath>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <sys/resource.h>
#include <unistd.h>
#if __has_include(<sys/stat.h>)
#include <sys/stat.h>
#endif

#include "cartpole.hpp"
#include "maskrl/checkpoint.hpp"
#include "maskrl/ppo.hpp"
#include "maskrl/recurrent_policy.hpp"
#include "maskrl/training_state.hpp"

using namespace maskrl;
namespace fs = std::filesystem;

namespace {

fs::path temp_path(const std::string& name) {
    const fs::path dir = fs::temp_directory_path() / "maskrl-tests";
    fs::create_directories(dir);
    return dir / name;
}

std::string read_bytes(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void write_bytes(const fs::path& p, const std::string& bytes) {
    std::ofstream(p, std::ios::binary) << bytes;
}

ActorCritic small_policy(std::uint64_t seed) {
    Rng rng(seed);
    ActorCritic p(4, 2, {{8, 8}, {16}, Activation::relu});
    p.init(rng);
    return p;
}

std::string error_of(const fs::path& p) {
    try {
        const auto s = read_checkpoint_file(p);
        load_policy(s, p.string(), 4, 2);
    } catch (const CheckpointError& e) {
        return e.what();
    }
    return "";
}

}  // namespace

TEST_CASE("checkpoint: policy round trip is exact") {
    const ActorCritic p = small_policy(1);
    CheckpointSections s;
    store_policy(s, p);
    s["meta"] = R"({"mask":"advanced"})";
    const fs::path path = temp_path("roundtrip.mrl");
    write_checkpoint_file(path, s);
    const CheckpointSections back = read_checkpoint_file(path);
    CHECK(back.at("meta") == s.at("meta"));
    const ActorCritic q = load_policy(back, path.string(), 4, 2);
    CHECK(q.actor().parameters() == p.actor().parameters());
    CHECK(q.critic().parameters() == p.critic().parameters());
    CHECK(q.actor().sizes() == p.actor().sizes());
    for (const auto& entry : fs::directory_iterator(path.parent_path()))  // no temporary left
        CHECK(entry.path().filename().string().find("roundtrip.mrl.tmp") == std::string::npos);
}

TEST_CASE("checkpoint: damaged files are refused with a message naming the problem") {
    CheckpointSections s;
    store_policy(s, small_policy(2));
    const std::string good = encode_checkpoint(s);
    const fs::path path = temp_path("damaged.mrl");
    struct Case {
        const char* name;
        std::string bytes;
        const char* message;
    };
    std::string flipped = good;
    flipped[good.size() / 2] ^= 0x10;
    std::string wrong_version = good;
    wrong_version[8] = 9;
    std::vector<Case> cases = {
        {"zero-length", "", "empty file"},
        {"foreign", "hello world, not a checkpoint at all", "bad magic"},
        {"truncated header", good.substr(0, 12), "truncated"},
        {"truncated body", good.substr(0, good.size() - 100), "truncated"},
        {"bit flip", flipped, "checksum"},
        {"wrong version", wrong_version, "format version 9"},
    };
    for (const auto& c : cases) {
        CAPTURE(c.name);
        write_bytes(path, c.bytes);
        const std::string err = error_of(path);
        CHECK(err.find(c.message) != std::string::npos);
        CHECK(err.find(path.string()) != std::string::npos);
    }
    CHECK(error_of(temp_path("does-not-exist.mrl")).find("cannot open") != std::string::npos);
}

TEST_CASE("checkpoint: a shape mismatch is refused") {
    CheckpointSections s;
    store_policy(s, small_policy(3));
    CHECK_THROWS_WITH_AS(load_policy(s, "x.mrl", 48, 2),
                         doctest::Contains("takes 4 observation values, the environment gives 48"),
                         CheckpointError);
    CHECK_THROWS_WITH_AS(load_policy(s, "x.mrl", 4, 5), doctest::Contains("has 2 actions"),
                         CheckpointError);
    // A well-formed file whose parameter count disagrees with its layer sizes.
    const std::string actor = s.at("actor");
    s["actor"][4 + 4 + 4] = 9;  // first layer size 4 -> 9
    CHECK_THROWS_WITH_AS(load_policy(s, "x.mrl", 0, 0), doctest::Contains("parameter count"),
                         CheckpointError);
    s["actor"] = actor;
    s.erase("critic");
    CHECK_THROWS_WITH_AS(load_policy(s, "x.mrl", 0, 0), doctest::Contains("missing section"),
                         CheckpointError);
}

TEST_CASE("checkpoint: a failed save leaves the previous file intact") {
    const fs::path path = temp_path("keep.mrl");
    CheckpointSections s;
    store_policy(s, small_policy(4));
    write_checkpoint_file(path, s);
    const std::string before = read_bytes(path);
    // a save of the same path that fails half-way: a larger file under a file-size limit it
    // exceeds (write() fails with EFBIG once SIGXFSZ is ignored), as a full disk would
    CheckpointSections larger;
    store_policy(larger, ActorCritic(4, 2, {{256, 256}, {16}, Activation::relu}));
    const std::size_t size = encode_checkpoint(larger).size();
    REQUIRE(size > before.size() + 4096);
    std::string message;
    {
        // the limit and the ignored signal last for this block only, whatever it throws
        struct FileSizeLimit {
            rlimit saved{};
            void (*handler)(int) = SIG_DFL;
            explicit FileSizeLimit(std::size_t bytes) {
                REQUIRE(::getrlimit(RLIMIT_FSIZE, &saved) == 0);
                handler = std::signal(SIGXFSZ, SIG_IGN);
                rlimit lowered = saved;
                lowered.rlim_cur = static_cast<rlim_t>(bytes);
                REQUIRE(::setrlimit(RLIMIT_FSIZE, &lowered) == 0);
            }
            ~FileSizeLimit() {
                ::setrlimit(RLIMIT_FSIZE, &saved);
                std::signal(SIGXFSZ, handler);
            }
        } limit(before.size() + 1024);
        try {
            write_checkpoint_file(path, larger);
        } catch (const CheckpointError& e) {
            message = e.what();
        }
    }
    CHECK(message.find(path.string() + ": ") == 0);
    CHECK(message.find("the previous file is unchanged") != std::string::npos);
    CHECK(read_bytes(path) == before);
    // and its temporary file (named for this process) is gone
    const std::string ours = ".keep.mrl.tmp-" + std::to_string(::getpid()) + "-";
    for (const auto& entry : fs::directory_iterator(path.parent_path()))
        CHECK(entry.path().filename().string().rfind(ours, 0) == std::string::npos);
    // a stale temporary file from a killed save does not affect reading the real one
    const fs::path stale = path.parent_path() / ".keep.mrl.tmp-1-0";
    write_bytes(stale, before.substr(0, 10));
    CHECK(read_bytes(path) == before);
    CHECK_NOTHROW(load_policy(read_checkpoint_file(path), path.string(), 4, 2));
    fs::remove(stale);
    // a save into a folder that does not exist fails by name as well
    CHECK_THROWS_AS(write_checkpoint_file(temp_path("no-such-dir") / "x" / "y.mrl", s),
                    CheckpointError);
}

TEST_CASE("checkpoint: training state round trip continues bit-identically") {
    PpoConfig config{.n_envs = 2, .n_steps = 64, .batch_size = 32, .n_epochs = 2};
    Ppo<testing::CartPole> a(testing::CartPole{}, config, 8);
    a.iterate();
    CheckpointSections s;
    store_training(s, a);
    const std::string bytes = encode_checkpoint(s);
    Ppo<testing::CartPole> b(testing::CartPole{}, config, 999);
    restore_training(decode_checkpoint(bytes, "mem"), "mem", b);
    CHECK(b.total_steps() == a.total_steps());
    CHECK(b.policy().actor().parameters() == a.policy().actor().parameters());
    CHECK(b.actor_optimizer().second_moment == a.actor_optimizer().second_moment);
    CHECK(b.rng().state() == a.rng().state());
    PpoConfig other = config;
    other.network.actor_hidden = {32};
    Ppo<testing::CartPole> c(testing::CartPole{}, other, 1);
    CHECK_THROWS_AS(restore_training(decode_checkpoint(bytes, "mem"), "mem", c), CheckpointError);
}

TEST_CASE("checkpoint: a network claiming huge layers is refused before anything is allocated") {
    // Regression: layer sizes are checked against the bytes present before the Mlp is built,
    // so a 17-byte section claiming 65536 x 65536 weights cannot reserve 16 GiB.
    detail::ByteWriter w;
    w.u32(0);  // relu
    w.u32(3);
    for (int s : {65536, 65536, 65536}) w.i32(s);
    w.u64(static_cast<std::uint64_t>(65536) * 65537 * 2);
    CHECK_THROWS_WITH_AS(decode_mlp(w.str(), "huge"), doctest::Contains("truncated"),
                         CheckpointError);
}

TEST_CASE("checkpoint: every network that can be built can be saved and read back") {
    // Regression: the reader refused layers above 65 536 units, inputs included, so a policy
    // on a 70 000-value observation trained, saved and could not be loaded.
    Rng rng(4);
    ActorCritic p(70000, ActionSpace::multi_discrete({40000, 30000}), {{8}, {8}, Activation::tanh});
    p.init(rng);
    CheckpointSections s;
    store_policy(s, p);
    const ActorCritic q = load_policy(decode_checkpoint(encode_checkpoint(s), "wide.mrl"), "wide.mrl");
    CHECK(q.observation_size() == 70000);
    CHECK(q.actor().output_size() == 70000);
    CHECK(q.actor().parameters() == p.actor().parameters());
    // what cannot be built is refused by the constructor and by the reader, by layer
    CHECK_THROWS_WITH_AS(Mlp({Mlp::max_input_size + 1, 2}, Activation::tanh),
                         doctest::Contains("Mlp layer 0 (the input) has 16777217 units, "
                                           "expected 1 to 16777216"),
                         std::invalid_argument);
    CHECK_THROWS_WITH_AS(Mlp({4, Mlp::max_layer_size + 1, 2}, Activation::tanh),
                         doctest::Contains("Mlp layer 1 has 4194305 units, expected 1 to 4194304"),
                         std::invalid_argument);
    detail::ByteWriter w;
    w.u32(0);
    w.u32(3);
    for (int size : {4, Mlp::max_layer_size + 1, 2}) w.i32(size);
    w.u64(0);
    CHECK_THROWS_WITH_AS(decode_mlp(w.str(), "f.mrl (actor)"),
                         doctest::Contains("f.mrl (actor): implausible size 4194305 of layer 1 "
                                           "(expected 1 to 4194304)"),
                         CheckpointError);
}

TEST_CASE("checkpoint: a policy file describes itself, its space must fit its networks") {
    const ActorCritic p = small_policy(3);
    CheckpointSections s;
    store_policy(s, p);
    REQUIRE(s.count("space") == 1);
    const ActorCritic q = load_policy(s, "self");  // no shapes restated
    CHECK(q.observation_size() == 4);
    CHECK(q.action_count() == 2);
    CHECK(q.actor().parameters() == p.actor().parameters());
    s["space"] = encode_spaces({4, ActionSpace::discrete(3)});
    CHECK_THROWS_WITH_AS(load_policy(s, "f.mrl"),
                         doctest::Contains("f.mrl: its space (4 observation values, Discrete(3)) "
                                           "does not fit its actor"),
                         CheckpointError);
    s["space"] = encode_spaces({4, ActionSpace{static_cast<ActionSpace::Kind>(7), {2}}});
    CHECK_THROWS_WITH_AS(load_policy(s, "f.mrl"), doctest::Contains("unknown action space kind 7"),
                         CheckpointError);
    s.erase("space");  // a file from before the section existed still loads
    CHECK_NOTHROW(load_policy(s, "old.mrl", 4, 2));
}

TEST_CASE("checkpoint: load_policy with an action space refuses another space by name") {
    // issue 32: sizes alone (12 inputs, 12 outputs) let a MultiDiscrete([4, 3, 5]) policy load
    // for a MultiDiscrete([6, 6]) environment
    Rng rng(9);
    ActorCritic p(12, ActionSpace::multi_discrete({4, 3, 5}), {{8}, {8}, Activation::tanh});
    p.init(rng);
    CheckpointSections s;
    store_policy(s, p);
    CHECK_THROWS_WITH_AS(load_policy(s, "units.mrl", 12, ActionSpace::multi_discrete({6, 6})),
                         doctest::Contains("units.mrl: the policy acts in MultiDiscrete([4, 3, "
                                           "5]), the environment in MultiDiscrete([6, 6])"),
                         CheckpointError);
    CHECK_THROWS_WITH_AS(load_policy(s, "units.mrl", 12, ActionSpace::discrete(12)),
                         doctest::Contains("the environment in Discrete(12)"), CheckpointError);
    CHECK_THROWS_WITH_AS(load_policy(s, "units.mrl", 11, ActionSpace::multi_discrete({4, 3, 5})),
                         doctest::Contains("takes 12 observation values"), CheckpointError);
    const ActorCritic q = load_policy(s, "units.mrl", 12, ActionSpace::multi_discrete({4, 3, 5}));
    CHECK(q.action_space() == p.action_space());
    CHECK(q.actor().parameters() == p.actor().parameters());
    // MultiBinary(3) and MultiDiscrete([2, 2, 2]) have the same shape but are different spaces
    ActorCritic b(2, ActionSpace::multi_binary(3), {{4}, {4}, Activation::tanh});
    b.init(rng);
    CheckpointSections sb;
    store_policy(sb, b);
    CHECK_THROWS_AS(load_policy(sb, "b.mrl", 2, ActionSpace::multi_discrete({2, 2, 2})),
                    CheckpointError);
    // a file from before the "space" section: read for the given space when the sizes agree
    s.erase("space");
    CHECK(load_policy(s, "old.mrl", 12, ActionSpace::multi_discrete({6, 6})).action_space() ==
          ActionSpace::multi_discrete({6, 6}));
    CHECK_THROWS_WITH_AS(load_policy(s, "old.mrl", 12, ActionSpace::discrete(11)),
                         doctest::Contains("old.mrl: the policy acts in Discrete(12), the "
                                           "environment in Discrete(11)"),
                         CheckpointError);
}

TEST_CASE("checkpoint: PpoConfig is saved field by field and read back exactly") {
    PpoConfig c{.n_envs = 3, .n_steps = 64, .batch_size = 32, .gamma = 0.999f,
                .clip_range_vf = 0.3f, .ent_coef = 1.0f / 3.0f};
    c.network = {{7, 5}, {}, Activation::relu};
    const std::string text = encode_ppo_config(c);
    const PpoConfig d = decode_ppo_config(text, "ppo");
    CHECK(encode_ppo_config(d) == text);
    CHECK(d.ent_coef == c.ent_coef);  // exact, not rounded
    CHECK(d.clip_range_vf == c.clip_range_vf);
    CHECK(!d.target_kl);
    CHECK(d.network.actor_hidden == std::vector<int>{7, 5});
    CHECK(d.network.critic_hidden.empty());
    std::string missing = text;
    missing.erase(missing.find("gamma"), missing.find('\n', missing.find("gamma")) -
                                             missing.find("gamma") + 1);
    CHECK_THROWS_WITH_AS(decode_ppo_config(missing, "x.mrl (ppo)"),
                         doctest::Contains("missing field 'gamma'"), CheckpointError);
    std::string bad = text;
    bad.replace(bad.find("n_envs 3"), 8, "n_envs 0");
    CHECK_THROWS_WITH_AS(decode_ppo_config(bad, "x.mrl (ppo)"),
                         doctest::Contains("PpoConfig.n_envs = 0 is out of range"),
                         CheckpointError);
    // the schedule is written as its integer: a fraction, NaN or another integer is no schedule
    // (it was read as a double and cast, so 0.5 became `constant`)
    for (const char* schedule : {"0.5", "nan", "2", "-1", "1e300"}) {
        CAPTURE(schedule);
        std::string wrong = text;
        const std::size_t at = wrong.find("lr_schedule ");
        REQUIRE(at != std::string::npos);
        wrong.replace(at, wrong.find('\n', at) - at, std::string("lr_schedule ") + schedule);
        const std::string expected =
            std::string("field 'lr_schedule' = '") + schedule + "', expected an integer in [0, 1]";
        CHECK_THROWS_WITH_AS(decode_ppo_config(wrong, "x.mrl (ppo)"),
                             doctest::Contains(expected.c_str()), CheckpointError);
    }
    // a field no version wrote is named, not only counted
    CHECK_THROWS_WITH_AS(decode_ppo_config(text + "learning_rat 0.1\n", "x.mrl (ppo)"),
                         doctest::Contains("x.mrl (ppo): unknown field 'learning_rat'"),
                         CheckpointError);
}

TEST_CASE("checkpoint: resuming into a trainer with other settings is refused by field") {
    PpoConfig config{.n_envs = 2, .n_steps = 32, .batch_size = 32, .n_epochs = 2};
    Ppo<testing::CartPole> trainer(testing::CartPole{}, config, 5);
    trainer.iterate();
    CheckpointSections s;
    store_training(s, trainer);
    config.learner_threads = 2;  // thread counts may change
    Ppo<testing::CartPole> same(testing::CartPole{}, config, 5);
    CHECK_NOTHROW(restore_training(s, "run.mrl", same));
    config.n_epochs = 3;
    Ppo<testing::CartPole> other(testing::CartPole{}, config, 5);
    CHECK_THROWS_WITH_AS(restore_training(s, "run.mrl", other),
                         "run.mrl: PpoConfig.n_epochs = 2 in the checkpoint, 3 in the trainer",
                         CheckpointError);
}

TEST_CASE("checkpoint: saving never replaces a special file or follows a planted link") {
    const fs::path dir = temp_path("hostile");
    fs::remove_all(dir);
    fs::create_directories(dir / "a-directory");
    CheckpointSections s;
    store_policy(s, small_policy(6));
    CHECK_THROWS_WITH_AS(write_checkpoint_file(dir / "a-directory", s),
                         doctest::Contains("is a directory; only a regular file or a new path"),
                         CheckpointError);
    CHECK(fs::is_directory(dir / "a-directory"));
    // the general writer's error is FileError (CheckpointError is one kind of it)
    CHECK_THROWS_WITH_AS(write_file_atomically("/dev/null", "x"), doctest::Contains("is a device"),
                         FileError);
    CHECK(fs::is_character_file("/dev/null"));
    // a link planted at the path, or at the old temporary name, redirects nothing
    write_bytes(dir / "victim.txt", "keep me");
    fs::create_symlink(dir / "victim.txt", dir / "out.mrl");
    CHECK_THROWS_WITH_AS(write_checkpoint_file(dir / "out.mrl", s),
                         doctest::Contains("is a symbolic link"), CheckpointError);
    fs::create_symlink(dir / "victim.txt", dir / "new.mrl.tmp");
    write_checkpoint_file(dir / "new.mrl", s);
    CHECK(read_bytes(dir / "victim.txt") == "keep me");
    CHECK_NOTHROW(load_policy(read_checkpoint_file(dir / "new.mrl"), "new.mrl", 4, 2));
}

TEST_CASE("checkpoint: reading refuses directories, devices and FIFOs by name, before opening") {
    const fs::path dir = temp_path("readers");
    fs::remove_all(dir);
    fs::create_directories(dir);
    CHECK_THROWS_WITH_AS(read_checkpoint_file(dir), doctest::Contains("is a directory"),
                         CheckpointError);
    CHECK_THROWS_WITH_AS(read_checkpoint_file("/dev/zero"), doctest::Contains("is a device"),
                         CheckpointError);
#if __has_include(<sys/stat.h>)
    const fs::path fifo = dir / "pipe.mrl";
    REQUIRE(::mkfifo(fifo.c_str(), 0600) == 0);
    CHECK_THROWS_WITH_AS(read_checkpoint_file(fifo), doctest::Contains("is a FIFO"),
                         CheckpointError);  // refused at once, not blocked on open
#endif
    write_bytes(dir / "big.txt", std::string(64, 'x'));
    CHECK_THROWS_WITH_AS(read_regular_file(dir / "big.txt", 10, "big.txt"),
                         "big.txt: 64 bytes, more than the 10 allowed", FileError);
}

TEST_CASE("checkpoint: every field of the training state is checked against what is possible") {
    PpoConfig config{.n_envs = 2, .n_steps = 32, .batch_size = 32, .n_epochs = 1};
    Ppo<testing::CartPole> trainer(testing::CartPole{}, config, 5);
    trainer.iterate();
    CheckpointSections good;
    store_training(good, trainer);
    const auto refused = [&](const char* section, std::string bytes) {
        CheckpointSections s = good;
        s[section] = std::move(bytes);
        Ppo<testing::CartPole> fresh(testing::CartPole{}, config, 5);
        try {
            restore_training(s, "run.mrl", fresh);
        } catch (const CheckpointError& e) {
            return std::string(e.what());
        }
        return std::string("accepted");
    };
    // an all-zero generator (it would hang the shuffle), an empty generator list
    std::string rng = good.at("rng");
    std::fill(rng.begin() + 8, rng.begin() + 40, '\0');
    CHECK(refused("rng", rng).find("generator 0 has the all-zero state") != std::string::npos);
    CHECK(refused("rng", std::string(8, '\0')).find("no generator states") != std::string::npos);
    // counters that no run of these settings reaches, and trailing bytes
    detail::ByteWriter far;
    far.u64(std::uint64_t{1} << 62);
    far.u64(1);
    CHECK(refused("progress", far.str()).find("field 'total_steps'") != std::string::npos);
    CHECK(refused("progress", good.at("progress") + "x").find("trailing bytes") !=
          std::string::npos);
    // 2^63 iterations of 64 steps wrap around to a total of 0 in 64 bits: refused
    detail::ByteWriter wrapped;
    wrapped.u64(0);
    wrapped.u64(std::uint64_t{1} << 63);
    CHECK(refused("progress", wrapped.str()).find("does not match 9223372036854775808 iterations") !=
          std::string::npos);
    // Adam moments: NaN, negative second moments, an absurd step count
    AdamState adam = trainer.critic_optimizer();
    adam.second_moment(3) = -1.0f;
    CHECK(refused("adam.critic", encode_adam(adam)).find("'second_moment' has a negative value") !=
          std::string::npos);
    adam = trainer.critic_optimizer();
    adam.first_moment(0) = std::nanf("");
    CHECK(refused("adam.critic", encode_adam(adam)).find("'first_moment' has a non-finite") !=
          std::string::npos);
    adam = trainer.critic_optimizer();
    adam.steps = -1;
    CHECK(refused("adam.critic", encode_adam(adam)).find("field 'steps'") != std::string::npos);
    CHECK(refused("progress", good.at("progress")) == "accepted");  // the real one still loads
}

TEST_CASE("checkpoint: the policy head's initial gain is a setting, saved and checked") {
    // the same draws under two gains: the actor's output layer scales, nothing else changes
    NetworkConfig small{.actor_hidden = {16}, .critic_hidden = {16}};
    NetworkConfig large = small;
    large.policy_head_gain = 1.0f;
    ActorCritic a(6, 3, small), b(6, 3, large);
    Rng ra(11), rb(11);
    a.init(ra);
    b.init(rb);
    const int last = a.actor().layer_count() - 1;
    CHECK(a.actor().weight(0) == b.actor().weight(0));
    CHECK(a.critic().parameters() == b.critic().parameters());
    CHECK(b.actor().weight(last).isApprox(a.actor().weight(last) * 100.0f, 1e-5f));
    // orthogonal rows (3 outputs over 16 inputs): each row's norm is the gain
    for (int r = 0; r < 3; ++r) CHECK(b.actor().weight(last).row(r).norm() == doctest::Approx(1));

    // the trainer initialises with it, the recurrent policy too
    PpoConfig config{.n_envs = 2, .n_steps = 32, .batch_size = 32, .n_epochs = 1};
    config.network.policy_head_gain = 0.5f;
    Ppo<testing::CartPole> trainer(testing::CartPole{}, config, 3);
    const auto& head = trainer.policy().actor().weight(trainer.policy().actor().layer_count() - 1);
    for (int r = 0; r < head.rows(); ++r) CHECK(head.row(r).norm() == doctest::Approx(0.5));
    RecurrentActorCritic ra_small(6, ActionSpace::discrete(3), small, {.hidden = 8}),
        ra_large(6, ActionSpace::discrete(3), large, {.hidden = 8});
    Rng rc(5), rd(5);
    ra_small.init(rc);
    ra_large.init(rd);
    const auto& hs = ra_small.actor().head();
    const auto& hl = ra_large.actor().head();
    CHECK(hl.weight(hl.layer_count() - 1)
              .isApprox(hs.weight(hs.layer_count() - 1) * 100.0f, 1e-5f));

    // saved and read back; a file from before the setting reads as 0.01; nonsense is refused
    const std::string text = encode_ppo_config(config);
    CHECK(text.find("network.policy_head_gain 0.5\n") != std::string::npos);
    CHECK(decode_ppo_config(text, "ppo").network.policy_head_gain == 0.5f);
    std::string old = text;
    old.erase(old.find("network.policy_head_gain"),
              std::string("network.policy_head_gain 0.5\n").size());
    CHECK(decode_ppo_config(old, "ppo").network.policy_head_gain == 0.01f);
    for (const char* value : {"0", "-1", "nan", "11"}) {
        std::string bad = text;
        bad.replace(bad.find("policy_head_gain 0.5"), 20, std::string("policy_head_gain ") + value);
        CHECK_THROWS_WITH_AS(decode_ppo_config(bad, "x.mrl (ppo)"),
                             doctest::Contains("network.policy_head_gain"), CheckpointError);
    }
    config.network.policy_head_gain = 0.0f;
    CHECK_THROWS_WITH_AS(config.validate(),
                         doctest::Contains("PpoConfig.network.policy_head_gain = 0 is out of "
                                           "range: expected (0, 10]"),
                         std::invalid_argument);
    // the networks refuse it too, built without a PpoConfig
    NetworkConfig nan_gain = small;
    nan_gain.policy_head_gain = std::nanf("");
    CHECK_THROWS_WITH_AS(ActorCritic(6, 3, nan_gain),
                         doctest::Contains("ActorCritic: NetworkConfig.policy_head_gain = nan, "
                                           "expected (0, 10]"),
                         std::invalid_argument);
    nan_gain.policy_head_gain = -1.0f;
    CHECK_THROWS_WITH_AS(RecurrentActorCritic(6, ActionSpace::discrete(3), nan_gain, {}),
                         doctest::Contains("policy_head_gain = -1"), std::invalid_argument);
    // a resume into another gain is not the same run
    PpoConfig other = config;
    config.network.policy_head_gain = 0.5f;
    other.network.policy_head_gain = 1.0f;
    CHECK(resume_mismatch(config, other).find("network.policy_head_gain") != std::string::npos);
}
