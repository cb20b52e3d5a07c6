// maskrl-nav's file handling under attack: the folder lock, the checked log, the write probe,
// the depth- and number-limited JSON reader, checkpoint metadata, and evaluation in blocks.
#include <doctest/doctest.h>

#include <sys/resource.h>

#include <algorithm>
#include <cmath>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>
#include <string>

#include "agent.hpp"
#include "evaluate.hpp"
#include "files.hpp"
#include "scratch_files.hpp"
#include "train.hpp"

using namespace nav_example;
namespace fs = std::filesystem;

namespace {

using testing::read_all;
using testing::scratch;

/// Lowers the file-size limit for its lifetime, with SIGXFSZ ignored (writes then fail with
/// EFBIG instead of killing the process).
class FileSizeLimit {
  public:
    explicit FileSizeLimit(rlim_t bytes) {
        getrlimit(RLIMIT_FSIZE, &saved_);
        old_handler_ = std::signal(SIGXFSZ, SIG_IGN);
        rlimit lowered = saved_;
        lowered.rlim_cur = bytes;
        setrlimit(RLIMIT_FSIZE, &lowered);
    }
    ~FileSizeLimit() {
        setrlimit(RLIMIT_FSIZE, &saved_);
        std::signal(SIGXFSZ, old_handler_);
    }

  private:
    rlimit saved_{};
    void (*old_handler_)(int) = nullptr;
};

}  // namespace

TEST_CASE("files: a second lock on an output folder is refused, naming the holder") {
    const fs::path dir = scratch("lock");
    {
        const FolderLock first(dir, "maskrl-nav train, started today");
        CHECK_THROWS_WITH_AS(FolderLock(dir, "another"),
                             doctest::Contains("in use by another run (maskrl-nav train, started "
                                               "today, process "),
                             UsageError);
    }
    // released with its owner: the folder can be taken again
    CHECK_NOTHROW(FolderLock(dir, "a later run"));
    // a planted link in place of the lock file is not followed
    fs::remove(dir / ".maskrl-lock");
    std::ofstream(dir / "victim.txt") << "victim";
    fs::create_symlink(dir / "victim.txt", dir / ".maskrl-lock");
    CHECK_THROWS_AS(FolderLock(dir, "x"), UsageError);
    CHECK(read_all(dir / "victim.txt") == "victim");
}

TEST_CASE("files: the write probe never follows a planted link") {
    const fs::path dir = scratch("probe");
    std::ofstream(dir / "victim.txt") << "victim";
    fs::create_symlink(dir / "victim.txt", dir / ".maskrl-write-test");
    require_writable_dir(dir);
    CHECK(read_all(dir / "victim.txt") == "victim");
    CHECK_THROWS_WITH_AS(require_writable_dir(dir / "victim.txt" / "sub"),
                         doctest::Contains("cannot create the directory"), UsageError);
}

TEST_CASE("files: a log write that fails names the file and leaves whole rows") {
    const fs::path dir = scratch("log");
    const fs::path path = dir / "train.csv.part";
    {
        LogFile log(path);
        const FileSizeLimit limit(100);
        log.write("header\n");
        bool failed = false;
        for (int row = 0; row < 20 && !failed; ++row) {
            try {
                log.write("1234567890,row\n");
            } catch (const maskrl::FileError& e) {
                failed = true;
                CHECK(std::string(e.what()) ==
                      path.string() + ": write failed (File too large)");
            }
        }
        CHECK(failed);
    }
    const std::string text = read_all(path);
    CHECK(text.size() <= 100);
    CHECK(text.back() == '\n');  // the cut row was undone
    CHECK(text.size() == 7 + 15 * ((100 - 7) / 15));
    // a log is never written through a link or into a device
    fs::create_symlink(dir / "elsewhere.csv", dir / "linked.csv");
    CHECK_THROWS_AS(LogFile(dir / "linked.csv"), maskrl::FileError);
    CHECK(!fs::exists(dir / "elsewhere.csv"));
    CHECK_THROWS_WITH_AS(LogFile("/dev/null"), "/dev/null: is not a regular file",
                         maskrl::FileError);
}

