// The residual policy network as the executor's Corrector: at every control step it encodes the current image
// (the goal image once, at construction), turns the predicted tracks and the plan window into tokens and returns
// the network's h actions. Images are prepared as for the track model (resized to 128x128 like PIL's bicubic,
// float 0..255); tracks are rescaled to the 128x128 model image and normalised with the policy's (lo, hi). A policy
// with point features also gets both images' encoder maps (the goal's kept from construction).
// It joins the policy network (policy), the image resize (predict) and the executor's interface (robot): the
// pipeline layer, above all three.
#pragma once

#include <track2act/core/error.hpp>
#include <track2act/core/image.hpp>
#include <track2act/core/tracks.hpp>
#include <track2act/policy/residual.hpp>
#include <track2act/policy/residual_policy.hpp>
#include <track2act/predict/resize.hpp>
#include <track2act/robot/executor.hpp>

#include <optional>
#include <string>
#include <vector>

namespace t2a::pipeline {

class PolicyCorrector final : public robot::Corrector {
 public:
  // `tracks`: the episode's predicted tracks in pixels of `goal`'s (and the camera's) image.
  PolicyCorrector(policy::ResidualPolicy& policy, const io::Image& goal, const Tracks& tracks) : policy_(policy) {
    if (!policy_.has_encoder()) {
      throw InvalidArgument("PolicyCorrector: the policy weights hold no 'vision_encoder' to encode the images");
    }
    if (tracks.horizon() != policy_.horizon()) {
      throw InvalidArgument("PolicyCorrector: the tracks have " + std::to_string(tracks.horizon()) +
                            " steps, the policy was trained on " + std::to_string(policy_.horizon()));
    }
    if (tracks.num_points() < 1 || !tracks.all_finite()) {
      throw InvalidArgument("PolicyCorrector: the tracks are empty or not finite");
    }
    constexpr int n = policy::ResidualPolicy::kImageSize;
    MatrixRowF channels = to_model_layout(rescaled(tracks, {n, n}));
    normalize_coordinates(channels, policy_.normalization());
    tracks_ = std::vector<float>(channels.data(), channels.data() + channels.size());
    points_ = tracks.num_points();
    z_goal_.resize(static_cast<size_t>(policy_.embedding_size()));
    z_cur_.resize(static_cast<size_t>(policy_.embedding_size()));
    encode(goal, z_goal_.data(), goal_maps_);
    plan_.resize(static_cast<size_t>(policy_.plan_horizon()) * policy::ResidualPolicy::kPlanTokenSize);
    out_.resize(static_cast<size_t>(policy_.plan_horizon()) * policy::ResidualPolicy::kActionSize);
  }

  int horizon() const override { return policy_.plan_horizon(); }
  // The policy's plan tokens and actions are its training gripper's end-effector poses (metadata tool_frame).
  std::optional<ToolFrame> tool_frame() const override { return policy_.tool_frame(); }
  bool trained_on_arm_camera() const override { return policy_.trained_on_arm_camera(); }

  std::vector<policy::ActionDelta> predict(const robot::Observation& now, int step,
                                           const std::vector<policy::PlanStep>& window) override {
    if (static_cast<int>(window.size()) != horizon()) {
      throw InvalidArgument("PolicyCorrector: a plan window of " + std::to_string(window.size()) + " steps, need " +
                            std::to_string(horizon()));
    }
    encode(now.rgb, z_cur_.data(), current_maps_);
    for (size_t k = 0; k < window.size(); ++k) {
      const policy::PlanToken tok = policy::plan_token(window[k]);
      for (int i = 0; i < policy::ResidualPolicy::kPlanTokenSize; ++i) {
        plan_[k * policy::ResidualPolicy::kPlanTokenSize + static_cast<size_t>(i)] = tok[i];
      }
    }
    policy::PolicyImageMaps maps;
    if (policy_.has_point_features()) maps = {&current_maps_, &goal_maps_};
    policy_.forward(tracks_.data(), points_, plan_.data(), static_cast<float>(step), z_cur_.data(), z_goal_.data(),
                    out_.data(), nullptr, maps);
    std::vector<policy::ActionDelta> actions(window.size());
    for (size_t k = 0; k < actions.size(); ++k) {
      const float* o = out_.data() + k * policy::ResidualPolicy::kActionSize;
      actions[k].translation = Eigen::Vector3d(o[0], o[1], o[2]);
      actions[k].rotation = Eigen::Vector3d(o[3], o[4], o[5]);
      actions[k].gripper = o[6];
    }
    return actions;
  }

 private:
  void encode(const io::Image& rgb, float* z, nn::StageMaps& maps) {
    if (rgb.empty() || rgb.channels != 3) throw InvalidArgument("PolicyCorrector: need an 8-bit RGB image");
    constexpr int n = policy::ResidualPolicy::kImageSize;
    const auto planar = predict::to_planar_float(predict::resize_like_pil(rgb, n, n));
    policy_.encode(planar.data(), z, policy_.has_point_features() ? &maps : nullptr);
  }

  policy::ResidualPolicy& policy_;
  std::vector<float> tracks_, z_goal_, z_cur_, plan_, out_;
  nn::StageMaps goal_maps_, current_maps_;  // the encoder maps point features sample (unused without them)
  int points_ = 0;
};

}  // namespace t2a::pipeline
