// Compiled by a second compiler (clang, where it is installed; tests/CMakeLists.txt), with
// -fsyntax-only: instantiates both trainers, a conv-trunk environment, evaluation and the
// training-state functions, so that a construct one compiler accepts and the other does not
// (designated initialisers deducing a class template's arguments, which g++ 12 takes and
// clang 14 refuses) fails a test instead of a user's build. Nothing here is run.

#include "maskrl/checkpoint.hpp"
#include "maskrl/envs/cue_corridor.hpp"
#include "maskrl/envs/harvest.hpp"
#include "maskrl/evaluate.hpp"
#include "maskrl/maskrl.hpp"
#include "maskrl/ppo.hpp"
#include "maskrl/recurrent_ppo.hpp"
#include "maskrl/training_state.hpp"

namespace {

template <class Trainer>
void train_and_store(Trainer& trainer) {
    trainer.iterate();
    maskrl::CheckpointSections sections;
    maskrl::store_training(sections, trainer);
    maskrl::restore_training(sections, "memory", trainer);
}

}  // namespace

void instantiate_everything() {
    using maskrl::envs::CueCorridor;
    using maskrl::envs::Harvest;
    maskrl::Ppo<CueCorridor> ppo(CueCorridor(8), {}, 1);
    train_and_store(ppo);
    (void)maskrl::evaluate(ppo.policy(), CueCorridor(8));
    maskrl::RecurrentPpo<CueCorridor> recurrent(CueCorridor(8), {}, {}, 1);
    train_and_store(recurrent);
    maskrl::Ppo<Harvest> harvest(Harvest(), {}, 1);
    train_and_store(harvest);
}

int main() {}
