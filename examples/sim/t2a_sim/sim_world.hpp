// SimWorld: a compiled MuJoCo scene with its state, an RGB-D renderer for the scene's fixed camera,
// state snapshots, and ground truth (object poses, joint values, exact 2D tracks of any pixel).
// Camera frame convention (as everywhere in track2act): x right, y down, z forward; pixel column u
// spans [u, u + 1), so the principal point of a W x H image is (W/2, H/2).
#pragma once

#include "gl_context.hpp"
#include "scene.hpp"

#include <track2act/core/pose.hpp>
#include <track2act/core/tracks.hpp>
#include <track2act/geometry/camera.hpp>
#include <track2act/io/image.hpp>

#include <mujoco/mujoco.h>

#include <Eigen/Geometry>

#include <array>
#include <cmath>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

namespace t2a::sim {

using t2a::Pose;  // core/pose.hpp

// Everything needed to put the simulation back where it was.
struct SimState {
  double time = 0.0;
  std::vector<double> qpos, qvel, act, ctrl, mocap_pos, mocap_quat;
  std::vector<unsigned char> eq_active;
};

struct RgbdFrame {
  io::Image rgb;                // 8-bit RGB, row 0 at the top
  io::BasicImage<float> depth;  // metres along the optical axis; 0 where nothing was hit
};

class SimWorld {
 public:
  explicit SimWorld(SceneSpec scene) : scene_(std::move(scene)) {
    const std::string xml = to_mjcf(scene_);
    auto vfs = std::make_unique<mjVFS>();
    mj_defaultVFS(vfs.get());
    if (mj_makeEmptyFileVFS(vfs.get(), "scene.xml", static_cast<int>(xml.size())) != 0) {
      throw Error("MuJoCo: cannot create the in-memory scene file");
    }
    const int index = mj_findFileVFS(vfs.get(), "scene.xml");
    std::memcpy(vfs->filedata[index], xml.data(), xml.size());
    char error[1024] = {0};
    model_ = mj_loadXML("scene.xml", vfs.get(), error, sizeof error);
    mj_deleteVFS(vfs.get());
    if (model_ == nullptr) throw FormatError(std::string("MuJoCo rejected the scene: ") + error);
    data_ = mj_makeData(model_);
    mj_forward(model_, data_);
    camera_id_ = mj_name2id(model_, mjOBJ_CAMERA, "rgbd");
  }
  ~SimWorld() {
    if (render_ready_) {
      GlContext::Scope gl;
      mjr_freeContext(&context_);
      mjv_freeScene(&scene_gl_);
    }
    if (data_) mj_deleteData(data_);
    if (model_) mj_deleteModel(model_);
  }
  SimWorld(const SimWorld&) = delete;
  SimWorld& operator=(const SimWorld&) = delete;

  const SceneSpec& scene() const { return scene_; }
  mjModel* model() const { return model_; }
  mjData* data() const { return data_; }
  double time() const { return data_->time; }

  int id(mjtObj type, const std::string& name) const {
    const int i = mj_name2id(model_, type, name.c_str());
    if (i < 0) throw NotFoundError("simulation: no " + std::string(mju_type2Str(type)) + " named '" + name + "'");
    return i;
  }

  // ---- State ----
  SimState save() const {
    SimState s;
    s.time = data_->time;
    s.qpos.assign(data_->qpos, data_->qpos + model_->nq);
    s.qvel.assign(data_->qvel, data_->qvel + model_->nv);
    s.act.assign(data_->act, data_->act + model_->na);
    s.ctrl.assign(data_->ctrl, data_->ctrl + model_->nu);
    s.mocap_pos.assign(data_->mocap_pos, data_->mocap_pos + 3 * model_->nmocap);
    s.mocap_quat.assign(data_->mocap_quat, data_->mocap_quat + 4 * model_->nmocap);
    s.eq_active.assign(model_->eq_active, model_->eq_active + model_->neq);
    return s;
  }
  void restore(const SimState& s) {
    data_->time = s.time;
    std::copy(s.qpos.begin(), s.qpos.end(), data_->qpos);
    std::copy(s.qvel.begin(), s.qvel.end(), data_->qvel);
    std::copy(s.act.begin(), s.act.end(), data_->act);
    std::copy(s.ctrl.begin(), s.ctrl.end(), data_->ctrl);
    std::copy(s.mocap_pos.begin(), s.mocap_pos.end(), data_->mocap_pos);
    std::copy(s.mocap_quat.begin(), s.mocap_quat.end(), data_->mocap_quat);
    std::copy(s.eq_active.begin(), s.eq_active.end(), model_->eq_active);
    mj_forward(model_, data_);
  }