TEST_CASE("files: resuming keeps the whole rows of the partial log only") {
    const fs::path dir = scratch("rows");
    // Three generations of rows: before the periodic evaluation (14 fields), with its first 4
    // fields (18), and with the failure shares and the value (24). Older rows get the missing
    // fields: empty where no evaluation was due, "nan" after the 4 an evaluation had.
    const std::string row1 = "100,0,1,1,2,3,4,5,6,7,8,9,10,11";
    const std::string row2 = "200,0,2,1,2,3,4,5,6,7,8,9,10,nan,0.5,900,1200,7";
    const std::string row3 = "220,0,2,1,2,3,4,5,6,7,8,9,10,12,,,,";
    const std::string row4 = "230,0,2,1,2,3,4,5,6,7,8,9,10,12,0.25,700,900,3,0.5,0,0.25,0,0,nan\n";
    const std::string row5 = "240,0,2,1,2,3,4,5,6,7,8,9,10,12,,,,,,,,,,\n";
    const std::string later = "300,1,3,1,2,3,4,5,6,7,8,9,10,11,,,,,,,,,,\n";
    write_text_file(dir / "log.part",
                    log_header() + row1 + "\n" + "150,0,1,1\n" + row2 + "\n" +
                        "210,0,2,1,2,3,4,5,6,7,8,9,10,12,0.5,,,\n" +  // evaluation half there
                        "215,0,2,1,2,3,4,5,6,7,8,9,10,12,,,,,\n" +     // one field too many
                        "216,0,2,1,2,3,4,5,6,7,8,9,10,12,1,2,3,4,5,6,7,8,9\n" +  // one too few
                        row3 + "\n" + "garbage\n" +
                        // rows training cannot have written: steps not a whole number above
                        // the last row's, a stage past the curriculum's 2, infinities, rates
                        // outside [0, 1]
                        "nan,0,2,1,2,3,4,5,6,7,8,9,10,12\n" + row3 + "\n" +
                        "210,0,2,1,2,3,4,5,6,7,8,9,10,12\n" +
                        "225.5,0,2,1,2,3,4,5,6,7,8,9,10,12\n" +
                        "225,2,2,1,2,3,4,5,6,7,8,9,10,12\n" +
                        "225,-1,2,1,2,3,4,5,6,7,8,9,10,12\n" +
                        "225,0,2,inf,2,3,4,5,6,7,8,9,10,12\n" +
                        "225,0,2,1.5,2,3,4,5,6,7,8,9,10,12\n" +
                        "225,0,2,1,2,3,4,-inf,6,7,8,9,10,12\n" +
                        "225,0,2,1,2,3,4,5,6,7,8,9,10,12,2,700,900,3,0.5,0,0.25,0,0,1\n" +
                        "225,0,2,1,2,3,4,5,6,7,8,9,10,12,0.5,700,900,3,0.5,-0.1,0.25,0,0,1\n" +
                        row4 + row5 + later + "400,1,4,1,2,3");
    TrainingCurves curves;
    const std::string kept = log_rows_up_to(dir / "log.part", 250, 2, curves);
    CHECK(kept == row1 + ",,,,,,,,,,\n" + row2 + ",nan,nan,nan,nan,nan,nan\n" + row3 +
                      ",,,,,,\n" + row4 + row5);
    CHECK(curves.success.x == std::vector<double>{100, 200, 220, 230, 240});
    CHECK(curves.reward.y == std::vector<double>{2, 2, 2, 2, 2});
    CHECK(curves.length.y == std::vector<double>{3, 3, 3, 3, 3});
    CHECK(curves.eval_success.x == std::vector<double>{200, 230});
    CHECK(curves.eval_success.y == std::vector<double>{0.5, 0.25});
    CHECK(curves.eval_length.y == std::vector<double>{1200, 900});
    CHECK(curves.eval_contact.y == std::vector<double>{7, 3});
    REQUIRE(curves.eval_failures[2].y.size() == 2);
    CHECK(std::isnan(curves.eval_failures[2].y[0]));  // the older evaluation had no shares
    CHECK(curves.eval_failures[2].y[1] == 0.25);      // parked near the target
    CHECK(curves.eval_failures[0].y[1] == 0.5);       // pressed on an obstacle
    CHECK(std::isnan(curves.eval_value_near.y[1]));   // no state came near the target
    CHECK(curves.has_failure_shares());
    // every kept row now parses as a whole row of the current log
    for (std::size_t at = 0; at < kept.size();) {
        const std::size_t end = kept.find('\n', at);
        double values[log_columns] = {};
        bool has_eval = false;
        CHECK(parse_log_row(kept.substr(at, end - at), values, has_eval));
        CHECK(std::count(kept.begin() + static_cast<long>(at), kept.begin() + static_cast<long>(end),
                         ',') == log_columns - 1);
        at = end + 1;
    }
    TrainingCurves none;
    CHECK(log_rows_up_to(dir / "absent.part", 250, 2, none).empty());
}

