// Where and how a result was made: written into every output file and report.
#pragma once

#include <string>

#include "results_file.hpp"

namespace sb {

std::string springbench_version();
std::string git_commit();       // at build time; "-dirty" when the tree had changes
std::string compiler_description();
std::string host_name();
std::string cpu_model();
int cpu_cores();
std::string utc_timestamp();    // ISO 8601
// GPU name and driver from nvidia-smi, if there is one ("" otherwise).
std::string nvidia_smi_query(const std::string& fields);

// Every provenance attribute of a sweep; `command_line` as the user typed it.
Attributes provenance_attributes(const std::string& command_line);

}  // namespace sb
