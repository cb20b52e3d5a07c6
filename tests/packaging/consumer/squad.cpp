// An outside user's program, written against maskrl's documented names only (docs/GUIDE.md
// walks through it): a squad of 3 units, each with 4 commands of which some are legal this turn,
// as MultiDiscrete([3, 4]) with a conditional mask (the commands legal for the unit just chosen).
//
//   squad train <file>   trains, evaluates and writes the policy to <file>
//   squad act <file>     in a second process, reads it back and acts 2 000 times
//
// Each mode exits 1 when what it checks fails: an illegal order, a policy no better than chance,
// a policy that loads for another action space.
#include <cstdio>
#include <cstring>
#include <exception>
#include <span>
#include <vector>

#include <maskrl/maskrl.hpp>

namespace {

// Observation: the unit to move (one-hot, 3), then which commands each unit may give (3 x 4).
// Moving that unit with a legal command earns 1, another unit 0, an illegal order -1.
class Squad {
public:
    static constexpr int units = 3, commands = 4, turns = 20;

    int observation_size() const { return units + units * commands; }
    maskrl::ActionSpace action_space() const {
        return maskrl::ActionSpace::multi_discrete({units, commands});
    }
    void reset(std::uint64_t seed, std::span<float> obs) {
        rng_.seed(seed);
        turn_ = 0;
        new_turn(obs);
    }
    maskrl::StepResult step(std::span<const int> order, std::span<float> obs) {
        const int unit = order[0], command = order[1];
        float reward = 0.0f;
        if (!legal_[unit][command])
            reward = -1.0f;
        else if (unit == target_)
            reward = 1.0f;
        ++turn_;
        new_turn(obs);
        return {.reward = reward, .truncated = turn_ >= turns};
    }
    /// Every unit may be chosen; then only that unit's legal commands.
    void action_mask(std::span<const int> chosen, int component, std::span<bool> mask) const {
        if (component == 1)
            for (int c = 0; c < commands; ++c) mask[c] = legal_[chosen[0]][c];
    }

private:
    void new_turn(std::span<float> obs) {
        target_ = static_cast<int>(rng_.below(units));
        for (auto& row : legal_) {
            bool any = false;
            for (bool& l : row) any |= (l = rng_.below(2) == 1);
            if (!any) row[rng_.below(commands)] = true;
        }
        for (float& v : obs) v = 0.0f;
        obs[target_] = 1.0f;
        for (int u = 0; u < units; ++u)
            for (int c = 0; c < commands; ++c)
                obs[units + u * commands + c] = legal_[u][c] ? 1.0f : 0.0f;
    }

    maskrl::Rng rng_;
    bool legal_[units][commands] = {};
    int target_ = 0, turn_ = 0;
};

int train(const char* path) {
    maskrl::Ppo<Squad> trainer(Squad{},
                               {.n_envs = 4, .n_steps = 128, .batch_size = 128, .n_epochs = 4,
                                .gamma = 0.5f, .learning_rate = 1e-3f},
                               7);
    while (trainer.total_steps() < 8192) trainer.iterate();
    const maskrl::EvaluationResult result =
        maskrl::evaluate(trainer.policy(), Squad{}, {.episodes = 20, .seed = 1});
    std::printf("squad train: mean return %.2f of %d over %zu episodes, %lld steps\n",
                result.mean_return(), Squad::turns, result.returns.size(), result.steps);
    maskrl::CheckpointSections sections;
    maskrl::store_policy(sections, trainer.policy());
    maskrl::write_checkpoint_file(path, sections);
    // chance is about a third of the turns (the right unit)
    return result.mean_return() > Squad::turns / 2.0 ? 0 : 1;
}

int act(const char* path) {
    const maskrl::CheckpointSections sections = maskrl::read_checkpoint_file(path);
    Squad env;
    const maskrl::ActorCritic policy = maskrl::load_policy(sections, path, env);
    // a policy for another space is refused by name
    try {
        (void)maskrl::load_policy(sections, path, env.observation_size(),
                                  maskrl::ActionSpace::multi_discrete({4, 3}));
        std::printf("squad act: a policy for MultiDiscrete([3, 4]) loaded for [4, 3]\n");
        return 1;
    } catch (const maskrl::CheckpointError& e) {
        std::printf("squad act: refused as expected: %s\n", e.what());
    }
    std::vector<float> obs(static_cast<std::size_t>(env.observation_size()));
    std::vector<int> order(2);
    maskrl::Rng rng(3);
    env.reset(42, obs);
    int illegal = 0;
    double reward = 0.0;
    for (int k = 0; k < 2000; ++k) {
        if (k % 2 == 0)
            policy.act_greedy(obs, env, order);  // the environment's own conditional mask
        else
            policy.act_sampled(
                obs,
                [&](std::span<const int> chosen, int c, std::span<bool> mask) {
                    env.action_mask(chosen, c, mask);
                },
                rng, order);
        const maskrl::StepResult r = env.step(order, obs);
        illegal += r.reward < 0;
        reward += r.reward;
        if (r.truncated) env.reset(43 + static_cast<std::uint64_t>(k), obs);
    }
    std::printf("squad act: 2000 orders, %d illegal, mean reward %.3f\n", illegal, reward / 2000);
    return illegal == 0 && reward / 2000 > 0.5 ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
    if (argc != 3 || (std::strcmp(argv[1], "train") != 0 && std::strcmp(argv[1], "act") != 0)) {
        std::fprintf(stderr, "usage: squad train|act <file>\n");
        return 2;
    }
    try {
        return std::strcmp(argv[1], "train") == 0 ? train(argv[2]) : act(argv[2]);
    } catch (const std::exception& e) {
        std::fprintf(stderr, "squad: %s\n", e.what());
        return 1;
    }
}