TEST_CASE("files: JSON too deep, numbers beyond double and bad text, each named") {
    CHECK_THROWS_WITH_AS(parse_json_limited(std::string(65, '[') + std::string(65, ']'), "f.json"),
                         "f.json: nested more than 64 levels deep", UsageError);
    CHECK_NOTHROW(parse_json_limited(std::string(64, '[') + std::string(64, ']'), "f.json"));
    // brackets inside strings do not count
    CHECK_NOTHROW(parse_json_limited("[\"" + std::string(100, '[') + "\"]", "f.json"));
    CHECK_THROWS_WITH_AS(parse_json_limited("{\"gamma\": 1e999}", "f.json"),
                         doctest::Contains("f.json: a number too large for a double"), UsageError);
    const std::string digits = "[" + std::string(400, '9') + "]";
    std::string message;
    try {
        parse_json_limited(digits, "f.json");
    } catch (const UsageError& e) {
        message = e.what();
    }
    CHECK(message.find("f.json: a number too large for a double") == 0);
    CHECK(message.size() < 300);  // the 400 digits are not echoed whole
    CHECK_THROWS_WITH_AS(parse_json_limited("{\"a\": ", "f.json"),
                         doctest::Contains("f.json: not valid JSON"), UsageError);
}

TEST_CASE("files: checkpoint metadata that maskrl-nav did not write is refused by field") {
    CHECK_THROWS_WITH_AS(mask_of_metadata(json::parse(R"({"mask": 7})"), "a.mrl"),
                         "a.mrl (meta): field 'mask' = 7, expected none, simple or advanced",
                         maskrl::CheckpointError);
    CHECK_THROWS_WITH_AS(mask_of_metadata(json::parse("[]"), "a.mrl"),
                         "a.mrl (meta): field 'mask' = missing, expected none, simple or advanced",
                         maskrl::CheckpointError);
    CHECK(mask_of_metadata(json::parse(R"({"mask": "simple"})"), "a.mrl") ==
          maskrl::envs::nav::MaskKind::simple);
    CHECK_THROWS_WITH_AS(settings_of_metadata(R"({"mask": "none"})", "a.mrl"),
                         "a.mrl (meta): no field 'settings'", maskrl::CheckpointError);
    CHECK_THROWS_WITH_AS(settings_of_metadata(R"({"settings": {"preset": ["quick"]}})", "a.mrl"),
                         "a.mrl (meta): field 'settings.preset' = [\"quick\"], expected quick, "
                         "paper or tuned",
                         maskrl::CheckpointError);
    CHECK_THROWS_WITH_AS(
        settings_of_metadata(R"({"settings": {"preset": "quick", "ppo": {"gamma": "x"}}})",
                             "a.mrl"),
        doctest::Contains("a.mrl (recorded settings): 'ppo.gamma' = \"x\""), SettingsError);
    const std::string deep = "{\"settings\": " + std::string(100000, '[') +
                             std::string(100000, ']') + "}";
    CHECK_THROWS_WITH_AS(settings_of_metadata(deep, "a.mrl"),
                         "a.mrl (meta): nested more than 64 levels deep", UsageError);
    const TrainSettings s = settings_of_metadata(
        agent_metadata(quick_preset(), 1, 16384).dump(), "a.mrl");
    CHECK(to_json(s) == to_json(quick_preset()));
}

TEST_CASE("nav example: evaluation in blocks gives the episodes of one batch") {
    NavEvaluateOptions o;
    o.seed = 11;
    o.episodes_per_set = 3;  // 18 episodes
    o.threads = 1;
    o.progress_seconds = 0;
    const std::optional<maskrl::ActorCritic> uniform;  // the random policy: no network batch
    const NavEvaluationResult whole = evaluate(uniform, o);
    o.max_concurrent = 5;  // blocks of 5, 5, 5, 3
    const NavEvaluationResult blocks = evaluate(uniform, o);
    REQUIRE(whole.episodes.size() == 18);
    REQUIRE(blocks.episodes.size() == 18);
    for (std::size_t i = 0; i < 18; ++i) {
        CHECK(whole.episodes[i].steps == blocks.episodes[i].steps);
        CHECK(whole.episodes[i].outcome == blocks.episodes[i].outcome);
        CHECK(whole.episodes[i].total_reward == blocks.episodes[i].total_reward);
    }
    o.max_concurrent = 0;
    CHECK_THROWS_AS(evaluate(uniform, o), std::invalid_argument);
}
