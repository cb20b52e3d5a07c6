#pragma once
/// \file
/// The robot-navigation environment of Tsampazis et al. ("Deep reinforcement learning with
/// action masking for differential-drive robot navigation using low-cost sensors"), as a
/// kinematic raycast simulator following the authors' Webots task (deepworlds
/// `find_and_avoid_v2`): a differential-drive robot with 13 sonars and two bumper touch sensors
/// drives to a target among obstacles. Satisfies maskrl::MaskedEnvironment and ReportsSuccess.
/// See docs/nav-env.md for every choice the specification leaves open.

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <functional>
#include <numbers>
#include <span>
#include <string_view>
#include <vector>

#include "maskrl/environment.hpp"
#include "maskrl/envs/nav/constants.hpp"
#include "maskrl/envs/nav/geometry.hpp"
#include "maskrl/envs/nav/map.hpp"
#include "maskrl/envs/nav/masks.hpp"
#include "maskrl/envs/nav/physics.hpp"
#include "maskrl/envs/nav/reward.hpp"
#include "maskrl/envs/nav/robot.hpp"
#include "maskrl/mask.hpp"
#include "maskrl/random.hpp"

namespace maskrl::envs::nav {

/// Training step limit (truncation).
inline constexpr long long training_step_limit = 16'384;
/// Evaluation step limit (truncation).
inline constexpr long long evaluation_step_limit = 32'768;
/// Training ends an episode (termination) after this many steps with a touch sensor at 1.
inline constexpr long long training_collision_step_limit = 4'096;
/// How many sonars the paper's "50 % of the distance sensors" denial switches off (of 13).
inline constexpr int random_half_of_sonars = 6;

/// How an episode ended.
enum class EpisodeOutcome : std::uint8_t {
    running,          ///< not ended yet
    reached_target,   ///< the robot came within 0.1 m of the target (terminated)
    collision_limit,  ///< too many steps in contact (terminated)
    timeout,          ///< the step limit cut it (truncated)
};

/// Name of an outcome ("running", "reached_target", "collision_limit", "timeout").
constexpr std::string_view to_string(EpisodeOutcome outcome) {
    constexpr std::array<std::string_view, 4> names = {"running", "reached_target",
                                                       "collision_limit", "timeout"};
    return names[static_cast<std::size_t>(outcome)];
}

/// How `NavEnv::set_target` treats the new target.
enum class TargetUpdate : std::uint8_t {
    fresh,    ///< a new target: distances are normalised by the distance to it now
    refined,  ///< the same target, better located: the normalisation and minimum are kept
};

/// The navigation task's own account of the current episode (how it ended, steps in contact),
/// final once `outcome` is no longer `running`. The library's maskrl::EpisodeRecord is what
/// VecEnv reports for any environment (return, length, success, copy); this is what only this
/// task knows, and what its evaluation counts.
struct EpisodeInfo {
    EpisodeOutcome outcome = EpisodeOutcome::running;  ///< how it ended
    long long steps = 0;                               ///< steps taken
    double total_reward = 0.0;                         ///< sum of the rewards
    long long collision_steps = 0;  ///< steps in which a (non-denied) touch sensor read 1
    /// Whether the episode has ended.
    constexpr bool done() const { return outcome != EpisodeOutcome::running; }
};

/// Run-time configuration of a NavEnv. Usable with designated initialisers:
/// `NavEnv env({.difficulty = training_curriculum[1].difficulty, .mask = MaskKind::simple});`
struct NavConfig {
    /// Maps drawn by `reset(seed, obs)` when no sampler is set.
    Difficulty difficulty = training_curriculum[0].difficulty;
    /// When set, `reset(seed, obs)` draws the difficulty from it first (same generator).
    std::function<Difficulty(Rng&)> difficulty_sampler{};
    /// Reward weights: RewardWeights::training() or RewardWeights::evaluation().
    RewardWeights reward = RewardWeights::training();
    /// Episode length limit: truncation.
    long long step_limit = training_step_limit;
    /// Steps in contact that end the episode (termination); 0 disables the rule.
    long long collision_step_limit = training_collision_step_limit;
    /// Which action mask `action_mask()` returns.
    MaskKind mask = MaskKind::advanced;
    /// Gaussian sonar noise on (the authors' setting) or off.
    bool sonar_noise = true;
    /// Sonars that always read 100 (denied), by index 0..12.
    std::vector<int> denied_sonars{};
    /// This many further sonars, drawn anew each episode, read 100 (6 = the paper's "50 %").
    int random_denied_sonars = 0;
    /// Touch sensors always read 0.
    bool deny_touch = false;
    /// Simulator steps (32 ms each) per decision: `step` applies the chosen action on the
    /// first, then "keep speeds" (no_action) on each further one while the episode runs and
    /// the mask, computed at every step, still allows the chosen action (so a robot driving
    /// at an obstacle is handed back to the agent as soon as the mask forbids going on); it
    /// returns the summed reward. 1 is the authors' setting (a decision every step). Limits
    /// and counts stay in simulator steps.
    int decision_steps = 1;
    /// The stall escape (ours; off in the paper's setting): when the distance and angle to the
    /// target are exactly those of 31 steps before and a wheel turns, the mask is
    /// stall_escape_mask() instead of the selected one (masks.hpp).
    bool stall_escape = false;
    /// Whether coming within 0.1 m of the target ends the episode (terminated, outcome
    /// `reached_target`). Off for a driver that moves the target with `set_target` and decides
    /// itself when a target is done (the search use case); the reach reward is still paid.
    bool end_at_target = true;
    /// The robot's physics: empty for the built-in kinematic model (`move_robot`,
    /// `read_touch`), or a factory such as `ode_physics()` (ode_robot.hpp, maskrl::ode) that
    /// gives each environment its own rigid-body model. Takes effect at the next reset.
    PhysicsFactory physics{};
    /// How the built-in kinematic model resolves a blocked motion (robot.hpp; ignored when
    /// `physics` is set): ContactModel::axes, the first model and the default, or
    /// ContactModel::rigid.
    ContactModel contact = ContactModel::axes;

