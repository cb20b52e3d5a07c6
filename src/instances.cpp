// The float networks and PPO's learner, compiled once for maskrl's own programs and tests: where this file is
// linked (the CMake target maskrl_instances, which defines MASKRL_EXTERN_TEMPLATES), the
// headers declare these instantiations `extern`, so no other file compiles them again. Built
// with the same definitions (oneDNN, OpenBLAS) as the programs that link it.
#include "maskrl/conv.hpp"
#include "maskrl/distribution.hpp"
#include "maskrl/gru.hpp"
#include "maskrl/mlp.hpp"
#include "maskrl/detail/orthogonal.hpp"
#include "maskrl/policy.hpp"
#include "maskrl/ppo_learner.hpp"
#include "maskrl/recurrent_policy.hpp"

namespace maskrl {

template MatrixOf<float> random_orthogonal<float>(Eigen::Index, Eigen::Index, Rng&);
template class BasicConvStack<float>;
template class BasicMlp<float>;
template class BasicMaskedCategorical<float>;
template class BasicGru<float>;
template class BasicActorCritic<float>;
template class BasicRecurrentNet<float>;
template class BasicRecurrentActorCritic<float>;
template class BasicPpoLearner<float>;

}  // namespace maskrl
