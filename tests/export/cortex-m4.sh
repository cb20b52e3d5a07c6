#!/usr/bin/env bash
# Builds the exported C files for a Cortex-M4F (Debian's gcc-arm-none-eabi, newlib) with the
# strict flags, links them into a bare program that calls the policy once, and prints the
# sizes: text (flash: code and constants), data and bss (RAM).
# Usage: cortex-m4.sh <arm-none-eabi-gcc> <export dir> <scratch dir>
set -euo pipefail
cc=$1
src=$2
work=$3
mkdir -p "$work"
flags=(-std=c99 -Wall -Wextra -Werror -pedantic -O2 -mcpu=cortex-m4 -mthumb -mfloat-abi=hard
    -mfpu=fpv4-sp-d16 -ffunction-sections -fdata-sections)
cat > "$work/main.c" <<'C'
#include "nav_policy.h"
#include "nav_policy_q8.h"
#include "nav_robot.h"
int main(void) {
    static nav_frames frames;
    nav_latch latch = {0, 0};
    nav_sensors sensors = {{0}, 0, 0, 0.0f, 0.0f, 0.0f};
    float observation[NAV_OBSERVATIONS];
    unsigned char mask[NAV_ACTIONS];
    int i, action = 0, action_q8 = 0;
    for (i = 0; i < NAV_SONARS; ++i) sensors.readings[i] = NAV_SONAR_MAX;
    nav_frames_reset(&frames);
    nav_advanced_mask(&sensors, &latch, mask);
    nav_observation(&frames, observation);
    if (nav_policy_act_greedy(observation, mask, &action) != 0) return 1;
    if (nav_policy_q8_act_greedy(observation, mask, &action_q8) != 0) return 1;
    nav_frames_push(&frames, 1.0f, 0.0f, 0.0f, 0.0f, 0, 0, action, sensors.readings);
    return action + action_q8;
}
C
for variant in nav_policy nav_policy_q8; do
    "$cc" "${flags[@]}" -I"$src" -c "$src/$variant.c" -o "$work/$variant.o"
done
"$cc" "${flags[@]}" -I"$src" -c "$src/nav_robot.c" -o "$work/nav_robot.o"
"$cc" "${flags[@]}" -I"$src" -c "$work/main.c" -o "$work/main.o"
size=${cc%gcc}size
echo "arm-none-eabi size (text = flash: code and constants; bss = RAM: static scratch):"
"$size" "$work/nav_policy.o" "$work/nav_policy_q8.o" "$work/nav_robot.o"
"$cc" "${flags[@]}" --specs=nosys.specs -Wl,--gc-sections "$work/main.o" "$work/nav_policy.o" \
    "$work/nav_policy_q8.o" "$work/nav_robot.o" -lm -o "$work/both.elf"
echo "a bare program calling both policies, the mask and the frame buffer (newlib's libm linked):"
"$size" "$work/both.elf" | tail -1
# clang 14's thumbv7em target with newlib's headers, the same strict flags
if command -v clang > /dev/null; then
    for f in nav_policy nav_policy_q8 nav_robot; do
        clang --target=thumbv7em-none-eabi -mcpu=cortex-m4 -mfloat-abi=hard -mfpu=fpv4-sp-d16 \
            -std=c99 -Wall -Wextra -Werror -pedantic -O2 -isystem /usr/lib/arm-none-eabi/include \
            -I"$src" -c "$src/$f.c" -o "$work/$f.clang.o"
    done
    echo "clang --target=thumbv7em-none-eabi: ok"
fi
echo "cortex-m4 build: ok"
