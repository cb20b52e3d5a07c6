#pragma once
/// \file
/// Data-parallel training: what a trainer needs from the other processes that train the same
/// policy (maskrl/mpi.hpp implements it on MPI; the header-only core never needs MPI), and how
/// a trainer takes part.
///
/// Each rank steps its own environment copies and computes the gradient of its own part of
/// every minibatch; the parts are summed in rank order, so every rank takes the same optimiser
/// step and holds the same parameters. One process can also split its copies into several
/// shards that it computes one after the other and sums the same way: a process with K shards
/// computes, bit for bit, what K ranks of one shard each compute (tests/mpi/).

#include <cstddef>
#include <cstdint>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "maskrl/detail/fnv1a.hpp"

namespace maskrl {

/// Ranks that disagree (parameters that differ, a checkpoint of another rank count), or a rank
/// that failed.
class DataParallelError : public std::runtime_error {
  public:
    using std::runtime_error::runtime_error;
};

/// The ranks that train one policy together. Every call is collective: each rank makes the same
/// calls, with the same sizes, in the same order.
class Reducer {
  public:
    virtual ~Reducer() = default;
    /// This process's rank, 0 to size() - 1.
    virtual int rank() const = 0;
    /// Ranks in all.
    virtual int size() const = 0;
    /// Replaces `values` on every rank by the sum over the ranks, added in rank order
    /// (((v0 + v1) + v2) + ...), so that every rank gets the same bits.
    virtual void sum(std::span<float> values) = 0;
    /// The same for doubles.
    virtual void sum(std::span<double> values) = 0;
    /// Every rank's `bytes`, indexed by rank (the sizes may differ).
    virtual std::vector<std::vector<unsigned char>> all_gather(
        std::span<const unsigned char> bytes) = 0;
};

/// How a trainer takes part in data-parallel training.
struct DataParallel {
    /// The other ranks; null: this process trains alone.
    Reducer* reducer = nullptr;
    /// Shards this process computes one after the other (its copies split evenly among them,
    /// each with its own generator, the minibatch the union of the shards' parts): a process
    /// with K shards trains exactly as K ranks of one shard each. With a reducer of more than
    /// one rank each rank is one shard.
    int shards = 1;
    /// Updates between the ranks' parameter checks (a checksum of every rank's parameters is
    /// compared; a mismatch raises DataParallelError); 0 = never.
    int check_every = 10;

    /// Ranks in all (1 without a reducer).
    int ranks() const { return reducer ? reducer->size() : 1; }
    /// This process's rank.
    int rank() const { return reducer ? reducer->rank() : 0; }
    /// Shards in all ranks.
    int total_shards() const { return ranks() * shards; }
    /// The first shard of this process.
    int first_shard() const { return rank() * shards; }

    /// Throws std::invalid_argument for settings that cannot work with `n_envs` copies per
    /// process, with observation normalisation (PpoConfig::normalize_observations) over
    /// several ranks, or with minibatches of `batch_size` larger than a shard's part of an
    /// `n_steps` rollout.
    void validate(int n_envs, bool normalize_observations = false, int n_steps = 1,
                  int batch_size = 1) const {
        // Each rank would update its statistics from its own copies alone (and a checkpoint
        // hold only the writing rank's), so K ranks would no longer compute what one process
        // of K shards does.
        if (ranks() > 1 && normalize_observations)
            throw std::invalid_argument(
                "PpoConfig.normalize_observations with " + std::to_string(ranks()) +
                " ranks: the running statistics are not combined across ranks; normalise "
                "in the environment, or train in one process (shards keep one set of "
                "statistics)");
        if (shards < 1 || shards > 1024)
            throw std::invalid_argument("DataParallel.shards = " + std::to_string(shards) +
                                        ", expected 1 to 1024");
        if (ranks() > 1 && shards != 1)
            throw std::invalid_argument("DataParallel.shards = " + std::to_string(shards) +
                                        " with " + std::to_string(ranks()) +
                                        " ranks: each rank is one shard");
        if (n_envs % shards != 0)
            throw std::invalid_argument("DataParallel.shards = " + std::to_string(shards) +
                                        " does not divide n_envs = " + std::to_string(n_envs));
        if (check_every < 0)
            throw std::invalid_argument("DataParallel.check_every = " +
                                        std::to_string(check_every) + ", expected >= 0");
        // a shard's minibatch is batch_size samples of its own block of the rollout (as a
        // rank's is of its rollout), so a larger one would be cut to the block unsaid
        const long long block = static_cast<long long>(n_steps) * (n_envs / shards);
        if (shards > 1 && batch_size > block)
            throw std::invalid_argument(
                "PpoConfig.batch_size = " + std::to_string(batch_size) + " with " +
                std::to_string(shards) + " shards: each shard's minibatch is batch_size "
                "samples of its own n_steps x n_envs / shards = " + std::to_string(block) +
                " (as each rank's is of its own rollout); expected at most " +
                std::to_string(block));
    }
};

/// The seed of shard `shard` (0 and up) of a run seeded with `seed`: shard 0 uses the run's
/// own generator, the others these.
inline std::uint64_t shard_seed(std::uint64_t seed, int shard) {
    std::uint64_t x = seed ^ (0xd1b54a32d192ed03ULL * static_cast<std::uint64_t>(shard));
    x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;  // splitmix64's finaliser
    x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
    return x ^ (x >> 31);
}

}  // namespace maskrl