    /// The authors' training setup (training weights, 16 384 steps, collision limit 4 096).
    static NavConfig training() { return {}; }
    /// The authors' evaluation setup (evaluation weights, 32 768 steps, no collision limit).
    static NavConfig evaluation() {
        NavConfig c;
        c.reward = RewardWeights::evaluation();
        c.step_limit = evaluation_step_limit;
        c.collision_step_limit = 0;
        return c;
    }
};

/// The navigation task as a maskrl environment: 48 observations (two 24-value frames: 31
/// steps back, and now), 5 actions, rewards from `step_reward`, the selected action mask
/// computed once per step.
class NavEnv {
  public:
    /// Values in one observation frame.
    static constexpr int frame_size = 24;
    /// Frames kept: the observation pairs the frame `frame_lag` steps back with the current one.
    static constexpr int frame_lag = 31;
    /// Observation size: two frames.
    static constexpr int observation_size = 2 * frame_size;
    /// Number of discrete actions.
    static constexpr int action_count = nav::action_count;

    /// Offsets of the frame's fields.
    static constexpr int distance_index = 0, angle_index = 1, wheel_left_index = 2,
                         wheel_right_index = 3, touch_left_index = 4, touch_right_index = 5,
                         action_index = 6, sonar_index = 11;

    /// An environment with the default (training) configuration; call reset before stepping.
    NavEnv() : NavEnv(NavConfig{}) {}

    /// An environment with the given configuration; call reset before stepping.
    explicit NavEnv(NavConfig config) : config_(std::move(config)) {}