  void step(int n = 1) {
    for (int i = 0; i < n; ++i) mj_step(model_, data_);
  }

  // ---- Ground truth ----
  Pose body_pose(int body) const {
    Pose p = Pose::Identity();
    for (int r = 0; r < 3; ++r) {
      p.translation()[r] = data_->xpos[3 * body + r];
      for (int c = 0; c < 3; ++c) p.linear()(r, c) = data_->xmat[9 * body + 3 * r + c];
    }
    return p;
  }
  Pose body_pose(const std::string& name) const { return body_pose(id(mjOBJ_BODY, name)); }
  Eigen::Vector3d site_position(const std::string& name) const {
    const int s = id(mjOBJ_SITE, name);
    return Eigen::Vector3d(data_->site_xpos[3 * s], data_->site_xpos[3 * s + 1], data_->site_xpos[3 * s + 2]);
  }
  double joint_value(const std::string& joint) const {
    return data_->qpos[model_->jnt_qposadr[id(mjOBJ_JOINT, joint)]];
  }
  void set_joint_value(const std::string& joint, double value) {
    data_->qpos[model_->jnt_qposadr[id(mjOBJ_JOINT, joint)]] = value;
    mj_forward(model_, data_);
  }
  // Places a free-joint object (pose of its body in the base frame) and zeroes its velocity.
  void set_free_pose(const std::string& object, const Pose& pose) {
    const int j = id(mjOBJ_JOINT, object + "_free");
    double* q = data_->qpos + model_->jnt_qposadr[j];
    const Eigen::Quaterniond quat(pose.linear());
    q[0] = pose.translation().x(), q[1] = pose.translation().y(), q[2] = pose.translation().z();
    q[3] = quat.w(), q[4] = quat.x(), q[5] = quat.y(), q[6] = quat.z();
    std::fill(data_->qvel + model_->jnt_dofadr[j], data_->qvel + model_->jnt_dofadr[j] + 6, 0.0);
    mj_forward(model_, data_);
  }

  // ---- Camera ----
  int image_size() const { return scene_.camera.image_size; }
  geometry::PinholeCamera intrinsics() const {
    const double n = image_size();
    const double f = 0.5 * n / std::tan(0.5 * model_->cam_fovy[camera_id_] * M_PI / 180.0);
    return geometry::PinholeCamera(f, f, 0.5 * n, 0.5 * n);
  }
  // Camera-to-base transform (camera frame: x right, y down, z forward).
  Pose camera_to_base() const {
    Pose p = Pose::Identity();
    Eigen::Matrix3d mj;
    for (int r = 0; r < 3; ++r) {
      p.translation()[r] = data_->cam_xpos[3 * camera_id_ + r];
      for (int c = 0; c < 3; ++c) mj(r, c) = data_->cam_xmat[9 * camera_id_ + 3 * r + c];
    }
    p.linear() = mj * Eigen::Vector3d(1.0, -1.0, -1.0).asDiagonal();  // MuJoCo's camera looks along -z, y up
    return p;
  }
  // Puts the camera at `camera_to_base` (camera frame as camera_to_base()'s) until moved again: a camera that
  // rides on the arm follows the hand this way. Only the camera's pose is recomputed (mj_camlight), not the physics.
  void set_camera_pose(const Pose& camera_to_base) {
    // The camera hangs from the world body, so its model pose is its pose in the base frame.
    const Eigen::Matrix3d mj = camera_to_base.linear() * Eigen::Vector3d(1.0, -1.0, -1.0).asDiagonal();
    const Eigen::Quaterniond q(mj);
    double* pos = model_->cam_pos + 3 * camera_id_;
    double* quat = model_->cam_quat + 4 * camera_id_;
    for (int i = 0; i < 3; ++i) pos[i] = camera_to_base.translation()[i];
    quat[0] = q.w(), quat[1] = q.x(), quat[2] = q.y(), quat[3] = q.z();
    mj_camlight(model_, data_);
  }

