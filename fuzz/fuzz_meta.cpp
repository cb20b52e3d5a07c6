// libFuzzer target: the JSON metadata inside a checkpoint, as maskrl-nav reads it back (eval,
// render, search and export read the mask; train --resume the recorded settings). Every input
// must end in a one-line error (CheckpointError, UsageError or SettingsError) or in metadata
// that reads back whole; nothing may crash, hang or recurse without bound.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "../examples/nav/agent.hpp"
#include "../examples/nav/train.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    const std::string_view text(reinterpret_cast<const char*>(data), size);
    try {
        const nlohmann::json meta = nav_example::parse_json_limited(text, "fuzz.mrl (meta)");
        (void)nav_example::mask_of_metadata(meta, "fuzz.mrl");
        (void)meta.dump();  // export copies the metadata this way
    } catch (const maskrl::FileError&) {
    } catch (const nav_example::UsageError&) {
    }
    try {
        nav_example::TrainSettings s = nav_example::settings_of_metadata(text, "fuzz.mrl");
        s.ppo.validate();  // recorded settings that are accepted must be valid ones
        (void)nav_example::to_json(s).dump();
    } catch (const maskrl::FileError&) {
    } catch (const nav_example::UsageError&) {
    } catch (const nav_example::SettingsError&) {
    }
    return 0;
}
