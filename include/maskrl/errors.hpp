#pragma once
/// \file
/// The error maskrl raises when a number that must be finite is not (a leaf header).
///
/// One family for every place a NaN or an infinity is caught: an environment's observation or
/// reward (VecEnv), a network's logits (the masked distribution), a loss or a gradient (PPO).
/// The message says where: the environment copy and episode step, the sample, or the update.

#include <stdexcept>

namespace maskrl {

/// A NaN or infinite value where a finite one is required.
class NonFiniteError : public std::runtime_error {
  public:
    using std::runtime_error::runtime_error;
};

/// A NaN or infinite loss or gradient in a PPO update (a NonFiniteError).
class NonFiniteLossError : public NonFiniteError {
  public:
    using NonFiniteError::NonFiniteError;
};

}  // namespace maskrl