    /// Starts an episode on a new map drawn from `seed` (difficulty from the sampler if set,
    /// else `config().difficulty`); the sonar noise and random sensor denial draw from a child
    /// generator of the same seed. Writes the all-zero first observation.
    void reset(std::uint64_t seed, std::span<float> obs) {
        Rng rng(seed);
        const Difficulty difficulty =
            config_.difficulty_sampler ? config_.difficulty_sampler(rng) : config_.difficulty;
        map_ = make_map(difficulty, rng);
        start_episode(rng.split(), obs);
    }

    /// Starts an episode on the given map (e.g. one of `evaluation_maps`); `seed` drives the
    /// sonar noise and random sensor denial. Writes the all-zero first observation.
    void reset(const Map& map, std::uint64_t seed, std::span<float> obs) {
        map_ = map;
        start_episode(seed, obs);
    }

    /// One decision: applies `action` (changes the wheel speeds), drives for one 32 ms step
    /// with collision response, reads the sensors, computes the reward, the episode end and the
    /// next mask, and writes the next observation; with `decision_steps` > 1 keeps the speeds
    /// for up to that many steps in all (see NavConfig), the rewards summed, and adds the
    /// progress shaping term once (RewardWeights::progress).
    StepResult step(int action, std::span<float> obs) {
        const double potential_before = progress_potential(distance_, initial_distance_);
        StepResult result = step_once(action, obs);
        double reward = result.reward;
        for (int k = 1; k < config_.decision_steps && !episode_.done() && mask_.allowed(action);
             ++k) {
            const StepResult more = step_once(no_action, obs);
            reward += more.reward;
            result.terminated = more.terminated;
            result.truncated = more.truncated;
        }
        if (config_.reward.progress != 0.0) {
            const double after =
                result.terminated ? 0.0 : progress_potential(distance_, initial_distance_);
            const double shaping = config_.reward.progress_gamma * after - potential_before;
            last_terms_.progress = shaping;
            reward += config_.reward.progress * shaping;
            episode_.total_reward += config_.reward.progress * shaping;
        }
        result.reward = static_cast<float>(reward);
        return result;
    }

    /// Moves the target of the running episode to `target` and rewrites `obs` (the current
    /// observation) to match. A `fresh` target reaches the agent exactly as a target at the
    /// start of a training episode: the distance it normalises by becomes the current distance
    /// (d = 1 now) and the reward's minimum distance restarts from it. A `refined` target (the
    /// same goal, better located) keeps both. Either way the (d, a) entries of the frames still
    /// in the observation window are rewritten as measured from the poses the robot had then,
    /// as if the target had stood there all along; sensor and action entries are kept. The mask
    /// is recomputed with the new target angle from the latch flags it started from.
    void set_target(Vec2 target, std::span<float> obs, TargetUpdate update = TargetUpdate::fresh) {
        target_ = target;
        const Vec2 to_target = target_ - pose_.position;
        distance_ = length(to_target);
        angle_ = wrap_angle(std::atan2(to_target.y, to_target.x) - pose_.yaw);
        if (update == TargetUpdate::fresh) {
            initial_distance_ = std::max(distance_, 1e-3);  // d stays finite for a target underfoot
            min_distance_ = initial_min_distance(initial_distance_);
        }
        previous_angle_ = angle_;
        const long long first = std::max(1LL, episode_.steps - frame_lag);
        for (long long t = first; t <= episode_.steps; ++t) {
            const Pose& then = pose_history_[static_cast<std::size_t>(t % history_frames)];
            const Vec2 rel = target_ - then.position;
            float* f = history_.data() + slot(t);
            f[distance_index] = static_cast<float>(
                std::clamp(length(rel) / initial_distance_, 0.0, 1.0));
            f[angle_index] = static_cast<float>(
                wrap_angle(std::atan2(rel.y, rel.x) - then.yaw) / std::numbers::pi);
        }
        if (episode_.steps > 0) write_observation(obs);
        recompute_mask_for_target();
    }

