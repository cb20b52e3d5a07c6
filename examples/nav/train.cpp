// `maskrl-nav train`: the trainer's settings, then the loop with the chosen policy
// (train_loop.hpp; train.hpp declares train()).
#include "train_loop.hpp"

namespace nav_example {

void train(const TrainSettings& s, const fs::path& out, double progress_seconds,
           const TrainControl& control) {
    const bool root = is_root(control.ranks);
    if (!root) progress_seconds = 0;
    check_gru_limits(s, control.ranks != nullptr);
    maskrl::PpoConfig ppo = s.ppo;
    ppo.lr_schedule = lr_schedule(s);
    ppo.lr_horizon = lr_horizon(s, 0);
    maskrl::envs::nav::NavConfig env_config = maskrl::envs::nav::NavConfig::training();
    env_config.mask = s.mask;
    env_config.sonar_noise = s.sonar_noise;
    env_config.reward = s.reward;
    env_config.reward.progress_gamma = s.ppo.gamma;  // the shaping's discount is the learner's
    env_config.decision_steps = s.decision_steps;
    env_config.stall_escape = s.stall_escape;
    env_config.contact = s.contact;
    if (s.physics == PhysicsModel::ode && !ode_built())
        throw UsageError("settings: physics 'ode', but this maskrl-nav was built without ODE "
                         "(install libode-dev and configure again with MASKRL_ODE on)");
    env_config.physics = physics_factory(s.physics);
    env_config.difficulty = s.curriculum.front().difficulty;
    if (s.policy == PolicyKind::gru)
        train_with_gru(env_config, ppo, s, out, progress_seconds, control);
    else
        train_with_mlp(env_config, ppo, s, out, progress_seconds, control);
}

}  // namespace nav_example
