#pragma once
/// \file
/// A forward camera with object recognition, as in the search use case of Tsampazis et al.
/// (section 3.4): Webots' default field of view of 0.785 rad, centred on the heading; an object
/// (the rubber duck) is recognised when its centre lies in the field of view, within the
/// recognition range, with a clear line of sight (a ray cast against every obstacle and wall).
/// A detection gives what a bounding box gives: the bearing of the object and its apparent
/// angular size, both noisy; the object's position is estimated from them and the robot's pose,
/// never read from the simulator. `ObjectEstimate` fuses the detections of one object.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <optional>

#include <maskrl/envs/nav/geometry.hpp>
#include <maskrl/envs/nav/robot.hpp>
#include <maskrl/random.hpp>

namespace nav_example {

using namespace maskrl::envs::nav;
using maskrl::Mask;
using maskrl::Rng;

/// The camera, its recognition module and the recognised object.
struct CameraConfig {
    Vec2 mount{0.05, 0.0};         ///< camera position in the robot frame (front of the body)
    double field_of_view = 0.785;  ///< horizontal field of view (rad), centred on the heading
    double max_distance = 1.5;     ///< objects farther than this (m) are not recognised
    double object_radius = 0.04;   ///< the duck's half width (m): it looks 0.08 m wide
    double bearing_noise = 0.01;   ///< standard deviation of the bearing (rad)
    double size_noise = 0.1;       ///< relative standard deviation of the apparent size
};

/// Why the object is or is not recognised.
enum class Visibility : std::uint8_t {
    visible,       ///< in view, in range, line of sight clear
    outside_view,  ///< its centre is outside the field of view
    too_far,       ///< beyond `max_distance`
    occluded,      ///< an obstacle or wall stands between camera and object
};

/// One detection: what the camera measured and the position that implies.
struct Detection {
    double bearing = 0.0;        ///< measured angle from the heading (rad, + = left)
    double apparent_size = 0.0;  ///< measured angular width (rad)
    double distance = 0.0;       ///< distance from the camera implied by the size (m)
    Vec2 camera;                 ///< where the camera was (m)
    Vec2 position;               ///< estimated object position (m)
};

/// The camera's position in the arena at `pose`.
inline Vec2 camera_position(const Pose& pose, const CameraConfig& camera) {
    return pose.position + rotate(camera.mount, pose.yaw);
}

/// Whether the object at `object` is recognisable from `pose` (field of view first, then range,
/// then line of sight).
inline Visibility object_visibility(const Pose& pose, Vec2 object, const World& world,
                                    const CameraConfig& camera) {
    const Vec2 eye = camera_position(pose, camera);
    const Vec2 to_object = object - eye;
    const double d = length(to_object);
    if (d > 0.0) {
        const double bearing = wrap_angle(std::atan2(to_object.y, to_object.x) - pose.yaw);
        if (std::abs(bearing) > 0.5 * camera.field_of_view) return Visibility::outside_view;
    }
    if (d > camera.max_distance) return Visibility::too_far;
    if (d > 0.0 && world.raycast(eye, (1.0 / d) * to_object, d).hit()) return Visibility::occluded;
    return Visibility::visible;
}

/// A detection of the object at `object` if it is visible: the true bearing plus Gaussian
/// noise (`bearing_noise`), the true angular width 2 asin(r / d) times 1 + N(0, size_noise)
/// (kept within [0.5, 1.5]), and the position those imply: distance r / sin(size / 2) from
/// the camera along the measured bearing.
inline std::optional<Detection> detect(const Pose& pose, Vec2 object, const World& world,
                                       const CameraConfig& camera, Rng& rng) {
    if (object_visibility(pose, object, world, camera) != Visibility::visible) return std::nullopt;
    Detection det;
    det.camera = camera_position(pose, camera);
    const Vec2 to_object = object - det.camera;
    const double d = std::max(length(to_object), camera.object_radius);
    const double true_bearing = wrap_angle(std::atan2(to_object.y, to_object.x) - pose.yaw);
    det.bearing = true_bearing + camera.bearing_noise * rng.normal();
    const double size_factor = std::clamp(1.0 + camera.size_noise * rng.normal(), 0.5, 1.5);
    det.apparent_size =
        std::min(2.0 * std::asin(camera.object_radius / d) * size_factor, std::numbers::pi);
    det.distance = camera.object_radius / std::sin(0.5 * det.apparent_size);
    det.position = det.camera + det.distance * unit(pose.yaw + det.bearing);
    return det;
}

/// The fused estimate of one object's position from its detections: a weighted mean with
/// weights 1 / d^2, the inverse variance of a distance whose error grows in proportion to d
/// (the lateral error from the bearing grows the same way), so near detections count most.
class ObjectEstimate {
  public:
    /// Adds a detection.
    void add(const Detection& det) {
        const double w = 1.0 / std::max(det.distance * det.distance, 1e-4);
        sum_ = sum_ + w * det.position;
        weight_ += w;
        ++count_;
        last_ = det;
    }
    /// Forgets every detection.
    void clear() { *this = ObjectEstimate{}; }
    /// Whether any detection was added.
    bool known() const { return count_ > 0; }
    /// The estimated position (meaningful when `known()`).
    Vec2 position() const { return weight_ > 0.0 ? (1.0 / weight_) * sum_ : Vec2{}; }
    /// Detections fused.
    long long count() const { return count_; }
    /// The latest detection.
    const Detection& last() const { return last_; }

  private:
    Vec2 sum_;
    double weight_ = 0.0;
    long long count_ = 0;
    Detection last_;
};

}  // namespace nav_example