    /// The actions allowed now, computed once after the last step or reset.
    Mask<action_count> action_mask() const { return mask_; }

    /// Whether the episode reached the target.
    bool success() const { return episode_.outcome == EpisodeOutcome::reached_target; }

    /// The current episode's statistics (final once it has ended).
    const EpisodeInfo& episode() const { return episode_; }

    /// The configuration.
    const NavConfig& config() const { return config_; }
    /// The configuration, to change between episodes (takes effect at the next reset; the
    /// mask kind at the next step).
    NavConfig& config() { return config_; }
    /// Sets the difficulty of the maps the next resets draw (clears any sampler).
    void set_difficulty(const Difficulty& difficulty) {
        config_.difficulty = difficulty;
        config_.difficulty_sampler = nullptr;
    }

    /// The current map.
    const Map& map() const { return map_; }
    /// The static world built from the map (shapes and broad phase).
    const World& world() const { return world_; }
    /// The robot's pose.
    const Pose& pose() const { return pose_; }
    /// The current wheel speeds.
    const WheelSpeeds& wheel_speeds() const { return wheels_; }
    /// The target position (m).
    Vec2 target() const { return target_; }
    /// Distance from the robot origin to the target (m).
    double distance_to_target() const { return distance_; }
    /// Distance to the target at reset (m).
    double initial_distance() const { return initial_distance_; }
    /// Signed angle from the heading to the target (rad, + = left), in [-pi, pi).
    double target_angle() const { return angle_; }
    /// Sonar readings as the agent sees them (cm, after noise and denial).
    const SonarReadings& sonar_readings() const { return readings_; }
    /// What each sonar's rays met (before denial), for rendering.
    const std::array<SonarEcho, sonar_count>& sonar_echoes() const { return echoes_; }
    /// Touch sensors as the agent sees them (after denial).
    TouchReadings touch() const { return touch_; }
    /// Which sonars are denied this episode.
    const std::array<bool, sonar_count>& denied_sonars() const { return denied_; }
    /// The advanced mask's latch flags.
    LatchFlags latch_flags() const { return flags_; }
    /// The unweighted reward terms of the last step (all 0 on the first).
    const RewardTerms& last_reward_terms() const { return last_terms_; }
    /// What the last step's motion did (fraction carried out, blocked).
    MoveResult last_move() const { return last_move_; }
    /// The episode's minimum distance to the target so far, as the reward tracks it (m).
    double min_distance() const { return min_distance_; }
    /// The current 24-value frame (what the second half of the observation holds).
    std::span<const float> current_frame() const {
        return {history_.data() + slot(episode_.steps), static_cast<std::size_t>(frame_size)};
    }
    /// The sonar model (ray directions), for rendering.
    const SonarArray& sonars() const { return sonars_; }

  private:
    static constexpr int history_frames = frame_lag + 1;

    static std::size_t slot(long long step) {
        return static_cast<std::size_t>(step % history_frames) * frame_size;
    }

