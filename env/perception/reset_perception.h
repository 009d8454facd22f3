#pragma once

/// The perception an episode starts from (docs/mdp.md#observation), in one place for every
/// caller — CleaningEnv's Reset and `cleanarena perceive` — so that what perceive shows is the
/// episode's perception: on the reset frame (a clear view), the table detected (RANSAC seeded
/// with the episode's seed), the pixel-to-cell map over the grid, k colour classes fitted on
/// the cells' pixels with the same seed, and the first observation. And, for evaluation only,
/// which true class each perceived class is.

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <vector>

#include "env/core/cell_grid.h"
#include "env/core/scenario.h"
#include "env/perception/cell_state_estimator.h"
#include "env/perception/color_classifier.h"
#include "env/robot/rgbd_frame.h"

namespace cleanarena::perception {

struct ResetPerception {
  std::unique_ptr<CellStateEstimator> estimator;  // the pixel map, over the detected table
  std::unique_ptr<ColorClassifier> classes;       // k classes, commonest first
  CellObservation first;                          // the reset frame's observation
  // wall-clock time of each stage, milliseconds: table detection with the pixel map and the
  // samples, the colour fit, the first observation
  double detect_ms = 0.0, fit_ms = 0.0, observe_ms = 0.0;
};

/// Perceives the reset frame (validated: ValidateFrame). Throws core::FailedPrecondition, the
/// message starting "perception at reset: ", where the frame shows no table or fewer than 10
/// pixels per class of the grid's cells (the scene's state: a camera that does not see the
/// table), and std::invalid_argument for k outside [1, 16].
ResetPerception PerceiveAtReset(const robot::RgbdFrame& frame, const core::CellGrid& grid, int k, uint64_t seed);

/// Evaluation only (privileged): per perceived class, the index of the true class it is, among
/// the m whose nominal colours (sRGB, [0, 1]) are given (-1 where m is 0). true_labels: the
/// renderer's label image of the frame `observation` was perceived from (per pixel 1 + the true
/// class; 0 and values above m are no surface), or null where the robot has none (a remote
/// driver). A perceived class is the true class under which it is likeliest: the one the
/// largest share of whose labelled grid pixels read as it (not the one most of its own pixels
/// are: under the camera's sway small debris' pixels miss their labels, and the table's numbers
/// would win). Without labels, or for a class with no labelled pixel, the one whose nominal
/// colour is nearest its mean (Lab) — which misleads where a class is fitted to shaded debris,
/// darker than its colour. Two perceived classes may be one true class.
std::vector<int> MatchTrueClasses(const CellObservation& observation, const std::vector<uint8_t>* true_labels,
                                  const ColorClassifier& classes, const std::vector<Eigen::Vector3f>& nominal_rgb);

/// The scenario's classes' nominal colours (sRGB, [0, 1]), in class order: MatchTrueClasses's.
std::vector<Eigen::Vector3f> NominalColours(const core::Scenario& scenario);

}  // namespace cleanarena::perception
