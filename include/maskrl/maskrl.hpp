#pragma once
/// \file
/// Umbrella header: the whole generic library (not the navigation task, which lives under
/// maskrl/envs/nav/).

#include "maskrl/adam.hpp"
#include "maskrl/checkpoint.hpp"
#include "maskrl/distribution.hpp"
#include "maskrl/environment.hpp"
#include "maskrl/errors.hpp"
#include "maskrl/evaluate.hpp"
#include "maskrl/float_mode.hpp"
#include "maskrl/gae.hpp"
#include "maskrl/gru.hpp"
#include "maskrl/mask.hpp"
#include "maskrl/matrix.hpp"
#include "maskrl/mlp.hpp"
#include "maskrl/policy.hpp"
#include "maskrl/ppo.hpp"
#include "maskrl/ppo_config.hpp"
#include "maskrl/precision.hpp"
#include "maskrl/random.hpp"
#include "maskrl/recurrent_policy.hpp"
#include "maskrl/recurrent_ppo.hpp"
#include "maskrl/thread_team.hpp"
#include "maskrl/training_memory.hpp"
#include "maskrl/training_state.hpp"
#include "maskrl/vec_env.hpp"
