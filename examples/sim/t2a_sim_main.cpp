// t2a-sim: renders the simulated robot's tasks. For every task: the start and goal RGB-D images,
// the exact ground-truth tracks of the default 20x20 query grid from start to goal (H = 8 steps),
// an overlay of those tracks, and one contact sheet (start | goal | tracks, a row per task).
//   t2a-sim [--tasks DIR | --task FILE.json] [--out DIR] [--horizon H]   (t2a-sim --help)
#include <t2a_cli.hpp>
#include <t2a_sim/sim_world.hpp>
#include <t2a_sim/tasks.hpp>

#include <track2act/io/overlay.hpp>
#include <track2act/io/tracks_io.hpp>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

namespace fs = std::filesystem;

int main(int argc, char** argv) {
  CLI::App app{"Renders the simulated robot's tasks: start and goal images, exact tracks and a contact sheet.",
               "t2a-sim"};
  std::string tasks_dir = T2A_DEFAULT_TASK_DIR, task_file, out = "t2a-sim-out";
  int horizon = 8;
  auto* tasks_option =
      app.add_option("--tasks", tasks_dir, "a folder of task files (*.json)")->check(CLI::ExistingDirectory);
  app.add_option("--task", task_file, "one task file instead")->check(CLI::ExistingFile)->excludes(tasks_option);
  app.add_option("--out", out, "where to write the images and tracks")->capture_default_str();
  app.add_option("--horizon", horizon, "steps H of the tracks")->check(CLI::Range(2, 64))->capture_default_str();
  if (const int rc = t2a::cli::parse(app, argc, argv); rc >= 0) return rc;
  try {
    std::vector<std::string> files;
    if (!task_file.empty()) {
      files.push_back(task_file);
    } else {
      if (!fs::is_directory(tasks_dir)) throw t2a::IoError(tasks_dir + ": not a folder of task files");
      for (const auto& e : fs::directory_iterator(tasks_dir))
        if (e.path().extension() == ".json") files.push_back(e.path().string());
      std::sort(files.begin(), files.end());
    }
    fs::create_directories(out);
    std::vector<t2a::io::Image> sheet;
    std::printf("%-18s %-4s %8s %10s %12s  %s\n", "task", "lvl", "moving", "moved_px", "goal_check", "description");
    for (const auto& file : files) {
      const auto task = t2a::sim::load_task(file);
      t2a::sim::SimWorld world(task.scene);
      world.step(50);  // free objects settle on the table
      const auto start_pose = world.body_pose(task.goal.object);
      const auto states = t2a::sim::interpolated_states(world, task, horizon);
      const auto start = world.render();
      world.restore(states.back());
      const auto goal = world.render();
      const bool goal_ok = t2a::sim::evaluate(world, task, start_pose).success;
      world.restore(states.front());

      const int n = world.image_size();
      const t2a::Points2f grid = t2a::default_query_grid({n, n});
      const t2a::Tracks tracks = world.ground_truth_tracks(grid, states);
      const Eigen::VectorXf moved = t2a::final_displacement(tracks);
      int moving = 0;
      double moving_sum = 0.0;
      for (int p = 0; p < tracks.num_points(); ++p) {
        if (moved[p] > 2.0f) ++moving, moving_sum += moved[p];
      }
      const auto overlay = t2a::io::draw_tracks(start.rgb, tracks);

      const std::string dir = out + "/" + task.name;
      fs::create_directories(dir);
      t2a::io::save_png(start.rgb, dir + "/start.png");
      t2a::io::save_png(goal.rgb, dir + "/goal.png");
      t2a::io::save_png(overlay, dir + "/tracks.png");
      t2a::io::save_tracks_json(tracks, dir + "/tracks.json");
      sheet.insert(sheet.end(), {start.rgb, goal.rgb, overlay});
      std::printf("%-18s %-4s %8d %10.2f %12s  %s\n", task.name.c_str(), task.level.c_str(), moving,
                  moving ? moving_sum / moving : 0.0, goal_ok ? "ok" : "FAILED", task.description.c_str());
      if (!goal_ok) throw t2a::Error(file + ": the goal state does not pass the task's own success test");
    }
    t2a::io::save_png(t2a::io::contact_sheet(sheet, 3), out + "/contact_sheet.png");
    std::printf("wrote %zu tasks to %s/ (start.png, goal.png, tracks.png, tracks.json each; contact_sheet.png)\n",
                files.size(), out.c_str());
    return 0;
  } catch (const t2a::Error& e) {
    std::fprintf(stderr, "t2a-sim: %s\n", e.what());
    return 1;
  }
}