    // One 32 ms simulator step with `action` (what step() does with decision_steps 1, apart
    // from the shaping term).
    StepResult step_once(int action, std::span<float> obs) {
        wheels_ = apply_action(wheels_, action);
        last_move_ = physics_.get()
                         ? physics_.get()->step(pose_, wheels_)
                         : move_robot(pose_, wheels_, world_, step_seconds, config_.contact);
        sense();
        ++episode_.steps;

        RewardInputs in;
        in.distance = distance_;
        in.initial_distance = initial_distance_;
        in.angle = angle_;
        in.previous_angle = previous_angle_;
        in.readings = readings_;
        in.touch_left = touch_.left;
        in.touch_right = touch_.right;
        in.step = episode_.steps;
        in.step_limit = config_.step_limit;
        const RewardResult r = step_reward(in, min_distance_, config_.reward);
        double reward = r.reward;
        last_terms_ = r.terms;
        if (episode_.steps == 1) {
            // The authors' first step of an episode earns nothing and sets no new minimum.
            reward = 0.0;
            last_terms_ = {};
        } else {
            min_distance_ = r.min_distance_after;
        }
        previous_angle_ = angle_;
        const bool touching = touch_.left || touch_.right;
        if (touching) ++episode_.collision_steps;
        episode_.total_reward += reward;

        StepResult result;
        result.reward = static_cast<float>(reward);
        if (r.reached && config_.end_at_target) {
            result.terminated = true;
            episode_.outcome = EpisodeOutcome::reached_target;
        } else if (config_.collision_step_limit > 0 &&
                   episode_.collision_steps >= config_.collision_step_limit) {
            result.terminated = true;
            episode_.outcome = EpisodeOutcome::collision_limit;
        } else if (episode_.steps >= config_.step_limit) {
            result.truncated = true;
            episode_.outcome = EpisodeOutcome::timeout;
        }

        write_frame(action);
        write_observation(obs);
        mask_ = compute_mask();
        return result;
    }

    void start_episode(std::uint64_t seed, std::span<float> obs) {
        build_world(map_, world_);
        pose_ = map_.robot_pose();
        target_ = map_.target();
        wheels_ = {};
        if (config_.physics) {
            physics_.set(config_.physics());
            physics_.get()->reset(world_, pose_);
        } else {
            physics_.set(nullptr);
        }
        rng_.seed(seed);
        denied_.fill(false);
        for (int i : config_.denied_sonars)
            if (i >= 0 && i < sonar_count) denied_[static_cast<std::size_t>(i)] = true;
        if (config_.random_denied_sonars > 0) {
            std::array<int, sonar_count> order{};
            for (int i = 0; i < sonar_count; ++i) order[static_cast<std::size_t>(i)] = i;
            const int k = std::min(config_.random_denied_sonars, sonar_count);
            for (int i = 0; i < k; ++i) {
                const int j =
                    i + static_cast<int>(rng_.below(static_cast<std::uint64_t>(sonar_count - i)));
                std::swap(order[static_cast<std::size_t>(i)], order[static_cast<std::size_t>(j)]);
                denied_[static_cast<std::size_t>(order[static_cast<std::size_t>(i)])] = true;
            }
        }
        episode_ = {};
        last_terms_ = {};
        last_move_ = {};
        sense();
        initial_distance_ = distance_;
        min_distance_ = initial_min_distance(initial_distance_);
        previous_angle_ = angle_;
        flags_ = {};
        history_.fill(0.0f);
        std::fill(obs.begin(), obs.end(), 0.0f);
        mask_ = compute_mask();
    }

    // Reads the sonars (noise, then denial) and the touch sensors; updates distance and angle.
    void sense() {
        sonars_.read(pose_, world_, readings_, config_.sonar_noise ? &rng_ : nullptr, &echoes_);
        for (int i = 0; i < sonar_count; ++i)
            if (denied_[static_cast<std::size_t>(i)])
                readings_[static_cast<std::size_t>(i)] = sonar_max_reading;
        touch_ = config_.deny_touch ? TouchReadings{}
                 : physics_.get() ? physics_.get()->touch()
                                  : read_touch(pose_, world_);
        const Vec2 to_target = target_ - pose_.position;
        distance_ = length(to_target);
        angle_ = wrap_angle(std::atan2(to_target.y, to_target.x) - pose_.yaw);
    }