  RgbdFrame render() {
    GlContext::Scope gl;
    ensure_renderer();
    mjv_updateScene(model_, data_, &options_, nullptr, &camera_, mjCAT_ALL, &scene_gl_);
    const int n = image_size();
    const mjrRect viewport = {0, 0, n, n};
    mjr_render(viewport, &scene_gl_, &context_);
    RgbdFrame frame{io::Image(n, n, 3), io::BasicImage<float>(n, n, 1)};
    rgb_buffer_.resize(static_cast<size_t>(n) * n * 3);
    depth_buffer_.resize(static_cast<size_t>(n) * n);
    mjr_readPixels(rgb_buffer_.data(), depth_buffer_.data(), viewport, &context_);
    const double extent = model_->stat.extent;
    const double znear = model_->vis.map.znear * extent, zfar = model_->vis.map.zfar * extent;
    for (int y = 0; y < n; ++y) {
      const int src = n - 1 - y;  // OpenGL rows start at the bottom
      std::memcpy(&frame.rgb.at(0, y), &rgb_buffer_[static_cast<size_t>(src) * n * 3], static_cast<size_t>(n) * 3);
      for (int x = 0; x < n; ++x) {
        const double d = depth_buffer_[static_cast<size_t>(src) * n + x];
        frame.depth.at(x, y) = d >= 1.0 ? 0.0f : static_cast<float>(znear / (1.0 - d * (1.0 - znear / zfar)));
      }
    }
    return frame;
  }

  // An image from the camera turned by `turn` about its own centre and then shifted by `shift` (base frame), as a
  // camera that moved between two captures sees the scene; the camera is put back after.
  RgbdFrame render_moved(const Eigen::Vector3d& shift, const Eigen::Matrix3d& turn) {
    double* pos = model_->cam_pos + 3 * camera_id_;
    double* quat = model_->cam_quat + 4 * camera_id_;
    const std::array<double, 3> pos0 = {pos[0], pos[1], pos[2]};
    const std::array<double, 4> quat0 = {quat[0], quat[1], quat[2], quat[3]};
    // The camera hangs from the world body, so its model pose is its pose in the base frame.
    const Eigen::Quaterniond q = Eigen::Quaterniond(turn) * Eigen::Quaterniond(quat[0], quat[1], quat[2], quat[3]);
    for (int i = 0; i < 3; ++i) pos[i] += shift[i];
    quat[0] = q.w(), quat[1] = q.x(), quat[2] = q.y(), quat[3] = q.z();
    mj_forward(model_, data_);
    RgbdFrame frame = render();
    std::copy(pos0.begin(), pos0.end(), pos);
    std::copy(quat0.begin(), quat0.end(), quat);
    mj_forward(model_, data_);
    return frame;
  }

