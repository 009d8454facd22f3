// Table detection, colour classes and cell states on simulated frames (the paper's four steps).
#include <google/protobuf/text_format.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numeric>
#include <set>
#include <stdexcept>
#include <vector>

#include "apps/perceive.h"
#include "env/core/rng.h"
#include "env/core/scenario.h"
#include "env/core/scenario_family.h"
#include "env/perception/cell_state_estimator.h"
#include "env/perception/color_classifier.h"
#include "env/perception/reset_perception.h"
#include "env/perception/table_detector.h"
#include "env/sim/sim_env.h"
#include "env/sim/sim_robot.h"

namespace cleanarena::perception {
namespace {

nlohmann::json Perceive(const std::string& scenario, uint64_t seed) {
  apps::PerceiveOptions opt;
  opt.scenario = scenario;
  opt.seed = seed;
  opt.out = (std::filesystem::temp_directory_path() /
             ("cleanarena_perceive_" + std::filesystem::path(scenario).filename().string() + "_" + std::to_string(seed)))
                .string();
  testing::internal::CaptureStdout();
  apps::RunPerceive(opt);
  testing::internal::GetCapturedStdout();
  std::ifstream in(opt.out + "/perceive.json");
  nlohmann::json j = nlohmann::json::parse(in);
  for (const char* png : {"camera.png", "table.png", "labels.png", "histogram.png"}) {
    EXPECT_GT(std::filesystem::file_size(opt.out + "/" + png), 1000u) << png;
  }
  std::filesystem::remove_all(opt.out);
  return j;
}

// Over 5 seeds on both paper scenarios: corners within 1 cm, heading within 2°, the k = 3
// classes one-to-one with the true classes, and >= 95 % of the cells' dominant class right.
TEST(PerceptionTest, PaperScenariosTableClassesAndCells) {
  for (const std::string scenario : {"paper-env-1", "paper-env-2"}) {
    for (uint64_t seed = 0; seed < 5; ++seed) {
      SCOPED_TRACE(scenario + " seed " + std::to_string(seed));
      const nlohmann::json j = Perceive(scenario, seed);
      EXPECT_LT(j["table_corner_error_m"].get<double>(), 0.01);
      EXPECT_LT(j["table_angle_error_deg"].get<double>(), 2.0);
      EXPECT_GE(j["cell_accuracy"].get<double>(), 0.95);
      EXPECT_EQ(j["cells_observed"].get<int>(), 135) << "the retracted arm hides nothing";
      std::set<std::string> true_classes;
      for (const auto& c : j["classes"]) true_classes.insert(c["true_class"].get<std::string>());
      EXPECT_EQ(true_classes.size(), 3u) << j["classes"].dump();
    }
  }
}

// `cleanarena perceive --seed S` shows the perception an env's Reset(S) builds — the table
// detector seeded alike — so that a tournament episode's perception can be looked at: the same
// colour classes, on a table whose fit depends on it (paper-tables-885, whose EM start the
// detector's pixels decide: unseeded, perceive showed a right fit where the episodes had split
// the table).
TEST(PerceptionTest, PerceiveShowsTheEpisodesPerception) {
  const core::Scenario s = core::GenerateFromFamily(core::LoadFamily("paper-tables"), 885);
  const std::string file = (std::filesystem::temp_directory_path() / "cleanarena_perceive_885.textproto").string();
  {
    std::string text;
    ASSERT_TRUE(google::protobuf::TextFormat::PrintToString(s, &text));
    std::ofstream(file) << text;
  }
  for (uint64_t seed : {1, 2}) {
    const nlohmann::json j = Perceive(file, seed);
    std::unique_ptr<env::CleaningEnv> env = sim::MakeSimCleaningEnv(s, env::ObservationMode::kRetract);
    env->Reset(seed);
    const std::vector<float> colors = env->class_colors();
    ASSERT_EQ(colors.size(), 3 * j["classes"].size());
    for (size_t c = 0; c < j["classes"].size(); ++c) {
      for (size_t ch = 0; ch < 3; ++ch) {
        EXPECT_NEAR(j["classes"][c]["mean_rgb"][ch].get<double>(), colors[3 * c + ch], 1e-6) << "seed " << seed << " class " << c;
      }
    }
  }
  std::filesystem::remove(file);
}

// Evaluation matches perceived classes to true ones. A class fitted to dark debris — darker than
// the debris' nominal colour, as beans' shaded sides are, and nearer a stain's — is the debris:
// the true class under which it is likeliest, the share of that class's labelled pixels it
// holds. Not the class most of its pixels are labelled: small debris' pixels miss their labels
// by a pixel or two under the camera's sway, and then the table's numbers win. Nominal colours
// decide only where there are no labels (a remote driver), or a class has no labelled pixel.
TEST(MatchTrueClassesTest, AClassIsTheTrueClassUnderWhichItIsLikeliest) {
  const uint8_t white[3] = {240, 240, 235}, dark[3] = {60, 45, 40}, brown[3] = {150, 100, 60};
  std::vector<uint8_t> px;
  for (int i = 0; i < 1000; ++i) {
    const uint8_t* c = i < 800 ? white : i < 900 ? dark : brown;
    px.insert(px.end(), c, c + 3);
  }
  const ColorClassifier classes = ColorClassifier::Fit(px, 3, 1);
  const int w = classes.Classify(white[0], white[1], white[2]), d = classes.Classify(dark[0], dark[1], dark[2]),
            b = classes.Classify(brown[0], brown[1], brown[2]);
  ASSERT_EQ(std::set<int>({w, d, b}).size(), 3u);
  // true classes: table (white), a stain this table does not have (dark grey-brown), beans (a
  // light brown, lighter than their shaded sides)
  const std::vector<Eigen::Vector3f> nominal = {{0.95f, 0.95f, 0.93f}, {0.25f, 0.2f, 0.18f}, {0.7f, 0.45f, 0.25f}};
  CellObservation obs;
  std::vector<uint8_t> truth;  // 1 + the true class
  auto add = [&](int perceived, uint8_t label, int n) {
    obs.labels.insert(obs.labels.end(), static_cast<size_t>(n), static_cast<uint8_t>(perceived));
    truth.insert(truth.end(), static_cast<size_t>(n), label);
  };
  add(w, 1, 800);  // the table
  add(w, 3, 15);   // beans' labels where the image shows table
  add(d, 1, 20);   // beans' shaded pixels on the table's labels: more than on their own
  add(d, 3, 15);
  add(b, 1, 10);
  add(b, 3, 25);   // beans' lit sides
  add(kNoLabel, 2, 30);  // off the grid: not counted
  std::vector<int> expected(3);
  expected[static_cast<size_t>(w)] = 0;
  expected[static_cast<size_t>(d)] = 2;
  expected[static_cast<size_t>(b)] = 2;
  EXPECT_EQ(MatchTrueClasses(obs, &truth, classes, nominal), expected) << "by the label image";
  expected[static_cast<size_t>(d)] = 1;
  EXPECT_EQ(MatchTrueClasses(obs, nullptr, classes, nominal), expected) << "without labels: the nearest nominal colour";
  const std::vector<uint8_t> short_truth(truth.begin(), truth.end() - 1);
  EXPECT_EQ(MatchTrueClasses(obs, &short_truth, classes, nominal), expected) << "labels of another frame size are none";
  for (size_t i = 815; i < 850; ++i) truth[i] = i % 2 ? 0 : 255;  // the dark pixels: background, the arm
  EXPECT_EQ(MatchTrueClasses(obs, &truth, classes, nominal)[static_cast<size_t>(d)], 1) << "no labelled pixel: the nearest colour";
}

// An episode's truth: one class is the beans, and the classes match one to one, so that a
// step's true transitions are counted. paper-tables-821 at seed 2: a table without stains has
// a class to spare, and the fit spends it on the beans' shaded sides (3 % of the pixels), whose
// mean is nearer the unused stain colour than the beans' own; matched by colour, the
// evaluation called it the stain, no class was dirt and the true transitions were empty.
// paper-env-1 at seed 5: the camera's sway moves the beans' pixels off their labels, most of
// the beans' class's pixels lie on the table's (what a match by majority got wrong).
TEST(MatchTrueClassesTest, OneClassIsTheBeansInAnEpisodesTruth) {
  const std::pair<core::Scenario, uint64_t> cases[] = {
      {core::GenerateFromFamily(core::LoadFamily("paper-tables"), 821), 2}, {core::LoadScenario("paper-env-1"), 5}};
  for (const auto& [s, seed] : cases) {
    std::unique_ptr<env::CleaningEnv> env = sim::MakeSimCleaningEnv(s, env::ObservationMode::kRetract);
    const core::StepResult& first = env->Reset(seed);
    const std::vector<uint8_t> dirt = first.info.privileged.dirt_classes;
    ASSERT_EQ(dirt.size(), 3u);
    EXPECT_EQ(dirt[0], 0) << s.name() << ": the table";
    EXPECT_EQ(std::count(dirt.begin(), dirt.end(), 1), 1) << s.name() << ": one class is the beans";
    const std::vector<float> beans = first.info.privileged.dirt_per_cell;
    const int cell = static_cast<int>(std::max_element(beans.begin(), beans.end()) - beans.begin());
    const core::StepResult& r = env->Step({cell});
    EXPECT_EQ(r.info.privileged.true_transitions.size(), 9u) << s.name() << ": the classes match one to one";
  }
}

// The perception of an episode seeded 0, as an env's Reset builds it.
ResetPerception Build(const robot::RgbdFrame& frame, const core::Scenario& s) {
  return PerceiveAtReset(frame, core::MakeCellGrid(s), s.mdp().num_classes(), 0);
}

TEST(PerceptionTest, CellsUnderTheArmAreUnobservedNotChanged) {
  core::Scenario s = core::LoadScenario("paper-env-1");
  s.mutable_camera()->set_sway_deg(0);  // what the arm does to a reading, not what the sway does
  sim::SimRobot robot(s);
  ASSERT_TRUE(robot.Retract().ok());
  const robot::RgbdFrame clear = robot.Capture();
  const ResetPerception p = Build(clear, s);
  CellObservation before;
  p.estimator->Estimate(clear, *p.classes, before);
  // the tool over the middle of the table at approach height: the arm hangs over it
  const core::CellGrid grid = core::MakeCellGrid(s);
  robot::ToolPath over;
  over.waypoints.resize(1);
  const core::Vec2 c = grid.Centre(67);
  over.waypoints[0].p_BTool = robot.world().X_BT() * Eigen::Vector3d(c.x, c.y, 0.04);
  over.waypoints[0].speed_mps = 0.5;
  ASSERT_TRUE(robot.Execute(over).ok());
  const robot::RgbdFrame occluded = robot.Capture();
  CellObservation now;
  p.estimator->Estimate(occluded, *p.classes, now);
  const auto& labels = robot.true_labels().data;
  int hidden = 0, wrongly_seen = 0, wrongly_hidden = 0;
  for (int cell = 0; cell < grid.num_cells(); ++cell) {
    const auto& pixels = p.estimator->cell_pixels()[static_cast<size_t>(cell)];
    int arm = 0;
    for (int32_t i : pixels) arm += labels[static_cast<size_t>(i)] == render::kArmLabel;
    const double arm_fraction = static_cast<double>(arm) / static_cast<double>(pixels.size());
    if (arm_fraction > 0.6) wrongly_seen += now.observed[static_cast<size_t>(cell)];
    if (arm == 0) wrongly_hidden += !now.observed[static_cast<size_t>(cell)];
    hidden += !now.observed[static_cast<size_t>(cell)];
    // an observed cell did not "change" because of the arm
    if (now.observed[static_cast<size_t>(cell)] && arm == 0) {
      for (int j = 0; j < 3; ++j) {
        EXPECT_NEAR(now.class_probs[cell * 3u + j], before.class_probs[cell * 3u + j], 0.1) << "cell " << cell;
      }
    }
  }
  EXPECT_GE(hidden, 3);
  EXPECT_EQ(wrongly_seen, 0);
  EXPECT_EQ(wrongly_hidden, 0);
}

TEST(PerceptionTest, SameSeedSameImageAndDistributions) {
  const core::Scenario s = core::LoadScenario("paper-env-2");
  sim::SimRobot a(s), b(s);
  a.Reset(3);
  b.Reset(3);
  a.Retract();
  b.Retract();
  const robot::RgbdFrame fa = a.Capture(), fb = b.Capture();
  EXPECT_EQ(fa.rgb.data, fb.rgb.data);
  EXPECT_EQ(fa.depth.data, fb.depth.data);
  const ResetPerception pa = Build(fa, s), pb = Build(fb, s);
  CellObservation oa, ob;
  pa.estimator->Estimate(fa, *pa.classes, oa);
  pb.estimator->Estimate(fb, *pb.classes, ob);
  EXPECT_EQ(oa.class_probs, ob.class_probs);
  b.Reset(4);
  b.Retract();
  EXPECT_NE(b.Capture().rgb.data, fa.rgb.data);
}

TEST(PerceptionTest, MalformedFramesGetClearErrors) {
  const core::Scenario s = core::LoadScenario("paper-env-1");
  sim::SimRobot robot(s);
  robot.Retract();
  const robot::RgbdFrame good = robot.Capture();
  auto expect_error = [](const robot::RgbdFrame& f, const std::string& text) {
    try {
      DetectTable(f);
      ADD_FAILURE() << "accepted; expected: " << text;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(text), std::string::npos) << e.what();
    }
  };
  robot::RgbdFrame f = good;
  f.rgb.data.clear();
  expect_error(f, "frame: empty");
  f = good;
  f.depth.width = 320;
  expect_error(f, "frame.depth = 320x480: must be 640x480");
  f = good;
  f.depth.data[1000] = std::nanf("");
  expect_error(f, "frame.depth[1][360] = nan: must be finite");
  f = good;
  std::fill(f.depth.data.begin(), f.depth.data.end(), 0.0f);
  expect_error(f, "no plane in view");
  f = good;  // a wall: every point on a vertical plane
  for (int v = 0; v < f.intrinsics.height; ++v) {
    for (int u = 0; u < f.intrinsics.width; ++u) f.depth.data[static_cast<size_t>(v * f.intrinsics.width + u)] = 1.0f;
  }
  f.X_BC = Eigen::Isometry3d::Identity();  // looking along B's z... rotate: optical axis horizontal
  f.X_BC.linear() << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  expect_error(f, "no plane in view");
  // the estimator checks sizes too
  const TableEstimate table = DetectTable(good);
  const CellStateEstimator est(good, table, core::MakeCellGrid(s));
  robot::RgbdFrame small = good;
  small.rgb.width = 10;
  CellObservation out;
  std::vector<uint8_t> px(300, 128);
  EXPECT_THROW(est.Estimate(small, ColorClassifier::Fit(px, 3, 0), out), std::invalid_argument);
  EXPECT_THROW(ColorClassifier::Fit(std::vector<uint8_t>(9, 0), 3, 0), std::invalid_argument);
}

TEST(ColorClassifierTest, SeparatesDistinctColoursAndSelectsKByBic) {
  core::Rng rng(1);
  std::vector<uint8_t> px;
  const uint8_t colours[3][3] = {{230, 230, 225}, {90, 160, 75}, {90, 55, 30}};
  for (int i = 0; i < 3000; ++i) {
    const auto& c = colours[i % 3 == 0 ? 0 : (i % 3 == 1 ? 1 : 2)];
    for (int ch = 0; ch < 3; ++ch) {
      px.push_back(static_cast<uint8_t>(std::clamp(c[ch] + 4.0 * rng.Normal(), 0.0, 255.0)));
    }
  }
  const ColorClassifier c = ColorClassifier::Fit(px, 3, 7);
  std::set<int> labels;
  for (const auto& col : colours) labels.insert(c.Classify(col[0], col[1], col[2]));
  EXPECT_EQ(labels.size(), 3u);
  EXPECT_EQ(ColorClassifier::SelectK(px, 1, 5, 7), 3);
}

// A noisy camera (sd 16 of 255 per channel) over a white table: its channels saturate at 255,
// so the table's colours are not one Gaussian, and a three-class EM fit spends two classes on
// the table and merges the rare beans into the green patch. Two fitted classes that overlap
// that much are one surface: the fit takes more components and merges the overlapping ones, and
// the table, the patch and the beans are each a class of their own.
TEST(ColorClassifierTest, ANoisyCamerasSaturatedTableIsOneClassAndTheBeansTheirOwn) {
  core::Rng rng(3);
  std::vector<uint8_t> px;
  const uint8_t table[3] = {235, 235, 230}, patch[3] = {89, 158, 77}, bean[3] = {92, 56, 31};
  for (int i = 0; i < 20000; ++i) {
    const int which = i % 50;  // 2 % beans, 8 % patch, 90 % table, as paper-env-1 is seen
    const uint8_t* c = which == 0 ? bean : which <= 4 ? patch : table;
    for (int ch = 0; ch < 3; ++ch) px.push_back(static_cast<uint8_t>(std::clamp(std::lround(c[ch] + 16.0 * rng.Normal()), 0L, 255L)));
  }
  const ColorClassifier c = ColorClassifier::Fit(px, 3, 7);
  const int t = c.Classify(table[0], table[1], table[2]), p = c.Classify(patch[0], patch[1], patch[2]),
            b = c.Classify(bean[0], bean[1], bean[2]);
  EXPECT_NE(t, p);
  EXPECT_NE(t, b);
  EXPECT_NE(p, b) << "the beans merged into the patch";
  EXPECT_NEAR(c.weight(t), 0.9, 0.03);
  EXPECT_EQ(c.Classify(255, 255, 255), t) << "a saturated table pixel is the table";
  EXPECT_EQ(c.Classify(255, 240, 255), t);
}

// The family's paper-tables-885: a mid-blue table under a noisy camera (pixel noise 15.8: ΔE
// ~11 in a and b), dark stains, a few purple beans (2 % of the pixels). EM from k-means' start
// split the broad table into two classes and put the beans into the stains' — a local optimum
// (log-likelihood ~120 below the better fit), from which the learners never reached 5 % dirt
// in two seed sets. A split-and-merge move (merge the table's two classes, split the stains')
// finds the better fit: for the episodes' seeds, the table is one class and over a third of
// the beans' pixels are a class of their own (their shaded sides read as the stains' class:
// 40 % of them, at this noise, in the fit that was right before too).
TEST(ColorClassifierTest, ABroadNoisyTableIsOneClassWhateverEmsStart) {
  const core::Scenario s = core::GenerateFromFamily(core::LoadFamily("paper-tables"), 885);
  ASSERT_GT(s.camera().pixel_noise(), 15.0);
  const int k = s.mdp().num_classes();
  for (uint64_t seed : {1, 2}) {  // the seeds of two seed sets' episodes, as an env's Reset seeds
    sim::SimRobot robot(s);
    robot.Reset(seed);
    ASSERT_TRUE(robot.Retract().ok());
    const robot::RgbdFrame frame = robot.Capture();
    const ResetPerception p = PerceiveAtReset(frame, core::MakeCellGrid(s), k, seed);
    const CellStateEstimator& estimator = *p.estimator;
    const ColorClassifier& classes = *p.classes;
    const auto& labels = robot.true_labels().data;
    std::vector<std::vector<int>> seen(static_cast<size_t>(k), std::vector<int>(static_cast<size_t>(k), 0));  // [true][fitted]
    for (const auto& pixels : estimator.cell_pixels()) {
      for (int32_t i : pixels) {
        const uint8_t* px = &frame.rgb.data[static_cast<size_t>(i) * 3];
        const int truth = labels[static_cast<size_t>(i)] - 1;
        if (truth >= 0 && truth < k) ++seen[static_cast<size_t>(truth)][static_cast<size_t>(classes.Classify(px[0], px[1], px[2]))];
      }
    }
    auto commonest = [&](int truth) {
      const auto& row = seen[static_cast<size_t>(truth)];
      return static_cast<int>(std::max_element(row.begin(), row.end()) - row.begin());
    };
    const int table = commonest(0), stain = commonest(1);
    EXPECT_GT(classes.weight(table), 0.85) << "seed " << seed << ": the table split";
    ASSERT_NE(stain, table) << "seed " << seed;
    const int third = k * (k - 1) / 2 - table - stain;  // the class neither is
    const auto& beans = seen[2];
    EXPECT_GT(3 * beans[static_cast<size_t>(third)], std::accumulate(beans.begin(), beans.end(), 0))
        << "seed " << seed << ": under a third of the beans' pixels are a class of their own";
  }
}

// A table one channel of which lies within the camera's noise of 255 (the family's
// paper-tables-802: a light green table at pixel noise 11.6): a share of its pixels sit at 255
// exactly — a spike, not a Gaussian's tail — which EM fitted as a class of its own, and the
// beans merged into the stains' class (the learner cleaned nothing in 200 actions). The classes
// are fitted on the unclipped pixels: each fitted class is mostly pixels of its own true class.
TEST(ColorClassifierTest, AClippedChannelIsNotAClassOfItsOwn) {
  const core::Scenario s = core::GenerateFromFamily(core::LoadFamily("paper-tables"), 802);
  ASSERT_GT(s.camera().pixel_noise(), 11.0);
  sim::SimRobot robot(s);
  ASSERT_TRUE(robot.Retract().ok());
  const robot::RgbdFrame frame = robot.Capture();
  const ResetPerception p = Build(frame, s);
  const auto& labels = robot.true_labels().data;
  const int k = s.mdp().num_classes();
  std::vector<std::vector<int>> seen(static_cast<size_t>(k), std::vector<int>(static_cast<size_t>(k), 0));  // [fitted][true]
  int clipped = 0;
  for (const auto& pixels : p.estimator->cell_pixels()) {
    for (int32_t i : pixels) {
      const uint8_t* px = &frame.rgb.data[static_cast<size_t>(i) * 3];
      const int truth = labels[static_cast<size_t>(i)] - 1;
      if (truth < 0 || truth >= k) continue;
      clipped += px[0] == 255 || px[1] == 255 || px[2] == 255;
      ++seen[static_cast<size_t>(p.classes->Classify(px[0], px[1], px[2]))][static_cast<size_t>(truth)];
    }
  }
  EXPECT_GT(clipped, 5000) << "the table's pixels clip";
  std::set<int> majority;
  for (int j = 0; j < k; ++j) {
    const auto& row = seen[static_cast<size_t>(j)];
    majority.insert(static_cast<int>(std::max_element(row.begin(), row.end()) - row.begin()));
  }
  EXPECT_EQ(majority.size(), static_cast<size_t>(k)) << "two fitted classes are one surface, and two surfaces one class";
}

// Three surfaces under sensor noise of sd 15 (levels), one of them with a channel beyond 255:
// each fitted class is mostly its own surface, and each surface is ≥ 95 % classified as its own
// class, whatever share of the bright surface clips. A near-white table 3 levels above 255 in
// red clips in about 70 % of its pixels (a majority: dropping the clipped pixels from the fit
// while they were a minority, as this classifier once did, left its spike a class and the beans
// inside the patch's); a yellow stain 45 levels above it in red clips whole (a minority: dropped,
// it was no class, and the table two) and stays a class of its own.
TEST(ColorClassifierTest, ASurfaceClippedInAnyShareIsOneClass) {
  struct Surface {
    double rgb[3];
    int share;  // of 100 pixels
  };
  const std::vector<std::vector<Surface>> tables = {
      {{{258, 236, 246}, 94}, {{134, 130, 97}, 4}, {{164, 51, 120}, 2}},  // the near-white table
      {{{150, 160, 170}, 87}, {{300, 210, 40}, 10}, {{92, 56, 31}, 3}},   // the yellow stain
  };
  for (size_t t = 0; t < tables.size(); ++t) {
    core::Rng rng(3 + t);
    std::vector<uint8_t> px;
    std::vector<int> truth;
    for (int i = 0; i < 6000; ++i) {
      const int slot = i % 100;
      int s = 0;
      for (int acc = tables[t][0].share; slot >= acc; acc += tables[t][static_cast<size_t>(s)].share) ++s;
      truth.push_back(s);
      for (int ch = 0; ch < 3; ++ch) {
        px.push_back(static_cast<uint8_t>(std::lround(std::clamp(tables[t][static_cast<size_t>(s)].rgb[ch] + 15.0 * rng.Normal(), 0.0, 255.0))));
      }
    }
    const ColorClassifier c = ColorClassifier::Fit(px, 3, 5);
    std::vector<std::array<int, 3>> seen(3, std::array<int, 3>{});  // [surface][class]
    for (size_t i = 0; i < truth.size(); ++i) {
      ++seen[static_cast<size_t>(truth[i])][static_cast<size_t>(c.Classify(px[i * 3], px[i * 3 + 1], px[i * 3 + 2]))];
    }
    std::set<int> own;
    for (int s = 0; s < 3; ++s) {
      const auto& row = seen[static_cast<size_t>(s)];
      const auto best = std::max_element(row.begin(), row.end());
      own.insert(static_cast<int>(best - row.begin()));
      const int all = row[0] + row[1] + row[2];
      EXPECT_GE(*best, 0.95 * all) << "table " << t << ", surface " << s << ": " << row[0] << " / " << row[1] << " / " << row[2];
    }
    EXPECT_EQ(own.size(), 3u) << "table " << t << ": two surfaces one class";
  }
}

// A surface under less light (a shadow: about half, the ambient alone) or more keeps its class:
// each class is judged at the colour relit by the likeliest light strength. White in a shadow
// is grey, and nearer the brown beans than the white in Lab; it is still the table. A colour
// no light strength makes out of another class keeps its own.
TEST(ColorClassifierTest, AShadowedSurfaceKeepsItsClass) {
  core::Rng rng(2);
  std::vector<uint8_t> px;
  const uint8_t colours[3][3] = {{235, 235, 230}, {90, 160, 75}, {92, 56, 31}};
  for (int i = 0; i < 3000; ++i) {
    for (int ch = 0; ch < 3; ++ch) {
      px.push_back(static_cast<uint8_t>(std::clamp(colours[i % 3][ch] + 2.0 * rng.Normal(), 0.0, 255.0)));
    }
  }
  const ColorClassifier c = ColorClassifier::Fit(px, 3, 7);
  auto lit = [](const uint8_t* colour, double s) {  // the colour under s times the light, sRGB
    std::array<uint8_t, 3> out{};
    for (int ch = 0; ch < 3; ++ch) {
      const double e = colour[ch] / 255.0;
      const double l = (e <= 0.04045 ? e / 12.92 : std::pow((e + 0.055) / 1.055, 2.4)) * s;
      const double back = l <= 0.0031308 ? 12.92 * l : 1.055 * std::pow(std::min(l, 1.0), 1.0 / 2.4) - 0.055;
      out[static_cast<size_t>(ch)] = static_cast<uint8_t>(std::lround(std::clamp(back, 0.0, 1.0) * 255.0));
    }
    return out;
  };
  const int table = c.Classify(235, 235, 230), green = c.Classify(90, 160, 75), bean = c.Classify(92, 56, 31);
  ASSERT_EQ(std::set<int>({table, green, bean}).size(), 3u);
  for (double s : {0.45, 0.55, 0.7, 1.0}) {
    SCOPED_TRACE(s);
    const auto t = lit(colours[0], s), g = lit(colours[1], s), b = lit(colours[2], s);
    EXPECT_EQ(c.Classify(t[0], t[1], t[2]), table) << "the table in a shadow";
    EXPECT_EQ(c.Classify(g[0], g[1], g[2]), green);
    EXPECT_EQ(c.Classify(b[0], b[1], b[2]), bean);
  }
  const auto bright = lit(colours[2], 1.3);
  EXPECT_EQ(c.Classify(bright[0], bright[1], bright[2]), bean) << "a bean under a brighter light";
}

// A class fitted on one frame of a uniform surface is as tight as that frame's noise; the next
// frame's pixels of it, a little darker and noisier, must not fall to a broad class beside it
// (beans blurred into the table: every mix from brown to white). No class is tighter than a
// camera keeps a colour, a few ΔE.
TEST(ColorClassifierTest, APixelAFewDeltaEOffATightClassKeepsIt) {
  core::Rng rng(3);
  std::vector<uint8_t> px;
  for (int i = 0; i < 6000; ++i) {
    std::array<double, 3> c{};
    if (i % 3 != 2) {
      c = {235, 235, 230};  // the table: uniform, noise of sd 1
      for (double& v : c) v += rng.Normal();
    } else {  // beans and their blurred rims: brown mixed with the table in any share
      const double t = rng.Uniform01() * 0.8;
      const double brown[3] = {92, 56, 31}, table[3] = {235, 235, 230};
      for (int ch = 0; ch < 3; ++ch) c[static_cast<size_t>(ch)] = (1 - t) * brown[ch] + t * table[ch] + 3.0 * rng.Normal();
    }
    for (double v : c) px.push_back(static_cast<uint8_t>(std::clamp(v, 0.0, 255.0)));
  }
  const ColorClassifier c = ColorClassifier::Fit(px, 2, 5);
  const int table = c.Classify(235, 235, 230), bean = c.Classify(92, 56, 31);
  ASSERT_NE(table, bean);
  // the next frame 3 % darker, and a pixel's noise of a few levels
  for (const auto& p : std::vector<std::array<uint8_t, 3>>{{228, 228, 223}, {222, 227, 216}, {226, 222, 219}}) {
    EXPECT_EQ(c.Classify(p[0], p[1], p[2]), table) << int(p[0]) << " " << int(p[1]) << " " << int(p[2]);
  }
  EXPECT_EQ(c.Classify(150, 120, 100), bean) << "a rim that is half bean";
}

// Blur mixes the colours of two surfaces at their border (a green stain on the white table): such
// a pixel is the nearer of the two, not a third class whose spread happens to cover the mix —
// the beans', fitted with their own blurred rims (every mix from brown to white). Without this,
// a stain's rim read as beans after every clean and the learner never stopped (blur 0.5 px,
// docs/scenarios.md#lighting).
TEST(ColorClassifierTest, ABorderOfTwoSurfacesIsOneOfThemNotAThirdClass) {
  core::Rng rng(4);
  std::vector<uint8_t> px;
  const double table[3] = {235, 235, 230}, green[3] = {90, 160, 75}, brown[3] = {92, 56, 31};
  for (int i = 0; i < 9000; ++i) {
    std::array<double, 3> c{};
    const int kind = i % 6;  // 3 table, 2 green, 1 beans with their rims
    const double t = kind == 5 ? rng.Uniform01() * 0.8 : 0.0;
    for (int ch = 0; ch < 3; ++ch) {
      const double base = kind < 3 ? table[ch] : kind < 5 ? green[ch] : (1 - t) * brown[ch] + t * table[ch];
      c[static_cast<size_t>(ch)] = base + 2.0 * rng.Normal();
    }
    for (double v : c) px.push_back(static_cast<uint8_t>(std::clamp(v, 0.0, 255.0)));
  }
  const ColorClassifier c = ColorClassifier::Fit(px, 3, 9);
  const int t_cls = c.Classify(235, 235, 230), g_cls = c.Classify(90, 160, 75), b_cls = c.Classify(92, 56, 31);
  ASSERT_EQ(std::set<int>({t_cls, g_cls, b_cls}).size(), 3u);
  for (double share : {0.2, 0.35, 0.45, 0.55, 0.65, 0.8}) {  // of green, on the table
    uint8_t mix[3];
    for (int ch = 0; ch < 3; ++ch) mix[ch] = static_cast<uint8_t>(std::lround((1 - share) * table[ch] + share * green[ch]));
    EXPECT_EQ(c.Classify(mix[0], mix[1], mix[2]), share < 0.5 ? t_cls : g_cls) << share;
  }
  EXPECT_EQ(c.Classify(150, 120, 100), b_cls) << "a bean's own rim, half bean";
}

}  // namespace
}  // namespace cleanarena::perception
