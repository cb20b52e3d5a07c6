#pragma once
/// \file
/// Observations normalised by a running mean and variance, as Gym's NormalizeObservation and
/// sb3's VecNormalize do it: every observation the policy acts on first updates the statistics
/// (Chan et al.'s parallel merge of a batch's mean and variance), then becomes
/// clip((x - mean) / sqrt(var + 1e-8), -clip, clip), entry by entry. The statistics are in
/// double, start at mean 0, variance 1 and a count of 1e-4 (sb3's), and are part of what a
/// trained policy needs: PPO stores them in checkpoints and evaluate() applies them frozen.

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>
#include <string_view>

#include "maskrl/detail/finite.hpp"
#include "maskrl/errors.hpp"
#include "maskrl/matrix.hpp"

namespace maskrl {

/// Running statistics of observations of a fixed size, and the normalisation they define.
class ObservationNormalizer {
public:
    ObservationNormalizer() = default;
    /// Statistics of `size`-value observations, normalised values clipped to [-clip, clip].
    ObservationNormalizer(int size, float clip)
        : mean_(Eigen::VectorXd::Zero(checked_size(size, clip))),
          var_(Eigen::VectorXd::Ones(size)),
          clip_(clip) {}

    /// Values per observation.
    int size() const { return static_cast<int>(mean_.size()); }
    /// The bound of normalised values.
    float clip() const { return clip_; }
    /// Observations seen (plus the initial 1e-4).
    double count() const { return count_; }
    const Eigen::VectorXd& mean() const { return mean_; }
    const Eigen::VectorXd& variance() const { return var_; }

    /// Adds the columns of `batch` (size() x n) to the statistics; a NaN or infinite value
    /// throws NonFiniteError and leaves them as they were (it would poison them for good).
    void update(const Eigen::Ref<const Matrix>& batch) {
        const auto n = static_cast<double>(batch.cols());
        if (batch.rows() != mean_.size() || batch.cols() == 0)
            throw std::invalid_argument("ObservationNormalizer::update: a batch of " +
                                        std::to_string(batch.rows()) + " x " +
                                        std::to_string(batch.cols()) + ", expected " +
                                        std::to_string(mean_.size()) + " rows and >= 1 column");
        if (!detail::all_finite(batch))
            throw NonFiniteError("ObservationNormalizer::update: a NaN or infinite observation "
                                 "value");
        const double total = count_ + n;
        for (Eigen::Index i = 0; i < mean_.size(); ++i) {
            double batch_mean = 0;
            for (Eigen::Index j = 0; j < batch.cols(); ++j) batch_mean += batch(i, j);
            batch_mean /= n;
            double batch_var = 0;  // the batch's population variance
            for (Eigen::Index j = 0; j < batch.cols(); ++j) {
                const double d = batch(i, j) - batch_mean;
                batch_var += d * d;
            }
            batch_var /= n;
            const double delta = batch_mean - mean_(i);
            mean_(i) += delta * n / total;
            // M2 of both parts plus the shift between their means
            var_(i) = (var_(i) * count_ + batch_var * n + delta * delta * count_ * n / total) /
                      total;
        }
        count_ = total;
    }

    /// Writes the normalised `in` (size() x n) into `out` (the same shape, resized if not); a
    /// NaN or infinite value throws NonFiniteError (clipping would hide it).
    void normalize(const Eigen::Ref<const Matrix>& in, Matrix& out) const {
        if (in.rows() != mean_.size())
            throw std::invalid_argument("ObservationNormalizer::normalize: observations of " +
                                        std::to_string(in.rows()) + " values, expected " +
                                        std::to_string(mean_.size()));
        if (!detail::all_finite(in))
            throw NonFiniteError("ObservationNormalizer::normalize: a NaN or infinite "
                                 "observation value");
        out.resize(in.rows(), in.cols());
        for (Eigen::Index j = 0; j < in.cols(); ++j)
            for (Eigen::Index i = 0; i < in.rows(); ++i) {
                const double z = (in(i, j) - mean_(i)) / std::sqrt(var_(i) + 1e-8);
                out(i, j) = static_cast<float>(std::clamp(z, -double{clip_}, double{clip_}));
            }
    }

    /// The statistics as bytes (little-endian doubles: size, clip, count, means, variances).
    std::string encode() const {
        std::string out;
        const auto put = [&](double v) {
            char b[8];
            std::memcpy(b, &v, 8);
            out.append(b, 8);
        };
        put(static_cast<double>(size()));
        put(clip_);
        put(count_);
        for (Eigen::Index i = 0; i < mean_.size(); ++i) put(mean_(i));
        for (Eigen::Index i = 0; i < var_.size(); ++i) put(var_(i));
        return out;
    }

    /// Reads what encode() wrote; throws std::invalid_argument, `what` naming the source,
    /// unless it holds statistics of `size`-value observations that could have been computed.
    static ObservationNormalizer decode(std::string_view bytes, int size, const std::string& what) {
        const auto fail = [&](const std::string& why) {
            throw std::invalid_argument(what + ": " + why);
        };
        if (size < 1) fail("statistics asked for " + std::to_string(size) + " values, expected >= 1");
        if (bytes.size() != 8 * (3 + 2 * static_cast<std::size_t>(size)))
            fail(std::to_string(bytes.size()) + " bytes, expected " +
                 std::to_string(8 * (3 + 2 * static_cast<std::size_t>(size))) + " for " +
                 std::to_string(size) + "-value observations");
        std::size_t at = 0;
        const auto get = [&] {
            double v = 0;
            std::memcpy(&v, bytes.data() + at, 8);
            at += 8;
            return v;
        };
        if (get() != size) fail("statistics of another observation size");
        const double clip = get(), count = get();
        // the clip is kept as a float: it must be one, finite and > 0, once converted
        const bool clip_ok = clip > 0 && clip <= std::numeric_limits<float>::max() &&
                             static_cast<float>(clip) > 0;
        if (!clip_ok || !(count > 0) || !detail::is_finite(count))
            fail("clip " + std::to_string(clip) + " and count " + std::to_string(count) +
                 ", expected both finite and > 0 (the clip as a float)");
        ObservationNormalizer n(size, static_cast<float>(clip));
        n.count_ = count;
        for (Eigen::Index i = 0; i < size; ++i) n.mean_(i) = get();
        for (Eigen::Index i = 0; i < size; ++i) n.var_(i) = get();
        if (!detail::all_finite(n.mean_) || !detail::all_finite(n.var_) || (n.var_.array() < 0).any())
            fail("a non-finite mean or a negative or non-finite variance");
        return n;
    }

private:
    static int checked_size(int size, float clip) {
        if (size < 1 || !(clip > 0) || !detail::is_finite(clip))
            throw std::invalid_argument("ObservationNormalizer: size " + std::to_string(size) +
                                        " and clip " + std::to_string(clip) +
                                        ", expected size >= 1 and a finite clip > 0");
        return size;
    }

    Eigen::VectorXd mean_, var_;
    double count_ = 1e-4;
    float clip_ = 10.0f;
};

}  // namespace maskrl
