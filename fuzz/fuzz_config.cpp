// libFuzzer target: maskrl-nav's JSON settings loader (the --config path: the depth-limited
// parse, then the settings table). Any input must end in a UsageError (not JSON, nested too
// deep, a number beyond double), a SettingsError naming the key, or valid settings that pass
// validation.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "../examples/nav/files.hpp"
#include "../examples/nav/settings.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    const std::string_view text(reinterpret_cast<const char*>(data), size);
    nav_example::TrainSettings s = nav_example::quick_preset();
    try {
        const nlohmann::json j = nav_example::parse_json_limited(text, "--config fuzz.json");
        nav_example::apply_json(j, "fuzz.json", s);
        s.ppo.validate();  // accepted settings must be valid ones
        (void)nav_example::to_json(s).dump();
    } catch (const nav_example::UsageError&) {
    } catch (const nav_example::SettingsError&) {
    }
    return 0;
}
