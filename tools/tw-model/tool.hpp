// The parts of tw-model's program (tools/tw-model/tw_model.cpp): the paper's
// tables, the scenes it sweeps, the validation against tw-pipeline's
// measured frames, and the plot.
#pragma once

#include <string>
#include <vector>

#include "tilewire/model/frame_model.hpp"
#include "tilewire/model/model_config.hpp"
#include "tilewire/model/scenes.hpp"

namespace tw::model {

// tw-model --paper: both tables beside the published ones; JSON or text.
void print_paper(bool json);

// A measured frame of tw-pipeline --json beside the model's prediction.
struct Validation {
  int ranks = 0;
  std::string layout, op;
  int launches = 0;  // the measured figures are medians over these
  Prediction model;
  // exchange_us: the empty frame's (ranks arrive together, as the model
  // has them); frame_exchange_us: in a frame, with the ranks' skew.
  double frame_exchange_us = 0;
  double queue_pairs = 0, registered_bytes = 0;  // the largest of any rank
  double frame_us = 0, exchange_us = 0, route_us = 0, composite_us = 0, display_us = 0;
};
// Reads tw-pipeline frame reports (JSON, one a line, a "[0] " prefix
// allowed), takes the medians of each configuration's launches and
// predicts each with the machine; throws naming a bad line.
std::vector<Validation> validate(const std::string& path, const Machine& m);
void print_validation(const std::vector<Validation>& v, bool json, Json* out);

// A PNG of the predicted terms against N, the measured frames on it.
void plot(const std::string& path, const std::vector<Prediction>& predicted,
          const std::vector<Validation>& measured, const std::string& title);

}  // namespace tw::model
