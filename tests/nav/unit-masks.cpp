// The navigation task's masks: every branch of the advanced mask and of the simple mask on
// constructed readings, and "no action" allowed on random inputs.

#include <doctest/doctest.h>

#include <initializer_list>
#include <numbers>
#include <string>

#include "maskrl/envs/nav/masks.hpp"
#include "maskrl/random.hpp"

namespace {

using maskrl::envs::nav::LatchFlags;
using maskrl::envs::nav::MaskInputs;
using NavMask = maskrl::Mask<maskrl::envs::nav::action_count>;
namespace nav = maskrl::envs::nav;

// Nothing within range, driving forward, target straight ahead.
MaskInputs clear_inputs() {
    MaskInputs in;
    in.readings.fill(nav::sonar_max_reading);
    in.wheel_left = 0.5f;
    in.wheel_right = 0.5f;
    in.target_angle = 0.0f;
    return in;
}

// `clear_inputs` with some sensors changed: {{index, reading}, ...}.
MaskInputs with_readings(std::initializer_list<std::pair<int, float>> changes) {
    MaskInputs in = clear_inputs();
    for (auto [i, reading] : changes) in.readings[i] = reading;
    return in;
}

MaskInputs with_angle(MaskInputs in, float angle) {
    in.target_angle = angle;
    return in;
}

MaskInputs with_wheels(MaskInputs in, float left, float right) {
    in.wheel_left = left;
    in.wheel_right = right;
    return in;
}

MaskInputs with_touch(MaskInputs in, bool left, bool right) {
    in.touch_left = left;
    in.touch_right = right;
    return in;
}

// "F B L R N" letters of the allowed actions, for readable failures.
std::string describe(NavMask mask) {
    const char* letters = "FBLRN";
    std::string out;
    for (int a = 0; a < nav::action_count; ++a) out += mask.allowed(a) ? letters[a] : '.';
    return out;
}

std::string describe(LatchFlags flags) {
    std::string out = "{left=";
    out += flags.left ? '1' : '0';
    out += ", right=";
    out += flags.right ? '1' : '0';
    out += '}';
    return out;
}

constexpr int F = nav::forward, B = nav::backward, L = nav::turn_left, R = nav::turn_right,
              N = nav::no_action;

struct AdvancedCase {
    const char* name;
    MaskInputs in;
    LatchFlags before;
    std::initializer_list<int> allowed;
    LatchFlags after;
};

}  // namespace

