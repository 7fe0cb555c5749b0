// tw-model's inputs and outputs as JSON: a machine file (what
// bench/model_measure.sh writes from this host's benchmarks, or a cluster
// described by hand) and a prediction as a JSON row (layout files:
// tilewire/model/layout_file.hpp). Every reader is strict: an unknown key, a
// value of the wrong type or out of range throws tw::Error naming it.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "tilewire/model/frame_model.hpp"
#include "tilewire/model/layout_file.hpp"

namespace tw::model {

using Json = nlohmann::ordered_json;

// Presets: "cluster" (the projected cluster: 200 Gb/s links, a
// 1.5 us hop, one core's compositing rate); anything else throws.
Machine machine_preset(std::string_view name);
// Keys as in machine_json(); keys absent keep `base`'s values.
Machine machine_from_json(const Json& j, Machine base);
Machine read_machine(const std::string& path, const Machine& base);
Json machine_json(const Machine& m);

Json prediction_json(const Prediction& p);

// Every JSON document of a file of benchmark reports, one a line (after
// tw-run's "[r] " prefix; lines without a '{' are skipped), each given its
// line number as "line". `who` names the reader in messages. Throws
// tw::Error naming the file and the line.
std::vector<Json> read_reports(const std::string& path, const std::string& who);
// The median of `v` (the mean of the middle two for an even count); not empty.
double median_of(std::vector<double> v);

}  // namespace tw::model