  // The first surface seen through pixel (u, v): its body, and the point in that body's frame.
  struct Hit {
    int body = -1;
    Eigen::Vector3d local = Eigen::Vector3d::Zero();
    double distance = 0.0;
  };
  Hit cast(const Eigen::Vector2d& pixel) const {
    const Pose cam = camera_to_base();
    const auto K = intrinsics();
    const Eigen::Vector3d dir =
        cam.linear() * Eigen::Vector3d((pixel.x() - K.cx) / K.fx, (pixel.y() - K.cy) / K.fy, 1.0);
    const Eigen::Vector3d unit = dir.normalized();
    int geom = -1;
    const double dist = mj_ray(model_, data_, cam.translation().data(), unit.data(), nullptr, 1, -1, &geom);
    Hit hit;
    if (geom < 0 || dist < 0) return hit;
    hit.body = model_->geom_bodyid[geom];
    hit.distance = dist;
    const Eigen::Vector3d world = cam.translation() + dist * unit;
    const Pose body = body_pose(hit.body);
    hit.local = body.inverse() * world;
    return hit;
  }

  // Exact tracks of `pixels` (seen in state `states[0]`) through every state: each pixel is cast onto
  // the body it sees in the first state, then follows that body and is projected again. A point is
  // marked invisible at a step where something else is in front of it. Restores the current state.
  Tracks ground_truth_tracks(const Points2f& pixels, const std::vector<SimState>& states) {
    if (states.empty()) throw InvalidArgument("ground_truth_tracks: need at least one state");
    const SimState current = save();
    const int P = static_cast<int>(pixels.rows()), H = static_cast<int>(states.size());
    Tracks tracks(P, H, {image_size(), image_size()});
    restore(states[0]);
    std::vector<Hit> hits(static_cast<size_t>(P));
    for (int p = 0; p < P; ++p) hits[static_cast<size_t>(p)] = cast(pixels.row(p).transpose().cast<double>());
    const auto K = intrinsics();
    for (int t = 0; t < H; ++t) {
      if (t > 0) restore(states[static_cast<size_t>(t)]);
      const Pose cam_from_base = camera_to_base().inverse();
      for (int p = 0; p < P; ++p) {
        const Hit& h = hits[static_cast<size_t>(p)];
        if (h.body < 0) {  // nothing there: the point stays
          tracks.set_point(p, t, pixels.row(p).transpose());
          tracks.set_visible(p, t, false);
          continue;
        }
        const Eigen::Vector3d world = body_pose(h.body) * h.local;
        const Eigen::Vector3d in_cam = cam_from_base * world;
        const Eigen::Vector2d uv = in_cam.z() > 1e-6 ? K.project(in_cam) : Eigen::Vector2d(-1, -1);
        tracks.set_point(p, t, uv.cast<float>());
        const Hit seen = cast(uv);
        tracks.set_visible(p, t, in_cam.z() > 1e-6 && seen.distance >= in_cam.norm() - 2e-3);
      }
    }
    restore(current);
    return tracks;
  }

 private:
  void ensure_renderer() {  // with the context current (render's scope)
    if (render_ready_) return;
    mjv_defaultScene(&scene_gl_);
    mjv_defaultOption(&options_);
    mjv_defaultCamera(&camera_);
    mjr_defaultContext(&context_);
    mjv_makeScene(model_, &scene_gl_, 2000);
    mjr_makeContext(model_, &context_, mjFONTSCALE_100);
    mjr_setBuffer(mjFB_OFFSCREEN, &context_);
    if (context_.currentBuffer != mjFB_OFFSCREEN) throw Error("MuJoCo: offscreen rendering is not supported here");
    camera_.type = mjCAMERA_FIXED;
    camera_.fixedcamid = camera_id_;
    scene_gl_.flags[mjRND_REFLECTION] = 0;
    scene_gl_.flags[mjRND_SKYBOX] = 0;
    for (int i = 0; i < mjNGROUP; ++i) options_.sitegroup[i] = 0;  // sites are for ground truth, not for the camera
    render_ready_ = true;
  }

  SceneSpec scene_;
  mjModel* model_ = nullptr;
  mjData* data_ = nullptr;
  int camera_id_ = -1;
  bool render_ready_ = false;
  mjvScene scene_gl_{};
  mjvOption options_{};
  mjvCamera camera_{};
  mjrContext context_{};
  std::vector<unsigned char> rgb_buffer_;
  std::vector<float> depth_buffer_;
};

}  // namespace t2a::sim