TEST_CASE("advanced mask: every branch on constructed readings") {
    const LatchFlags none{}, left{.left = true}, right{.right = true},
        both{.left = true, .right = true};
    const MaskInputs clear = clear_inputs();
    // One case per entry reads better than one field per line.
    // clang-format off
    const AdvancedCase cases[] = {
        // Step 1: backward only while some wheel turns forward.
        {"clear, target ahead: turns masked (nothing detecting)", clear, none, {F, B, N}, none},
        {"wheels stopped: backward masked", with_wheels(clear, 0, 0), none, {F, N}, none},
        {"wheels backward: backward masked", with_wheels(clear, -0.25f, -1), none, {F, N}, none},
        {"one wheel forward: backward allowed", with_wheels(clear, 0.25f, -0.25f), none,
         {F, B, N}, none},
        // Step 5, target angle with nothing detecting.
        {"target left: right masked", with_angle(clear, 0.5f), none, {F, B, L, N}, none},
        {"target right: left masked", with_angle(clear, -0.5f), none, {F, B, R, N}, none},
        {"angle exactly 0.1: right masked", with_angle(clear, 0.1f), none, {F, B, L, N}, none},
        {"angle exactly -0.1: left masked", with_angle(clear, -0.1f), none, {F, B, R, N}, none},
        {"angle just inside 0.1: both masked", with_angle(clear, 0.0999f), none, {F, B, N}, none},
        // Step 5, detecting (reading <= 50) but nothing below its threshold.
        {"detecting, target ahead: turns allowed", with_readings({{2, 40}}), none,
         {F, B, L, R, N}, none},
        {"reading exactly 50 is detecting", with_readings({{2, 50}}), none, {F, B, L, R, N},
         none},
        {"reading 50.5 is not detecting", with_readings({{2, 50.5f}}), none, {F, B, N}, none},
        {"detecting, target left: right masked", with_angle(with_readings({{2, 40}}), 0.3f), none,
         {F, B, L, N}, none},
        // Step 5, one slice close.
        {"left slice close: left masked", with_readings({{1, 5}}), none, {F, B, R, N}, none},
        {"left close beats target left", with_angle(with_readings({{1, 5}}), 1.0f), none,
         {F, B, R, N}, none},
        {"right slice close: right masked", with_readings({{11, 5}}), none, {F, B, L, N}, none},
        {"right close beats target right", with_angle(with_readings({{11, 5}}), -1.0f), none,
         {F, B, L, N}, none},
        {"reading exactly at threshold is clear", with_readings({{1, 8}}), none,
         {F, B, L, R, N}, none},
        {"sensor 4 is in the left slice", with_readings({{4, 10}}), none, {F, B, R, N}, none},
        {"sensor 8 is in the right slice", with_readings({{8, 10}}), none, {F, B, L, N}, none},
        // Step 5, front very close (a frontal reading below half its threshold).
        {"front very close: forward masked", with_readings({{6, 5}}), none, {B, L, R, N}, none},
        {"front at exactly half threshold: forward allowed", with_readings({{6, 6.35f}}), none,
         {F, B, L, R, N}, none},
        {"sensor 4 very close: forward and left masked", with_readings({{4, 7}}), none,
         {B, R, N}, none},
        // Step 5, both slices close: compare the sums of u_i.
        {"both close, left clearer (S_l - S_r = -6)", with_readings({{0, 7}, {12, 1}}), none,
         {F, B, L, R, N}, none},
        {"both close, right clearer (S_l - S_r = 6)", with_readings({{0, 1}, {12, 7}}), none,
         {F, B, L, R, N}, none},
        {"both close, sums within 5: boxed in, both flags set", with_readings({{0, 5}, {12, 6}}),
         none, {F, B, L, R, N}, both},
        {"both close, S_l - S_r exactly 5: boxed in", with_readings({{0, 2}, {12, 7}}), none,
         {F, B, L, R, N}, both},
        {"both close, S_l - S_r exactly -5: boxed in", with_readings({{0, 7}, {12, 2}}), none,
         {F, B, L, R, N}, both},
        // Step 3 and 4: touch sensors latch their side.
        {"touch left: back out turning right", with_touch(clear, true, false), none, {B, R, N},
         left},
        {"touch right: back out turning left", with_touch(clear, false, true), none, {B, L, N},
         right},
        {"touch both: back out either way", with_touch(clear, true, true), none, {B, L, R, N},
         both},
        {"touch re-allows backward with wheels stopped",
         with_wheels(with_touch(clear, true, false), 0, 0), none, {B, R, N}, left},
        {"touch right adds to a latched left flag", with_touch(clear, false, true), left,
         {B, L, R, N}, both},
        {"touch left keeps a latched right flag", with_touch(clear, true, false), right,
         {B, L, R, N}, both},
        {"latched left persists while a sensor is close", with_readings({{11, 5}}), left,
         {B, R, N}, left},
        {"latched right persists while a sensor is close", with_readings({{1, 5}}), right,
         {B, L, N}, right},
        {"latched both persists while a sensor is close", with_readings({{6, 10}}), both,
         {B, L, R, N}, both},
        {"latch re-allows backward with wheels stopped",
         with_wheels(with_readings({{6, 10}}), 0, 0), left, {B, R, N}, left},
        {"latch cleared when nothing is close", with_angle(clear, 0.5f), both, {F, B, L, N},
         none},
        {"latch cleared even while detecting", with_readings({{2, 40}}), left, {F, B, L, R, N},
         none},
    };
    // clang-format on
    for (const AdvancedCase& c : cases) {
        CAPTURE(c.name);
        LatchFlags flags = c.before;
        const NavMask got = nav::advanced_mask(c.in, flags);
        CHECK(describe(got) == describe(NavMask::only(c.allowed)));
        CHECK(describe(flags) == describe(c.after));
    }
}

