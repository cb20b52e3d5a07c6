// libFuzzer target: maskrl-nav's JSON settings loader (the --config path). Any input must end
// in a parse error, a SettingsError naming the key, or valid settings that pass validation.
#include <cstddef>
#include <cstdint>

#include "../examples/nav/settings.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    const nlohmann::json j = nlohmann::json::parse(data, data + size, nullptr, false);
    if (j.is_discarded()) return 0;
    nav_example::TrainSettings s = nav_example::quick_preset();
    try {
        nav_example::apply_json(j, "fuzz.json", s);
        s.ppo.validate();  // accepted settings must be valid ones
        (void)nav_example::to_json(s).dump();
    } catch (const nav_example::SettingsError&) {
    }
    return 0;
}