    void write_frame(int action) {
        pose_history_[static_cast<std::size_t>(episode_.steps % history_frames)] = pose_;
        float* f = history_.data() + slot(episode_.steps);
        f[distance_index] = static_cast<float>(std::clamp(distance_ / initial_distance_, 0.0, 1.0));
        f[angle_index] = static_cast<float>(angle_ / std::numbers::pi);
        f[wheel_left_index] = static_cast<float>(wheels_.left);
        f[wheel_right_index] = static_cast<float>(wheels_.right);
        f[touch_left_index] = touch_.left ? 1.0f : 0.0f;
        f[touch_right_index] = touch_.right ? 1.0f : 0.0f;
        for (int a = 0; a < action_count; ++a) f[action_index + a] = a == action ? 1.0f : 0.0f;
        for (int i = 0; i < sonar_count; ++i)
            f[sonar_index + i] = 1.0f - readings_[static_cast<std::size_t>(i)] / sonar_max_reading;
    }

    // [frame 31 steps back (zeros before the episode), current frame]
    void write_observation(std::span<float> obs) const {
        const float* past = history_.data() + slot(episode_.steps + 1);
        const float* now = history_.data() + slot(episode_.steps);
        std::copy(past, past + frame_size, obs.begin());
        std::copy(now, now + frame_size, obs.begin() + frame_size);
    }

    // The mask again after a target change, from the flags as they were before this step's
    // computation changed them (so asking twice gives the same mask).
    void recompute_mask_for_target() {
        flags_ = flags_before_mask_;
        mask_ = compute_mask();
    }

    // Whether the robot is stalled: its wheels turn, yet the distance and angle to the target in
    // the current frame are exactly those of the frame 31 steps back.
    bool stalled() const {
        if (episode_.steps <= frame_lag || (wheels_.left == 0.0 && wheels_.right == 0.0))
            return false;
        const float* past = history_.data() + slot(episode_.steps + 1);
        const float* now = history_.data() + slot(episode_.steps);
        return past[distance_index] == now[distance_index] &&
               past[angle_index] == now[angle_index];
    }

    Mask<action_count> compute_mask() {
        const Mask<action_count> selected = compute_selected_mask();
        if (!config_.stall_escape || !stalled()) return selected;
        MaskInputs in;
        in.wheel_left = static_cast<float>(wheels_.left);
        in.wheel_right = static_cast<float>(wheels_.right);
        return stall_escape_mask(in);
    }

    // The mask of config_.mask (the latch flags move on as the advanced mask sees the step).
    Mask<action_count> compute_selected_mask() {
        flags_before_mask_ = flags_;
        MaskInputs in;
        in.readings = readings_;
        in.touch_left = touch_.left;
        in.touch_right = touch_.right;
        in.wheel_left = static_cast<float>(wheels_.left);
        in.wheel_right = static_cast<float>(wheels_.right);
        in.target_angle = static_cast<float>(angle_);
        switch (config_.mask) {
            case MaskKind::simple:
                return simple_mask(in);
            case MaskKind::advanced:
                return advanced_mask(in, flags_);
            case MaskKind::none:
                break;
        }
        return Mask<action_count>::all();
    }

    NavConfig config_;
    Map map_;
    World world_;
    SonarArray sonars_;
    Rng rng_;
    Pose pose_;
    WheelSpeeds wheels_;
    Vec2 target_;
    SonarReadings readings_{};
    std::array<SonarEcho, sonar_count> echoes_{};
    TouchReadings touch_;
    std::array<bool, sonar_count> denied_{};
    double distance_ = 0.0, initial_distance_ = 1.0, min_distance_ = 0.0;
    double angle_ = 0.0, previous_angle_ = 0.0;
    LatchFlags flags_, flags_before_mask_;
    Mask<action_count> mask_;
    EpisodeInfo episode_;
    RewardTerms last_terms_;
    MoveResult last_move_;
    detail::PhysicsSlot physics_;  // empty: the kinematic model
    std::array<float, static_cast<std::size_t>(history_frames* frame_size)> history_{};
    std::array<Pose, static_cast<std::size_t>(history_frames)> pose_history_{};  // per slot
};

static_assert(MaskedEnvironment<NavEnv>);
static_assert(ReportsSuccess<NavEnv>);

}  // namespace maskrl::envs::nav