TEST_CASE("simple mask: every branch on constructed readings") {
    struct SimpleCase {
        const char* name;
        MaskInputs in;
        std::initializer_list<int> allowed;
    };
    // clang-format off
    const SimpleCase cases[] = {
        {"nothing close: backward masked", clear_inputs(), {F, L, R, N}},
        {"front close: forward masked", with_readings({{6, 12}}), {B, L, R, N}},
        {"left close: left masked", with_readings({{1, 7}}), {F, B, R, N}},
        {"right close: right masked", with_readings({{11, 7}}), {F, B, L, N}},
        {"sensor 4 close: forward and left masked", with_readings({{4, 14}}), {B, R, N}},
        {"sensor 8 close: forward and right masked", with_readings({{8, 14}}), {B, L, N}},
        {"left and right close", with_readings({{0, 1}, {12, 1}}), {F, B, N}},
        {"all close: only backward and none", with_readings({{2, 1}, {6, 1}, {10, 1}}), {B, N}},
        {"reading exactly at threshold is clear", with_readings({{6, 12.7f}}), {F, L, R, N}},
        {"touches, wheels and target are ignored",
         with_angle(with_wheels(with_touch(clear_inputs(), true, true), -1, -1), 0.5f),
         {F, L, R, N}},
    };
    // clang-format on
    for (const SimpleCase& c : cases) {
        CAPTURE(c.name);
        CHECK(describe(nav::simple_mask(c.in)) == describe(NavMask::only(c.allowed)));
    }
}

TEST_CASE("nav masks: no action is never masked (random inputs)") {
    maskrl::Rng rng(20240611);
    int checked = 0;
    for (int trial = 0; trial < 20000; ++trial) {
        MaskInputs in;
        for (float& reading : in.readings) {
            // Mix of far, clear, close and exact-boundary readings.
            switch (rng.below(4)) {
                case 0:
                    reading = nav::sonar_max_reading;
                    break;
                case 1:
                    reading = static_cast<float>(rng.uniform(0.0, 100.0));
                    break;
                case 2:
                    reading = static_cast<float>(rng.uniform(0.0, 15.0));
                    break;
                default:
                    reading = nav::sonar_thresholds[rng.below(nav::sonar_count)];
                    break;
            }
        }
        in.touch_left = rng.below(4) == 0;
        in.touch_right = rng.below(4) == 0;
        in.wheel_left = 0.25f * static_cast<float>(rng.between(-4, 4));
        in.wheel_right = 0.25f * static_cast<float>(rng.between(-4, 4));
        in.target_angle = static_cast<float>(rng.uniform(-std::numbers::pi, std::numbers::pi));
        LatchFlags flags{.left = rng.below(2) == 0, .right = rng.below(2) == 0};

        const NavMask advanced = nav::advanced_mask(in, flags);
        const NavMask simple = nav::simple_mask(in);
        if (!advanced.allowed(N) || !simple.allowed(N)) {
            FAIL_CHECK("trial " << trial << ": advanced " << describe(advanced) << ", simple "
                                << describe(simple));
            break;
        }
        ++checked;
    }
    CHECK(checked == 20000);  // every trial's masks allowed "no action"
}

TEST_CASE("nav masks: mask kind names round-trip") {
    using nav::MaskKind;
    for (MaskKind kind : {MaskKind::none, MaskKind::simple, MaskKind::advanced}) {
        CHECK(nav::parse_mask_kind(nav::to_string(kind)) == kind);
    }
    CHECK(nav::to_string(MaskKind::advanced) == "advanced");
    CHECK(nav::parse_mask_kind("simple") == MaskKind::simple);
    CHECK_FALSE(nav::parse_mask_kind("Advanced").has_value());
    CHECK_FALSE(nav::parse_mask_kind("").has_value());
    CHECK_FALSE(nav::parse_mask_kind("none ").has_value());
    static_assert(nav::parse_mask_kind("none") == MaskKind::none);
}
