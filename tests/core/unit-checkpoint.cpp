#include <doctest/doctest.h>

#include <filesystem>
#include <fstream>

#include "cartpole.hpp"
#include "maskrl/checkpoint.hpp"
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
    CHECK(!fs::exists(path.string() + ".tmp"));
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
    CHECK_THROWS_AS(write_checkpoint_file(temp_path("no-such-dir") / "x" / "y.mrl", s),
                    CheckpointError);
    // a stale temporary file from a killed save does not affect reading the real one
    write_bytes(path.string() + ".tmp", before.substr(0, 10));
    CHECK(read_bytes(path) == before);
    CHECK_NOTHROW(load_policy(read_checkpoint_file(path), path.string(), 4, 2));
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
