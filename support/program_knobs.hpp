// The tools', benchmarks' and test suites' own TW_* variables: a table of
// their own beside the library's (tilewire/core/detail/knob_table.hpp),
// read by the same strict parser, listed by tw-info after the library's.
#pragma once

#include <optional>
#include <span>
#include <string>
#include <string_view>

#include "tilewire/core/knob.hpp"

namespace tw::support {

std::span<const core::Knob> program_knobs() noexcept;
// As core::knob_count and the others, on this table; a name not in it
// throws tw::Error (a programming error).
std::optional<std::uint64_t> program_knob_count(std::string_view name);
std::optional<double> program_knob_real(std::string_view name);
std::optional<std::string> program_knob_text(std::string_view name);

}  // namespace tw::support
