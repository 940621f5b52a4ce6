// The error and picture subcommands of the tool: `measure`, `render`,
// `compare`, and the `simplify --measure` report. Kept out of main.cpp so
// the tool's other subcommands and these can change independently.
#pragma once

#include <quadcell/measure.h>
#include <quadcell/quadcell.h>

#include <CLI/CLI.hpp>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>

namespace qc::app {

struct ErrorCommands;  // the subcommands and the option values CLI11 binds

// Adds measure, render and compare to `app`. The result must outlive parsing
// and run_error_commands.
std::shared_ptr<ErrorCommands> add_error_commands(CLI::App& app);

// When the parsed command line chose one of these subcommands: runs it,
// sets *rc to its exit code, and returns true. Otherwise returns false.
bool run_error_commands(const ErrorCommands& commands, int* rc);

// simplify --measure: the error of `result` against `input` (input is A),
// with the default MeasureOptions.
Status measure_simplified(const MeshView& input, const MeshView& result, MeasureReport* report);
// The report as JSON (model units, relative values, samples, seconds).
nlohmann::json measure_json(const MeasureReport& report);
// The report as a small table on `out`, each line prefixed by `indent`.
void print_measure(std::FILE* out, const MeasureReport& report, const char* indent);

}  // namespace qc::app
