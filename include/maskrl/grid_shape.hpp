#pragma once
/// \file
/// The shape of a grid observation (channels x height x width), as an environment declares it
/// and a convolutional network reads it: no network code, so an environment header needs none.

#include <string>

namespace maskrl {

/// A grid observation of `channels` planes of `height` x `width` cells, stored channel-major:
/// the value of plane c at row y, column x is entry `(c * height + y) * width + x` of the
/// observation (what a C x H x W array holds in row-major order).
struct GridShape {
    int channels = 0;  ///< planes per cell (C)
    int height = 0;    ///< rows (H)
    int width = 0;     ///< columns (W)

    /// Values of one observation of this shape: C * H * W.
    constexpr long long size() const {
        return static_cast<long long>(channels) * height * width;
    }
    /// Whether every extent is positive.
    constexpr bool valid() const { return channels > 0 && height > 0 && width > 0; }
    /// "C x H x W", for messages.
    std::string describe() const {
        return std::to_string(channels) + " x " + std::to_string(height) + " x " +
               std::to_string(width);
    }
    constexpr bool operator==(const GridShape&) const = default;
};

}  // namespace maskrl
